//! The PPO losses on tensors.

use super::config::CriticLoss;
use crate::tensor::{Tensor0, Tensor1, Tensor2};
use dfdx::losses::{huber_loss, mse_loss};
use dfdx::prelude::*;

/// Per-sample data of a minibatch, in the original frame.
pub struct Targets<'a, A = usize> {
    /// Actions taken (indices of discrete actions; the sampled, unclipped vectors of
    /// continuous ones).
    pub actions: &'a [A],
    /// Their log-probabilities under the behaviour policy.
    pub old_log_probs: &'a [f32],
    /// Advantages (normalised or not).
    pub advantages: &'a [f32],
    /// Return targets of the critic.
    pub returns: &'a [f32],
    /// 1 where the sample trains the actor, 0 where the mask left a single action (the
    /// reference drops those from the actor loss).
    pub actor_weights: &'a [f32],
}

impl<'a, A> Targets<'a, A> {
    /// The same targets for other actions (the indices of discrete ones, say).
    pub fn with_actions<'b, B>(&self, actions: &'b [B]) -> Targets<'b, B>
    where
        'a: 'b,
    {
        Targets {
            actions,
            old_log_probs: self.old_log_probs,
            advantages: self.advantages,
            returns: self.returns,
            actor_weights: self.actor_weights,
        }
    }
}

/// Statistics of the actor loss of one minibatch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ActorStats {
    /// Mean entropy of the policy.
    pub entropy: f32,
    /// Share of samples whose ratio was clipped.
    pub clip_fraction: f32,
    /// Mean of `old_log_prob - log_prob` (an estimate of the KL to the behaviour policy).
    pub approx_kl: f32,
    /// The negated clipped objective without the entropy bonus, `-mean(w * min(r A,
    /// clip(r) A))` (CleanRL's `pg_loss`).
    pub policy_loss: f32,
}

/// The negated clipped PPO objective with entropy bonus, `-mean(w * (min(r A, clip(r) A) +
/// beta H))`, for the policy's log-probabilities `[B, A]` (a categorical policy).
pub fn actor_loss<T: Tape<f32, Cpu>>(
    log_probs: Tensor2<T>,
    targets: &Targets,
    clip_epsilon: f32,
    entropy_coef: f32,
) -> (Tensor0<T>, ActorStats) {
    let dev = log_probs.device().clone();
    let batch = targets.actions.len();
    let actions = dev.tensor_from_vec(targets.actions.to_vec(), (batch,));
    let entropy_terms = log_probs.with_empty_tape();
    let taken = log_probs.select(actions);
    let entropy = move || {
        (entropy_terms.with_empty_tape().exp() * entropy_terms)
            .sum::<(usize,), Axis<1>>()
            .negate()
    };
    clipped_objective(taken, entropy, targets, clip_epsilon, entropy_coef)
}

/// The negated clipped PPO objective with entropy bonus, `-mean(w * (min(r A, clip(r) A) +
/// beta H))`, of any policy family: `taken` holds the log-densities of the taken actions
/// `[B]` and `entropy` makes the per-sample entropies `[B]` (both carrying the tape; the
/// entropy is made after the ratio, so that every family records its terms in the same
/// order).
pub fn clipped_objective<A, T: Tape<f32, Cpu>>(
    taken: Tensor1<T>,
    entropy: impl FnOnce() -> Tensor1<T>,
    targets: &Targets<A>,
    clip_epsilon: f32,
    entropy_coef: f32,
) -> (Tensor0<T>, ActorStats) {
    let dev = taken.device().clone();
    let batch = targets.actions.len();
    let vec1 = |v: &[f32]| dev.tensor_from_vec(v.to_vec(), (batch,));
    let ratio = (taken - vec1(targets.old_log_probs)).exp();
    let ratios = ratio.as_vec();
    let advantages = vec1(targets.advantages);
    let unclipped = ratio.with_empty_tape() * advantages.clone();
    let clipped = ratio.clamp(1.0 - clip_epsilon, 1.0 + clip_epsilon) * advantages;
    let surrogate = unclipped.minimum(clipped);
    let surrogates = surrogate.as_vec();
    let entropy = entropy();
    let entropies = entropy.as_vec();
    let objective = (surrogate + entropy * entropy_coef) * vec1(targets.actor_weights);
    let n = batch.max(1) as f32;
    let stats = ActorStats {
        entropy: entropies.iter().sum::<f32>() / n,
        clip_fraction: ratios
            .iter()
            .filter(|r| (*r - 1.0).abs() > clip_epsilon)
            .count() as f32
            / n,
        approx_kl: ratios.iter().map(|r| -r.ln()).sum::<f32>() / n,
        policy_loss: -surrogates
            .iter()
            .zip(targets.actor_weights)
            .map(|(s, w)| s * w)
            .sum::<f32>()
            / n,
    };
    (objective.mean().negate(), stats)
}

