//! The state of an episode and the scenario it starts from.

use super::bitgrid::BitGrid;
use super::config::CppConfig;
use super::scene::Scene;
use std::sync::Arc;
use symrl_core::grid::{Grid, GridShape, Pos};
use symrl_core::GroupAction;

/// Where an episode starts: the map, the start cell, the battery and the target zone.
///
/// uavSim calls it the *init*. Traces record it, so that an episode can be replayed
/// without uavSim's random number generator.
#[derive(Clone, Debug, PartialEq, GroupAction)]
pub struct Scenario {
    /// The map.
    #[rotate(nested)]
    pub scene: Arc<Scene>,
    /// The start cell (a landing cell of the map).
    #[rotate(point(in = target))]
    pub position: Pos,
    /// The starting battery.
    pub budget: u32,
    /// The cells to be seen, in the scene's frame (never on obstacles).
    #[rotate(grid)]
    pub target: BitGrid,
}

/// The state of an episode: everything the dynamics read and write.
///
/// The group acts on it through the derive: the scene, the target layers, the position
/// history and the positions move with the grid; battery, flags and counters are
/// invariant.
#[derive(Clone, Debug, PartialEq, GroupAction)]
pub struct CppState {
    pub(crate) config: Arc<CppConfig>,
    /// `decay^k` for the ages `k` of the position history, by repeated multiplication.
    pub(crate) history_powers: Arc<[f32]>,
    #[rotate(nested)]
    pub(crate) scene: Arc<Scene>,
    /// The target zone at the start of the episode.
    #[rotate(grid)]
    pub(crate) target: BitGrid,
    /// Target cells not seen yet.
    #[rotate(grid)]
    pub(crate) remaining: BitGrid,
    /// For every cell, the step counter at the last visit (`u32::MAX`: never visited).
    #[rotate(grid)]
    pub(crate) last_visit: Grid<u32>,
    /// The distinct cells visited, in order of first visit.
    #[rotate(point(in = remaining))]
    pub(crate) visited: Vec<Pos>,
    #[rotate(point(in = remaining))]
    pub(crate) position: Pos,
    pub(crate) budget: u32,
    pub(crate) landed: bool,
    pub(crate) crashed: bool,
    pub(crate) terminated: bool,
    pub(crate) truncated: bool,
    pub(crate) steps: u32,
    pub(crate) remaining_count: u32,
    pub(crate) target_count: u32,
    pub(crate) boundary_counter: u32,
    pub(crate) charging_steps: u32,
    pub(crate) episodic_reward: f64,
}

/// `decay^k` for `k = 0..=steps`, multiplied out in float64 as uavSim decays its history.
fn decay_powers(decay: f64, steps: u32) -> Arc<[f32]> {
    let mut value = 1.0f64;
    (0..=steps)
        .map(|_| {
            let v = value as f32;
            value *= decay;
            v
        })
        .collect()
}

/// A never-visited cell in [`CppState::last_visit`].
pub(crate) const NEVER: u32 = u32::MAX;

impl CppState {
    /// The state at the start of `scenario`: landed on the start cell, nothing covered.
    ///
    /// # Panics
    /// When the target's shape differs from the scene's frame or the start cell lies
    /// outside it.
    pub fn new(config: Arc<CppConfig>, scenario: &Scenario) -> Self {
        let frame = scenario.scene.frame();
        let history_powers = decay_powers(config.position_history_decay, config.timeout_steps);
        let mut state = CppState {
            config,
            history_powers,
            scene: scenario.scene.clone(),
            target: BitGrid::new(frame),
            remaining: BitGrid::new(frame),
            last_visit: Grid::filled(frame, 1, NEVER),
            visited: Vec::with_capacity(frame.cells()),
            position: scenario.position,
            budget: 0,
            landed: true,
            crashed: false,
            terminated: false,
            truncated: false,
            steps: 0,
            remaining_count: 0,
            target_count: 0,
            boundary_counter: 0,
            charging_steps: 0,
            episodic_reward: 0.0,
        };
        state.reset(scenario);
        state
    }

