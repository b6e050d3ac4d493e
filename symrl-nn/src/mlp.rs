//! A multilayer perceptron for vector observations.

use super::collection::{probe, Layers, BUILT_BY_CONSTRUCTORS};
use super::inputs::ShapeError;
use super::layers::Dense;
use super::Float;
use dfdx::prelude::*;
use serde::{Deserialize, Serialize};

/// The nonlinearity between the layers of an [`Mlp`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Nonlinearity {
    /// `tanh`, CleanRL's choice for classic control.
    #[default]
    Tanh,
    /// `max(0, x)`.
    Relu,
}

/// The width and depth of an [`Mlp`].
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MlpConfig {
    /// Units of each hidden layer, input side first (empty: a linear model).
    pub hidden: Vec<usize>,
    /// The nonlinearity after each hidden layer.
    pub nonlinearity: Nonlinearity,
}

/// Two hidden layers of 64 units with tanh, as CleanRL's PPO for classic control.
impl Default for MlpConfig {
    fn default() -> Self {
        MlpConfig {
            hidden: vec![64, 64],
            nonlinearity: Nonlinearity::Tanh,
        }
    }
}

/// What an [`Mlp`] reads and writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MlpIo {
    /// Features per observation.
    pub inputs: usize,
    /// Outputs per observation.
    pub outputs: usize,
}

/// A multilayer perceptron `[B, inputs] -> [B, outputs]` of [`Dense`] layers: the network
/// for vector observations. Its parameters, as dfdx visits them: `hidden.{i}` and `head`
/// (each `.weight` and `.bias`).
#[derive(Clone, Debug)]
pub struct Mlp<E: Dtype = f32, D: Storage<E> = Cpu> {
    config: MlpConfig,
    io: MlpIo,
    hidden: Layers<Dense<E, D>>,
    head: Dense<E, D>,
}

impl<E: Float> Mlp<E, Cpu>
where
    Cpu: Device<E>,
{
    /// A freshly initialised network (Glorot uniform weights, zero biases).
    pub fn new(dev: &Cpu, config: &MlpConfig, io: MlpIo) -> Self {
        let mut inputs = io.inputs;
        let hidden = config
            .hidden
            .iter()
            .map(|&units| {
                let layer = Dense::new(dev, inputs, units);
                inputs = units;
                layer
            })
            .collect::<Vec<_>>();
        Mlp {
            config: config.clone(),
            io,
            hidden: hidden.into(),
            head: Dense::new(dev, inputs, io.outputs),
        }
    }
}

impl<E: Dtype, D: Storage<E>> Mlp<E, D> {
    /// The configuration it was built with.
    pub fn config(&self) -> &MlpConfig {
        &self.config
    }

    /// Its inputs and outputs.
    pub fn io(&self) -> MlpIo {
        self.io
    }

    /// Whether `features` features per observation fit the network.
    ///
    /// # Errors
    /// When they differ from [`MlpIo::inputs`].
    pub fn check_input(&self, features: usize) -> Result<(), ShapeError> {
        if features == self.io.inputs {
            Ok(())
        } else {
            Err(ShapeError::Features {
                expected: self.io.inputs,
                found: features,
            })
        }
    }
}

impl<E: Float, D: Device<E>> TensorCollection<E, D> for Mlp<E, D> {
    type To<E2: Dtype, D2: Device<E2>> = Mlp<E2, D2>;

    fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
        visitor: &mut V,
    ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
        let layout = probe(visitor, |n: &Self| (n.config.clone(), n.io))?;
        visitor.visit_fields(
            (
                Self::module("hidden", |n| &n.hidden, |n| &mut n.hidden),
                Self::module("head", |n| &n.head, |n| &mut n.head),
            ),
            move |(hidden, head)| {
                let (config, io) = layout.expect(BUILT_BY_CONSTRUCTORS);
                Mlp {
                    config,
                    io,
                    hidden,
                    head,
                }
            },
        )
    }
}

impl<E: Float, T: Tape<E, Cpu>> Module<Tensor<(usize, usize), E, Cpu, T>> for Mlp<E, Cpu>
where
    Cpu: Device<E>,
{
    type Output = Tensor<(usize, usize), E, Cpu, T>;
    type Error = CpuError;

    /// # Panics
    /// When the features do not fit (see [`Mlp::check_input`]).
    fn try_forward(&self, x: Tensor<(usize, usize), E, Cpu, T>) -> Result<Self::Output, CpuError> {
        if let Err(e) = self.check_input(x.shape().1) {
            panic!("Mlp: {e}");
        }
        let mut h = x;
        for layer in self.hidden.iter() {
            h = layer.try_forward(h)?;
            h = match self.config.nonlinearity {
                Nonlinearity::Tanh => h.try_tanh()?,
                Nonlinearity::Relu => h.try_relu()?,
            };
        }
        self.head.try_forward(h)
    }
}
