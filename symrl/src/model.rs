//! The interface between networks and the algorithms: a [`MapNetwork`] maps a batch of
//! map observations to one row of outputs per observation.

use crate::env::MapObservation;
use crate::nn::{MapBatch, MapNet};
use crate::tensor::{Tensor2, Tensor4};
use dfdx::nn::tensor_collection::TensorCollection;
use dfdx::prelude::*;

/// A trainable network over batches of map observations: actor (one logit per action) or
/// critic (one value). Any such network can be wrapped in an
/// [`Ensemble`](crate::ensemble::Ensemble) and trained by [`crate::ppo`].
pub trait MapNetwork: TensorCollection<f32, Cpu> + Clone + Send {
    /// Outputs `[N, out]` for maps `[N, rows, cols, channels]` and scalars `[N, S]`. The
    /// tape, if any, rides on the maps.
    fn forward<T: Tape<f32, Cpu>>(&self, maps: Tensor4<T>, scalars: Tensor2) -> Tensor2<T>;
}

impl MapNetwork for MapNet<f32, Cpu> {
    fn forward<T: Tape<f32, Cpu>>(&self, maps: Tensor4<T>, scalars: Tensor2) -> Tensor2<T> {
        Module::forward(self, (maps, scalars))
    }
}

/// Stacks observations into tensors.
///
/// # Panics
/// When `obs` is empty or the observations differ in map shape or number of scalars (a
/// batch is one tensor; environments pad their maps to a common size).
pub fn batch<'a, O: MapObservation>(dev: &Cpu, obs: impl IntoIterator<Item = &'a O>) -> MapBatch {
    MapBatch::from_observations(dev, obs).unwrap_or_else(|e| panic!("{e}"))
}
