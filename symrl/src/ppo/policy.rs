//! Actor and critic together, and inference with or without the ensemble.
//!
//! [`ActorCritic::policy`] is the one way to read a trained agent, for discrete and
//! continuous actions: a [`Policy`] gives the greedy (mean) action, draws, log-densities
//! and the value. [`ActorCritic::infer`] gives the raw log-probabilities of every member of
//! a discrete policy, for diagnostics.

use super::agent::AgentKind;
use super::family::PolicyFamily;
use crate::action::GroupAction;
use crate::ensemble::{Ensemble, MemberValues, Readout};
use crate::group::Group;
use crate::model::{InputError, Network, Observation};
use crate::space::{ActionSpace, DiscreteAction};
use crate::tensor::Tensor2;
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

    /// One forward pass of both networks over `ensemble`'s members of `obs`: the actor's
    /// outputs and the members' values.
    fn forward<G, O>(
        &self,
        dev: &Cpu,
        ensemble: &Ensemble<G>,
        obs: &[O],
    ) -> Result<(Tensor2, MemberValues<NoneTape>), InputError>
    where
        G: Group,
        O: Observation<Input = N::Input> + GroupAction<G>,
    {
        let input = O::batch_members(dev, obs, ensemble.elements())?;
        let outputs = self.actor.run(input.clone(), NoneTape)?;
        let values = ensemble.values(self.critic.run(input, NoneTape)?);
        Ok((outputs, values))
    }

    /// The policy of every observation and its value over `ensemble`'s members, read out
    /// as the ensemble, for any action space (the policy family `F`). With
    /// [`acting_ensemble`](Self::acting_ensemble) this is the behaviour policy: the full
    /// ensemble over `G` when the agent uses it, the plain networks otherwise. `masks` holds
    /// one mask per observation.
    ///
    /// # Errors
    /// When the observations do not make an input of the networks.
    #[allow(clippy::type_complexity)]
    pub fn behaviour<G, O, F>(
        &self,
        dev: &Cpu,
        ensemble: &Ensemble<G>,
        obs: &[O],
        masks: &[<F::Action as ActionSpace>::Mask],
    ) -> Result<(Vec<F::Dist>, Vec<f32>), InputError>
    where
        G: Group,
        O: Observation<Input = N::Input> + GroupAction<G>,
        F: PolicyFamily<G>,
    {
        let (outputs, values) = self.forward(dev, ensemble, obs)?;
        Ok((
            F::policies(ensemble, outputs, masks, Readout::Ensemble),
            values.into_readout(Readout::Ensemble).as_vec(),
        ))
    }

    /// The policy and value of one observation, as the agent acts: the ensemble over `G`
    /// when its kind uses one, the plain networks otherwise. For discrete and continuous
    /// actions alike; see [`Policy`].
    ///
    /// # Errors
    /// When the observation does not make an input of the networks.
    pub fn policy<G, O, A>(
        &self,
        dev: &Cpu,
        obs: &O,
        mask: &A::Mask,
    ) -> Result<Policy<G, A>, InputError>
    where
        G: Group,
        O: Observation<Input = N::Input> + GroupAction<G>,
        A: ActionSpace,
        A::Kind: PolicyFamily<G, Action = A>,
    {
        let ensemble = self.acting_ensemble::<G>();
        let mut policies = self.policies_with::<G, O, A>(
            dev,
            &ensemble,
            std::slice::from_ref(obs),
            std::slice::from_ref(mask),
        )?;
        Ok(policies.remove(0))
    }

    /// The policies and values of a batch of observations (one mask each) under any
    /// ensemble: [`Ensemble::full`] for the equivariant ensemble over `G`,
    /// [`Ensemble::identity`] for the plain networks, whatever the agent's kind.
    ///
    /// # Errors
    /// When the observations do not make an input of the networks.
    pub fn policies_with<G, O, A>(
        &self,
        dev: &Cpu,
        ensemble: &Ensemble<G>,
        obs: &[O],
        masks: &[A::Mask],
    ) -> Result<Vec<Policy<G, A>>, InputError>
    where
        G: Group,
        O: Observation<Input = N::Input> + GroupAction<G>,
        A: ActionSpace,
        A::Kind: PolicyFamily<G, Action = A>,
    {
        let (dists, values) = self.behaviour::<G, O, A::Kind>(dev, ensemble, obs, masks)?;
        Ok(dists
            .into_iter()
            .zip(values)
            .map(|(dist, value)| Policy { dist, value })
            .collect())
    }

    /// The behaviour policy and value: the full ensemble over `G` when the agent uses it,
    /// the plain networks otherwise. `masks` holds `A::count()` flags per observation.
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
        let (logits, values) = self.forward(dev, ensemble, obs)?;
        let policies = ensemble.policies::<A, _>(logits, masks);
        Ok(Inference {
            batch: obs.len(),
            members: ensemble.size(),
            actions: A::count(),
            member_log_probs: policies.detached().as_vec(),
            member_values: values.detached().as_vec(),
            log_probs: policies.into_readout(readout).as_vec(),
            values: values.into_readout(readout).as_vec(),
        })
    }
}

