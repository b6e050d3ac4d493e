//! The reference network for map observations: uavSim's actor and critic (`MapModel`).

use super::chain::{chain, share, InputGrad, Stage};
use super::collection::{probe, Layers, BUILT_BY_CONSTRUCTORS};
use super::conv::{Activation, ConvSpec};
use super::inputs::{MapBatch, MapMembers, ShapeError};
use super::layers::{Conv2d, Dense};
use super::pool::{GlobalPool, Pooling};
use super::{Float, MapShape};
use dfdx::prelude::*;
use serde::{Deserialize, Serialize};

/// The width and depth of a [`MapNet`]. The field comments name the reference's parameters.
///
/// The network: a 1x1 convolution to `kernels` channels without activation (a pixel-wise
/// embedding); `blocks` times [a `kernel_size` convolution with relu; double the kernels;
/// another with relu; 2x2 max pooling if `block_pooling`]; global pooling over rows and
/// columns; concatenation with the scalar features; `hidden_layers` dense layers of
/// `hidden_size` units with relu; a linear head. All convolutions use "same" padding.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapNetConfig {
    /// Kernels of the embedding and of the first convolution (`conv_kernels`).
    pub kernels: usize,
    /// Convolution blocks (`conv_layers`).
    pub blocks: usize,
    /// Rows and columns of the convolution kernels (`conv_kernel_size`).
    pub kernel_size: usize,
    /// 2x2 max pooling after each block (`use_pooling`).
    pub block_pooling: bool,
    /// From feature maps to a feature vector (`conversion: "reduce"` is [`GlobalPool::Max`]).
    pub global_pool: GlobalPool,
    /// Units of each hidden dense layer (`hidden_layer_size`).
    pub hidden_size: usize,
    /// Hidden dense layers (`hidden_layer_num`).
    pub hidden_layers: usize,
}

impl MapNetConfig {
    /// The paper's network (uavSim's `config/equiv/*.json`): 24 kernels, 5 blocks of 3x3
    /// convolutions with pooling, global max pooling, 3 hidden layers of 256 units.
    pub fn paper() -> Self {
        MapNetConfig {
            kernels: 24,
            blocks: 5,
            kernel_size: 3,
            block_pooling: true,
            global_pool: GlobalPool::Max,
            hidden_size: 256,
            hidden_layers: 3,
        }
    }

    /// The smallest map side the network accepts: each pooled block halves the map
    /// (rounding down), and the global pooling needs at least one cell.
    pub fn min_map_side(&self) -> usize {
        if self.block_pooling {
            1 << self.blocks
        } else {
            1
        }
    }
}

/// The CPU-sized network, the same architecture narrower and shallower than the paper's:
/// 8 kernels, 2 blocks of 3x3 convolutions with pooling, global max pooling, 2 hidden layers
/// of 64 units.
impl Default for MapNetConfig {
    fn default() -> Self {
        MapNetConfig {
            kernels: 8,
            blocks: 2,
            kernel_size: 3,
            block_pooling: true,
            global_pool: GlobalPool::Max,
            hidden_size: 64,
            hidden_layers: 2,
        }
    }
}

/// What a [`MapNet`] reads and writes: the channels of its maps, the number of scalar
/// features, and the number of outputs (actions for an actor, 1 for a critic).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapNetIo {
    /// Channels of the input maps.
    pub map_channels: usize,
    /// Scalar features per observation.
    pub scalars: usize,
    /// Outputs per observation.
    pub outputs: usize,
}

impl MapNetIo {
    /// The inputs of `batch`, with `outputs` outputs.
    pub fn of<E: Dtype>(batch: &MapBatch<E>, outputs: usize) -> Self {
        MapNetIo {
            map_channels: batch.held_maps().shape().3,
            scalars: batch.scalars().shape().1,
            outputs,
        }
    }
}

/// Two convolutions with relu, the second doubling the channels.
#[derive(Clone, Debug)]
struct ConvBlock<E: Dtype, D: Storage<E>> {
    conv1: Conv2d<E, D>,
    conv2: Conv2d<E, D>,
}

impl<E: Float, D: Device<E>> TensorCollection<E, D> for ConvBlock<E, D> {
    type To<E2: Dtype, D2: Device<E2>> = ConvBlock<E2, D2>;

    fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
        visitor: &mut V,
    ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
        visitor.visit_fields(
            (
                Self::module("conv1", |b| &b.conv1, |b| &mut b.conv1),
                Self::module("conv2", |b| &b.conv2, |b| &mut b.conv2),
            ),
            |(conv1, conv2)| ConvBlock { conv1, conv2 },
        )
    }
}

