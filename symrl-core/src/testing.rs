//! Proptest strategies for symrl's types and groups, and a proptest configuration that
//! works in any crate (feature `testing`; `symrl`'s feature `testing` turns it on and
//! re-exports it as `symrl::testing`).
//!
//! Enable it for your tests only:
//!
//! ```toml
//! [dev-dependencies]
//! symrl-core = { version = "0.1", features = ["testing"] }
//! ```
//!
//! ```
//! use proptest::prelude::*;
//! use symrl_core::prelude::*;
//! use symrl_core::testing;
//!
//! proptest! {
//!     #![proptest_config(testing::config("my_grid_laws", 16))]
//!     // In a test file, mark it `#[test]`; here the doc test calls it.
//!     fn grids_obey_the_action_laws(grid in testing::grid()) {
//!         symrl_core::laws::check_action::<D4, _>(&grid).map_err(|e| TestCaseError::fail(e.to_string()))?;
//!     }
//! }
//! grids_obey_the_action_laws();
//! ```
//!
//! proptest records failing cases next to the crate's `lib.rs` by default and warns
//! "failed to find lib.rs" in packages without one (a workspace root holding only tests
//! and examples, say). [`config`] records them in `tests/proptest-regressions/NAME.txt`
//! instead, which works everywhere.

// The example above shows a proptest test as a user writes it.
#![allow(clippy::test_attr_in_doctest)]

use crate::grid::{Dir, Grid, GridShape, Pos, Vec2};
use crate::group::Group;
use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;

/// A configuration with `cases` cases that records failing cases in
/// `tests/proptest-regressions/<name>.txt`, relative to the package being tested.
pub fn config(name: &str, cases: u32) -> ProptestConfig {
    let path: &'static str =
        Box::leak(format!("tests/proptest-regressions/{name}.txt").into_boxed_str());
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(path))),
        ..ProptestConfig::default()
    }
}

/// Any element of `G`.
pub fn element<G: Group>() -> impl Strategy<Value = G> {
    proptest::sample::select(G::elements().to_vec())
}

/// Grid shapes from 1x1 to 7x9, square and not.
pub fn shape() -> impl Strategy<Value = GridShape> {
    (1usize..8, 1usize..10).prop_map(|(r, c)| GridShape::new(r, c))
}

/// A grid of arbitrary integers with 1 to 3 channels, so that any misplaced cell shows.
pub fn grid() -> impl Strategy<Value = Grid<i32>> {
    (shape(), 1usize..4).prop_flat_map(|(shape, channels)| {
        proptest::collection::vec(any::<i32>(), shape.cells() * channels)
            .prop_map(move |data| Grid::from_vec(shape, channels, data).expect("sized to fit"))
    })
}

/// A position inside `shape`.
pub fn pos_in(shape: GridShape) -> impl Strategy<Value = Pos> {
    (0..shape.cols as i32, 0..shape.rows as i32).prop_map(|(x, y)| Pos::new(x, y))
}

/// A grid with a position inside it.
pub fn grid_and_pos() -> impl Strategy<Value = (Grid<i32>, Pos)> {
    grid().prop_flat_map(|g| {
        let shape = g.shape();
        (Just(g), pos_in(shape))
    })
}

/// Any of the eight compass directions.
pub fn dir() -> impl Strategy<Value = Dir> {
    proptest::sample::select(Dir::ALL.to_vec())
}

/// A small integer offset.
pub fn vec2() -> impl Strategy<Value = Vec2> {
    (-20i32..20, -20i32..20).prop_map(|(dx, dy)| Vec2::new(dx, dy))
}

/// `n` finite floats in `[-range, range]`.
pub fn floats(n: usize, range: f32) -> impl Strategy<Value = Vec<f32>> {
    proptest::collection::vec(-range..=range, n)
}
