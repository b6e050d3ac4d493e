//! The PPO training loop: vectorised rollouts, GAE, minibatch updates.

use super::config::{ConfigError, PpoConfig};
use super::family::PolicyFamily;
use super::loss::{critic_loss, Targets};
use super::normalize::{NormalizeError, ObservationNormalizer, RewardNormalizer};
use super::policy::ActorCritic;
use super::records::TrainingLog;
use super::rollout::{Rollout, StepEnd};
use super::symmetric_env::SymmetricEnv;
use crate::action::{GroupAction, NotSignedPermutation};
use crate::ensemble::{Ensemble, Readout};
use crate::env::{Env, EpisodeStats};
use crate::group::Group;
use crate::logging::{LogError, Logger};
use crate::model::{self, InputError, Network, Observation};
use crate::optim::{Adam, AdamState, StepError};
use crate::regularize;
use crate::space::ActionSpace;
use dfdx::prelude::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;
use std::time::Instant;

/// Counters of a training run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Progress {
    /// Rollout-and-update iterations done.
    pub iteration: u64,
    /// Environment steps taken.
    pub env_steps: u64,
    /// Episodes finished.
    pub episodes: u64,
    /// Episodes solved (drives the discount schedule).
    pub solved: u64,
}

/// Means over the minibatches of one update.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct UpdateStats {
    /// The actor's loss including its regularizer.
    pub actor_loss: f32,
    /// The critic's loss including its regularizer.
    pub critic_loss: f32,
    /// The actor regularizer before its weight (measured for every agent: 0 for a single
    /// member; it enters the loss only when the agent regularizes).
    pub actor_reg: f32,
    /// The critic regularizer before its weight (as `actor_reg`).
    pub critic_reg: f32,
    /// Mean entropy of the policy.
    pub entropy: f32,
    /// Share of clipped ratios.
    pub clip_fraction: f32,
    /// Estimated KL to the behaviour policy.
    pub approx_kl: f32,
    /// The clipped objective alone (negated; no entropy bonus, no regularizer).
    #[serde(default)]
    pub policy_loss: f32,
    /// The critic's loss alone (no regularizer).
    #[serde(default)]
    pub value_loss: f32,
}

/// What one iteration did.
#[derive(Clone, Debug)]
pub struct IterationReport {
    /// Counters after the iteration.
    pub progress: Progress,
    /// Episodes that finished during the rollout.
    pub episodes: Vec<EpisodeStats>,
    /// Losses of the update.
    pub update: UpdateStats,
    /// Discount used for the advantages.
    pub gamma: f64,
    /// Seconds spent collecting the rollout.
    pub collect_seconds: f64,
    /// Seconds spent updating the networks.
    pub update_seconds: f64,
    /// The share of the returns' variance that the rollout's values explain,
    /// `1 - Var(returns - values) / Var(returns)`; `None` when the returns are constant.
    pub explained_variance: Option<f32>,
    /// The learning rates of the actor and of the critic in the update.
    pub learning_rates: (f64, f64),
    /// The behaviour policy's standard deviations per action entry, means over the
    /// rollout (continuous actions; empty for discrete ones).
    pub action_stds: Vec<f32>,
}

