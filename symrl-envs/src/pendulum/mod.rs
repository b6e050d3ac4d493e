//! Pendulum-v1, exact to Gymnasium, with its mirror symmetry.
//!
//! A pendulum hangs from a motor that applies a torque in `[-2, 2]` N·m; the task is to
//! swing it up and hold it upright. With `theta` the angle from upright and `w` its
//! angular velocity, a step of Gymnasium's (`g = 10`, `m = l = 1`, `dt = 0.05`) is
//!
//! ```text
//! u      = clip(u, -2, 2)                                  (float32)
//! cost   = angle_normalize(theta)^2 + 0.1 w^2 + 0.001 u^2
//! w'     = clip(w + (3 g / (2 l) sin(theta) + 3 / (m l^2) u) dt, -8, 8)
//! theta' = theta + w' dt
//! ```
//!
//! and the reward is `-cost`; the observation is `[cos theta, sin theta, w]` as `f32`.
//! Episodes never terminate and are truncated after 200 steps. NumPy 2 computes the
//! torque terms `0.001 u^2` and `3 / (m l^2) u` in float32, because `u` is a float32 and
//! a Python float does not widen it, and its scalar `x**2` is the C library's `pow`, which
//! is not always `x * x`; [`Physics::step`] does the same, so that a step reproduces
//! Gymnasium's `f64` state and reward bit for bit.
//!
//! The system is mirror-symmetric: under [`Mirror`](symrl_core::group::Mirror) `theta` and `w`
//! change sign, so the observation's `sin theta` and `w`, and the torque. The state and
//! observation map exactly; the reward agrees to rounding (`angle_normalize(-theta)` is
//! `-angle_normalize(theta)` only up to the rounding of `theta + pi`: measured at most
//! `1.8e-15`, 2 ulps of the cost).
//!
//! ```
//! use symrl_envs::pendulum::{Pendulum, PendulumState, Torque};
//! use symrl::env::{Env, StatefulEnv};
//! use symrl::prelude::*;
//!
//! let mut env = Pendulum::new();
//! env.set_state(&PendulumState::new([0.5, -0.2]));
//! let mut mirrored = Pendulum::new();
//! mirrored.set_state(&env.state().act(Mirror::Reflect));
//! env.step(Torque::new(1.5));
//! mirrored.step(Torque::new(1.5).act(Mirror::Reflect));
//! assert_eq!(mirrored.state(), env.state().act(Mirror::Reflect));
//! ```

mod dynamics;

pub use dynamics::{angle_normalize, PendulumState, Physics};

use crate::gymnasium::{Outcome, RecordError};
use rand::{Rng, RngCore};
use symrl::Observation;
use symrl_core::env::{Env, EpisodeCounter, EpisodeStats, StatefulEnv, Transition};
use symrl_core::space::{BoxAction, Unmasked};
use symrl_core::GroupAction;

/// The motor's torque, N·m: one float in `[-2, 2]` (larger values are clipped by the
/// environment). The mirror negates it.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
pub struct Torque {
    /// The torque, as the one entry of the action vector.
    #[act(negate)]
    pub torque: [f32; 1],
}

impl Torque {
    /// The torque `u`.
    pub const fn new(u: f32) -> Self {
        Torque { torque: [u] }
    }
}

impl BoxAction for Torque {
    fn dim() -> usize {
        1
    }

    fn low() -> Vec<f32> {
        vec![-2.0]
    }

    fn high() -> Vec<f32> {
        vec![2.0]
    }

    fn to_vec(&self) -> Vec<f32> {
        self.torque.to_vec()
    }

    fn from_slice(values: &[f32]) -> Option<Self> {
        Some(Torque {
            torque: values.try_into().ok()?,
        })
    }
}

symrl_core::continuous_action!(Torque);

/// What the agent sees: `[cos theta, sin theta, theta_dot]` as `f32`; the mirror negates
/// `sin theta` and `theta_dot`.
#[derive(Clone, Copy, Debug, PartialEq, GroupAction, Observation)]
pub struct PendulumObs {
    /// `cos theta`.
    #[input(normalize)]
    pub cos: f32,
    /// `sin theta`.
    #[act(negate)]
    #[input(normalize)]
    pub sin: f32,
    /// The angular velocity.
    #[act(negate)]
    #[input(normalize)]
    pub theta_dot: f32,
}

/// The Pendulum-v1 environment with Gymnasium's 200-step time limit.
#[derive(Clone, Debug)]
pub struct Pendulum {
    physics: Physics,
    state: PendulumState,
    time_limit: u32,
    episode: EpisodeCounter,
}

impl Default for Pendulum {
    fn default() -> Self {
        Self::new()
    }
}

impl Pendulum {
    /// Pendulum-v1: Gymnasium's constants and its time limit of 200 steps.
    pub fn new() -> Self {
        Self::with_time_limit(200)
    }