/// The critic's loss against the return targets.
pub fn critic_loss<T: Tape<f32, Cpu>>(
    values: Tensor1<T>,
    returns: &[f32],
    loss: CriticLoss,
) -> Tensor0<T> {
    let dev = values.device().clone();
    let targets = dev.tensor_from_vec(returns.to_vec(), (returns.len(),));
    match loss {
        CriticLoss::Huber { delta } => huber_loss(values, targets, delta),
        CriticLoss::Mse => mse_loss(values, targets),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objective_matches_a_hand_computation() {
        let dev = Cpu::default();
        // Two samples, two actions. Policy: sample 0 p = (0.5, 0.5); sample 1 p = (0.8, 0.2).
        let lp = dev.tensor_from_vec(
            vec![0.5f32.ln(), 0.5f32.ln(), 0.8f32.ln(), 0.2f32.ln()],
            (2, 2),
        );
        let targets = Targets {
            actions: &[0, 1],
            old_log_probs: &[0.25f32.ln(), 0.2f32.ln()],
            advantages: &[1.0, -1.0],
            returns: &[0.0, 0.0],
            actor_weights: &[1.0, 1.0],
        };
        let (loss, stats) = actor_loss(lp, &targets, 0.2, 0.1);
        // Sample 0: r = 2, clipped to 1.2, min(2, 1.2) = 1.2. Sample 1: r = 1, -1.
        let h0 = -(0.5f32 * 0.5f32.ln() * 2.0);
        let h1 = -(0.8f32 * 0.8f32.ln() + 0.2 * 0.2f32.ln());
        let expected = -((1.2 + 0.1 * h0) + (-1.0 + 0.1 * h1)) / 2.0;
        assert!(
            (loss.array() - expected).abs() < 1e-6,
            "{} vs {expected}",
            loss.array()
        );
        assert_eq!(stats.clip_fraction, 0.5);
        assert!((stats.policy_loss - -(1.2 - 1.0) / 2.0).abs() < 1e-6);
        assert!((stats.entropy - (h0 + h1) / 2.0).abs() < 1e-6);
    }

    #[test]
    fn zero_weights_drop_samples_and_critic_losses_differ() {
        let dev = Cpu::default();
        let lp = dev.tensor_from_vec(vec![0.0, -30.0], (1, 2));
        let targets = Targets {
            actions: &[0],
            old_log_probs: &[0.0],
            advantages: &[5.0],
            returns: &[3.0],
            actor_weights: &[0.0],
        };
        assert_eq!(actor_loss(lp, &targets, 0.2, 0.01).0.array(), 0.0);
        let v = dev.tensor_from_vec(vec![0.0f32], (1,));
        assert_eq!(critic_loss(v.clone(), &[3.0], CriticLoss::Mse).array(), 9.0);
        assert_eq!(
            critic_loss(v, &[3.0], CriticLoss::Huber { delta: 1.0 }).array(),
            2.5
        );
    }
}