/// Why training stopped.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrainError {
    /// A field of the configuration is out of its range.
    #[error("invalid configuration: {0}")]
    Config(#[from] ConfigError),
    /// The number of environments or of saved episodes is not `num_envs`.
    #[error("invalid configuration: num_envs is {num_envs}, but there are {envs} environments and {episodes} saved episodes")]
    EnvCount {
        /// `num_envs` of the configuration.
        num_envs: usize,
        /// The environments given.
        envs: usize,
        /// The episodes of the saved state.
        episodes: usize,
    },
    /// A saved episode records an action the action space does not make.
    #[error("invalid configuration: saved action {action} is not an action")]
    SavedAction {
        /// The record, as `Debug` writes it.
        action: String,
    },
    /// A normalisation flag of the configuration differs from the saved state's.
    #[error("invalid configuration: `{field}` differs from the saved state's")]
    StateMismatch {
        /// `normalize_rewards` or `normalize_observations`.
        field: &'static str,
    },
    /// The group does not act on the actions as the policy family needs.
    #[error("invalid configuration: {0}")]
    Group(#[from] NotSignedPermutation),
    /// The networks' output widths do not fit the action space.
    #[error("invalid configuration: the actor has {actor} outputs for {actions} actions and the critic {critic} for one value")]
    Outputs {
        /// The actor's outputs.
        actor: usize,
        /// The outputs the action space needs of the actor.
        actions: usize,
        /// The critic's outputs (one is needed).
        critic: usize,
    },
    /// The observations do not make an input of the networks.
    #[error("the observations do not fit the networks: {0}")]
    Input(#[from] InputError),
    /// The observations cannot be normalised as `normalize_observations` asks.
    #[error("{0}")]
    Normalize(#[from] NormalizeError),
    /// A loss was NaN or infinite: the update stopped before touching the weights with it.
    #[error("the {network} loss is {value} in iteration {iteration}; the update stopped and the weights were left as they were (try a lower learning rate)")]
    NonFiniteLoss {
        /// `actor` or `critic`.
        network: &'static str,
        /// The iteration it happened in.
        iteration: u64,
        /// The loss value.
        value: f32,
    },
    /// The log could not be written.
    #[error("{0}")]
    Log(#[from] LogError),
    /// The optimiser refused a step.
    #[error("{network} update in iteration {iteration}: {error}")]
    Optimizer {
        /// `actor` or `critic`.
        network: &'static str,
        /// The iteration it happened in.
        iteration: u64,
        /// Why.
        error: StepError,
    },
}

/// How to re-create an environment's running episode: the seed of its reset and the
/// actions since, as the action space records them (`R`: indices of discrete actions, the
/// applied vectors of continuous ones). Checkpoints store these so that a resumed run
/// continues exactly.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(bound(deserialize = "R: DeserializeOwned"))]
pub struct EpisodeRecord<R = u32> {
    /// The seed the episode was reset with.
    pub seed: u64,
    /// The actions applied since the reset.
    pub actions: Vec<R>,
}

/// Everything besides the networks and the environments that a resumed run needs; `R`
/// is the record of an action ([`ActionSpace::Record`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(deserialize = "R: DeserializeOwned"))]
pub struct TrainerState<R = u32> {
    /// The counters.
    pub progress: Progress,
    /// The run's seed.
    pub seed: u64,
    /// The actor's optimiser.
    pub actor_optimizer: AdamState,
    /// The critic's optimiser.
    pub critic_optimizer: AdamState,
    /// The running episode of every environment.
    pub episodes: Vec<EpisodeRecord<R>>,
    /// The reward normaliser's statistics, when the run normalises rewards.
    pub reward_normalizer: Option<RewardNormalizer>,
    /// The observation normaliser's statistics, when the run normalises observations.
    #[serde(default)]
    pub observation_normalizer: Option<ObservationNormalizer>,
}

/// The policy family of an environment's actions.
type Family<E> = <<E as Env>::Action as ActionSpace>::Kind;
/// The mask of an environment's actions.
type Mask<E> = <<E as Env>::Action as ActionSpace>::Mask;
/// The record of an environment's actions.
type Record<E> = <<E as Env>::Action as ActionSpace>::Record;

/// PPO over a vector of environments with a symmetry group `G`, for any observations and
/// networks that fit each other (`E::Obs: Observation<Input = N::Input>`), and discrete or
/// continuous actions alike (the policy family of `E::Action`, [`PolicyFamily`]): every
/// environment that is a [`SymmetricEnv<G, N, C>`](SymmetricEnv).
///
/// The critic's type `C` defaults to the actor's `N`.
pub struct Trainer<E: Env, G, N: Network, C: Network = N> {
    config: PpoConfig,
    nets: ActorCritic<N, C>,
    actor_opt: Adam,
    critic_opt: Adam,
    actor_grads: Gradients<f32, Cpu>,
    critic_grads: Gradients<f32, Cpu>,
    envs: Vec<E>,
    episodes: Vec<EpisodeRecord<Record<E>>>,
    reward_normalizer: Option<RewardNormalizer>,
    observation_normalizer: Option<ObservationNormalizer>,
    /// What the agent sees of each environment now (normalised when the run normalises).
    obs: Vec<E::Obs>,
    progress: Progress,
    seed: u64,
    dev: Cpu,
    group: PhantomData<fn() -> G>,
    log: Option<TrainingLog>,
}

/// The RNG of one iteration: resuming at an iteration draws the same numbers.
fn iteration_rng(seed: u64, iteration: u64) -> StdRng {
    StdRng::seed_from_u64(seed ^ iteration.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

impl<E, G, N, C> Trainer<E, G, N, C>
where
    E: SymmetricEnv<G, N, C>,
    G: Group,
    N: Network,
    C: Network<Input = N::Input>,
{
    /// A new run: resets every environment from seeds drawn from `seed`.
    ///
    /// For the `augment` agent, give environments whose maps include the rotations.
    ///
    /// # Errors
    /// When the configuration is invalid, the number of environments differs from
    /// `config.num_envs`, or the observations, transformed by the group elements the agent
    /// uses, do not make an input of the networks with one output per action (actor) and
    /// one value (critic): a non-square map under quarter turns, say; or when the group
    /// does not act on continuous actions as a signed permutation keeping their bounds.
    /// Also when `normalize_observations` is on and the observations have no value to
    /// normalise.
    pub fn new(
        config: PpoConfig,
        nets: ActorCritic<N, C>,
        mut envs: Vec<E>,
        seed: u64,
    ) -> Result<Self, TrainError> {
        let mut rng = StdRng::seed_from_u64(seed);
        let episodes: Vec<EpisodeRecord<Record<E>>> = envs
            .iter()
            .map(|_| EpisodeRecord {
                seed: rng.gen(),
                actions: Vec::new(),
            })
            .collect();
        let observation_normalizer = match (config.normalize_observations, envs.first_mut()) {
            (true, Some(env)) => {
                env.reset(&mut StdRng::seed_from_u64(episodes[0].seed));
                Some(ObservationNormalizer::new(&env.observe())?)
            }
            _ => None,
        };
        let state = TrainerState {
            progress: Progress::default(),
            seed,
            actor_optimizer: AdamState::default(),
            critic_optimizer: AdamState::default(),
            reward_normalizer: config
                .normalize_rewards
                .then(|| RewardNormalizer::new(envs.len(), config.discount.base)),
            observation_normalizer,
            episodes,
        };
        Self::start(config, nets, envs, state, true)
    }

    /// Continues a run from its saved state: replays every environment's running episode.
    ///
    /// # Errors
    /// As [`Trainer::new`], and when the state holds another number of environments.
    pub fn restore(
        config: PpoConfig,
        nets: ActorCritic<N, C>,
        envs: Vec<E>,
        state: TrainerState<Record<E>>,
    ) -> Result<Self, TrainError> {
        Self::start(config, nets, envs, state, false)
    }

    /// A run from `state`; `fresh`: the first observations are new to the observation
    /// statistics (a new run), rather than already in them (a resumed one).
    fn start(
        config: PpoConfig,
        nets: ActorCritic<N, C>,
        mut envs: Vec<E>,
        mut state: TrainerState<Record<E>>,
        fresh: bool,
    ) -> Result<Self, TrainError> {
        config.validate()?;
        if envs.len() != config.num_envs || state.episodes.len() != envs.len() {
            return Err(TrainError::EnvCount {
                num_envs: config.num_envs,
                envs: envs.len(),
                episodes: state.episodes.len(),
            });
        }
        for (env, record) in envs.iter_mut().zip(&state.episodes) {
            env.reset(&mut StdRng::seed_from_u64(record.seed));
            for a in &record.actions {
                let action = E::Action::from_record(a).ok_or_else(|| TrainError::SavedAction {
                    action: format!("{a:?}"),
                })?;
                env.step(action);
            }
        }
        if config.normalize_rewards != state.reward_normalizer.is_some() {
            return Err(TrainError::StateMismatch {
                field: "normalize_rewards",
            });
        }
        if config.normalize_observations != state.observation_normalizer.is_some() {
            return Err(TrainError::StateMismatch {
                field: "normalize_observations",
            });
        }
        Family::<E>::check_group()?;
        let mut obs: Vec<E::Obs> = envs.iter().map(Env::observe).collect();
        match &mut state.observation_normalizer {
            Some(normalizer) if fresh => normalizer.observe::<G, _>(&mut obs)?,
            Some(normalizer) => {
                for o in &mut obs {
                    normalizer.normalize(o)?;
                }
            }
            None => {}
        }
        check_fit::<G, _, _, _>(&nets, &obs, Family::<E>::actor_outputs())?;
        let mut actor_opt = Adam::new(config.actor_lr.base, Some(config.grad_clip));
        actor_opt.set_state(state.actor_optimizer);
        let mut critic_opt = Adam::new(config.critic_lr.base, Some(config.grad_clip));
        critic_opt.set_state(state.critic_optimizer);
        Ok(Trainer {
            actor_grads: nets.actor.alloc_grads(),
            critic_grads: nets.critic.alloc_grads(),
            config,
            nets,
            actor_opt,
            critic_opt,
            envs,
            episodes: state.episodes,
            reward_normalizer: state.reward_normalizer,
            observation_normalizer: state.observation_normalizer,
            obs,
            progress: state.progress,
            seed: state.seed,
            dev: Cpu::default(),
            group: PhantomData,
            log: None,
        })
    }

    /// Logs every iteration from now on to `logger`:
    /// `trainer.with_logger((JsonLines::new(&dir), TensorBoard::new(&dir)))?`. A resumed
    /// run's logger keeps the records up to the run's step and drops the later ones (see
    /// [`crate::logging`]); a new run's starts afresh. The records and their tags are
    /// listed in [`records`](super::records).
    ///
    /// # Errors
    /// When the logger cannot prepare its files.
    pub fn with_logger(mut self, logger: impl Logger + 'static) -> Result<Self, TrainError> {
        self.log = Some(TrainingLog::open(Box::new(logger), self.progress)?);
        Ok(self)
    }

    /// Logs an evaluation's episodes at the run's current step (nothing without a logger).
    ///
    /// # Errors
    /// When the log cannot be written.
    pub fn log_evaluation(&mut self, episodes: &[EpisodeStats]) -> Result<(), TrainError> {
        match &mut self.log {
            Some(log) => Ok(log.evaluation(self.progress, episodes)?),
            None => Ok(()),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PpoConfig {
        &self.config
    }

    /// The networks.
    pub fn nets(&self) -> &ActorCritic<N, C> {
        &self.nets
    }

    /// The counters.
    pub fn progress(&self) -> Progress {
        self.progress
    }

    /// Whether `total_steps` environment steps were taken.
    pub fn is_done(&self) -> bool {
        self.progress.env_steps >= self.config.total_steps
    }

    /// The state to save for resuming (with the networks).
    pub fn state(&self) -> TrainerState<Record<E>> {
        TrainerState {
            progress: self.progress,
            seed: self.seed,
            actor_optimizer: self.actor_opt.state().clone(),
            critic_optimizer: self.critic_opt.state().clone(),
            episodes: self.episodes.clone(),
            reward_normalizer: self.reward_normalizer.clone(),
            observation_normalizer: self.observation_normalizer.clone(),
        }
    }

    /// The observation statistics, when the run normalises observations: evaluate the
    /// trained agent through [`NormalizedEnv`](super::NormalizedEnv) with them.
    pub fn observation_normalizer(&self) -> Option<&ObservationNormalizer> {
        self.observation_normalizer.as_ref()
    }

    /// One rollout and one update, logged when the trainer has a logger.
    ///
    /// # Errors
    /// When a loss or gradient is not finite; the networks keep their last good weights.
    /// When the log cannot be written (the iteration is done).
    pub fn iterate(&mut self) -> Result<IterationReport, TrainError> {
        let mut rng = iteration_rng(self.seed, self.progress.iteration);
        let started = Instant::now();
        let (rollout, last_values, episodes, action_stds) = self.collect(&mut rng)?;
        let collect_seconds = started.elapsed().as_secs_f64();
        let gamma = self.config.discount.gamma(self.progress.solved);
        let started = Instant::now();
        let (update, explained_variance) =
            self.update(&rollout, &last_values, gamma as f32, &mut rng)?;
        self.progress.iteration += 1;
        let report = IterationReport {
            progress: self.progress,
            episodes,
            update,
            gamma,
            collect_seconds,
            update_seconds: started.elapsed().as_secs_f64(),
            explained_variance,
            learning_rates: (
                self.config.actor_lr.at(self.progress.env_steps),
                self.config.critic_lr.at(self.progress.env_steps),
            ),
            action_stds,
        };
        if let Some(log) = &mut self.log {
            log.iteration(&report)?;
        }
        Ok(report)
    }

    /// Steps every environment `rollout_steps / num_envs` times with the behaviour policy;
    /// with the last values, the finished episodes and the policies' mean standard
    /// deviations.
    #[allow(clippy::type_complexity)]
    fn collect(
        &mut self,
        rng: &mut StdRng,
    ) -> Result<
        (
            Rollout<E::Obs, E::Action>,
            Vec<f32>,
            Vec<EpisodeStats>,
            Vec<f32>,
        ),
        TrainError,
    > {
        let n = self.envs.len();
        let mut rollout = Rollout::new(n);
        let mut finished = Vec::new();
        let mut std_sums: Vec<f64> = Vec::new();
        let acting = self.nets.acting_ensemble::<G>();
        for _ in 0..self.config.rollout_steps / n {
            let masks: Vec<Mask<E>> = self.envs.iter().map(Env::action_mask).collect();
            let (policies, values) = self
                .nets
                .behaviour::<G, E::Obs, Family<E>>(&self.dev, &acting, &self.obs, &masks)?;
            let mut truncated = Vec::new();
            for (e, mask) in masks.into_iter().enumerate() {
                let stds = Family::<E>::stds(&policies[e]);
                std_sums.resize(stds.len(), 0.0);
                for (sum, s) in std_sums.iter_mut().zip(stds) {
                    *sum += f64::from(s);
                }
                let (action, log_prob) = Family::<E>::sample(&policies[e], rng);
                let applied = Family::<E>::applied(&action);
                self.episodes[e].actions.push(applied.record());
                let t = self.envs[e].step(applied);
                let end = if t.terminated {
                    StepEnd::Terminated
                } else if t.truncated {
                    truncated.push((rollout.len(), self.envs[e].observe()));
                    StepEnd::Truncated { bootstrap: 0.0 }
                } else {
                    StepEnd::Continues
                };
                let reward = match &mut self.reward_normalizer {
                    Some(normalizer) => normalizer.scale(e, t.reward, t.done()) as f32,
                    None => t.reward as f32,
                };
                let obs = std::mem::replace(&mut self.obs[e], self.envs[e].observe());
                rollout.push(obs, mask, action, log_prob, values[e], reward, end);
                if t.done() {
                    let stats = self.envs[e].stats();
                    self.progress.episodes += 1;
                    self.progress.solved += u64::from(stats.solved);
                    finished.push(stats);
                    let seed = rng.gen();
                    self.envs[e].reset(&mut StdRng::seed_from_u64(seed));
                    self.episodes[e] = EpisodeRecord {
                        seed,
                        actions: Vec::new(),
                    };
                    self.envs[e].observe_into(&mut self.obs[e]);
                }
            }
            // The step's new observations (and the final ones of truncated episodes), as
            // the agent sees them.
            if let Some(normalizer) = &mut self.observation_normalizer {
                let finals = truncated.iter_mut().map(|(_, obs)| obs);
                normalizer.observe::<G, _>(finals.chain(self.obs.iter_mut()))?;
            }
            if !truncated.is_empty() {
                let (index, final_obs): (Vec<usize>, Vec<E::Obs>) = truncated.into_iter().unzip();
                let final_masks: Vec<Mask<E>> =
                    index.iter().map(|&i| rollout.mask(i).clone()).collect();
                let (_, values) = self.nets.behaviour::<G, E::Obs, Family<E>>(
                    &self.dev,
                    &acting,
                    &final_obs,
                    &final_masks,
                )?;
                for (i, v) in index.into_iter().zip(values) {
                    rollout.ends[i] = StepEnd::Truncated { bootstrap: v };
                }
            }
            self.progress.env_steps += n as u64;
        }
        let masks: Vec<Mask<E>> = self.envs.iter().map(Env::action_mask).collect();
        let (_, last_values) = self
            .nets
            .behaviour::<G, E::Obs, Family<E>>(&self.dev, &acting, &self.obs, &masks)?;
        let samples = rollout.len().max(1) as f64;
        let stds = std_sums.iter().map(|s| (s / samples) as f32).collect();
        Ok((rollout, last_values, finished, stds))
    }

    /// The members a training minibatch is evaluated on.
    fn train_ensemble(&self, rng: &mut StdRng) -> Ensemble<G> {
        let kind = self.nets.kind;
        match (kind.needs_all_members(), self.config.ensemble_subset) {
            (false, _) => Ensemble::identity(),
            (true, None) => Ensemble::full(),
            (true, Some(k)) if kind.uses_ensemble() => Ensemble::random_subset(k, rng),
            // The regularized agent's policy is the identity member: keep it first.
            (true, Some(k)) => {
                let others: Vec<G> = G::ELEMENTS[1..]
                    .choose_multiple(rng, k.saturating_sub(1))
                    .copied()
                    .collect();
                Ensemble::over(std::iter::once(G::identity()).chain(others).collect())
            }
        }
    }

    /// `epochs` passes of minibatch updates over the rollout; with the variance of the
    /// returns that the values explain.
    fn update(
        &mut self,
        rollout: &Rollout<E::Obs, E::Action>,
        last_values: &[f32],
        gamma: f32,
        rng: &mut StdRng,
    ) -> Result<(UpdateStats, Option<f32>), TrainError> {
        let (mut advantages, returns) =
            rollout.advantages(last_values, gamma, self.config.gae_lambda);
        let explained = explained_variance(&rollout.values, &returns);
        if self.config.normalize_advantages {
            normalize(&mut advantages);
        }
        let weights: Vec<f32> = rollout
            .masks
            .iter()
            .map(Family::<E>::actor_weight)
            .collect();
        self.actor_opt
            .set_lr(self.config.actor_lr.at(self.progress.env_steps));
        self.critic_opt
            .set_lr(self.config.critic_lr.at(self.progress.env_steps));
        let mut total = UpdateStats::default();
        let mut batches = 0;
        let mut order: Vec<usize> = (0..rollout.len()).collect();
        for _ in 0..self.config.epochs {
            order.shuffle(rng);
            for idx in order.chunks_exact(self.config.batch_size) {
                let pick = |v: &[f32]| idx.iter().map(|&i| v[i]).collect::<Vec<f32>>();
                let actions: Vec<E::Action> =
                    idx.iter().map(|&i| rollout.actions[i].clone()).collect();
                let (old, adv, ret, w) = (
                    pick(&rollout.log_probs),
                    pick(&advantages),
                    pick(&returns),
                    pick(&weights),
                );
                let targets = Targets {
                    actions: &actions,
                    old_log_probs: &old,
                    advantages: &adv,
                    returns: &ret,
                    actor_weights: &w,
                };
                let masks: Vec<Mask<E>> = idx.iter().map(|&i| rollout.mask(i).clone()).collect();
                let ensemble = self.train_ensemble(rng);
                let stats = self.minibatch(
                    &ensemble,
                    idx.iter().map(|&i| &rollout.observations[i]),
                    &masks,
                    &targets,
                )?;
                accumulate(&mut total, &stats);
                batches += 1;
            }
        }
        Ok((scale(total, 1.0 / batches.max(1) as f32), explained))
    }

    /// One optimiser step of the actor and of the critic on one minibatch.
    ///
    /// One path for every agent: the members' outputs are read out as the agent's policy
    /// and value (the ensemble, or the identity member), and the regularizers are measured
    /// on the members and enter the losses with their weights when the agent regularizes
    /// (weight 0 otherwise, which leaves the gradients as they are).
    fn minibatch<'a>(
        &mut self,
        ensemble: &Ensemble<G>,
        obs: impl IntoIterator<Item = &'a E::Obs>,
        masks: &[Mask<E>],
        targets: &Targets<E::Action>,
    ) -> Result<UpdateStats, TrainError>
    where
        E::Obs: 'a,
    {
        let kind = self.nets.kind;
        let readout = if kind.uses_ensemble() {
            Readout::Ensemble
        } else {
            Readout::Member(0)
        };
        let (actor_weight, critic_weight) = if kind.uses_regularizer() {
            (self.config.actor_reg_weight, self.config.critic_reg_weight)
        } else {
            (0.0, 0.0)
        };
        let input = E::Obs::batch_members(&self.dev, obs, ensemble.elements())?;
        let mut stats = UpdateStats::default();
        self.actor_step(
            input.clone(),
            ensemble,
            readout,
            masks,
            targets,
            actor_weight,
            &mut stats,
        )?;
        self.critic_step(input, ensemble, readout, targets, critic_weight, &mut stats)?;
        Ok(stats)
    }

    /// The actor's step: the clipped objective of the policy plus the weighted regularizer.
    #[allow(clippy::too_many_arguments)]
    fn actor_step(
        &mut self,
        input: N::Input,
        ensemble: &Ensemble<G>,
        readout: Readout,
        masks: &[Mask<E>],
        targets: &Targets<E::Action>,
        reg_weight: f32,
        stats: &mut UpdateStats,
    ) -> Result<(), TrainError> {
        let grads = std::mem::replace(&mut self.actor_grads, Gradients::leaky());
        let outputs = self.nets.actor.run(input, model::tape(&self.dev, grads))?;
        let (loss, reg, s) =
            Family::<E>::actor_losses(ensemble, outputs, masks, targets, readout, &self.config);
        (stats.actor_reg, stats.entropy) = (reg.array(), s.entropy);
        (stats.clip_fraction, stats.approx_kl) = (s.clip_fraction, s.approx_kl);
        stats.policy_loss = s.policy_loss;
        let loss = loss + reg * reg_weight;
        stats.actor_loss = loss.array();
        let iteration = self.progress.iteration;
        self.actor_grads = step(
            &mut self.nets.actor,
            &mut self.actor_opt,
            loss,
            "actor",
            iteration,
        )?;
        Ok(())
    }

    /// The critic's step: the value loss of the agent's value plus the weighted regularizer.
    fn critic_step(
        &mut self,
        input: N::Input,
        ensemble: &Ensemble<G>,
        readout: Readout,
        targets: &Targets<E::Action>,
        reg_weight: f32,
        stats: &mut UpdateStats,
    ) -> Result<(), TrainError> {
        let grads = std::mem::replace(&mut self.critic_grads, Gradients::leaky());
        let values = ensemble.values(self.nets.critic.run(input, model::tape(&self.dev, grads))?);
        let target = values.ensemble_detached();
        let (value, members) = values.into_readout_and_members(readout);
        let reg = regularize::critic(members, &target);
        stats.critic_reg = reg.array();
        let value_loss = critic_loss(value, targets.returns, self.config.critic_loss);
        stats.value_loss = value_loss.array();
        let loss = value_loss + reg * reg_weight;
        stats.critic_loss = loss.array();
        let iteration = self.progress.iteration;
        self.critic_grads = step(
            &mut self.nets.critic,
            &mut self.critic_opt,
            loss,
            "critic",
            iteration,
        )?;
        Ok(())
    }
}

/// Whether the first observation, transformed by every element the agent uses, makes an
/// input of both networks, with `actions` outputs of the actor (logits, or means and
/// log-stds) and one value.
fn check_fit<G, O, N, C>(
    nets: &ActorCritic<N, C>,
    obs: &[O],
    actions: usize,
) -> Result<(), TrainError>
where
    G: Group,
    O: GroupAction<G> + Observation<Input = N::Input>,
    N: Network,
    C: Network<Input = N::Input>,
{
    let Some(first) = obs.first() else {
        return Ok(());
    };
    let ensemble = if nets.kind.needs_all_members() {
        Ensemble::<G>::full()
    } else {
        Ensemble::identity()
    };
    let dev = Cpu::default();
    let input = O::batch_members(&dev, [first], ensemble.elements())?;
    let logits = nets.actor.run(input.clone(), NoneTape)?.shape().1;
    let values = nets.critic.run(input, NoneTape)?.shape().1;
    if (logits, values) != (actions, 1) {
        return Err(TrainError::Outputs {
            actor: logits,
            actions,
            critic: values,
        });
    }
    Ok(())
}

/// Backpropagates `loss` and steps the optimiser; returns the zeroed gradients for reuse.
fn step<N: Network>(
    net: &mut N,
    opt: &mut Adam,
    loss: crate::tensor::Tensor0<OwnedTape<f32, Cpu>>,
    network: &'static str,
    iteration: u64,
) -> Result<Gradients<f32, Cpu>, TrainError> {
    let value = loss.array();
    if !value.is_finite() {
        return Err(TrainError::NonFiniteLoss {
            network,
            iteration,
            value,
        });
    }
    let mut grads = loss.backward();
    opt.step(net, &mut grads)
        .map_err(|error| TrainError::Optimizer {
            network,
            iteration,
            error,
        })?;
    net.zero_grads(&mut grads);
    Ok(grads)
}

/// Shifts and scales to mean 0 and standard deviation 1.
fn normalize(values: &mut [f32]) {
    let n = values.len().max(1) as f32;
    let mean = values.iter().sum::<f32>() / n;
    let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n).sqrt();
    for v in values.iter_mut() {
        *v = (*v - mean) / (std + 1e-8);
    }
}

fn accumulate(total: &mut UpdateStats, s: &UpdateStats) {
    total.actor_loss += s.actor_loss;
    total.critic_loss += s.critic_loss;
    total.actor_reg += s.actor_reg;
    total.critic_reg += s.critic_reg;
    total.entropy += s.entropy;
    total.clip_fraction += s.clip_fraction;
    total.approx_kl += s.approx_kl;
    total.policy_loss += s.policy_loss;
    total.value_loss += s.value_loss;
}

fn scale(s: UpdateStats, k: f32) -> UpdateStats {
    UpdateStats {
        actor_loss: s.actor_loss * k,
        critic_loss: s.critic_loss * k,
        actor_reg: s.actor_reg * k,
        critic_reg: s.critic_reg * k,
        entropy: s.entropy * k,
        clip_fraction: s.clip_fraction * k,
        approx_kl: s.approx_kl * k,
        policy_loss: s.policy_loss * k,
        value_loss: s.value_loss * k,
    }
}

/// `1 - Var(returns - values) / Var(returns)` (CleanRL's `explained_variance`), in `f64`;
/// `None` when the returns are constant.
fn explained_variance(values: &[f32], returns: &[f32]) -> Option<f32> {
    let of_returns = variance(returns.iter().map(|&r| f64::from(r)));
    let residuals = variance(
        returns
            .iter()
            .zip(values)
            .map(|(&r, &v)| f64::from(r) - f64::from(v)),
    );
    (of_returns > 0.0).then(|| (1.0 - residuals / of_returns) as f32)
}

/// The population variance.
fn variance(values: impl Iterator<Item = f64>) -> f64 {
    let values: Vec<f64> = values.collect();
    let n = values.len().max(1) as f64;
    let mean = values.iter().sum::<f64>() / n;
    values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n
}

#[cfg(test)]
mod tests {
    use super::explained_variance;

    #[test]
    fn explained_variance_as_cleanrl_computes_it() {
        let returns = [1.0, 2.0, 3.0, 6.0];
        assert_eq!(explained_variance(&returns, &returns), Some(1.0));
        assert_eq!(explained_variance(&[0.0; 4], &returns), Some(0.0));
        // Residuals (0, 1, 0, -1): variance 0.5 of the returns' 3.5.
        let values = [1.0, 1.0, 3.0, 7.0];
        let ev = explained_variance(&values, &returns).unwrap();
        assert!((ev - (1.0 - 0.5 / 3.5)).abs() < 1e-6, "{ev}");
        assert_eq!(explained_variance(&values, &[2.0; 4]), None);
    }
}
