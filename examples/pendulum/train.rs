//! `train`'s run on Pendulum-v1 (trained by `classic_train::train`): Gaussian policies, a
//! deterministic evaluation (the mean action) on 20 episodes and on their mirror images.

use dfdx::prelude::*;
use symrl::env::{Env, StatefulEnv};
use symrl::nn::{GaussianHead, Mlp, MlpIo};
use symrl::ppo::{ActorCritic, PpoConfig};
use symrl::prelude::*;
use symrl_envs::pendulum::Pendulum;
use symrl_examples::classic_train::{RunConfig, Task};

/// The networks: a Gaussian actor with state-independent log-stds, an MLP critic.
pub type Nets = ActorCritic<GaussianHead<Mlp>, Mlp>;

/// The Pendulum program's runs: a Gaussian actor with state-independent log-stds and an
/// MLP critic, CleanRL's `ppo_continuous_action`.
pub struct PendulumTask;

impl symrl::ppo::Task for PendulumTask {
    type Env = Mirrored;
    type Group = Mirror;
    type Actor = GaussianHead<Mlp>;
    type Critic = Mlp;
}

impl Task for PendulumTask {
    const PROGRAM: &'static str = "pendulum";
    const DEFAULT_STEPS: u64 = 300_000;
    type Plain = Pendulum;

    /// CleanRL's `ppo_continuous_action` ([`PpoConfig::classic_control_gaussian`]).
    fn ppo(total_steps: u64) -> PpoConfig {
        PpoConfig::classic_control_gaussian(total_steps)
    }

    /// A Gaussian actor with state-independent log-stds, an MLP critic.
    fn nets(config: &RunConfig) -> Nets {
        let dev = Cpu::seed_from_u64(config.seed);
        let io = |outputs| MlpIo { inputs: 3, outputs };
        ActorCritic {
            actor: GaussianHead::new(&dev, Mlp::new(&dev, &config.net, io(1)), 1),
            critic: Mlp::new(&dev, &config.net, io(1)),
            kind: config.agent,
        }
    }

    /// The `augment` agent starts every other environment from mirrored states;
    /// Pendulum's start distribution is itself mirror-symmetric, so this changes which
    /// states are drawn, not their distribution (augmenting Pendulum needs no more).
    fn env(config: &RunConfig, index: usize) -> Mirrored {
        Mirrored {
            env: Pendulum::new(),
            mirror: config.agent.augments_maps() && index % 2 == 1,
        }
    }

    fn plain() -> Pendulum {
        Pendulum::new()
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
