//! `train`: PPO with Gaussian policies on Pendulum-v1 with a progress bar, metrics, a
//! checkpoint, and a deterministic evaluation (the mean action) on 20 episodes (and on
//! their mirror images).

use dfdx::prelude::*;
use serde::{Deserialize, Serialize};
use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;
use symrl::env::{Env, StatefulEnv};
use symrl::envs::pendulum::Pendulum;
use symrl::nn::{GaussianHead, Mlp, MlpConfig, MlpIo};
use symrl::ppo::{checkpoint, ActorCritic, AgentKind, PpoConfig, Trainer};
use symrl::prelude::*;
use symrl_examples::classic_run::{self, Args, Evaluation, Log, EVAL_EPISODES};

/// The networks: a Gaussian actor with state-independent log-stds, an MLP critic.
pub type Nets = ActorCritic<GaussianHead<Mlp>, Mlp>;

/// Everything that defines a run, written to `config.json` and beside the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunConfig {
    /// The agent.
    pub agent: AgentKind,
    /// The seed.
    pub seed: u64,
    /// The networks (actor and critic alike).
    pub net: MlpConfig,
    /// PPO's hyperparameters.
    pub ppo: PpoConfig,
}

impl RunConfig {
    /// The configuration of `args`: CleanRL's `ppo_continuous_action`
    /// ([`PpoConfig::classic_control_gaussian`]), tanh MLPs of 64 and 64 units.
    pub fn of(args: &Args) -> Self {
        RunConfig {
            agent: args.agent,
            seed: args.seed,
            net: MlpConfig::default(),
            ppo: PpoConfig {
                normalize_observations: args.normalize_observations,
                ..PpoConfig::classic_control_gaussian(args.steps.unwrap_or(DEFAULT_STEPS).max(1))
            },
        }
    }

    /// Freshly initialised networks.
    pub fn nets(&self) -> Nets {
        let dev = Cpu::seed_from_u64(self.seed);
        let io = |outputs| MlpIo { inputs: 3, outputs };
        ActorCritic {
            actor: GaussianHead::new(&dev, Mlp::new(&dev, &self.net, io(1)), 1),
            critic: Mlp::new(&dev, &self.net, io(1)),
            kind: self.agent,
        }
    }
}

/// The environments of a run. The `augment` agent starts half of them from mirrored
/// states; Pendulum's start distribution is itself mirror-symmetric, so this changes
/// which states are drawn, not their distribution (augmenting Pendulum needs no more).
fn envs(config: &RunConfig) -> Vec<Mirrored> {
    (0..config.ppo.num_envs)
        .map(|i| Mirrored {
            env: Pendulum::new(),
            mirror: config.agent.augments_maps() && i % 2 == 1,
        })
        .collect()
}

/// A pendulum whose resets are mirrored when `mirror` is set.
#[derive(Clone, Debug)]
pub struct Mirrored {
    env: Pendulum,
    mirror: bool,
}

impl Env for Mirrored {
    type Obs = <Pendulum as Env>::Obs;
    type Action = <Pendulum as Env>::Action;

    fn reset(&mut self, rng: &mut dyn rand::RngCore) {
        self.env.reset(rng);
        if self.mirror {
            let state = self.env.state().act(Mirror::Reflect);
            self.env.set_state(&state);
        }
    }

    fn step(&mut self, action: Self::Action) -> symrl::env::Transition {
        self.env.step(action)
    }

    fn observe(&self) -> Self::Obs {
        self.env.observe()
    }

    fn action_mask(&self) -> symrl::action::Unmasked {
        symrl::action::Unmasked
    }

    fn stats(&self) -> symrl::env::EpisodeStats {
        self.env.stats()
    }
}

/// Environment steps of a run unless `--steps` says otherwise.
pub const DEFAULT_STEPS: u64 = 300_000;

/// Trains as `args` say (continuing a run of the same configuration found in `--out`),
/// evaluates, and writes everything into `--out`.
pub fn train(args: &Args) -> Result<Evaluation, Box<dyn Error>> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/pendulum"));
    let config = RunConfig::of(args);
    let run = classic_run::prepare(&out, &config, args.fresh)?;
    let mut nets = config.nets();
    let envs = envs(&config);
    let trainer = match &run.resume {
        Some(ckpt) => {
            checkpoint::load_nets(ckpt, &mut nets)?;
            let state = checkpoint::read_state(ckpt)?;
            Trainer::<_, Mirror, _, _>::restore(config.ppo.clone(), nets, envs, state)?
        }
        None => Trainer::<_, Mirror, _, _>::new(config.ppo.clone(), nets, envs, config.seed)?,
    };
    if trainer.is_done() {
        if let Some(eval) = classic_run::finished(&out, args.quiet)? {
            return Ok(eval);
        }
    }
    let trained_from = trainer.progress().env_steps;
    let started = Instant::now();
    let mut trainer = trainer.with_logger(classic_run::logger(&out))?;
    let mut log = Log::open(trained_from, config.ppo.total_steps, args.quiet);
    while !trainer.is_done() {
        let report = trainer.iterate()?;
        log.record(&report)?;
        let every = args.checkpoint_every;
        if classic_run::checkpoint_due(report.progress.iteration, every, trainer.is_done()) {
            checkpoint::save(&out, trainer.nets(), &trainer.state(), &config, 2)?;
        }
    }
    log.finish();
    let train_seconds = started.elapsed().as_secs_f64();
    let trained = trainer.progress().env_steps - trained_from;
    let (mean_return, mirrored_mean_return) = classic_run::mirrored_returns(
        trainer.nets(),
        Pendulum::new,
        trainer.observation_normalizer(),
    )?;
    let eval = Evaluation {
        episodes: EVAL_EPISODES,
        mean_return,
        mirrored_mean_return,
        train_seconds,
        env_steps_per_second: trained as f64 / train_seconds.max(1e-9),
    };
    classic_run::report(&out, &eval, args.quiet)?;
    Ok(eval)
}
