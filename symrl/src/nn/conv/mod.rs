//! 2-D convolution of NHWC maps: the shape arithmetic ([`ConvGeometry`]), the im2col + GEMM
//! kernels and the op that records its backward pass on the dfdx tape ([`conv2d`]).
//!
//! With the channels of a cell contiguous, the patch of an output pixel is a few runs of
//! contiguous input values (one per kernel row), and the convolution of a batch is the GEMM
//! `[B*Ho*Wo, Kh*Kw*Cin] x [Kh*Kw*Cin, Cout] -> [B*Ho*Wo, Cout]`, whose result is the NHWC
//! output itself. The kernel is stored as `[Kh, Kw, Cin, Cout]` (the Keras layout), which is
//! that `[Kh*Kw*Cin, Cout]` matrix. The patches are built a cache-sized tile of rows at a
//! time, in tasks of whole images that rayon spreads over its threads.

mod geometry;
mod kernels;

pub use geometry::ConvGeometry;

use super::tape::{grad_values, put_grad, take_grad, to_vec};
use super::{Float, MapShape};
use dfdx::prelude::*;
use kernels::{backward_kernel, forward_kernel};
use serde::{Deserialize, Serialize};

/// How a convolution treats the border of its input.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Padding {
    /// Zero padding as Keras' `padding="same"`: the output has `ceil(input / stride)` rows
    /// and columns (the input's size for stride 1); when the padding of an axis is odd, the
    /// extra row or column goes to the bottom or right.
    #[default]
    Same,
    /// No padding, as Keras' `padding="valid"`: `(input - kernel) / stride + 1` rows and
    /// columns, rounded down.
    Valid,
}

/// The stride and padding of a convolution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ConvSpec {
    /// Step between two output pixels, in input pixels, along both axes (at least 1).
    pub stride: usize,
    /// Border handling.
    pub padding: Padding,
}

impl ConvSpec {
    /// Stride 1 with "same" padding: the output has the size of the input.
    pub const SAME: ConvSpec = ConvSpec {
        stride: 1,
        padding: Padding::Same,
    };
}

/// The function a convolution applies to its output (after the bias).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Activation {
    /// None: the identity.
    #[default]
    Linear,
    /// `max(0, x)`, with derivative 0 at 0 (as dfdx's `relu`).
    Relu,
}

impl Activation {
    /// The activation of `x`.
    pub(super) fn apply<E: Float>(self, x: E) -> E {
        match self {
            Activation::Linear => x,
            Activation::Relu => x.max(E::zero()),
        }
    }
}

/// The gradient before a relu, from the gradient after it and the relu's output.
fn relu_backward<E: Float>(grad: &[E], out: &[E]) -> Vec<E> {
    grad.iter()
        .zip(out)
        .map(|(&g, &o)| if o > E::zero() { g } else { E::zero() })
        .collect()
}

/// The sizes of a tensor of rank 4.
fn dims4<S: Shape>(shape: &S, what: &str) -> [usize; 4] {
    let concrete = shape.concrete();
    <[usize; 4]>::try_from(concrete.as_ref()).unwrap_or_else(|_| {
        panic!("conv2d: the {what} must have 4 dimensions, its shape is {shape:?}")
    })
}

/// 2-D convolution of an NHWC batch `x`, plus a bias, then `activation`, recorded on the tape
/// of `x`.
///
/// `kernel` has the sizes `[kernel_rows, kernel_cols, in_channels, out_channels]` and `bias`
/// `out_channels` values; any shape types with those sizes do (the layers use
/// [`ParamDim`](super::ParamDim)s). The output is `[batch, out_rows, out_cols, out_channels]`
/// as [`ConvGeometry`] computes it. Gradients flow to `x`, `kernel` and `bias`. The work runs
/// on the threads of the current rayon pool. A fused [`Activation::Relu`] costs a fraction of
/// a separate `relu` op.
///
/// # Panics
/// When the shapes do not fit together (see [`ConvGeometry::new`]).
pub fn conv2d<E: Float, K: Shape, B: Shape, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
    kernel: &Tensor<K, E, Cpu>,
    bias: &Tensor<B, E, Cpu>,
    spec: ConvSpec,
    activation: Activation,
) -> Tensor<MapShape, E, Cpu, T>
where
    Cpu: Device<E>,
{
    let x = x.contiguous();
    let g = ConvGeometry::new(x.shape().concrete(), dims4(kernel.shape(), "kernel"), spec);
    assert_eq!(
        bias.shape().num_elements(),
        g.out_channels,
        "conv2d: {} kernels need as many biases, got {}",
        g.out_channels,
        bias.shape().num_elements()
    );
    let (x, mut tape) = x.split_tape();
    let input = to_vec(&x);
    let kernel_data = to_vec(kernel);
    let mut out = vec![E::zero(); g.output_shape().num_elements()];
    let bias_data = to_vec(bias);
    let threads = super::threads();
    forward_kernel(
        &g,
        &input,
        &kernel_data,
        &bias_data,
        activation,
        &mut out,
        threads,
    );
    // The gradient of a relu reads its output.
    let relu_out = (T::OWNS_TAPE && activation == Activation::Relu).then(|| out.clone());
    let out = x.device().tensor_from_vec(out, g.output_shape());
    if T::OWNS_TAPE {
        let (x, kernel, bias, out) = (x.ghost(), kernel.ghost(), bias.ghost(), out.ghost());
        tape.add_backward_op(move |grads| {
            let grad_out = take_grad::<E>(grads.get_or_alloc_mut(&out)?);
            let mut grad_x = take_grad::<E>(grads.get_or_alloc_mut(&x)?);
            let mut grad_kernel = take_grad::<E>(grads.get_or_alloc_mut(&kernel)?);
            let before_relu = relu_out.map(|out| relu_backward(&grad_out, &out));
            backward_kernel(
                &g,
                &input,
                &kernel_data,
                before_relu.as_deref().unwrap_or(&grad_out),
                &mut grad_x,
                &mut grad_kernel,
                grad_values::<E>(grads.get_or_alloc_mut(&bias)?),
                super::threads(),
            );
            put_grad::<E>(grads.get_or_alloc_mut(&kernel)?, grad_kernel);
            put_grad::<E>(grads.get_or_alloc_mut(&x)?, grad_x);
            put_grad::<E>(grads.get_or_alloc_mut(&out)?, grad_out);
            Ok(())
        });
    }
    out.put_tape(tape)
}
