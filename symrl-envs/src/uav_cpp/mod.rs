//! Power-constrained UAV coverage path planning with recharge, exact to uavSim.
//!
//! A drone starts landed in a landing zone with a random battery and must see every cell
//! of a random target zone with its 5x5 camera (shadowed by obstacles), recharging in
//! landing zones, and land again. The rules (reset, mask, step order, rewards, occlusion)
//! are those of uavSim's `CPPGym`; [`replay`] checks them against recorded traces.
//!
//! - [`MapLayers`]: a map loaded from PNG or text and validated; [`generator`] draws new ones.
//! - [`MapSet`]: maps padded to a common frame, as [`Scene`]s with precomputed static data.
//! - [`CppEnv`]: the environment ([`symrl_core::env::Env`]); [`CppState`] and [`Scenario`].
//! - [`CppObservation`], [`CppAction`]: the symmetric observation and action types.
//! - [`heuristic`]: the greedy planner that defines the RD metric.
//! - `render` (feature `render`): pictures of states and episodes (PNG, SVG) and
//!   animations (GIF).

mod action;
pub mod bitgrid;
mod config;
mod dynamics;
mod env;
pub mod generator;
pub mod heuristic;
pub mod layers;
pub mod map;
mod observation;
#[cfg(feature = "render")]
pub mod render;
pub mod replay;
mod scene;
mod state;
pub mod targets;

pub use action::CppAction;
pub use bitgrid::BitGrid;
pub use config::{ConfigError, CppConfig, Occlusion, RewardConfig, TargetConfig};
pub use dynamics::StepOutcome;
pub use env::{random_allowed, CppEnv, MapSet};
pub use heuristic::{GreedyHeuristic, HeuristicEpisode};
pub use map::{MapError, MapErrorKind, MapLayers, MapRules};
pub use observation::{channel, CppObservation};
pub use scene::{FrameError, Scene, SceneLayers};
pub use state::{CppState, Scenario};
