//! The ops on NHWC maps, each a chain of one stage: convolution and pooling, recorded on the
//! dfdx tape.
//!
//! The kernels live with their stages (`conv`, `pool`); `chain` runs stages; these ops are
//! the one-stage chains that the layers and users call. Nothing below imports this module.

use super::chain::{chain, InputGrad, Stage};
use super::conv::{Activation, ConvSpec, ConvStage};
use super::pool::{GlobalPool, Pooling};
use super::{Float, MapShape};
use dfdx::prelude::*;

/// 2-D convolution of an NHWC batch `x`, plus a bias, then `activation`, recorded on the tape
/// of `x`.
///
/// `kernel` has the sizes `[kernel_rows, kernel_cols, in_channels, out_channels]` and `bias`
/// `out_channels` values; any shape types with those sizes do (the layers use
/// [`ParamDim`](super::ParamDim)s). The output is `[batch, out_rows, out_cols, out_channels]`
/// as [`ConvGeometry`](super::ConvGeometry) computes it. Gradients flow to `x`, `kernel` and `bias`. The work runs
/// on the threads of the current rayon pool. A fused [`Activation::Relu`] costs a fraction of
/// a separate `relu` op.
///
/// # Panics
/// When the shapes do not fit together (see [`ConvGeometry::new`](super::ConvGeometry::new)).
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
    let stage = Stage::Conv(Box::new(ConvStage::new(kernel, bias, spec, activation)));
    chain(
        x,
        vec![stage],
        |[b, h, w, c]| (b, h, w, c),
        InputGrad::Computed,
    )
}

/// 2x2 max pooling with stride 2, as Keras' `MaxPool2D(2)`: `[B, H, W, C] -> [B, H/2, W/2, C]`
/// rounded down, so that an odd last row or column is dropped.
pub fn max_pool_2x2<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
) -> Tensor<MapShape, E, Cpu, T>
where
    Cpu: Device<E>,
{
    let shape = |[b, h, w, c]: [usize; 4]| (b, h, w, c);
    chain(
        x,
        vec![Stage::Pool(Pooling::Max2x2)],
        shape,
        InputGrad::Computed,
    )
}

/// The largest value of each channel over all rows and columns: `[B, H, W, C] -> [B, C]`.
///
/// # Panics
/// When the maps have no cells.
pub fn global_max_pool<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
) -> Tensor<(usize, usize), E, Cpu, T>
where
    Cpu: Device<E>,
{
    global_pool(x, GlobalPool::Max)
}

/// The mean of each channel over all rows and columns: `[B, H, W, C] -> [B, C]`.
///
/// # Panics
/// When the maps have no cells.
pub fn global_mean_pool<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
) -> Tensor<(usize, usize), E, Cpu, T>
where
    Cpu: Device<E>,
{
    global_pool(x, GlobalPool::Mean)
}

/// The global pooling `kind` of `x`: `[B, H, W, C] -> [B, C]`.
pub(crate) fn global_pool<E: Float, T: Tape<E, Cpu>>(
    x: Tensor<MapShape, E, Cpu, T>,
    kind: GlobalPool,
) -> Tensor<(usize, usize), E, Cpu, T>
where
    Cpu: Device<E>,
{
    chain(
        x,
        vec![Stage::Pool(Pooling::Global(kind))],
        |[b, _, _, c]| (b, c),
        InputGrad::Computed,
    )
}