/// The reference actor or critic network (see [`MapNetConfig`]) as a dfdx module: it maps
/// `(maps, scalars)`, an NHWC batch `[B, H, W, C]` and `[B, S]`, to `[B, outputs]`, and
/// records on the tape of `maps` when it has one.
///
/// Its parameters, as dfdx visits them (the names in safetensors files): `embed`,
/// `blocks.{i}.conv1`, `blocks.{i}.conv2` (each `.kernel` and `.bias`), `hidden.{i}` and `head`
/// (each `.weight` and `.bias`).
#[derive(Clone, Debug)]
pub struct MapNet<E: Dtype = f32, D: Storage<E> = Cpu> {
    config: MapNetConfig,
    io: MapNetIo,
    embed: Conv2d<E, D>,
    blocks: Layers<ConvBlock<E, D>>,
    hidden: Layers<Dense<E, D>>,
    head: Dense<E, D>,
}

impl<E: Float> MapNet<E, Cpu>
where
    Cpu: Device<E>,
{
    /// A freshly initialised network (Glorot uniform kernels and weights, zero biases, drawn
    /// from the device's RNG).
    pub fn new(dev: &Cpu, config: &MapNetConfig, io: MapNetIo) -> Self {
        let k = config.kernel_size;
        let (same, linear, relu) = (ConvSpec::SAME, Activation::Linear, Activation::Relu);
        let embed = Conv2d::new(dev, io.map_channels, config.kernels, 1, same, linear);
        let blocks = (0..config.blocks)
            .map(|i| {
                let width = config.kernels << i;
                ConvBlock {
                    conv1: Conv2d::new(dev, width, width, k, same, relu),
                    conv2: Conv2d::new(dev, width, 2 * width, k, same, relu),
                }
            })
            .collect::<Vec<_>>();
        let mut inputs = (config.kernels << config.blocks) + io.scalars;
        let hidden = (0..config.hidden_layers)
            .map(|_| {
                let layer = Dense::new(dev, inputs, config.hidden_size);
                inputs = config.hidden_size;
                layer
            })
            .collect::<Vec<_>>();
        MapNet {
            config: config.clone(),
            io,
            embed,
            blocks: blocks.into(),
            hidden: hidden.into(),
            head: Dense::new(dev, inputs, io.outputs),
        }
    }
}

impl<E: Dtype, D: Storage<E>> MapNet<E, D> {
    /// Whether `batch` fits the network: its channels, its features, a common batch size,
    /// and maps of at least [`MapNetConfig::min_map_side`].
    ///
    /// # Errors
    /// The first misfit found.
    pub fn check_input(&self, batch: &MapBatch<E>) -> Result<(), ShapeError> {
        let (_, rows, cols, channels) = *batch.held_maps().shape();
        let (maps, features, width) = (
            batch.len(),
            batch.scalars().shape().0,
            batch.scalars().shape().1,
        );
        let min_side = self.config.min_map_side();
        if channels != self.io.map_channels {
            Err(ShapeError::Channels {
                expected: self.io.map_channels,
                found: channels,
            })
        } else if width != self.io.scalars {
            Err(ShapeError::Features {
                expected: self.io.scalars,
                found: width,
            })
        } else if maps != features {
            Err(ShapeError::Batch { maps, features })
        } else if rows < min_side || cols < min_side {
            Err(ShapeError::MapTooSmall {
                rows,
                cols,
                blocks: self.config.blocks,
                min_side,
            })
        } else {
            Ok(())
        }
    }

    /// The configuration it was built with.
    pub fn config(&self) -> &MapNetConfig {
        &self.config
    }

    /// Its inputs and outputs.
    pub fn io(&self) -> MapNetIo {
        self.io
    }
}

impl<E: Float, D: Device<E>> TensorCollection<E, D> for MapNet<E, D> {
    type To<E2: Dtype, D2: Device<E2>> = MapNet<E2, D2>;

    fn iter_tensors<V: ModuleVisitor<Self, E, D>>(
        visitor: &mut V,
    ) -> Result<Option<Self::To<V::E2, V::D2>>, V::Err> {
        let layout = probe(visitor, |n: &Self| (n.config.clone(), n.io))?;
        visitor.visit_fields(
            (
                Self::module("embed", |n| &n.embed, |n| &mut n.embed),
                Self::module("blocks", |n| &n.blocks, |n| &mut n.blocks),
                Self::module("hidden", |n| &n.hidden, |n| &mut n.hidden),
                Self::module("head", |n| &n.head, |n| &mut n.head),
            ),
            move |(embed, blocks, hidden, head)| {
                let (config, io) = layout.expect(BUILT_BY_CONSTRUCTORS);
                MapNet {
                    config,
                    io,
                    embed,
                    blocks,
                    hidden,
                    head,
                }
            },
        )
    }
}

