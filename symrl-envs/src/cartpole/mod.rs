//! CartPole-v1, exact to Gymnasium, with its mirror symmetry.
//!
//! A pole is hinged on a cart that moves along a frictionless track; each step pushes the
//! cart left or right with a force of 10 N. The dynamics are Gymnasium's (the Euler
//! integration of Barto, Sutton and Anderson's equations), computed in `f64` in the same
//! order, so that a step reproduces Gymnasium's state bit for bit; the observation is the
//! state rounded to `f32`. An episode terminates when the cart leaves `[-2.4, 2.4]` or the
//! pole leans more than 12 degrees, and is truncated after 500 steps; every step earns 1.
//!
//! The system is mirror-symmetric: under [`Mirror`](symrl_core::group::Mirror) every state
//! component changes sign and the two pushes swap, both declared with the derive.
//!
//! ```
//! use symrl_envs::cartpole::{CartPole, CartPoleState, Push};
//! use symrl::env::{Env, StatefulEnv};
//! use symrl::prelude::*;
//!
//! let mut env = CartPole::new();
//! env.set_state(&CartPoleState::new([0.01, -0.02, 0.03, 0.04]));
//! let mut mirrored = CartPole::new();
//! mirrored.set_state(&env.state().act(Mirror::Reflect));
//! env.step(Push::Left);
//! mirrored.step(Push::Left.act(Mirror::Reflect));
//! assert_eq!(mirrored.state(), env.state().act(Mirror::Reflect));
//! ```

mod dynamics;

pub use dynamics::{CartPoleState, Physics};

use crate::gymnasium::{Outcome, RecordError};
use rand::{Rng, RngCore};
use symrl::Observation;
use symrl_core::env::{Env, EpisodeCounter, EpisodeStats, StatefulEnv, Transition};
use symrl_core::space::ActionMask;
use symrl_core::{DiscreteAction, GroupAction};

/// The two actions, in Gymnasium's order: 0 pushes left, 1 pushes right. The mirror
/// swaps them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, GroupAction, DiscreteAction)]
#[permute(actions)]
pub enum Push {
    /// A force of `-10` N.
    #[swap(Right)]
    Left,
    /// A force of `+10` N.
    Right,
}

/// What the agent sees: `[x, x_dot, theta, theta_dot]` as `f32`, all negated by the
/// mirror.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction, Observation)]
pub struct CartPoleObs {
    /// Cart position, cart velocity, pole angle, pole angular velocity.
    #[act(negate)]
    #[input(normalize)]
    pub values: [f32; 4],
}

/// The CartPole-v1 environment with Gymnasium's 500-step time limit.
#[derive(Clone, Debug)]
pub struct CartPole {
    physics: Physics,
    state: CartPoleState,
    time_limit: u32,
    episode: EpisodeCounter,
    terminated: bool,
}

impl Default for CartPole {
    fn default() -> Self {
        Self::new()
    }
}

impl CartPole {
    /// CartPole-v1: Gymnasium's constants and its time limit of 500 steps.
    pub fn new() -> Self {
        Self::with_time_limit(500)
    }

    /// The same system truncated after `time_limit` steps.
    pub fn with_time_limit(time_limit: u32) -> Self {
        CartPole {
            physics: Physics::default(),
            state: CartPoleState::new([0.0; 4]),
            time_limit,
            episode: EpisodeCounter::default(),
            terminated: false,
        }
    }

    /// The time limit.
    pub fn time_limit(&self) -> u32 {
        self.time_limit
    }
}

impl Env for CartPole {
    type Obs = CartPoleObs;
    type Action = Push;

    /// Every state component uniform in `[-0.05, 0.05)`, as Gymnasium draws them (from
    /// `rng`, not NumPy's generator).
    fn reset(&mut self, rng: &mut dyn RngCore) {
        let mut draw = || rng.gen_range(-0.05..0.05);
        let values = [draw(), draw(), draw(), draw()];
        self.set_state(&CartPoleState::new(values));
    }

