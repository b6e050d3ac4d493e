//! The PPO training loop: vectorised rollouts, GAE, minibatch updates.

use super::config::{ConfigError, PpoConfig};
use super::exchange::Exchange;
use super::family::PolicyFamily;
use super::loss::{critic_loss, Targets};
use super::normalize::{NormalizeError, ObservationNormalizer, RewardNormalizer};
use super::policy::ActorCritic;
use super::records::TrainingLog;
use super::report::{IterationReport, Progress, UpdateStats};
use super::rollout::{Rollout, StepEnd};
use super::symmetric_env::SymmetricEnv;
use crate::action::{GroupAction, NotSignedPermutation};
use crate::ensemble::{Ensemble, Readout};
use crate::env::{Env, EpisodeStats};
use crate::group::Group;
use crate::logging::{LogError, Logger, Repair};
use crate::model::{self, InputError, Network, Observation};
use crate::optim::{Adam, AdamState, StepError};
use crate::regularize;
use crate::space::ActionSpace;
use crate::workers::{Single, WorkerError, Workers};
use dfdx::prelude::*;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::marker::PhantomData;
use std::time::Instant;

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
    /// A worker's environments are not its share of `num_envs`.
    #[error("invalid configuration: num_envs is {num_envs} over {workers} workers, but this worker has {envs} environments (each worker steps num_envs / workers, and workers must divide num_envs) and the state {episodes} saved episodes (num_envs)")]
    WorkerShare {
        /// `num_envs` of the configuration: every worker's environments together.
        num_envs: usize,
        /// The number of workers.
        workers: usize,
        /// This worker's environments.
        envs: usize,
        /// The episodes of the saved state.
        episodes: usize,
    },
    /// An exchange between the workers failed, or they disagree.
    #[error("{0}")]
    Workers(#[from] WorkerError),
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
    /// The saved state is of a run under another group, or a group built from other tables.
    #[error("the saved state is of a run under another symmetry group ({saved}), not this run's ({current})")]
    GroupMismatch {
        /// The saved state's group signature.
        saved: String,
        /// This run's.
        current: String,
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
#[serde(deny_unknown_fields, bound(deserialize = "R: DeserializeOwned"))]
pub struct EpisodeRecord<R = u32> {
    /// The seed the episode was reset with.
    pub seed: u64,
    /// The actions applied since the reset.
    pub actions: Vec<R>,
}

/// Everything besides the networks and the environments that a resumed run needs; `R`
/// is the record of an action ([`ActionSpace::Record`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, bound(deserialize = "R: DeserializeOwned"))]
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
    /// The symmetry group's [`signature`](Group::signature): a run restored under another
    /// group (or a group built from other tables) is refused. `None` in states saved before
    /// runs recorded it.
    #[serde(default)]
    pub group: Option<String>,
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
    /// Every exchange with the other workers (the identity in one process).
    exchange: Exchange,
}

/// The RNG of one iteration's update (minibatch order, ensemble subsets), the same in
/// every worker: resuming at an iteration draws the same numbers.
fn iteration_rng(seed: u64, iteration: u64) -> StdRng {
    StdRng::seed_from_u64(seed ^ iteration.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// The RNG of global environment `env` in one iteration's rollout (its actions and the
/// seeds of its next episodes): one stream per environment, so that the run is the same
/// however its environments are split over workers.
fn environment_rng(seed: u64, iteration: u64, env: usize) -> StdRng {
    let mix = |h: u64, x: u64| {
        let mut z = (h ^ x).wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    };
    StdRng::seed_from_u64(mix(mix(seed, iteration), env as u64))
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
        envs: Vec<E>,
        seed: u64,
    ) -> Result<Self, TrainError> {
        Self::new_worker(Box::new(Single), config, nets, envs, seed)
    }

    /// One worker of a new data-parallel run over `workers`: `envs` are this worker's
    /// share, `config.num_envs / workers.count()` of the run's `config.num_envs`, and every
    /// worker is given the same configuration, networks and seed. The run trains as one
    /// process with all `config.num_envs` environments would (to the rounding of sums
    /// taken in another order): each worker steps its environments, computes the gradients
    /// of its part of every minibatch, and the gradients are summed over the workers
    /// before every worker applies the same optimiser step. After every iteration the
    /// workers check that their weights are identical.
    ///
    /// Every worker's [`state`](Self::state) is the whole run's (save it from one worker);
    /// only worker 0 logs ([`with_logger`](Self::with_logger) is ignored elsewhere).
    ///
    /// # Errors
    /// As [`Trainer::new`]; when the workers do not divide `num_envs` or `envs` is not this
    /// worker's share.
    pub fn new_worker(
        workers: Box<dyn Workers>,
        config: PpoConfig,
        nets: ActorCritic<N, C>,
        mut envs: Vec<E>,
        seed: u64,
    ) -> Result<Self, TrainError> {
        let mut rng = StdRng::seed_from_u64(seed);
        let episodes: Vec<EpisodeRecord<Record<E>>> = (0..config.num_envs)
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
                .then(|| RewardNormalizer::new(config.num_envs, config.discount.base)),
            observation_normalizer,
            episodes,
            group: Some(G::signature()),
        };
        Self::start(workers, config, nets, envs, state, true)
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
        Self::start(Box::new(Single), config, nets, envs, state, false)
    }

    /// One worker of a data-parallel run continued from its saved state (the whole run's,
    /// as every worker's [`state`](Self::state) is; a one-process run's state serves as
    /// well, and the other way round): `envs` are this worker's share, as for
    /// [`Trainer::new_worker`].
    ///
    /// # Errors
    /// As [`Trainer::new_worker`], and when the state holds another number of
    /// environments than `config.num_envs`.
    pub fn restore_worker(
        workers: Box<dyn Workers>,
        config: PpoConfig,
        nets: ActorCritic<N, C>,
        envs: Vec<E>,
        state: TrainerState<Record<E>>,
    ) -> Result<Self, TrainError> {
        Self::start(workers, config, nets, envs, state, false)
    }

    /// A run from `state`; `fresh`: the first observations are new to the observation
    /// statistics (a new run), rather than already in them (a resumed one).
    fn start(
        workers: Box<dyn Workers>,
        config: PpoConfig,
        nets: ActorCritic<N, C>,
        mut envs: Vec<E>,
        state: TrainerState<Record<E>>,
        fresh: bool,
    ) -> Result<Self, TrainError> {
        config.validate()?;
        config.validate_for_group(G::order())?;
        let count = workers.count();
        if count == 1 && (envs.len() != config.num_envs || state.episodes.len() != envs.len()) {
            return Err(TrainError::EnvCount {
                num_envs: config.num_envs,
                envs: envs.len(),
                episodes: state.episodes.len(),
            });
        }
        if !config.num_envs.is_multiple_of(count)
            || envs.len() != config.num_envs / count
            || state.episodes.len() != config.num_envs
        {
            return Err(TrainError::WorkerShare {
                num_envs: config.num_envs,
                workers: count,
                envs: envs.len(),
                episodes: state.episodes.len(),
            });
        }
        let exchange = Exchange::new(workers, config.num_envs);
        let first = exchange.share().first();
        let records = &state.episodes[first..first + envs.len()];
        for (env, record) in envs.iter_mut().zip(records) {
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
        if let Some(saved) = state.group.as_ref().filter(|&g| *g != G::signature()) {
            return Err(TrainError::GroupMismatch {
                saved: saved.clone(),
                current: G::signature(),
            });
        }
        Family::<E>::check_group()?;
        let mut obs: Vec<E::Obs> = envs.iter().map(Env::observe).collect();
        // A resumed run's statistics hold its current observations already.
        if let (Some(normalizer), false) = (&state.observation_normalizer, fresh) {
            for o in &mut obs {
                normalizer.normalize(o)?;
            }
        }
        check_fit::<G, _, _, _>(&nets, &obs, Family::<E>::actor_outputs())?;
        let mut actor_opt = Adam::new(config.actor_lr.base, Some(config.grad_clip));
        actor_opt.set_state(state.actor_optimizer);
        let mut critic_opt = Adam::new(config.critic_lr.base, Some(config.grad_clip));
        critic_opt.set_state(state.critic_optimizer);
        let mut trainer = Trainer {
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
            exchange,
        };
        if fresh {
            trainer.observe_step(&mut [])?;
        }
        Ok(trainer)
    }

    /// Logs every iteration from now on to `logger`:
    /// `trainer.with_logger((JsonLines::new(&dir), TensorBoard::new(&dir)))?`. A resumed
    /// run's logger keeps the records up to the run's step and drops the later ones (see
    /// [`crate::logging`]); a new run's starts afresh. The records and their tags are
    /// listed in [`records`](super::records).
    ///
    /// # Errors
    /// When the logger cannot prepare its files.
    ///
    /// In a run over several workers only worker 0 logs: elsewhere the logger is dropped
    /// unopened.
    pub fn with_logger(mut self, logger: impl Logger + 'static) -> Result<Self, TrainError> {
        if self.exchange.rank() == 0 {
            self.log = Some(TrainingLog::open(Box::new(logger), self.progress)?);
        }
        Ok(self)
    }

    /// What the logger of [`with_logger`](Self::with_logger) found damaged in its files
    /// when it opened them for a resumed run, and what it did about it (see
    /// [`crate::logging`]): for the program to say. Empty without a logger, for a new run,
    /// and for intact files.
    pub fn log_repairs(&self) -> &[Repair] {
        self.log.as_ref().map_or(&[], |log| log.repairs())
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
            group: Some(G::signature()),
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
    /// When the log cannot be written (the iteration is done). Over several workers, when
    /// an exchange fails or the workers' weights differ after the update.
    pub fn iterate(&mut self) -> Result<IterationReport, TrainError> {
        let mut rng = iteration_rng(self.seed, self.progress.iteration);
        self.exchange.restart();
        let started = Instant::now();
        let (rollout, last_values, episodes, action_stds) = self.collect()?;
        let collect_seconds = started.elapsed().as_secs_f64();
        let gamma = self.config.discount.gamma(self.progress.solved);
        let started = Instant::now();
        let (update, explained_variance) =
            self.update(&rollout, &last_values, gamma as f32, &mut rng)?;
        self.progress.iteration += 1;
        self.exchange
            .check_weights(&self.nets, self.progress.iteration)?;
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
            reduced_bytes: self.exchange.counters().0,
            exchange_seconds: self.exchange.counters().1,
        };
        if let Some(log) = &mut self.log {
            log.iteration(&report)?;
        }
        Ok(report)
    }

    /// Steps this worker's environments `rollout_steps / num_envs` times with the
    /// behaviour policy, each environment drawing from its own stream; with the last
    /// values, every worker's finished episodes (in the order of one process: by step,
    /// then by environment) and the policies' mean standard deviations over every worker.
    #[allow(clippy::type_complexity)]
    fn collect(
        &mut self,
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
        let first = self.exchange.share().first();
        let iteration = self.progress.iteration;
        let mut rngs: Vec<StdRng> = (0..n)
            .map(|e| environment_rng(self.seed, iteration, first + e))
            .collect();
        let mut rollout = Rollout::new(n);
        let mut finished = Vec::new();
        let mut std_sums: Vec<f64> = Vec::new();
        let acting = self.nets.acting_ensemble::<G>();
        for step in 0..self.config.rollout_steps / self.config.num_envs {
            let masks: Vec<Mask<E>> = self.envs.iter().map(Env::action_mask).collect();
            let (policies, values) = self
                .nets
                .behaviour::<G, E::Obs, Family<E>>(&self.dev, &acting, &self.obs, &masks)?;
            let mut truncated = Vec::new();
            let mut step_rewards = Vec::with_capacity(n);
            let step_start = rollout.len();
            for (e, mask) in masks.into_iter().enumerate() {
                let stds = Family::<E>::stds(&policies[e]);
                std_sums.resize(stds.len(), 0.0);
                for (sum, s) in std_sums.iter_mut().zip(stds) {
                    *sum += f64::from(s);
                }
                let (action, log_prob) = Family::<E>::sample(&policies[e], &mut rngs[e]);
                let applied = Family::<E>::applied(&action);
                self.episodes[first + e].actions.push(applied.record());
                let t = self.envs[e].step(applied);
                let end = if t.terminated {
                    StepEnd::Terminated
                } else if t.truncated {
                    truncated.push((rollout.len(), self.envs[e].observe()));
                    StepEnd::Truncated { bootstrap: 0.0 }
                } else {
                    StepEnd::Continues
                };
                // Scaled below, once every worker's rewards of the step are known.
                step_rewards.push((t.reward, t.done()));
                let obs = std::mem::replace(&mut self.obs[e], self.envs[e].observe());
                rollout.push(obs, mask, action, log_prob, values[e], t.reward as f32, end);
                if t.done() {
                    finished.push((step, first + e, self.envs[e].stats()));
                    let seed = rngs[e].gen();
                    self.envs[e].reset(&mut StdRng::seed_from_u64(seed));
                    self.episodes[first + e] = EpisodeRecord {
                        seed,
                        actions: Vec::new(),
                    };
                    self.envs[e].observe_into(&mut self.obs[e]);
                }
            }
            if self.reward_normalizer.is_some() {
                let scaled = self.scale_rewards(&step_rewards)?;
                rollout.rewards[step_start..].copy_from_slice(&scaled);
            }
            // The step's new observations (and the final ones of truncated episodes), as
            // the agent sees them.
            let (index, mut final_obs): (Vec<usize>, Vec<E::Obs>) = truncated.into_iter().unzip();
            self.observe_step(&mut final_obs)?;
            if !index.is_empty() {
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
            self.progress.env_steps += self.config.num_envs as u64;
        }
        let masks: Vec<Mask<E>> = self.envs.iter().map(Env::action_mask).collect();
        let (_, last_values) = self
            .nets
            .behaviour::<G, E::Obs, Family<E>>(&self.dev, &acting, &self.obs, &masks)?;
        let finished = self.share_episodes(finished)?;
        self.progress.episodes += finished.len() as u64;
        self.progress.solved += finished.iter().filter(|s| s.solved).count() as u64;
        std_sums.push(rollout.len() as f64);
        self.exchange.sum_f64(&mut std_sums)?;
        let samples = std_sums.pop().unwrap_or_default().max(1.0);
        let stds = std_sums.iter().map(|s| (s / samples) as f32).collect();
        Ok((rollout, last_values, finished, stds))
    }

    /// Folds one step's observations of every worker into the observation statistics, in
    /// the order of one process (the final observations of the episodes truncated in the
    /// step, then the current ones, each by environment), then normalises this worker's:
    /// `finals` and its current observations. Nothing without observation normalisation.
    fn observe_step(&mut self, finals: &mut [E::Obs]) -> Result<(), TrainError> {
        let Some(normalizer) = &self.observation_normalizer else {
            return Ok(());
        };
        let mine = [
            normalizer.images::<G, _>(finals.iter())?,
            normalizer.images::<G, _>(self.obs.iter())?,
        ];
        let (mut all_finals, mut all_current) = (Vec::new(), Vec::new());
        for [f, c] in self.exchange.gather("observation values", mine)? {
            all_finals.extend(f);
            all_current.extend(c);
        }
        let normalizer = self.observation_normalizer.as_mut().expect("checked above");
        normalizer.fold(&all_finals)?;
        normalizer.fold(&all_current)?;
        for o in finals.iter_mut().chain(self.obs.iter_mut()) {
            normalizer.normalize(o)?;
        }
        Ok(())
    }

    /// This worker's rewards of one step (with whether each ended its episode), scaled by
    /// the reward normaliser, which folds in every worker's rewards of the step in the
    /// order of the environments, as one process does (each worker keeps the whole run's
    /// normaliser).
    fn scale_rewards(&mut self, local: &[(f64, bool)]) -> Result<Vec<f32>, TrainError> {
        let all: Vec<(f64, bool)> = self.exchange.gather("rewards", local.to_vec())?.concat();
        if all.len() != self.config.num_envs {
            return Err(WorkerError::Disagree(format!(
                "the workers stepped {} environments of {}",
                all.len(),
                self.config.num_envs
            ))
            .into());
        }
        let normalizer = self
            .reward_normalizer
            .as_mut()
            .expect("rewards are normalised");
        let scaled: Vec<f32> = all
            .iter()
            .enumerate()
            .map(|(env, &(reward, done))| normalizer.scale(env, reward, done) as f32)
            .collect();
        let first = self.exchange.share().first();
        Ok(scaled[first..first + local.len()].to_vec())
    }

    /// Every worker's finished episodes, ordered by `(step, environment)`, and every
    /// worker's running episodes in `self.episodes` (the whole run's state in each worker).
    fn share_episodes(
        &mut self,
        finished: Vec<(usize, usize, EpisodeStats)>,
    ) -> Result<Vec<EpisodeStats>, TrainError> {
        let first = self.exchange.share().first();
        let mut episodes = std::mem::take(&mut self.episodes);
        let running: Vec<_> = episodes.drain(first..first + self.envs.len()).collect();
        let parts = self.exchange.gather("episodes", (finished, running))?;
        let mut finished = Vec::new();
        for (done, running) in parts {
            finished.extend(done);
            self.episodes.extend(running);
        }
        if self.episodes.len() != self.config.num_envs {
            return Err(WorkerError::Disagree(format!(
                "the workers hold {} running episodes for {} environments",
                self.episodes.len(),
                self.config.num_envs
            ))
            .into());
        }
        finished.sort_by_key(|&(step, env, _)| (step, env));
        Ok(finished.into_iter().map(|(_, _, stats)| stats).collect())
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
                let others: Vec<G> = G::elements()[1..]
                    .choose_multiple(rng, k.saturating_sub(1))
                    .copied()
                    .collect();
                Ensemble::over(std::iter::once(G::identity()).chain(others).collect())
            }
        }
    }

    /// `epochs` passes of minibatch updates over the run's rollout (every worker's), each
    /// worker computing the gradients of its part of each minibatch; with the variance of
    /// the returns that the values explain.
    fn update(
        &mut self,
        rollout: &Rollout<E::Obs, E::Action>,
        last_values: &[f32],
        gamma: f32,
        rng: &mut StdRng,
    ) -> Result<(UpdateStats, Option<f32>), TrainError> {
        let (mut advantages, returns) =
            rollout.advantages(last_values, gamma, self.config.gae_lambda);
        let explained = self
            .exchange
            .explained_variance(&rollout.values, &returns)?;
        if self.config.normalize_advantages {
            self.exchange.normalize(&mut advantages)?;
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
        let batch_size = self.config.batch_size;
        let samples = rollout.len() * self.exchange.count();
        let mut order: Vec<usize> = (0..samples).collect();
        for _ in 0..self.config.epochs {
            order.shuffle(rng);
            for batch in order.chunks_exact(batch_size) {
                let idx: Vec<usize> = batch
                    .iter()
                    .filter_map(|&g| self.exchange.share().local_sample(g))
                    .collect();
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
                let part = idx.len() as f32 / batch_size as f32;
                let stats = self.minibatch(
                    &ensemble,
                    idx.iter().map(|&i| &rollout.observations[i]),
                    &masks,
                    &targets,
                    part,
                )?;
                accumulate(&mut total, &scale(stats, part));
                batches += 1;
            }
        }
        let mut sums = to_array(&total);
        self.exchange.sum_f32(&mut sums)?;
        Ok((
            scale(from_array(sums), 1.0 / batches.max(1) as f32),
            explained,
        ))
    }

    /// One optimiser step of the actor and of the critic on one minibatch, of which this
    /// worker holds the samples in `targets`, the share `part` of the minibatch (1 in one
    /// process): the losses are scaled by `part`, so that the gradients summed over the
    /// workers are those of the whole minibatch's mean loss. The statistics are this
    /// worker's samples' means.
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
        part: f32,
    ) -> Result<UpdateStats, TrainError>
    where
        E::Obs: 'a,
    {
        let mut stats = UpdateStats::default();
        if targets.actions.is_empty() {
            // None of the minibatch is here: this worker adds zero gradients to the others'.
            let actor = Part::Empty(std::mem::replace(&mut self.actor_grads, Gradients::leaky()));
            self.actor_grads = self.step_actor(actor)?;
            let critic = Part::Empty(std::mem::replace(
                &mut self.critic_grads,
                Gradients::leaky(),
            ));
            self.critic_grads = self.step_critic(critic)?;
            return Ok(stats);
        }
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
        let loss = self.actor_loss(
            input.clone(),
            ensemble,
            readout,
            masks,
            targets,
            actor_weight,
            &mut stats,
        )?;
        self.actor_grads = self.step_actor(Part::Loss(loss * part))?;
        let loss =
            self.critic_loss(input, ensemble, readout, targets, critic_weight, &mut stats)?;
        self.critic_grads = self.step_critic(Part::Loss(loss * part))?;
        Ok(stats)
    }

    /// The actor's loss: the clipped objective of the policy plus the weighted regularizer.
    #[allow(clippy::too_many_arguments)]
    fn actor_loss(
        &mut self,
        input: N::Input,
        ensemble: &Ensemble<G>,
        readout: Readout,
        masks: &[Mask<E>],
        targets: &Targets<E::Action>,
        reg_weight: f32,
        stats: &mut UpdateStats,
    ) -> Result<Loss, TrainError> {
        let grads = std::mem::replace(&mut self.actor_grads, Gradients::leaky());
        let outputs = self.nets.actor.run(input, model::tape(&self.dev, grads))?;
        let (loss, reg, s) =
            Family::<E>::actor_losses(ensemble, outputs, masks, targets, readout, &self.config);
        (stats.actor_reg, stats.entropy) = (reg.array(), s.entropy);
        (stats.clip_fraction, stats.approx_kl) = (s.clip_fraction, s.approx_kl);
        stats.policy_loss = s.policy_loss;
        let loss = loss + reg * reg_weight;
        stats.actor_loss = loss.array();
        Ok(loss)
    }

    /// The critic's loss: the value loss of the agent's value plus the weighted regularizer.
    fn critic_loss(
        &mut self,
        input: N::Input,
        ensemble: &Ensemble<G>,
        readout: Readout,
        targets: &Targets<E::Action>,
        reg_weight: f32,
        stats: &mut UpdateStats,
    ) -> Result<Loss, TrainError> {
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
        Ok(loss)
    }

    /// The actor's optimiser step on `part`; returns the zeroed gradients for reuse.
    fn step_actor(&mut self, part: Part) -> Result<Gradients<f32, Cpu>, TrainError> {
        let mut step = OptimiserStep {
            exchange: &mut self.exchange,
            network: "actor",
            iteration: self.progress.iteration,
        };
        step.apply(&mut self.nets.actor, &mut self.actor_opt, part)
    }

    /// The critic's optimiser step on `part`; returns the zeroed gradients for reuse.
    fn step_critic(&mut self, part: Part) -> Result<Gradients<f32, Cpu>, TrainError> {
        let mut step = OptimiserStep {
            exchange: &mut self.exchange,
            network: "critic",
            iteration: self.progress.iteration,
        };
        step.apply(&mut self.nets.critic, &mut self.critic_opt, part)
    }
}

/// A loss with its tape.
type Loss = crate::tensor::Tensor0<OwnedTape<f32, Cpu>>;

/// What a worker's part of a minibatch gives an optimiser step.
enum Part {
    /// The loss of the worker's samples, scaled by their share of the minibatch.
    Loss(Loss),
    /// No samples: the (zeroed) gradients to add to the other workers'.
    Empty(Gradients<f32, Cpu>),
}

/// One optimiser step of one network, its gradients summed over the workers first.
struct OptimiserStep<'a> {
    exchange: &'a mut Exchange,
    network: &'static str,
    iteration: u64,
}

