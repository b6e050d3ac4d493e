//! Every parameter of the environment, with uavSim's baseline values as defaults.

use serde::{Deserialize, Serialize};

/// The longest supported side of a map, in cells.
pub const MAX_MAP_SIDE: usize = 256;

/// How the camera's view is shadowed by obstacles.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Occlusion {
    /// uavSim's occlusion, bit for bit: a cell is visible when a 4-connected Bresenham walk
    /// from the camera towards some map border cell reaches it before any obstacle. The
    /// walk breaks ties toward one axis, so this model is only nearly rotation-symmetric.
    #[default]
    Reference,
    /// The union of the reference visibility over the eight rotations and reflections of
    /// the map, mapped back: symmetric under the whole group `D4` by construction.
    Symmetric,
}

/// Rewards of one step, applied in uavSim's order (see [`CppConfig`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Subtracted on every step.
    pub movement_penalty: f64,
    /// Subtracted when the action was infeasible (uavSim's `boundary_penalty`).
    pub boundary_penalty: f64,
    /// Subtracted when the drone crashes (uavSim's `empty_battery_penalty`).
    pub crash_penalty: f64,
    /// Added per target cell seen for the first time.
    pub cell_reward: f64,
    /// Added on every step that ends landed with no target left.
    pub completion_reward: f64,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            movement_penalty: 0.02,
            boundary_penalty: 0.0,
            crash_penalty: 5.0,
            cell_reward: 0.01,
            completion_reward: 0.0,
        }
    }
}

/// The random target zones drawn at every reset.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetConfig {
    /// Accepted share of the map's area covered by the shapes, before obstacle cells are
    /// removed: `[min, max]`.
    pub coverage_range: (f64, f64),
    /// Number of shapes, `[min, max]` inclusive.
    pub shape_range: (u32, u32),
}

impl Default for TargetConfig {
    fn default() -> Self {
        TargetConfig {
            coverage_range: (0.2, 0.5),
            shape_range: (3, 8),
        }
    }
}

/// The parameters of the UAV coverage path planning environment.
///
/// The defaults are the `gym` block of uavSim's `config/baseline.json`: budget drawn from
/// `[50, 100]`, timeout 1500 steps, charge +2 per step, a 5x5 camera (half length 2),
/// maps padded to 50x50, rewards `-0.02` per step, `+0.01` per new cell, `-5` for a crash.
///
/// One step's reward, in float64 and in this order: `r = -movement_penalty`;
/// `r -= boundary_penalty` if the action was infeasible; `r -= crash_penalty` if crashed;
/// `r += new_cells * cell_reward`; `r += completion_reward` if landed with no target left.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CppConfig {
    /// Battery at the start of an episode: `round(uniform(min, max))`. The maximum is also
    /// the battery's capacity and the scale of the battery observation.
    pub budget_range: (u32, u32),
    /// Episodes are truncated after this many steps.
    pub timeout_steps: u32,
    /// Net battery gained by one charge step (the step's own cost already deducted).
    pub charge_amount: u32,
    /// The camera sees the `(2h+1) x (2h+1)` cells around the drone, minus shadows
    /// (at most 3, a 7x7 footprint).
    pub camera_half_length: u32,
    /// Rewards.
    pub rewards: RewardConfig,
    /// Target zone generator.
    pub targets: TargetConfig,
    /// Every map is padded to a square of at least this side (uavSim's `min_size`); the
    /// side is also at least the largest map's.
    pub min_size: usize,
    /// The shadowing model of the camera.
    pub occlusion: Occlusion,
    /// Decay per step of the position-history observation channel.
    pub position_history_decay: f64,
}

impl Default for CppConfig {
    fn default() -> Self {
        CppConfig {
            budget_range: (50, 100),
            timeout_steps: 1500,
            charge_amount: 2,
            camera_half_length: 2,
            rewards: RewardConfig::default(),
            targets: TargetConfig::default(),
            min_size: 50,
            occlusion: Occlusion::Reference,
            position_history_decay: 0.99,
        }
    }
}

