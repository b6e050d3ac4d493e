//! Layers as dfdx modules: convolution, dense, 2x2 max pooling and global pooling.
//!
//! Parameters are initialised as Keras does: Glorot uniform kernels and weights, zero
//! biases. [`dfdx::nn::ResetParams`] re-draws them the same way from the device's RNG.

use super::chain::Stage;
use super::collection::{probe, BUILT_BY_CONSTRUCTORS};
use super::conv::{Activation, ConvSpec, ConvStage};
use super::ops::{conv2d, global_pool, max_pool_2x2};
use super::param::{glorot_uniform, new_param, zeros, ParamDim, Shape1, Shape2, Shape4};
use super::pool::GlobalPool;
use super::{Float, MapShape};
use dfdx::prelude::*;

/// A 2-D convolution with bias and activation over NHWC maps: see [`conv2d`].
#[derive(Clone, Debug)]
pub struct Conv2d<E: Dtype = f32, D: Storage<E> = Cpu> {
    /// `[kernel_rows, kernel_cols, in_channels, out_channels]`, the Keras layout.
    pub kernel: Tensor<Shape4, E, D>,
    /// One bias per output channel.
    pub bias: Tensor<Shape1, E, D>,
    /// Stride and padding.
    pub spec: ConvSpec,
    /// Applied to the output.
    pub activation: Activation,
}

impl<E: Float> Conv2d<E, Cpu>
where
    Cpu: Device<E>,
{
    /// A convolution from `in_channels` to `out_channels` with a square `kernel_size` kernel.
    pub fn new(
        dev: &Cpu,
        in_channels: usize,
        out_channels: usize,
        kernel_size: usize,
        spec: ConvSpec,
        activation: Activation,
    ) -> Self {
        let [k, i, o] = [kernel_size, in_channels, out_channels].map(ParamDim);
        Conv2d {
            kernel: new_param(dev, (k, k, i, o), glorot_uniform),
            bias: new_param(dev, (o,), zeros),
            spec,
            activation,
        }
    }

    /// Input channels.
    pub fn in_channels(&self) -> usize {
        self.kernel.shape().2 .0
    }

    /// Output channels.
    pub fn out_channels(&self) -> usize {
        self.kernel.shape().3 .0
    }

    /// This convolution as a stage of a chain.
    pub(crate) fn stage(&self) -> Stage<E> {
        Stage::Conv(Box::new(ConvStage::new(
            &self.kernel,
            &self.bias,
            self.spec,
            self.activation,
        )))
    }
}

impl<E, D> TensorCollection<E, D> for Conv2d<E, D>
where
    E: Float,
    D: Device<E>,
{
    type To<E2: Dtype, D2: Device<E2>> = Conv2d<E2, D2>;

    fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
        visitor: &mut V,
    ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
        let layout = probe(visitor, |c: &Self| (c.spec, c.activation))?;
        visitor.visit_fields(
            (
                Self::tensor(
                    "kernel",
                    |c| &c.kernel,
                    |c| &mut c.kernel,
                    TensorOptions::reset_with(glorot_uniform),
                ),
                Self::tensor(
                    "bias",
                    |c| &c.bias,
                    |c| &mut c.bias,
                    TensorOptions::reset_with(zeros),
                ),
            ),
            move |(kernel, bias)| {
                let (spec, activation) = layout.expect(BUILT_BY_CONSTRUCTORS);
                Conv2d {
                    kernel,
                    bias,
                    spec,
                    activation,
                }
            },
        )
    }
}

impl<E: Float, T: Tape<E, Cpu>> Module<Tensor<MapShape, E, Cpu, T>> for Conv2d<E, Cpu>
where
    Cpu: Device<E>,
{
    type Output = Tensor<MapShape, E, Cpu, T>;
    type Error = CpuError;

    fn try_forward(&self, x: Tensor<MapShape, E, Cpu, T>) -> Result<Self::Output, CpuError> {
        Ok(conv2d(
            x,
            &self.kernel,
            &self.bias,
            self.spec,
            self.activation,
        ))
    }
}

