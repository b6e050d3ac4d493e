//! # symrl-core: the symmetry of an environment, without tensors
//!
//! Everything symrl knows about symmetry that needs no neural network: finite groups
//! (the grid's, the mirror, `S_n`, and groups built at run time from tables), their
//! actions on values (`#[derive(GroupAction)]`), grid types, action spaces
//! (`#[derive(DiscreteAction)]`, [`BoxAction`]), symmetries given as tables, the group and
//! action laws, the environment traits, [`env::check_symmetry`], and the search for an
//! environment's symmetries from its dynamics ([`discover`]). A crate that only
//! declares and checks the symmetry of its types depends on this one; `symrl` re-exports
//! all of it and adds the ensembles, the regularizers and PPO.
//!
//! ```
//! use symrl_core::prelude::*;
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
//! symrl_core::laws::check_action::<D4, _>(&obs).unwrap();
//! symrl_core::laws::check_discrete_action::<D4, Move>().unwrap();
//! ```

#![forbid(unsafe_code)]

// Lets the derive macros, which name `::symrl_core`, be used inside this crate too.
extern crate self as symrl_core;

pub mod action;
pub mod discover;
pub mod env;
pub mod fields;
pub mod grid;
pub mod group;
pub mod laws;
pub mod space;
pub mod tables;
#[cfg(feature = "testing")]
pub mod testing;

pub use action::{GroupAction, Permutation, SignedPermutation};
pub use space::{ActionMask, ActionSpace, BoxAction, DiscreteAction};
pub use symrl_derive::{DiscreteAction, GroupAction};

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
    pub use crate::space::{ActionMask, ActionSpace, BoxAction, DiscreteAction};
    pub use symrl_derive::{DiscreteAction, GroupAction};
}
