//! Network inputs: batches of maps, action masks, and why an input does not fit.

use super::MapShape;
use crate::action::{ActionMask, DiscreteAction};
use dfdx::prelude::*;

/// The input of a [`MapNet`](super::MapNet): a batch of feature maps as one NHWC tensor
/// (laid out like [`crate::grid::Grid`], so observations are copied without transposing)
/// and a feature vector per map, `[batch, features]`. `symrl::model::MapBatchBuilder`
/// makes one from observations.
#[derive(Clone, Debug)]
pub struct MapBatch<E: Dtype = f32> {
    /// `[batch, rows, cols, channels]`.
    pub maps: Tensor<MapShape, E, Cpu>,
    /// `[batch, features]`.
    pub scalars: Tensor<(usize, usize), E, Cpu>,
}

/// Why an input does not fit a network.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ShapeError {
    /// The maps have another number of channels than the network reads.
    #[error("the network reads maps of {expected} channels, the input's have {found}")]
    Channels {
        /// Channels the network reads.
        expected: usize,
        /// Channels of the input.
        found: usize,
    },
    /// The feature vectors have another length than the network reads.
    #[error("the network reads {expected} features per observation, the input has {found}")]
    Features {
        /// Features the network reads.
        expected: usize,
        /// Features of the input.
        found: usize,
    },
    /// The maps and the features disagree on the batch size.
    #[error("{maps} maps but {features} feature rows")]
    Batch {
        /// Maps in the batch.
        maps: usize,
        /// Rows of features.
        features: usize,
    },
    /// The maps are smaller than the network's pooling allows.
    #[error("{rows}x{cols} maps are too small for the network's {blocks} pooled blocks (at least {min_side}x{min_side})")]
    MapTooSmall {
        /// Rows of the maps.
        rows: usize,
        /// Columns of the maps.
        cols: usize,
        /// Pooled blocks of the network.
        blocks: usize,
        /// The smallest side the network accepts.
        min_side: usize,
    },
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
