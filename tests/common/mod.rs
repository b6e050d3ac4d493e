//! Proptest strategies for the grid types, shared by the integration tests.
#![allow(dead_code)] // each test binary uses a different subset

use proptest::prelude::*;
use proptest::test_runner::FileFailurePersistence;
use symrl::prelude::*;

/// A proptest configuration with `cases` cases that records failing cases in
/// `tests/proptest-regressions/<test>.txt` (the workspace's root package has no `lib.rs`
/// for proptest's default location).
pub fn config(test: &'static str, cases: u32) -> ProptestConfig {
    let path: &'static str =
        Box::leak(format!("tests/proptest-regressions/{test}.txt").into_boxed_str());
    ProptestConfig {
        cases,
        failure_persistence: Some(Box::new(FileFailurePersistence::Direct(path))),
        ..ProptestConfig::default()
    }
}

/// Shapes from 1x1 to 7x9, square and not.
pub fn shape() -> impl Strategy<Value = GridShape> {
    (1usize..8, 1usize..10).prop_map(|(r, c)| GridShape::new(r, c))
}

/// A grid of distinct-ish integers, so that any misplaced cell shows.
pub fn grid() -> impl Strategy<Value = Grid<i32>> {
    (shape(), 1usize..4).prop_flat_map(|(shape, channels)| {
        proptest::collection::vec(any::<i32>(), shape.cells() * channels)
            .prop_map(move |data| Grid::from_vec(shape, channels, data).unwrap())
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

/// Runs `$body` with the type alias `$g` bound to every grid symmetry group in turn.
#[macro_export]
macro_rules! for_each_group {
    ($g:ident => $body:block) => {
        for_each_group!(@each $g $body; Trivial C2 C4 FlipX FlipY FlipDiagonal Klein4 D4)
    };
    (@each $g:ident $body:block; $($group:ident)*) => {{
        $({
            type $g = symrl::group::$group;
            $body
        })*
    }};
}
