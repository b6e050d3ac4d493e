//! `train`'s run on Pendulum-v1 (trained by `classic_train::train`): Gaussian policies, a
//! deterministic evaluation (the mean action) on 20 episodes and on their mirror images.

use dfdx::prelude::*;
use serde::{Deserialize, Serialize};
use std::error::Error;
use symrl::env::{Env, StatefulEnv};
use symrl::envs::pendulum::Pendulum;
use symrl::nn::{GaussianHead, Mlp, MlpConfig, MlpIo};
use symrl::ppo::{ActorCritic, AgentKind, ObservationNormalizer, PpoConfig};
use symrl::prelude::*;
use symrl_examples::classic_run::{self, Args};
use symrl_examples::classic_train::Task;

/// The networks: a Gaussian actor with state-independent log-stds, an MLP critic.
pub type Nets = ActorCritic<GaussianHead<Mlp>, Mlp>;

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
    type Env = Mirrored;
    type Actor = GaussianHead<Mlp>;
    type Critic = Mlp;

    const PROGRAM: &'static str = "pendulum";

    /// The configuration of `args`: CleanRL's `ppo_continuous_action`
    /// ([`PpoConfig::classic_control_gaussian`]), tanh MLPs of 64 and 64 units.
    fn of(args: &Args) -> Self {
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

    fn ppo(&self) -> &PpoConfig {
        &self.ppo
    }

    fn seed(&self) -> u64 {
        self.seed
    }

    /// A Gaussian actor with state-independent log-stds, an MLP critic.
    fn nets(&self) -> Nets {
        let dev = Cpu::seed_from_u64(self.seed);
        let io = |outputs| MlpIo { inputs: 3, outputs };
        ActorCritic {
            actor: GaussianHead::new(&dev, Mlp::new(&dev, &self.net, io(1)), 1),
            critic: Mlp::new(&dev, &self.net, io(1)),
            kind: self.agent,
        }
    }

    /// The `augment` agent starts every other environment from mirrored states;
    /// Pendulum's start distribution is itself mirror-symmetric, so this changes which
    /// states are drawn, not their distribution (augmenting Pendulum needs no more).
    fn env(&self, index: usize) -> Mirrored {
        Mirrored {
            env: Pendulum::new(),
            mirror: self.agent.augments_maps() && index % 2 == 1,
        }
    }

    fn evaluate(
        nets: &Nets,
        normalizer: Option<&ObservationNormalizer>,
    ) -> Result<(f64, f64), Box<dyn Error>> {
        classic_run::mirrored_returns(nets, Pendulum::new, normalizer)
    }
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

    fn action_mask(&self) -> symrl::space::Unmasked {
        symrl::space::Unmasked
    }

    fn stats(&self) -> symrl::env::EpisodeStats {
        self.env.stats()
    }
}

/// Environment steps of a run unless `--steps` says otherwise.
pub const DEFAULT_STEPS: u64 = 300_000;
