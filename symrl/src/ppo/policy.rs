//! Actor and critic together, and inference with or without the ensemble.

use super::agent::AgentKind;
use super::family::PolicyFamily;
use crate::action::{ActionSpace, DiscreteAction, GroupAction};
use crate::ensemble::{Ensemble, Readout};
use crate::group::Group;
use crate::model::{InputError, Network, Observation};
use dfdx::prelude::*;
use rand::Rng;

/// The actor and critic networks of an agent, with its configuration. They read the same
/// input and may be of different types (a [`GaussianHead`](crate::nn::GaussianHead) actor
/// with an [`Mlp`](crate::nn::Mlp) critic, say); `C` defaults to `N`.
#[derive(Clone, Debug)]
pub struct ActorCritic<N, C = N> {
    /// The policy network (one logit per discrete action; the means and log-stds of a
    /// Gaussian over continuous ones).
    pub actor: N,
    /// The value network (one output).
    pub critic: C,
    /// The agent configuration (whether the ensemble is the policy).
    pub kind: AgentKind,
}

/// Outputs of one forward pass, without tapes, in the original frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Inference {
    /// Number of observations `B`.
    pub batch: usize,
    /// Number of ensemble members `M`.
    pub members: usize,
    /// Number of actions `A`.
    pub actions: usize,
    /// The policy's log-probabilities, `B x A`, row-major.
    pub log_probs: Vec<f32>,
    /// The critic's values, `B`.
    pub values: Vec<f32>,
    /// Every member's log-probabilities, `B x M x A`.
    pub member_log_probs: Vec<f32>,
    /// Every member's values, `B x M`.
    pub member_values: Vec<f32>,
}

impl Inference {
    /// The policy's log-probabilities for observation `b`.
    pub fn row(&self, b: usize) -> &[f32] {
        &self.log_probs[b * self.actions..(b + 1) * self.actions]
    }

    /// Member `m`'s log-probabilities for observation `b`, in the original frame.
    pub fn member_row(&self, b: usize, m: usize) -> &[f32] {
        let start = (b * self.members + m) * self.actions;
        &self.member_log_probs[start..start + self.actions]
    }
}

impl<N: Network, C: Network<Input = N::Input>> ActorCritic<N, C> {
    /// The ensemble the agent acts with: the full group when it uses the ensemble, the
    /// identity otherwise.
    pub fn acting_ensemble<G: Group>(&self) -> Ensemble<G> {
        if self.kind.uses_ensemble() {
            Ensemble::full()
        } else {
            Ensemble::identity()
        }
    }

    /// The behaviour policy of every observation and its value, for any action space
    /// (the policy family `F`): the full ensemble over `G` when the agent uses it, the
    /// plain networks otherwise. `masks` holds one mask per observation.
    ///
    /// # Errors
    /// When the observations do not make an input of the networks.
    #[allow(clippy::type_complexity)]
    pub fn behaviour<G, O, F>(
        &self,
        dev: &Cpu,
        obs: &[O],
        masks: &[<F::Action as ActionSpace>::Mask],
    ) -> Result<(Vec<F::Dist>, Vec<f32>), InputError>
    where
        G: Group,
        O: Observation<Input = N::Input> + GroupAction<G>,
        F: PolicyFamily<G>,
    {
        let ensemble = self.acting_ensemble::<G>();
        let input = O::batch_members(dev, obs, ensemble.elements())?;
        let outputs = self.actor.run(input.clone(), NoneTape)?;
        let values = ensemble.values(self.critic.run(input, NoneTape)?);
        Ok((
            F::policies(&ensemble, outputs, masks, Readout::Ensemble),
            values.into_readout(Readout::Ensemble).as_vec(),
        ))
    }

    /// The behaviour policy and value: the full ensemble over `G` when the agent uses it,
    /// the plain networks otherwise. `masks` holds `A::COUNT` flags per observation.
    ///
    /// # Errors
    /// When the observations do not make an input of the networks.
    pub fn infer<G, O, A>(
        &self,
        dev: &Cpu,
        obs: &[O],
        masks: &[bool],
    ) -> Result<Inference, InputError>
    where
        G: Group,
        O: Observation<Input = N::Input> + GroupAction<G>,
        A: DiscreteAction + GroupAction<G>,
    {
        let ensemble = self.acting_ensemble::<G>();
        self.infer_with::<G, O, A>(dev, &ensemble, Readout::Ensemble, obs, masks)
    }

    /// One forward pass of the actor and critic over `ensemble`'s members, with the policy
    /// and value read out as `readout` says (for diagnostics: every member of any agent).
    ///
    /// # Errors
    /// When the observations do not make an input of the networks.
    pub fn infer_with<G, O, A>(
        &self,
        dev: &Cpu,
        ensemble: &Ensemble<G>,
        readout: Readout,
        obs: &[O],
        masks: &[bool],
    ) -> Result<Inference, InputError>
    where
        G: Group,
        O: Observation<Input = N::Input> + GroupAction<G>,
        A: DiscreteAction + GroupAction<G>,
    {
        let input = O::batch_members(dev, obs, ensemble.elements())?;
        let logits = self.actor.run(input.clone(), NoneTape)?;
        let values = self.critic.run(input, NoneTape)?;
        let policies = ensemble.policies::<A, _>(logits, masks);
        let values = ensemble.values(values);
        Ok(Inference {
            batch: obs.len(),
            members: ensemble.size(),
            actions: A::COUNT,
            member_log_probs: policies.detached().as_vec(),
            member_values: values.detached().as_vec(),
            log_probs: policies.into_readout(readout).as_vec(),
            values: values.into_readout(readout).as_vec(),
        })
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
