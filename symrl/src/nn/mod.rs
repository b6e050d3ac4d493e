//! Neural networks: the CPU engine of the crate [`symrl_nn`] (layers, ops, [`MapNet`],
//! [`Mlp`], checkpoints), re-exported here, and action masks as tensors.
//!
//! Every item of `symrl_nn` is reachable under `symrl::nn` (`symrl::nn::MapNet` is
//! `symrl_nn::MapNet`); this module adds [`mask_tensor`], the one piece that knows
//! symrl's action types.

pub use symrl_nn::*;

use crate::space::{ActionMask, DiscreteAction};
use dfdx::prelude::*;

/// Action masks as a `[batch, A::count()]` tensor of flags (`true`: allowed), for
/// [`masked_log_softmax`].
pub fn mask_tensor<'a, A: DiscreteAction>(
    dev: &Cpu,
    masks: impl IntoIterator<Item = &'a ActionMask<A>>,
) -> Tensor<(usize, usize), bool, Cpu> {
    let flags: Vec<bool> = masks
        .into_iter()
        .flat_map(|m| m.flags().iter().copied())
        .collect();
    let batch = flags.len() / A::count();
    dev.tensor_from_vec(flags, (batch, A::count()))
}
