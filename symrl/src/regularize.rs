//! Equivariance regularizers: pull every ensemble member toward the (stop-gradient)
//! ensemble.
//!
//! - actor: `mean_{s, m} D(p_m || p_bar)` where `p_m(a) = pi(K_{g_m} a | L_{g_m} s)` is
//!   member `m` read back into the original frame and `p_bar` their average;
//! - critic: `mean_{s, m} (V(L_{g_m} s) - V_bar(s))^2`.
//!
//! For continuous actions ([`gaussian_actor`]) the members are diagonal Gaussians and the
//! target is the moment-matched single Gaussian of their mixture (gradient stopped), so
//! the divergences have closed forms (per entry, with `d = mu_m - mu_q`):
//!
//! ```text
//! KL(p_m || q) = ln(s_q / s_m) + (s_m^2 + d^2) / (2 s_q^2) - 1/2
//! KL(q || p_m) = ln(s_m / s_q) + (s_q^2 + d^2) / (2 s_m^2) - 1/2
//! ```
//!
//! Both are zero when all members agree (up to `f32` rounding of the log-space average)
//! and positive otherwise. Multiply them by their weights (reference: 1 and 1) before
//! adding them to the PPO losses.

use crate::ensemble::{GaussianTarget, MemberGaussians};
use crate::tensor::{Tensor0, Tensor1, Tensor2, Tensor3};
use dfdx::prelude::*;
use serde::{Deserialize, Serialize};

/// The divergence the actor regularizer measures between a member and the ensemble.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Divergence {
    /// `KL(member || ensemble)`.
    KlMemberToEnsemble,
    /// `KL(ensemble || member)`.
    KlEnsembleToMember,
    /// `KL(member || ensemble) + KL(ensemble || member)` (the reference).
    SymmetricKl,
}

/// The actor regularizer: the mean over samples and members of `D(p_m || p_bar)`.
///
/// `members` are the members' log-probabilities `[B, M, A]` (with the tape; see
/// [`MemberPolicies`](crate::ensemble::MemberPolicies)); `target` the ensemble's
/// log-probabilities `[B, A]` without the tape (the stop-gradient).
pub fn actor<T: Tape<f32, Cpu>>(
    members: Tensor3<T>,
    target: &Tensor2,
    divergence: Divergence,
) -> Tensor0<T> {
    let shape = *members.shape();
    let log_target = target.clone().broadcast_like::<_, Axis<1>>(&shape);
    let per_action = match divergence {
        Divergence::KlMemberToEnsemble => {
            let p = members.with_empty_tape().exp();
            (members - log_target) * p
        }
        Divergence::KlEnsembleToMember => {
            (members - log_target.clone()) * log_target.exp().negate()
        }
        Divergence::SymmetricKl => {
            let p = members.with_empty_tape().exp();
            (members - log_target.clone()) * (p - log_target.exp())
        }
    };
    per_action.sum::<(usize, usize), Axis<2>>().mean()
}

/// The critic regularizer: the mean over samples and members of `(V_m - V_bar)^2`.
///
/// `members` are the members' values `[B, M]` (with the tape), `target` the ensemble
/// value `[B]` without the tape.
pub fn critic<T: Tape<f32, Cpu>>(members: Tensor2<T>, target: &Tensor1) -> Tensor0<T> {
    let shape = *members.shape();
    (members - target.clone().broadcast_like::<_, Axis<1>>(&shape))
        .square()
        .mean()
}

/// The actor regularizer of Gaussian members: the mean over samples and members of the
/// closed-form `D(p_m || q)`, summed over the action's entries, where `q` is the
/// stop-gradient `target` (the moment-matched Gaussian of the mixture,
/// [`MemberGaussians::moment_matched`]).
pub fn gaussian_actor<T: Tape<f32, Cpu>>(
    members: MemberGaussians<T>,
    target: &GaussianTarget,
    divergence: Divergence,
) -> Tensor0<T> {
    let (means, log_stds) = members.into_parts();
    let shape = *means.shape();
    let mean_q = target.means.clone().broadcast_like::<_, Axis<1>>(&shape);
    let log_std_q = target.log_stds.clone().broadcast_like::<_, Axis<1>>(&shape);
    let var_q = (log_std_q.clone() * 2.0).exp();
    let d2 = (means - mean_q).square();
    let per_entry = match divergence {
        Divergence::KlMemberToEnsemble => {
            let var_m = (log_stds.with_empty_tape() * 2.0).exp();
            (var_m + d2) * (var_q.recip() * 0.5) - log_stds + log_std_q - 0.5
        }
        Divergence::KlEnsembleToMember => {
            let inv_var_m = (log_stds.with_empty_tape() * -2.0).exp();
            log_stds - log_std_q + (d2 + var_q) * inv_var_m * 0.5 - 0.5
        }
        Divergence::SymmetricKl => {
            // The log terms cancel.
            let var_m = (log_stds.with_empty_tape() * 2.0).exp();
            let inv_var_m = (log_stds * -2.0).exp();
            let to_q = (var_m + d2.with_empty_tape()) * (var_q.clone().recip() * 0.5);
            let to_m = (d2 + var_q) * inv_var_m * 0.5;
            to_q + to_m - 1.0
        }
    };
    per_entry.sum::<(usize, usize), Axis<2>>().mean()
}