/// The distribution of `A`'s policy family under `G`.
type Dist<G, A> = <<A as ActionSpace>::Kind as PolicyFamily<G>>::Dist;

/// What an agent makes of one observation, for discrete and continuous actions alike: its
/// policy (a masked categorical distribution, or the Gaussian mixture of
/// `docs/continuous.md`) and its value. [`ActorCritic::policy`] reads it.
///
/// ```
/// use dfdx::prelude::*;
/// use symrl::envs::pendulum::{PendulumObs, Torque};
/// use symrl::nn::{GaussianHead, Mlp, MlpConfig};
/// use symrl::ppo::{ActorCritic, AgentKind};
/// use symrl::prelude::*;
///
/// let dev = Cpu::seed_from_u64(0);
/// let obs = PendulumObs { cos: 1.0, sin: 0.0, theta_dot: 0.5 };
/// let io = |outputs| symrl::model::mlp_io(&obs, outputs).unwrap();
/// let config = MlpConfig::default();
/// let nets = ActorCritic {
///     actor: GaussianHead::new(&dev, Mlp::new(&dev, &config, io(1)), 1),
///     critic: Mlp::new(&dev, &config, io(1)),
///     kind: AgentKind::Ensemble,
/// };
/// let policy = nets.policy::<Mirror, _, Torque>(&dev, &obs, &symrl::space::Unmasked)?;
/// let mean: Torque = policy.greedy();
/// let draw = policy.sample(&mut rand::thread_rng());
/// assert!(policy.log_prob(&mean) >= policy.log_prob(&Torque::new(mean.torque[0] + 3.0)));
/// assert!(policy.log_prob(&draw).is_finite());
/// assert!(policy.value().is_finite());
/// // The mixture's members, read back into the original frame: their means and stds.
/// assert_eq!(policy.distribution().members(), 2);
/// # Ok::<(), symrl::model::InputError>(())
/// ```
pub struct Policy<G: Group, A: ActionSpace>
where
    A::Kind: PolicyFamily<G, Action = A>,
{
    dist: Dist<G, A>,
    value: f32,
}

impl<G: Group, A: ActionSpace> Policy<G, A>
where
    A::Kind: PolicyFamily<G, Action = A>,
{
    /// The deterministic action: the most probable allowed action, or the mixture's mean
    /// (unclipped: [`BoxAction::clip`](crate::space::BoxAction::clip) gives the applied
    /// one).
    pub fn greedy(&self) -> A {
        A::Kind::greedy(&self.dist)
    }

    /// A draw from the policy (a continuous one unclipped).
    pub fn sample(&self, rng: &mut impl Rng) -> A {
        A::Kind::sample(&self.dist, rng).0
    }

    /// The log-probability (discrete; hugely negative for a masked action) or
    /// log-density (continuous) of `action`.
    pub fn log_prob(&self, action: &A) -> f32 {
        A::Kind::log_prob(&self.dist, action)
    }

    /// The critic's value (the mean of the members' values for an ensemble).
    pub fn value(&self) -> f32 {
        self.value
    }

    /// The distribution itself: the log-probabilities of the actions (discrete), a
    /// [`GaussianMixture`](crate::ensemble::GaussianMixture) of the members' read-back
    /// Gaussians (continuous).
    pub fn distribution(&self) -> &Dist<G, A> {
        &self.dist
    }
}

impl<G: Group, A: ActionSpace> Clone for Policy<G, A>
where
    A::Kind: PolicyFamily<G, Action = A>,
{
    fn clone(&self) -> Self {
        Policy {
            dist: self.dist.clone(),
            value: self.value,
        }
    }
}

impl<G: Group, A: ActionSpace> std::fmt::Debug for Policy<G, A>
where
    A::Kind: PolicyFamily<G, Action = A>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Policy")
            .field("dist", &self.dist)
            .field("value", &self.value)
            .finish()
    }
}
