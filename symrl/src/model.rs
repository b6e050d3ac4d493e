//! The interface between networks and the algorithms: a [`MapNetwork`] maps a batch of
//! map observations to one row of outputs per observation.

use crate::env::MapObservation;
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

/// A batch of observations as tensors.
#[derive(Clone, Debug)]
pub struct MapBatch {
    /// `[N, rows, cols, channels]`.
    pub maps: Tensor4,
    /// `[N, S]`.
    pub scalars: Tensor2,
}

/// Stacks observations into tensors.
///
/// # Panics
/// When `obs` is empty or the observations differ in map shape, channels or number of
/// scalars (a batch is one tensor).
pub fn batch<O: MapObservation>(dev: &Cpu, obs: &[O]) -> MapBatch {
    let first = obs.first().expect("a batch needs at least one observation");
    let (shape, channels, scalars) = (
        first.map().shape(),
        first.map().channels(),
        first.scalars().len(),
    );
    let mut maps = Vec::with_capacity(obs.len() * shape.cells() * channels);
    let mut flat_scalars = Vec::with_capacity(obs.len() * scalars);
    for (i, o) in obs.iter().enumerate() {
        let map = o.map();
        assert!(
            map.shape() == shape && map.channels() == channels && o.scalars().len() == scalars,
            "observation {i} has a {} map with {} channels and {} scalars, the first one a {shape} map with {channels} channels and {scalars} scalars",
            map.shape(),
            map.channels(),
            o.scalars().len()
        );
        maps.extend_from_slice(map.as_slice());
        flat_scalars.extend_from_slice(o.scalars());
    }
    let n = obs.len();
    MapBatch {
        maps: dev.tensor_from_vec(maps, (n, shape.rows, shape.cols, channels)),
        scalars: dev.tensor_from_vec(flat_scalars, (n, scalars)),
    }
}
