//! Network inputs built from observations and action masks.

use super::{from_f32, Float, MapShape};
use crate::action::{ActionMask, DiscreteAction};
use crate::env::MapObservation;
use dfdx::prelude::*;
use std::fmt;

/// A batch of [`MapObservation`]s as the inputs of a [`MapNet`](super::MapNet): the maps as
/// one NHWC tensor (the grids' own layout, copied without transposing) and the scalars as
/// `[batch, scalars]`.
#[derive(Clone, Debug)]
pub struct MapBatch<E: Dtype = f32> {
    /// `[batch, rows, cols, channels]`.
    pub maps: Tensor<MapShape, E, Cpu>,
    /// `[batch, scalars]`.
    pub scalars: Tensor<(usize, usize), E, Cpu>,
}

/// Why observations do not make a batch.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BatchError {
    /// There are no observations (a batch's map shape comes from its first one).
    Empty,
    /// Observation `index` has a map of another shape than the first.
    MapShape {
        /// Position of the observation in the batch.
        index: usize,
        /// `(rows, cols, channels)` of the first observation's map.
        expected: (usize, usize, usize),
        /// `(rows, cols, channels)` of this one's.
        found: (usize, usize, usize),
    },
    /// Observation `index` has another number of scalars than the first.
    Scalars {
        /// Position of the observation in the batch.
        index: usize,
        /// Scalars of the first observation.
        expected: usize,
        /// Scalars of this one.
        found: usize,
    },
}

impl fmt::Display for BatchError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            BatchError::Empty => write!(f, "a batch needs at least one observation"),
            BatchError::MapShape {
                index,
                expected,
                found,
            } => write!(
                f,
                "observation {index} has a {}x{}x{} map, the batch's maps are {}x{}x{} \
                 (rows x cols x channels); pad the maps to a common size",
                found.0, found.1, found.2, expected.0, expected.1, expected.2
            ),
            BatchError::Scalars {
                index,
                expected,
                found,
            } => write!(
                f,
                "observation {index} has {found} scalars, the batch's have {expected}"
            ),
        }
    }
}

impl std::error::Error for BatchError {}

fn map_dims(observation: &impl MapObservation) -> (usize, usize, usize) {
    let map = observation.map();
    (map.rows(), map.cols(), map.channels())
}

impl<E: Float> MapBatch<E> {
    /// The batch of `observations`, in order.
    ///
    /// # Errors
    /// When there are none, or their maps or scalar counts differ.
    pub fn from_observations<'a, O: MapObservation>(
        dev: &Cpu,
        observations: impl IntoIterator<Item = &'a O>,
    ) -> Result<Self, BatchError> {
        let mut observations = observations.into_iter().peekable();
        let first = observations.peek().ok_or(BatchError::Empty)?;
        let (dims, n_scalars) = (map_dims(*first), first.scalars().len());
        let (map_len, expected) = (dims.0 * dims.1 * dims.2, observations.size_hint().0);
        let mut maps = Vec::with_capacity(expected * map_len);
        let mut scalars = Vec::with_capacity(expected * n_scalars);
        let mut batch = 0;
        for (index, observation) in observations.enumerate() {
            let found = map_dims(observation);
            if found != dims {
                return Err(BatchError::MapShape {
                    index,
                    expected: dims,
                    found,
                });
            }
            let found = observation.scalars().len();
            if found != n_scalars {
                return Err(BatchError::Scalars {
                    index,
                    expected: n_scalars,
                    found,
                });
            }
            maps.extend(
                observation
                    .map()
                    .as_slice()
                    .iter()
                    .map(|&v| from_f32::<E>(v)),
            );
            scalars.extend(observation.scalars().iter().map(|&v| from_f32::<E>(v)));
            batch += 1;
        }
        Ok(MapBatch {
            maps: dev.tensor_from_vec(maps, (batch, dims.0, dims.1, dims.2)),
            scalars: dev.tensor_from_vec(scalars, (batch, n_scalars)),
        })
    }
}

impl<E: Dtype> MapBatch<E> {
    /// Observations in the batch.
    pub fn len(&self) -> usize {
        self.maps.shape().0
    }

    /// Whether the batch is empty (never, for a batch built from observations).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Action masks as a `[batch, A::COUNT]` tensor of flags (`true`: allowed), for
/// [`masked_log_softmax`](super::masked_log_softmax).
pub fn mask_tensor<'a, A: DiscreteAction>(
    dev: &Cpu,
    masks: impl IntoIterator<Item = &'a ActionMask<A>>,
) -> Tensor<(usize, usize), bool, Cpu> {
    let flags: Vec<bool> = masks
        .into_iter()
        .flat_map(|m| m.flags().iter().copied())
        .collect();
    let batch = flags.len() / A::COUNT;
    dev.tensor_from_vec(flags, (batch, A::COUNT))
}