impl<E: Float, T: Tape<E, Cpu>>
    Module<(Tensor<MapShape, E, Cpu, T>, Tensor<(usize, usize), E, Cpu>)> for MapNet<E, Cpu>
where
    Cpu: Device<E>,
{
    type Output = Tensor<(usize, usize), E, Cpu, T>;
    type Error = CpuError;

    /// The backward pass computes the gradient of the maps too, as any dfdx module's does
    /// for an input on the tape ([`MapNet::forward_data`] does not).
    ///
    /// # Panics
    /// When the inputs do not fit the network (see [`MapNet::check_input`], which says so
    /// without panicking; `symrl::model::Network::run` checks first).
    fn try_forward(
        &self,
        (maps, scalars): (Tensor<MapShape, E, Cpu, T>, Tensor<(usize, usize), E, Cpu>),
    ) -> Result<Self::Output, CpuError> {
        self.try_forward_with(maps, scalars, InputGrad::Computed, None)
    }
}

impl<E: Float> MapNet<E, Cpu>
where
    Cpu: Device<E>,
{
    /// The outputs for `maps` and `scalars` recorded on `tape`, whose backward pass computes
    /// the gradients of the parameters alone: the maps are data, not on the tape, and get no
    /// gradient (which spares the embedding's input-gradient product and a gradient of the
    /// maps' size per pass). What symrl's `Network::run` calls.
    ///
    /// # Panics
    /// As [`Module::forward`]'s.
    pub fn forward_data<T: Tape<E, Cpu>>(
        &self,
        maps: Tensor<MapShape, E, Cpu>,
        scalars: Tensor<(usize, usize), E, Cpu>,
        tape: T,
    ) -> Tensor<(usize, usize), E, Cpu, T> {
        self.try_forward_with(maps.put_tape(tape), scalars, InputGrad::Skipped, None)
            .expect("CPU ops do not fail")
    }

    /// The outputs for `batch` recorded on `tape`, the maps as data (as
    /// [`forward_data`](Self::forward_data)). When the batch holds each observation's map
    /// once ([`MapBatch::members`]), the embedding (a 1x1 convolution, which commutes with
    /// moving cells) runs once per observation, and so does the first block's first
    /// convolution when every member's cell order is a rotation or reflection of the maps
    /// (it commutes with them once its kernel turns too: one convolution by the members'
    /// kernels side by side); the output is copied to each member in its cell order. The
    /// outputs are those of the batch of every member's maps, and the parameter gradients,
    /// to rounding, at a fraction of the cost of those two layers.
    ///
    /// # Panics
    /// As [`Module::forward`]'s.
    pub fn forward_batch<T: Tape<E, Cpu>>(
        &self,
        batch: MapBatch<E>,
        tape: T,
    ) -> Tensor<(usize, usize), E, Cpu, T> {
        let members = batch.members().cloned();
        let maps = batch.held_maps().clone().put_tape(tape);
        let scalars = batch.scalars().clone();
        self.try_forward_with(maps, scalars, InputGrad::Skipped, members)
            .expect("CPU ops do not fail")
    }

    /// The forward pass, the maps' gradient computed or not as `input_grad` says, the maps
    /// held once per observation for `members`.
    fn try_forward_with<T: Tape<E, Cpu>>(
        &self,
        maps: Tensor<MapShape, E, Cpu, T>,
        scalars: Tensor<(usize, usize), E, Cpu>,
        input_grad: InputGrad,
        members: Option<MapMembers>,
    ) -> Result<Tensor<(usize, usize), E, Cpu, T>, CpuError> {
        let held = maps.retaped::<NoneTape>();
        let input = match members.clone() {
            Some(members) => MapBatch::of_members(held, scalars.clone(), members),
            None => MapBatch::new(held, scalars.clone()),
        };
        if let Err(e) = self.check_input(&input) {
            panic!("MapNet: {e}");
        }
        // The trunk, from the maps to the pooled features, as one op.
        let mut stages = vec![self.embed.stage()];
        for block in self.blocks.iter() {
            stages.extend([block.conv1.stage(), block.conv2.stage()]);
            if self.config.block_pooling {
                stages.push(Stage::Pool(Pooling::Max2x2));
            }
        }
        stages.push(Stage::Pool(Pooling::Global(self.config.global_pool)));
        if let Some(members) = members {
            let (_, rows, cols, _) = *maps.shape();
            stages = share(stages, members, [rows, cols]);
        }
        let features = chain(maps, stages, |[b, _, _, c]| (b, c), input_grad);
        let mut h = (features, scalars).try_concat_along(Axis::<1>)?;
        for layer in self.hidden.iter() {
            h = layer.try_forward(h)?.try_relu()?;
        }
        self.head.try_forward(h)
    }
}