    fn step(&mut self, action: Push) -> Transition {
        self.state = self.physics.step(&self.state, action == Push::Right);
        self.episode.record(1.0);
        self.terminated = self.physics.fails(&self.state);
        Transition {
            reward: 1.0,
            terminated: self.terminated,
            truncated: self.episode.steps() >= self.time_limit,
        }
    }

    fn observe(&self) -> CartPoleObs {
        CartPoleObs {
            values: self.state.values().map(|v| v as f32),
        }
    }

    fn action_mask(&self) -> ActionMask<Push> {
        ActionMask::all_allowed()
    }

    /// Solved: the pole stayed up until the time limit.
    fn stats(&self) -> EpisodeStats {
        let steps = self.episode.steps();
        self.episode.stats(
            !self.terminated && steps >= self.time_limit,
            f64::from(steps) / f64::from(self.time_limit),
        )
    }
}

impl StatefulEnv for CartPole {
    type State = CartPoleState;

    fn state(&self) -> CartPoleState {
        self.state
    }

    /// Starts a new episode in `state`.
    fn set_state(&mut self, state: &CartPoleState) {
        self.state = *state;
        self.episode.restart();
        self.terminated = false;
    }
}

impl crate::gymnasium::Replay for CartPole {
    type Action = u32;
    const ENV_ID: &'static str = "CartPole-v1";

    fn start(&mut self, state: &[f64]) -> Result<Outcome, RecordError> {
        let values: [f64; 4] = state.try_into().map_err(|_| RecordError::StateLength {
            env: "CartPole",
            expected: 4,
            got: state.len(),
        })?;
        self.set_state(&CartPoleState::new(values));
        Ok(self.outcome(None))
    }

    fn take(&mut self, action: &u32) -> Result<Outcome, RecordError> {
        let push = Push::from_index(*action as usize).ok_or_else(|| RecordError::ActionIndex {
            env: "CartPole",
            count: Push::count(),
            got: u64::from(*action),
        })?;
        let t = self.step(push);
        Ok(self.outcome(Some((t.reward, t.terminated, t.truncated))))
    }
}

impl CartPole {
    fn outcome(&self, transition: Option<(f64, bool, bool)>) -> Outcome {
        Outcome {
            state: self.state.values().to_vec(),
            obs: self.observe().values.to_vec(),
            transition,
        }
    }
}

/// The state `[x, x_dot, theta, theta_dot]` and the pushes `0` (left) and `1` (right),
/// for [`discover`](symrl_core::discover::discover).
impl symrl_core::discover::Dynamics for CartPole {
    type Error = RecordError;

    fn state_len(&self) -> usize {
        4
    }

    fn action_spec(&self) -> symrl_core::discover::ActionSpec {
        symrl_core::discover::ActionSpec::Discrete(Push::count())
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), RecordError> {
        crate::gymnasium::Replay::start(self, state).map(|_| ())
    }

    fn observe(&mut self) -> Result<Vec<f64>, RecordError> {
        Ok(Env::observe(self).values.map(f64::from).to_vec())
    }

    fn step(
        &mut self,
        action: &symrl_core::discover::Action,
    ) -> Result<symrl_core::discover::Step, RecordError> {
        let index = match action {
            symrl_core::discover::Action::Discrete(i) => *i,
            symrl_core::discover::Action::Continuous(v) => {
                return Err(RecordError::ActionLength {
                    env: "CartPole",
                    expected: 0,
                    got: v.len(),
                })
            }
        };
        let index = u32::try_from(index).unwrap_or(u32::MAX);
        Ok(crate::gymnasium::Replay::take(self, &index)?.into_step())
    }

    fn reset(&mut self, seed: u64) -> Result<Option<Vec<f64>>, RecordError> {
        use rand::SeedableRng;
        Env::reset(self, &mut rand::rngs::StdRng::seed_from_u64(seed));
        Ok(Some(self.state.values().to_vec()))
    }
}
