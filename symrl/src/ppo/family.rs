//! Policy families: how an actor's outputs become a policy for each kind of action space.
//!
//! One trainer serves discrete and continuous actions. What differs is behind
//! [`PolicyFamily`], implemented for the marker an [`ActionSpace`] names as its `Kind`:
//!
//! - [`Discrete<A>`]: a masked categorical policy, one logit per action; the ensemble
//!   averages the members' probabilities; the regularizer compares categorical
//!   distributions ([`regularize::actor`]).
//! - [`Continuous<A>`]: a diagonal Gaussian, `2 * dim()` outputs (means, then log-stds);
//!   the ensemble is the mixture of the read-back members; the entropy bonus is the mean
//!   of the members' entropies (a lower bound of the mixture's, see
//!   [`read_entropies`]); the regularizer is the closed-form KL to the moment-matched
//!   Gaussian ([`regularize::gaussian_actor`]). Bounds are treated as CleanRL's
//!   `ppo_continuous_action` does: the policy is an unbounded Gaussian and the action is
//!   clipped to the box when it is applied ([`PolicyFamily::applied`]); the rollout keeps
//!   the unclipped draw, whose density is the policy's.

use super::config::PpoConfig;
use super::loss::{actor_loss, clipped_objective, ActorStats, Targets};
use crate::action::{GroupAction, NotSignedPermutation};
use crate::ensemble::{read_entropies, read_log_probs, Ensemble, GaussianMixture, Readout};
use crate::group::Group;
use crate::regularize;
use crate::space::{
    ActionMask, ActionSpace, BoxAction, Continuous, Discrete, DiscreteAction, Unmasked,
};
use crate::tensor::{Tensor0, Tensor2};
use dfdx::prelude::*;
use rand::Rng;
use std::fmt::Debug;

/// The policy family of an action space `Self::Action` under the group `G`.
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a policy family under the group `{G}`",
    label = "an action space's `ActionSpace::Kind` names its policy family",
    note = "`Discrete<A>` is one for actions with `#[derive(DiscreteAction, GroupAction)]`, `Continuous<A>` for actions that implement `BoxAction` and `GroupAction`"
)]
pub trait PolicyFamily<G: Group>: 'static {
    /// The action space.
    type Action: ActionSpace + GroupAction<G>;
    /// The policy of one observation without the tape: what rollouts sample from and
    /// evaluation picks the deterministic action of.
    type Dist: Clone + Debug;

    /// Outputs per observation the actor must have.
    fn actor_outputs() -> usize;

    /// Whether the group acts on the actions as the family needs (a signed permutation
    /// for continuous actions).
    ///
    /// # Errors
    /// The element, the action type and the unit vector the element does not map to a
    /// signed unit vector.
    fn check_group() -> Result<(), NotSignedPermutation>;

    /// The policies of a batch from the actor's outputs on the transformed batch
    /// (`[B * M, outputs]`, no tape), read out as `readout` says.
    fn policies(
        ensemble: &Ensemble<G>,
        outputs: Tensor2,
        masks: &[<Self::Action as ActionSpace>::Mask],
        readout: Readout,
    ) -> Vec<Self::Dist>;

    /// A draw from `dist` and its log-probability (log-density) under `dist`.
    fn sample(dist: &Self::Dist, rng: &mut impl Rng) -> (Self::Action, f32);

    /// The deterministic action: the most probable discrete action, the mixture's mean.
    fn greedy(dist: &Self::Dist) -> Self::Action;

    /// The log-probability (discrete) or log-density (continuous) of `action` under `dist`.
    fn log_prob(dist: &Self::Dist, action: &Self::Action) -> f32;

    /// The action the environment receives for a drawn one (continuous: clipped to the
    /// bounds; discrete: itself).
    fn applied(action: &Self::Action) -> Self::Action;

    /// The weight of a sample in the actor loss (0 where a mask leaves one action).
    fn actor_weight(mask: &<Self::Action as ActionSpace>::Mask) -> f32;

    /// The standard deviations of a continuous policy per action entry (what the run's
    /// log shows); none for discrete ones.
    fn stds(_dist: &Self::Dist) -> Vec<f32> {
        Vec::new()
    }

    /// The actor's PPO loss and its (unweighted) regularizer on a minibatch, from the
    /// actor's taped outputs on the transformed batch; the policy is read out as
    /// `readout` says and the regularizer sees every member.
    fn actor_losses<T: Tape<f32, Cpu>>(
        ensemble: &Ensemble<G>,
        outputs: Tensor2<T>,
        masks: &[<Self::Action as ActionSpace>::Mask],
        targets: &Targets<Self::Action>,
        readout: Readout,
        config: &PpoConfig,
    ) -> (Tensor0<T>, Tensor0<T>, ActorStats);
}