    /// Restarts from `scenario`, reusing the buffers when the frame keeps its shape.
    ///
    /// # Panics
    /// As [`new`](Self::new).
    pub fn reset(&mut self, scenario: &Scenario) {
        let frame: GridShape = scenario.scene.frame();
        assert_eq!(
            scenario.target.shape(),
            frame,
            "the target does not match the scene's frame"
        );
        assert!(
            frame.contains(scenario.position),
            "the start cell lies outside the frame"
        );
        if self.target.shape() != frame {
            self.target = BitGrid::new(frame);
            self.remaining = BitGrid::new(frame);
            self.last_visit = Grid::filled(frame, 1, NEVER);
        }
        self.scene = scenario.scene.clone();
        self.target.copy_from(&scenario.target);
        self.remaining.copy_from(&scenario.target);
        for p in self.visited.drain(..) {
            *self
                .last_visit
                .get_mut(p, 0)
                .expect("visited cells are in the frame") = NEVER;
        }
        self.position = scenario.position;
        self.steps = 0;
        self.visit();
        self.budget = scenario.budget;
        self.landed = true;
        self.crashed = false;
        self.terminated = false;
        self.truncated = false;
        self.remaining_count = self.remaining.count_ones() as u32;
        self.target_count = self.remaining_count;
        self.boundary_counter = 0;
        self.charging_steps = 0;
        self.episodic_reward = 0.0;
    }

    /// Records a visit of the current position at the current step.
    #[inline]
    pub(crate) fn visit(&mut self) {
        let slot = self
            .last_visit
            .get_mut(self.position, 0)
            .expect("the drone stays in the frame");
        if *slot == NEVER {
            self.visited.push(self.position);
        }
        *slot = self.steps;
    }

    /// The configuration.
    pub fn config(&self) -> &CppConfig {
        &self.config
    }

    /// The map.
    pub fn scene(&self) -> &Arc<Scene> {
        &self.scene
    }

    /// The drone's cell.
    pub fn position(&self) -> Pos {
        self.position
    }

    /// The battery.
    pub fn budget(&self) -> u32 {
        self.budget
    }

    /// Whether the drone is on the ground.
    pub fn landed(&self) -> bool {
        self.landed
    }

    /// Whether the drone has crashed (every later step does nothing).
    pub fn crashed(&self) -> bool {
        self.crashed
    }

    /// Whether the episode has terminated: crashed, or landed with every target seen.
    pub fn terminated(&self) -> bool {
        self.terminated
    }

    /// Whether the step counter has reached the timeout.
    pub fn truncated(&self) -> bool {
        self.truncated
    }

    /// Whether the task is solved: landed with every target cell seen.
    pub fn task_solved(&self) -> bool {
        self.landed && self.remaining_count == 0
    }

    /// Steps taken (steps after a crash do not count).
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// The target zone at the start.
    pub fn target(&self) -> &BitGrid {
        &self.target
    }

    /// Target cells not seen yet.
    pub fn remaining(&self) -> &BitGrid {
        &self.remaining
    }

    /// Number of target cells not seen yet.
    pub fn remaining_count(&self) -> u32 {
        self.remaining_count
    }

    /// Number of target cells at the start.
    pub fn target_count(&self) -> u32 {
        self.target_count
    }

    /// The share of the target seen: `1 - remaining / target` (1 for an empty target).
    pub fn collection_ratio(&self) -> f64 {
        if self.target_count == 0 {
            1.0
        } else {
            1.0 - self.remaining_count as f64 / self.target_count as f64
        }
    }

    /// Number of infeasible actions taken (uavSim's `boundary_counter`).
    pub fn boundary_counter(&self) -> u32 {
        self.boundary_counter
    }

    /// Number of successful charge steps.
    pub fn charging_steps(&self) -> u32 {
        self.charging_steps
    }

    /// Sum of the rewards so far.
    pub fn episodic_reward(&self) -> f64 {
        self.episodic_reward
    }

    /// The position history of a cell last visited `age` steps ago: `decay^age`.
    pub(crate) fn history_value(&self, age: u32) -> f32 {
        match self.history_powers.get(age as usize) {
            Some(&v) => v,
            None => self.config.position_history_decay.powi(age as i32) as f32,
        }
    }

    /// The steps since the last visit of each visited cell, with the cell.
    pub fn visits(&self) -> impl Iterator<Item = (Pos, u32)> + '_ {
        self.visited.iter().map(|&p| {
            let last = *self
                .last_visit
                .get(p, 0)
                .expect("visited cells are in the frame");
            (p, self.steps - last)
        })
    }
}
