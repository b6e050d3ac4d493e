//! Parameter tensors whose sizes are chosen at run time, and their initialisation.

use super::Float;
use dfdx::prelude::*;
use rand::distributions::Uniform;

/// A dimension of a parameter tensor, fixed when its layer is built.
///
/// dfdx 0.13 visits the parameters of a model (for optimizers, gradients, safetensors) with
/// `TensorOptions`, which code outside dfdx can only create for shapes made of compile-time
/// dimensions (`ConstShape`). `ParamDim` satisfies that bound while carrying its size at run
/// time. The compile-time size it declares (0, like its default) is read only when dfdx builds
/// a module from nothing (`BuildModule`); the layers of [this crate](crate) are built by their
/// constructors instead.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct ParamDim(pub usize);

impl Dim for ParamDim {
    fn size(&self) -> usize {
        self.0
    }

    fn from_size(size: usize) -> Option<Self> {
        Some(ParamDim(size))
    }
}

impl ConstDim for ParamDim {
    const SIZE: usize = 0;
}

/// Shape of a vector parameter (a bias).
pub type Shape1 = (ParamDim,);
/// Shape of a matrix parameter (a dense layer's weights, `[inputs, outputs]`).
pub type Shape2 = (ParamDim, ParamDim);
/// Shape of a convolution kernel, `[kernel_rows, kernel_cols, in_channels, out_channels]`.
pub type Shape4 = (ParamDim, ParamDim, ParamDim, ParamDim);

/// Fills `t` with Glorot (Xavier) uniform values, as Keras initialises kernels: uniform in
/// `[-l, l]` with `l = sqrt(6 / (fan_in + fan_out))`, where for a shape
/// `[..receptive, inputs, outputs]` `fan_in = inputs * receptive` and
/// `fan_out = outputs * receptive`.
pub(crate) fn glorot_uniform<S: Shape, E: Float, D: Device<E>>(
    t: &mut Tensor<S, E, D>,
) -> Result<(), D::Err> {
    let dims = t.shape().concrete();
    let dims = dims.as_ref();
    let (receptive, io) = dims.split_at(dims.len().saturating_sub(2));
    let receptive: usize = receptive.iter().product();
    let fans = receptive * io.iter().sum::<usize>();
    let limit = (6.0 / fans.max(1) as f64).sqrt();
    let limit = E::from_f64(limit).expect("a float converts to the parameter type");
    t.try_fill_with_distr(Uniform::new_inclusive(-limit, limit))
}

/// Fills `t` with zeros, as Keras initialises biases.
pub(crate) fn zeros<S: Shape, E: Float, D: Device<E>>(
    t: &mut Tensor<S, E, D>,
) -> Result<(), D::Err> {
    t.try_fill_with_zeros()
}

/// A parameter of the given sizes, filled by `init` (one of this module's initialisers).
pub(crate) fn new_param<S: Shape, E: Float>(
    dev: &Cpu,
    shape: S,
    init: fn(&mut Tensor<S, E, Cpu>) -> Result<(), CpuError>,
) -> Tensor<S, E, Cpu>
where
    Cpu: Device<E>,
{
    let mut t = dev.zeros_like(&shape);
    init(&mut t).expect("filling a CPU tensor cannot fail");
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glorot_limits_follow_the_fans() {
        let dev = Cpu::seed_from_u64(1);
        // 3x3 kernel, 4 -> 8 channels: fans 36 + 72, limit sqrt(6 / 108).
        let k: Tensor<Shape4, f64, _> = new_param(
            &dev,
            (ParamDim(3), ParamDim(3), ParamDim(4), ParamDim(8)),
            glorot_uniform,
        );
        let limit = (6.0f64 / 108.0).sqrt();
        let v = k.as_vec();
        assert!(v.iter().all(|x| x.abs() <= limit));
        let largest = v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(largest > 0.9 * limit, "{largest} vs {limit}");
        // Dense 10 -> 6: limit sqrt(6 / 16).
        let w: Tensor<Shape2, f64, _> =
            new_param(&dev, (ParamDim(10), ParamDim(6)), glorot_uniform);
        let limit = (6.0f64 / 16.0).sqrt();
        assert!(w.as_vec().iter().all(|x| x.abs() <= limit));
    }
}