impl<G, A> PolicyFamily<G> for Discrete<A>
where
    G: Group,
    A: DiscreteAction + GroupAction<G> + Send + Sync,
{
    type Action = A;
    /// The log-probabilities of the actions.
    type Dist = Vec<f32>;

    fn actor_outputs() -> usize {
        A::count()
    }

    fn check_group() -> Result<(), NotSignedPermutation> {
        Ok(())
    }

    fn policies(
        ensemble: &Ensemble<G>,
        outputs: Tensor2,
        masks: &[ActionMask<A>],
        readout: Readout,
    ) -> Vec<Vec<f32>> {
        let flags = flags(masks);
        let log_probs = ensemble
            .policies::<A, _>(outputs, &flags)
            .into_readout(readout)
            .as_vec();
        log_probs.chunks(A::count()).map(<[f32]>::to_vec).collect()
    }

    fn sample(dist: &Vec<f32>, rng: &mut impl Rng) -> (A, f32) {
        let i = sample_action(dist, rng);
        (A::from_index(i).expect("sampled in range"), dist[i])
    }

    fn greedy(dist: &Vec<f32>) -> A {
        A::from_index(greedy_action(dist)).expect("in range")
    }

    fn log_prob(dist: &Vec<f32>, action: &A) -> f32 {
        dist[action.index()]
    }

    fn applied(action: &A) -> A {
        *action
    }

    fn actor_weight(mask: &ActionMask<A>) -> f32 {
        f32::from(u8::from(mask.count_allowed() > 1))
    }

    fn actor_losses<T: Tape<f32, Cpu>>(
        ensemble: &Ensemble<G>,
        outputs: Tensor2<T>,
        masks: &[ActionMask<A>],
        targets: &Targets<A>,
        readout: Readout,
        config: &PpoConfig,
    ) -> (Tensor0<T>, Tensor0<T>, ActorStats) {
        let members = ensemble.policies::<A, _>(outputs, &flags(masks));
        let target = members.ensemble_detached();
        let (policy, members) = members.into_readout_and_members(readout);
        let reg = regularize::actor(members, &target, config.divergence);
        let indices: Vec<usize> = targets.actions.iter().map(|a| a.index()).collect();
        let (loss, stats) = actor_loss(
            policy,
            &targets.with_actions(&indices),
            config.clip_epsilon,
            config.entropy_coef,
        );
        (loss, reg, stats)
    }
}

/// The masks' flags, row-major.
fn flags<A: DiscreteAction>(masks: &[ActionMask<A>]) -> Vec<bool> {
    masks
        .iter()
        .flat_map(|m| m.flags().iter().copied())
        .collect()
}

impl<G, A> PolicyFamily<G> for Continuous<A>
where
    G: Group,
    A: BoxAction + ActionSpace<Mask = Unmasked> + GroupAction<G>,
{
    type Action = A;
    type Dist = GaussianMixture;

    fn actor_outputs() -> usize {
        2 * A::dim()
    }

    fn check_group() -> Result<(), NotSignedPermutation> {
        Ensemble::<G>::full().action_maps::<A>().map(|_| ())
    }

    fn policies(
        ensemble: &Ensemble<G>,
        outputs: Tensor2,
        _masks: &[Unmasked],
        readout: Readout,
    ) -> Vec<GaussianMixture> {
        ensemble.gaussians::<A, _>(outputs).mixtures(readout)
    }

    fn sample(dist: &GaussianMixture, rng: &mut impl Rng) -> (A, f32) {
        let a = dist.sample(rng);
        let log_prob = dist.log_prob(&a);
        (A::from_slice(&a).expect("dim() entries"), log_prob)
    }

    fn greedy(dist: &GaussianMixture) -> A {
        A::from_slice(&dist.mean()).expect("dim() entries")
    }

    fn log_prob(dist: &GaussianMixture, action: &A) -> f32 {
        dist.log_prob(&action.to_vec())
    }

    fn applied(action: &A) -> A {
        A::from_slice(&A::clip(&action.to_vec())).expect("dim() entries")
    }

    fn actor_weight(_mask: &Unmasked) -> f32 {
        1.0
    }

    fn stds(dist: &GaussianMixture) -> Vec<f32> {
        dist.std()
    }

    fn actor_losses<T: Tape<f32, Cpu>>(
        ensemble: &Ensemble<G>,
        outputs: Tensor2<T>,
        _masks: &[Unmasked],
        targets: &Targets<A>,
        readout: Readout,
        config: &PpoConfig,
    ) -> (Tensor0<T>, Tensor0<T>, ActorStats) {
        let dev = outputs.device().clone();
        let members = ensemble.gaussians::<A, _>(outputs);
        let target = members.moment_matched();
        let (policy, members) = members.into_twins();
        let reg = regularize::gaussian_actor(members, &target, config.divergence);
        let (for_density, for_entropy) = policy.into_twins();
        let actions: Vec<f32> = targets.actions.iter().flat_map(BoxAction::to_vec).collect();
        let actions = dev.tensor_from_vec(actions, (targets.actions.len(), A::dim()));
        let taken = read_log_probs(for_density.log_probs(&actions), readout);
        let entropy = move || read_entropies(for_entropy.entropies(), readout);
        let (loss, stats) = clipped_objective(
            taken,
            entropy,
            targets,
            config.clip_epsilon,
            config.entropy_coef,
        );
        (loss, reg, stats)
    }
}

/// Draws an action index from log-probabilities (masked actions have probability 0).
pub fn sample_action(log_probs: &[f32], rng: &mut impl Rng) -> usize {
    let u: f32 = rng.gen();
    let mut acc = 0.0;
    let mut last_allowed = 0;
    for (i, lp) in log_probs.iter().enumerate() {
        let p = lp.exp();
        if p > 0.0 {
            last_allowed = i;
        }
        acc += p;
        if u < acc {
            return i;
        }
    }
    last_allowed
}

/// The most probable action index (the first one on ties).
pub fn greedy_action(log_probs: &[f32]) -> usize {
    let mut best = 0;
    for (i, &lp) in log_probs.iter().enumerate() {
        if lp > log_probs[best] {
            best = i;
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn sampling_follows_the_probabilities_and_never_picks_masked_actions() {
        let lp = [0.7f32.ln(), crate::nn::MASKED_LOGIT, 0.3f32.ln()];
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let mut counts = [0usize; 3];
        for _ in 0..10_000 {
            counts[sample_action(&lp, &mut rng)] += 1;
        }
        assert_eq!(counts[1], 0);
        assert!(
            (counts[0] as f32 / 10_000.0 - 0.7).abs() < 0.02,
            "{counts:?}"
        );
        assert_eq!(greedy_action(&lp), 0);
    }
}
