//! `train`'s run on CartPole-v1 (trained by `classic_train::train`): tanh MLPs, a
//! greedy evaluation on 20 episodes and on their mirror images.

use dfdx::prelude::*;
use symrl::group::Mirror;
use symrl::nn::{Mlp, MlpIo};
use symrl::ppo::{ActorCritic, PpoConfig};
use symrl_envs::cartpole::CartPole;
use symrl_examples::classic_train::{RunConfig, Task};

/// The CartPole program's runs: tanh MLPs reading the four state entries, CleanRL's PPO
/// for classic control.
pub struct CartPoleTask;

impl symrl::ppo::Task for CartPoleTask {
    type Env = CartPole;
    type Group = Mirror;
    type Actor = Mlp;
    type Critic = Mlp;
}

impl Task for CartPoleTask {
    const PROGRAM: &'static str = "cartpole";
    const DEFAULT_STEPS: u64 = 150_000;
    type Plain = CartPole;

    /// CleanRL's PPO for classic control ([`PpoConfig::classic_control`]).
    fn ppo(total_steps: u64) -> PpoConfig {
        PpoConfig::classic_control(total_steps)
    }

    fn nets(config: &RunConfig) -> ActorCritic<Mlp> {
        let dev = Cpu::seed_from_u64(config.seed);
        let io = |outputs| MlpIo { inputs: 4, outputs };
        ActorCritic {
            actor: Mlp::new(&dev, &config.net, io(2)),
            critic: Mlp::new(&dev, &config.net, io(1)),
            kind: config.agent,
        }
    }

    fn env(_: &RunConfig, _: usize) -> CartPole {
        CartPole::new()
    }

    fn plain() -> CartPole {
        CartPole::new()
    }
}