/// Why a [`CppConfig`] cannot be used: the offending field and value.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("invalid UAV CPP config: {0}")]
pub struct ConfigError(pub String);

impl CppConfig {
    /// The largest supported camera half length (a 7x7 footprint fits one 64-bit mask).
    pub const MAX_CAMERA_HALF_LENGTH: u32 = 3;

    /// The longest supported episode (the position history precomputes one value per step).
    pub const MAX_TIMEOUT_STEPS: u32 = 1_000_000;

    /// The largest battery capacity and charge per step: a charge adds `charge_amount + 1`
    /// up to the capacity plus one, which must stay within 32 bits (and the heuristic's
    /// signed distances within 31).
    pub const MAX_BUDGET: u32 = 1_000_000_000;

    /// The most target shapes per draw: every reset draws up to 101 sets of them until one
    /// covers the asked share of the map, and a few dozen shapes cover any map already.
    pub const MAX_SHAPES: u32 = 64;

    /// The battery capacity, `budget_range.1`.
    pub fn max_budget(&self) -> u32 {
        self.budget_range.1
    }

    /// Checks that the values make sense together.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let fail = |m: String| Err(ConfigError(m));
        let (lo, hi) = self.budget_range;
        if lo > hi || hi == 0 {
            return fail(format!("budget_range [{lo}, {hi}] is empty or zero"));
        }
        for (field, value) in [
            (format!("budget_range [{lo}, {hi}]: the capacity {hi}"), hi),
            (
                format!("charge_amount {}", self.charge_amount),
                self.charge_amount,
            ),
        ] {
            if value > Self::MAX_BUDGET {
                return fail(format!(
                    "{field} exceeds {}, the largest battery supported",
                    Self::MAX_BUDGET
                ));
            }
        }
        if self.camera_half_length > Self::MAX_CAMERA_HALF_LENGTH {
            return fail(format!(
                "camera_half_length {} exceeds {}",
                self.camera_half_length,
                Self::MAX_CAMERA_HALF_LENGTH
            ));
        }
        let (c0, c1) = self.targets.coverage_range;
        if !(0.0..=1.0).contains(&c0) || !(0.0..=1.0).contains(&c1) || c0 > c1 {
            return fail(format!(
                "coverage_range [{c0}, {c1}] is not a sub-range of [0, 1]"
            ));
        }
        let (s0, s1) = self.targets.shape_range;
        if s0 > s1 || s1 == 0 {
            return fail(format!("shape_range [{s0}, {s1}] is empty"));
        }
        if s1 > Self::MAX_SHAPES {
            return fail(format!(
                "shape_range [{s0}, {s1}] allows more than {} shapes (every reset draws up \
                 to 101 sets of them, and a few dozen cover any map)",
                Self::MAX_SHAPES
            ));
        }
        let r = &self.rewards;
        for (field, value) in [
            ("movement_penalty", r.movement_penalty),
            ("boundary_penalty", r.boundary_penalty),
            ("crash_penalty", r.crash_penalty),
            ("cell_reward", r.cell_reward),
            ("completion_reward", r.completion_reward),
        ] {
            if !value.is_finite() {
                return fail(format!("rewards.{field} {value} is not a finite number"));
            }
        }
        if !(0.0..=1.0).contains(&self.position_history_decay) {
            return fail(format!(
                "position_history_decay {} is not in [0, 1]",
                self.position_history_decay
            ));
        }
        if !(1..=Self::MAX_TIMEOUT_STEPS).contains(&self.timeout_steps) {
            return fail(format!(
                "timeout_steps {} is not in 1..={}",
                self.timeout_steps,
                Self::MAX_TIMEOUT_STEPS
            ));
        }
        if self.min_size > MAX_MAP_SIDE {
            return fail(format!(
                "min_size {} exceeds the largest map side, {}",
                self.min_size, MAX_MAP_SIDE
            ));
        }
        Ok(())
    }
}
