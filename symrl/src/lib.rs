//! # symrl: reinforcement learning that exploits symmetry
//!
//! A finite group `G` acts on observations (`L_g`) and actions (`K_g`). symrl turns any
//! policy and value network into an equivariant ensemble over `G`, adds equivariance
//! regularizers, and trains with PPO. The symmetry of a new environment is declared with
//! `#[derive(GroupAction)]` on its observation and action types:
//!
//! ```
//! use symrl::prelude::*;
//!
//! #[derive(Clone, Debug, PartialEq, GroupAction)]
//! struct Obs {
//!     #[rotate(grid)]
//!     map: Grid<f32>,
//!     #[rotate(point(in = map))]
//!     agent: Pos,
//!     battery: f32, // invariant: left untouched
//! }
//!
//! #[derive(Clone, Copy, Debug, PartialEq, Eq, GroupAction, DiscreteAction)]
//! #[permute(actions)]
//! enum Move {
//!     #[dir(east)]
//!     East,
//!     #[dir(south)]
//!     South,
//!     #[dir(west)]
//!     West,
//!     #[dir(north)]
//!     North,
//!     Stay,
//! }
//!
//! let obs = Obs {
//!     map: Grid::filled(GridShape::new(3, 5), 2, 0.0),
//!     agent: Pos::new(4, 0),
//!     battery: 0.5,
//! };
//! let turned = obs.act(C4::new(1)); // a quarter turn counter-clockwise
//! assert_eq!(turned.map.shape(), GridShape::new(5, 3));
//! assert_eq!(turned.agent, Pos::new(0, 0));
//! assert_eq!(Move::East.act(C4::new(1)), Move::North);
//! assert_eq!(Permutation::of_actions::<D4, Move>(D4::FLIP_X).images(), &[2, 1, 0, 3, 4]);
//! // The laws hold for every element of every grid group:
//! symrl::laws::check_action::<D4, _>(&obs).unwrap();
//! symrl::laws::check_discrete_action::<D4, Move>().unwrap();
//! ```

#![forbid(unsafe_code)]

// Lets the derive macros, which name `::symrl`, be used inside this crate too.
extern crate self as symrl;

/// The README's examples, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../README.md")]
pub struct ReadmeDoctests;

/// The examples of `docs/framework.md`, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../docs/framework.md")]
pub struct FrameworkDoctests;

/// The examples of `docs/continuous.md`, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../../docs/continuous.md")]
pub struct ContinuousDoctests;

pub mod ensemble;
pub mod io;
pub mod logging;
pub mod model;
pub mod nn;
pub mod optim;
pub mod ppo;
pub mod regularize;
pub mod tensor;
mod visit;
pub mod workers;

// The tensor-free core, at the paths it always had here.
#[cfg(feature = "testing")]
pub use symrl_core::testing;
pub use symrl_core::{action, discover, env, fields, grid, group, laws, space, tables};
pub use symrl_core::{continuous_action, group_slot};

pub use action::{GroupAction, Permutation, SignedPermutation};
/// dfdx, the tensor and autodiff library symrl builds on, at the version symrl uses.
pub use dfdx;
pub use space::{ActionMask, ActionSpace, BoxAction, DiscreteAction};
pub use symrl_derive::{DiscreteAction, GroupAction, Observation};

/// The traits, groups and spatial types most programs need.
pub mod prelude {
    pub use crate::action::{GroupAction, Permutation, SignedPermutation};
    pub use crate::grid::{
        Dir, Directional, Framed, Grid, GridLike, GridPoint, GridShape, GridVector, Pos, Vec2,
    };
    pub use crate::group::{
        FlipDiagonal, FlipX, FlipY, GridSymmetry, Group, Klein4, Mirror, Permuting, Reflection,
        Sym, Trivial, C2, C4, D4,
    };
    pub use crate::model::{Network, Observation};
    pub use crate::space::{ActionMask, ActionSpace, BoxAction, DiscreteAction};
    pub use symrl_derive::{DiscreteAction, GroupAction, Observation};
}
