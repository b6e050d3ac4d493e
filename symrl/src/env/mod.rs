//! The environment interface the trainer drives.
//!
//! An environment has an action type ([`ActionSpace`]: discrete and maskable, or a bounded
//! vector of floats) and an observation type that a network can read ([`Observation`]:
//! feature vectors, maps, or both). Both types declare their
//! symmetry by implementing [`GroupAction`](crate::GroupAction), usually through the derive
//! macro; [`check_symmetry`] checks that the dynamics commute with them.

mod symmetry;

pub use symmetry::{check_symmetry, check_symmetry_by, check_symmetry_with, CheckableEnv};

use crate::model::Observation;
use crate::space::ActionSpace;
use rand::RngCore;

/// What one step of an environment returns.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transition {
    /// The reward of the step.
    pub reward: f64,
    /// The episode reached a terminal state (no bootstrapping past it).
    pub terminated: bool,
    /// The episode was cut off (time limit); bootstrap from the next state's value.
    pub truncated: bool,
}

impl Transition {
    /// Whether the episode is over, by termination or truncation.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// Summary of a finished (or running) episode, for logs and metrics.
#[derive(Clone, Copy, Debug, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EpisodeStats {
    /// Steps taken so far.
    pub steps: u32,
    /// Sum of rewards so far.
    pub total_reward: f64,
    /// Whether the task was solved.
    pub solved: bool,
    /// Share of the task done, in `[0, 1]` (for coverage tasks: the coverage ratio).
    pub progress: f64,
}

/// The running count of an episode: its steps and the sum of its rewards, which an
/// environment's [`Env::stats`] reports with what it alone knows (solved, progress).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EpisodeCounter {
    steps: u32,
    total_reward: f64,
}

impl EpisodeCounter {
    /// Counts one step and its reward.
    pub fn record(&mut self, reward: f64) {
        self.steps += 1;
        self.total_reward += reward;
    }

    /// Starts a new episode.
    pub fn restart(&mut self) {
        *self = EpisodeCounter::default();
    }

    /// Steps so far.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The sum of the rewards so far.
    pub fn total_reward(&self) -> f64 {
        self.total_reward
    }

    /// The episode's statistics, with whether it was `solved` and its `progress`.
    pub fn stats(&self, solved: bool, progress: f64) -> EpisodeStats {
        EpisodeStats {
            steps: self.steps,
            total_reward: self.total_reward,
            solved,
            progress,
        }
    }
}

/// A reinforcement-learning environment with discrete, maskable actions or continuous ones.
pub trait Env: Send {
    /// The observation type.
    type Obs: Observation;
    /// The action type: a [`DiscreteAction`](crate::DiscreteAction), or a
    /// [`BoxAction`](crate::space::BoxAction) made an action space by
    /// [`continuous_action!`](crate::continuous_action).
    type Action: ActionSpace;

    /// Starts a new episode, drawing the scenario from `rng`.
    fn reset(&mut self, rng: &mut dyn RngCore);

    /// Applies one action.
    fn step(&mut self, action: Self::Action) -> Transition;

    /// The current observation.
    fn observe(&self) -> Self::Obs;

    /// Writes the current observation into `obs`, reusing its buffers (the fast path of
    /// rollouts).
    fn observe_into(&self, obs: &mut Self::Obs) {
        *obs = self.observe();
    }

    /// The actions allowed in the current state: an
    /// [`ActionMask`](crate::ActionMask) for discrete actions,
    /// [`Unmasked`](crate::space::Unmasked) for continuous ones.
    fn action_mask(&self) -> <Self::Action as ActionSpace>::Mask;

    /// Statistics of the current episode.
    fn stats(&self) -> EpisodeStats;
}

/// An environment whose whole state can be read and set: what a symmetry check, a replay
/// or an exact resume needs.
pub trait StatefulEnv: Env {
    /// Everything the dynamics depend on.
    type State: Clone;

    /// The current state.
    fn state(&self) -> Self::State;

    /// Continues from `state` (the episode's counters start over).
    fn set_state(&mut self, state: &Self::State);
}