    /// The same system truncated after `time_limit` steps.
    pub fn with_time_limit(time_limit: u32) -> Self {
        Pendulum {
            physics: Physics::default(),
            state: PendulumState::new([0.0; 2]),
            time_limit,
            episode: EpisodeCounter::default(),
        }
    }

    /// The time limit.
    pub fn time_limit(&self) -> u32 {
        self.time_limit
    }

    fn outcome(&self, transition: Option<(f64, bool, bool)>) -> Outcome {
        let o = self.observe();
        Outcome {
            state: self.state.values().to_vec(),
            obs: vec![o.cos, o.sin, o.theta_dot],
            transition,
        }
    }
}

impl Env for Pendulum {
    type Obs = PendulumObs;
    type Action = Torque;

    /// `theta` uniform in `[-pi, pi)` and `theta_dot` in `[-1, 1)`, as Gymnasium draws
    /// them (from `rng`, not NumPy's generator).
    fn reset(&mut self, rng: &mut dyn RngCore) {
        use std::f64::consts::PI;
        let theta = rng.gen_range(-PI..PI);
        let theta_dot = rng.gen_range(-1.0..1.0);
        self.set_state(&PendulumState::new([theta, theta_dot]));
    }

    fn step(&mut self, action: Torque) -> Transition {
        let (state, reward) = self.physics.step(&self.state, action.torque[0]);
        self.state = state;
        self.episode.record(reward);
        Transition {
            reward,
            terminated: false,
            truncated: self.episode.steps() >= self.time_limit,
        }
    }

    fn observe(&self) -> PendulumObs {
        let [theta, theta_dot] = self.state.values();
        PendulumObs {
            cos: theta.cos() as f32,
            sin: theta.sin() as f32,
            theta_dot: theta_dot as f32,
        }
    }

    fn action_mask(&self) -> Unmasked {
        Unmasked
    }

    /// Never solved (the task has no goal state); progress is the share of the time limit.
    fn stats(&self) -> EpisodeStats {
        let progress = f64::from(self.episode.steps()) / f64::from(self.time_limit);
        self.episode.stats(false, progress)
    }
}

impl StatefulEnv for Pendulum {
    type State = PendulumState;

    fn state(&self) -> PendulumState {
        self.state
    }

    /// Starts a new episode in `state`.
    fn set_state(&mut self, state: &PendulumState) {
        self.state = *state;
        self.episode.restart();
    }
}

impl crate::gymnasium::Replay for Pendulum {
    type Action = Vec<f32>;
    const ENV_ID: &'static str = "Pendulum-v1";

    fn start(&mut self, state: &[f64]) -> Result<Outcome, RecordError> {
        let values: [f64; 2] = state.try_into().map_err(|_| RecordError::StateLength {
            env: "Pendulum",
            expected: 2,
            got: state.len(),
        })?;
        self.set_state(&PendulumState::new(values));
        Ok(self.outcome(None))
    }

    fn take(&mut self, action: &Vec<f32>) -> Result<Outcome, RecordError> {
        let torque = Torque::from_slice(action).ok_or(RecordError::ActionLength {
            env: "Pendulum",
            expected: Torque::dim(),
            got: action.len(),
        })?;
        let t = self.step(torque);
        Ok(self.outcome(Some((t.reward, t.terminated, t.truncated))))
    }
}

/// The state `[theta, theta_dot]` and the torque in `[-2, 2]`, for
/// [`discover`](symrl_core::discover::discover).
impl symrl_core::discover::Dynamics for Pendulum {
    type Error = RecordError;

    fn state_len(&self) -> usize {
        2
    }

    fn action_spec(&self) -> symrl_core::discover::ActionSpec {
        symrl_core::discover::ActionSpec::Continuous {
            low: Torque::low().into_iter().map(f64::from).collect(),
            high: Torque::high().into_iter().map(f64::from).collect(),
        }
    }

    fn set_state(&mut self, state: &[f64]) -> Result<(), RecordError> {
        crate::gymnasium::Replay::start(self, state).map(|_| ())
    }

    fn observe(&mut self) -> Result<Vec<f64>, RecordError> {
        let o = Env::observe(self);
        Ok([o.cos, o.sin, o.theta_dot].map(f64::from).to_vec())
    }

    fn step(
        &mut self,
        action: &symrl_core::discover::Action,
    ) -> Result<symrl_core::discover::Step, RecordError> {
        let torque: Vec<f32> = match action {
            symrl_core::discover::Action::Continuous(v) => v.iter().map(|&x| x as f32).collect(),
            symrl_core::discover::Action::Discrete(_) => Vec::new(),
        };
        Ok(crate::gymnasium::Replay::take(self, &torque)?.into_step())
    }

    fn reset(&mut self, seed: u64) -> Result<Option<Vec<f64>>, RecordError> {
        use rand::SeedableRng;
        Env::reset(self, &mut rand::rngs::StdRng::seed_from_u64(seed));
        Ok(Some(self.state.values().to_vec()))
    }
}
