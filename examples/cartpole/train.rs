//! `train`'s run on CartPole-v1 (trained by `classic_train::train`): tanh MLPs, a
//! greedy evaluation on 20 episodes and on their mirror images.

use dfdx::prelude::*;
use serde::{Deserialize, Serialize};
use std::error::Error;
use symrl::envs::cartpole::CartPole;
use symrl::nn::{Mlp, MlpConfig, MlpIo};
use symrl::ppo::{ActorCritic, AgentKind, ObservationNormalizer, PpoConfig};
use symrl_examples::classic_run::{self, Args};
use symrl_examples::classic_train::Task;

/// Everything that defines a run, written to `config.json` and beside the checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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

impl Task for RunConfig {
    type Env = CartPole;
    type Actor = Mlp;
    type Critic = Mlp;

    const PROGRAM: &'static str = "cartpole";

    /// The configuration of `args`: CleanRL's PPO for classic control
    /// ([`PpoConfig::classic_control`]), tanh MLPs of 64 and 64 units.
    fn of(args: &Args) -> Self {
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

    fn ppo(&self) -> &PpoConfig {
        &self.ppo
    }

    fn seed(&self) -> u64 {
        self.seed
    }

    fn nets(&self) -> ActorCritic<Mlp> {
        let dev = Cpu::seed_from_u64(self.seed);
        let io = |outputs| MlpIo { inputs: 4, outputs };
        ActorCritic {
            actor: Mlp::new(&dev, &self.net, io(2)),
            critic: Mlp::new(&dev, &self.net, io(1)),
            kind: self.agent,
        }
    }

    fn env(&self, _: usize) -> CartPole {
        CartPole::new()
    }

    fn evaluate(
        nets: &ActorCritic<Mlp>,
        normalizer: Option<&ObservationNormalizer>,
    ) -> Result<(f64, f64), Box<dyn Error>> {
        classic_run::mirrored_returns(nets, CartPole::new, normalizer)
    }
}

/// Environment steps of a run unless `--steps` says otherwise.
pub const DEFAULT_STEPS: u64 = 150_000;