impl OptimiserStep<'_> {
    /// Backpropagates `part`'s loss, sums the gradients over the workers and steps the
    /// optimiser; returns the zeroed gradients for reuse.
    fn apply<M: Network>(
        &mut self,
        net: &mut M,
        opt: &mut Adam,
        part: Part,
    ) -> Result<Gradients<f32, Cpu>, TrainError> {
        let (network, iteration) = (self.network, self.iteration);
        let mut grads = match part {
            Part::Loss(loss) => {
                let value = loss.array();
                if !value.is_finite() {
                    return Err(TrainError::NonFiniteLoss {
                        network,
                        iteration,
                        value,
                    });
                }
                loss.backward()
            }
            Part::Empty(grads) => grads,
        };
        self.exchange.sum_gradients(net, &mut grads)?;
        opt.step(net, &mut grads)
            .map_err(|error| TrainError::Optimizer {
                network,
                iteration,
                error,
            })?;
        net.zero_grads(&mut grads);
        Ok(grads)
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

fn accumulate(total: &mut UpdateStats, s: &UpdateStats) {
    let mut sums = to_array(total);
    for (t, v) in sums.iter_mut().zip(to_array(s)) {
        *t += v;
    }
    *total = from_array(sums);
}

fn scale(s: UpdateStats, k: f32) -> UpdateStats {
    from_array(to_array(&s).map(|v| v * k))
}

/// The statistics as an array, in the order of their fields.
fn to_array(s: &UpdateStats) -> [f32; 9] {
    [
        s.actor_loss,
        s.critic_loss,
        s.actor_reg,
        s.critic_reg,
        s.entropy,
        s.clip_fraction,
        s.approx_kl,
        s.policy_loss,
        s.value_loss,
    ]
}

/// The inverse of [`to_array`].
fn from_array(a: [f32; 9]) -> UpdateStats {
    let [actor_loss, critic_loss, actor_reg, critic_reg, entropy, clip_fraction, approx_kl, policy_loss, value_loss] =
        a;
    UpdateStats {
        actor_loss,
        critic_loss,
        actor_reg,
        critic_reg,
        entropy,
        clip_fraction,
        approx_kl,
        policy_loss,
        value_loss,
    }
}
