//! Tensor aliases: every tensor in symrl lives on dfdx's CPU device with `f32` values and
//! runtime dimensions.

use dfdx::prelude::{Cpu, NoneTape, Tensor};

/// A scalar.
pub type Tensor0<T = NoneTape> = Tensor<(), f32, Cpu, T>;
/// A vector, `[n]`.
pub type Tensor1<T = NoneTape> = Tensor<(usize,), f32, Cpu, T>;
/// A matrix, `[rows, cols]`.
pub type Tensor2<T = NoneTape> = Tensor<(usize, usize), f32, Cpu, T>;
/// A rank-3 tensor.
pub type Tensor3<T = NoneTape> = Tensor<(usize, usize, usize), f32, Cpu, T>;
/// A rank-4 tensor; batches of maps are `[batch, rows, cols, channels]` (NHWC).
pub type Tensor4<T = NoneTape> = Tensor<(usize, usize, usize, usize), f32, Cpu, T>;
