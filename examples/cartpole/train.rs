//! `train`: PPO on CartPole-v1 with a progress bar, metrics, a checkpoint, and a greedy
//! evaluation on 20 episodes (and on their mirror images).

use dfdx::prelude::*;
use serde::{Deserialize, Serialize};
use std::error::Error;
use std::path::PathBuf;
use std::time::Instant;
use symrl::envs::cartpole::CartPole;
use symrl::nn::{Mlp, MlpConfig, MlpIo};
use symrl::ppo::{checkpoint, ActorCritic, AgentKind, PpoConfig, Trainer};
use symrl::prelude::*;
use symrl_examples::classic_run::{self, Args, Evaluation, Log, EVAL_EPISODES};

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
    /// The configuration of `args`: CleanRL's PPO for classic control
    /// ([`PpoConfig::classic_control`]), tanh MLPs of 64 and 64 units.
    pub fn of(args: &Args) -> Self {
        RunConfig {
            agent: args.agent,
            seed: args.seed,
            net: MlpConfig::default(),
            ppo: PpoConfig {
                normalize_observations: args.normalize_observations,
                ..PpoConfig::classic_control(args.steps.unwrap_or(DEFAULT_STEPS).max(1))
            },
        }
    }

    /// Freshly initialised networks.
    pub fn nets(&self) -> ActorCritic<Mlp> {
        let dev = Cpu::seed_from_u64(self.seed);
        let io = |outputs| MlpIo { inputs: 4, outputs };
        ActorCritic {
            actor: Mlp::new(&dev, &self.net, io(2)),
            critic: Mlp::new(&dev, &self.net, io(1)),
            kind: self.agent,
        }
    }
}

/// Environment steps of a run unless `--steps` says otherwise.
pub const DEFAULT_STEPS: u64 = 150_000;

/// Trains as `args` say (continuing a run of the same configuration found in `--out`),
/// evaluates, and writes everything into `--out`.
pub fn train(args: &Args) -> Result<Evaluation, Box<dyn Error>> {
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/cartpole"));
    let config = RunConfig::of(args);
    let run = classic_run::prepare(&out, &config, args.fresh)?;
    let mut nets = config.nets();
    let envs = (0..config.ppo.num_envs).map(|_| CartPole::new()).collect();
    let trainer = match &run.resume {
        Some(ckpt) => {
            checkpoint::load_nets(ckpt, &mut nets)?;
            let state = checkpoint::read_state(ckpt)?;
            Trainer::<_, Mirror, _>::restore(config.ppo.clone(), nets, envs, state)?
        }
        None => Trainer::<_, Mirror, _>::new(config.ppo.clone(), nets, envs, config.seed)?,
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
        CartPole::new,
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
