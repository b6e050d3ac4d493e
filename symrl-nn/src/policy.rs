//! Discrete policies from logits.

use super::{from_f32, Float};
use dfdx::prelude::*;

/// The logit masked actions get before the softmax: large and negative but finite, as the
/// reference does it. A masked action gets probability 0 (its exponential underflows) and a
/// log-probability near `-1e9`, never `-inf` or NaN, so that sums of log-probabilities
/// weighted by zero probabilities stay 0; when every action is masked the distribution is
/// uniform.
pub const MASKED_LOGIT: f32 = -1e9;

/// Log-probabilities over the actions of each row of `logits` (`[batch, actions]`), with
/// the actions whose `mask` flag is `false` given the logit [`MASKED_LOGIT`]. No gradient
/// flows to masked logits. The log-probabilities of taken actions are
/// `masked_log_softmax(logits, &mask).select(actions)`.
///
/// # Panics
/// When `mask` and `logits` differ in shape.
pub fn masked_log_softmax<E: Float, T: Tape<E, Cpu>>(
    logits: Tensor<(usize, usize), E, Cpu, T>,
    mask: &Tensor<(usize, usize), bool, Cpu>,
) -> Tensor<(usize, usize), E, Cpu, T>
where
    Cpu: Device<E>,
{
    assert_eq!(
        mask.shape(),
        logits.shape(),
        "masked_log_softmax: the mask's shape differs from the logits'"
    );
    let fill = logits.device().ones_like(logits.shape()) * from_f32::<E>(MASKED_LOGIT);
    mask.clone().choose(logits, fill).log_softmax::<Axis<1>>()
}