/// A dense (fully connected) layer, `y = x · weight + bias` on `[batch, inputs]`.
#[derive(Clone, Debug)]
pub struct Dense<E: Dtype = f32, D: Storage<E> = Cpu> {
    /// `[inputs, outputs]`, the Keras layout.
    pub weight: Tensor<Shape2, E, D>,
    /// One bias per output.
    pub bias: Tensor<Shape1, E, D>,
}

impl<E: Float> Dense<E, Cpu>
where
    Cpu: Device<E>,
{
    /// A dense layer from `inputs` to `outputs` features.
    pub fn new(dev: &Cpu, inputs: usize, outputs: usize) -> Self {
        Dense {
            weight: new_param(dev, (ParamDim(inputs), ParamDim(outputs)), glorot_uniform),
            bias: new_param(dev, (ParamDim(outputs),), zeros),
        }
    }

    /// Input features.
    pub fn inputs(&self) -> usize {
        self.weight.shape().0 .0
    }

    /// Output features.
    pub fn outputs(&self) -> usize {
        self.weight.shape().1 .0
    }
}

impl<E, D> TensorCollection<E, D> for Dense<E, D>
where
    E: Float,
    D: Device<E>,
{
    type To<E2: Dtype, D2: Device<E2>> = Dense<E2, D2>;

    fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
        visitor: &mut V,
    ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
        visitor.visit_fields(
            (
                Self::tensor(
                    "weight",
                    |d| &d.weight,
                    |d| &mut d.weight,
                    TensorOptions::reset_with(glorot_uniform),
                ),
                Self::tensor(
                    "bias",
                    |d| &d.bias,
                    |d| &mut d.bias,
                    TensorOptions::reset_with(zeros),
                ),
            ),
            |(weight, bias)| Dense { weight, bias },
        )
    }
}

impl<E: Float, T: Tape<E, Cpu>> Module<Tensor<(usize, usize), E, Cpu, T>> for Dense<E, Cpu>
where
    Cpu: Device<E>,
{
    type Output = Tensor<(usize, usize), E, Cpu, T>;
    type Error = CpuError;

    fn try_forward(&self, x: Tensor<(usize, usize), E, Cpu, T>) -> Result<Self::Output, CpuError> {
        let (inputs, outputs) = (self.inputs(), self.outputs());
        let batch = x.shape().0;
        // Same ids as the parameters, so that the gradients land on them.
        let weight = self
            .weight
            .retaped::<T>()
            .try_reshape_like(&(inputs, outputs))?;
        let bias = self.bias.retaped::<T>().try_reshape_like(&(outputs,))?;
        x.try_matmul(weight)?
            .try_add(bias.try_broadcast_like::<_, Axis<0>>(&(batch, outputs))?)
    }
}

/// 2x2 max pooling with stride 2: see [`max_pool_2x2`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MaxPool2x2;

impl ZeroSizedModule for MaxPool2x2 {}
impl NonMutableModule for MaxPool2x2 {}

impl<E: Float, T: Tape<E, Cpu>> Module<Tensor<MapShape, E, Cpu, T>> for MaxPool2x2
where
    Cpu: Device<E>,
{
    type Output = Tensor<MapShape, E, Cpu, T>;
    type Error = CpuError;

    fn try_forward(&self, x: Tensor<MapShape, E, Cpu, T>) -> Result<Self::Output, CpuError> {
        Ok(max_pool_2x2(x))
    }
}

impl<E: Float, T: Tape<E, Cpu>> Module<Tensor<MapShape, E, Cpu, T>> for GlobalPool
where
    Cpu: Device<E>,
{
    type Output = Tensor<(usize, usize), E, Cpu, T>;
    type Error = CpuError;

    fn try_forward(&self, x: Tensor<MapShape, E, Cpu, T>) -> Result<Self::Output, CpuError> {
        Ok(global_pool(x, *self))
    }
}
