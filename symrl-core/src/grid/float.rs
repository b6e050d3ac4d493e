//! Float 2-vectors under the grid groups: `[f32; 2]` and `[f64; 2]` as `#[rotate(vector)]`
//! (a force, a velocity, a position relative to the centre of a square) and as
//! `#[rotate(point)]` (a position in a grid's cell coordinates) fields.
//!
//! They follow the convention of the integer types exactly: the image of `[x, y]` is the
//! image of [`Vec2`](super::Vec2) `(x, y)` under [`D4::apply_vector`] (`x` east, `y`
//! south; a quarter turn takes east to north), read off it rather than written again, so
//! the float and integer vectors cannot disagree. A quarter turn or a mirror moves the
//! components with signs and never mixes them, so the images are exact (no rounding).
//!
//! A struct holding one `#[rotate(vector)]` float 2-vector is a 2-D continuous action
//! whose signed permutation comes from the derive:
//!
//! ```
//! use symrl_core::action::SignedPermutation;
//! use symrl_core::space::BoxAction;
//! use symrl_core::prelude::*;
//!
//! #[derive(Clone, Copy, Debug, PartialEq, GroupAction)]
//! struct Force {
//!     #[rotate(vector)]
//!     force: [f32; 2],
//! }
//!
//! impl BoxAction for Force {
//!     fn dim() -> usize {
//!         2
//!     }
//!     fn low() -> Vec<f32> { vec![-1.0; 2] }
//!     fn high() -> Vec<f32> { vec![1.0; 2] }
//!     fn to_vec(&self) -> Vec<f32> { self.force.to_vec() }
//!     fn from_slice(v: &[f32]) -> Option<Self> { Some(Force { force: v.try_into().ok()? }) }
//! }
//! symrl_core::continuous_action!(Force);
//!
//! // A quarter turn counter-clockwise (as displayed): east becomes north (`-y`).
//! assert_eq!(Force { force: [1.0, 0.0] }.act(C4::new(1)).force, [0.0, -1.0]);
//! let rho = SignedPermutation::of_actions::<D4, Force>(D4::rotation(1)).unwrap();
//! assert_eq!(rho.apply(&[0.5, 0.25]), vec![0.25, -0.5]);
//! ```
//!
//! An unannotated float array is invariant, as every unannotated field: mark the ones that
//! turn.

use super::{GridPoint, GridShape, GridVector};
use crate::group::D4;
use std::ops::Neg;

/// `[x, y]` turned by the linear part of `g`: each unit vector's image, `+-e_j`, is read
/// off [`D4::apply_vector`].
fn turn<T: Copy + Neg<Output = T>>(v: [T; 2], g: D4) -> [T; 2] {
    let mut out = v;
    for (i, (ux, uy)) in [(1, 0), (0, 1)].into_iter().enumerate() {
        let (dx, dy) = g.apply_vector(ux, uy);
        let (j, sign) = if dx != 0 { (0, dx) } else { (1, dy) };
        out[j] = if sign < 0 { -v[i] } else { v[i] };
    }
    out
}

macro_rules! float_vector {
    ($($t:ty),*) => {$(
        /// A vector `[x, y]` (east, south), turned as [`Vec2`](super::Vec2) is.
        impl GridVector for [$t; 2] {
            fn act_vector(&self, g: D4) -> Self {
                turn(*self, g)
            }
        }

        /// A point `[x, y]` in the cell coordinates of a grid (cell `(i, j)` has its centre
        /// at `[i, j]`), moved with the cells as [`Pos`](super::Pos) is.
        impl GridPoint for [$t; 2] {
            fn act_in(&self, g: D4, frame: GridShape) -> Self {
                // Doubled coordinates centred on the grid, where the group acts linearly.
                let centred = |x: $t, extent: usize| 2.0 * x - (extent as $t - 1.0);
                let uncentred = |u: $t, extent: usize| (u + (extent as $t - 1.0)) / 2.0;
                let [u, v] = turn([centred(self[0], frame.cols), centred(self[1], frame.rows)], g);
                let out = frame.act(g);
                [uncentred(u, out.cols), uncentred(v, out.rows)]
            }
        }
    )*};
}

float_vector!(f32, f64);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Dir, Pos, Vec2};
    use crate::group::Group;
    use proptest::prelude::*;

    proptest! {
        /// The float and integer vectors turn alike under every element of `D4`.
        #[test]
        fn float_vectors_turn_as_integer_vectors(dx in -50i32..50, dy in -50i32..50) {
            for &g in D4::elements() {
                let Vec2 { dx: ex, dy: ey } = Vec2::new(dx, dy).act_vector(g);
                prop_assert_eq!([dx as f32, dy as f32].act_vector(g), [ex as f32, ey as f32]);
                prop_assert_eq!([dx as f64, dy as f64].act_vector(g), [ex as f64, ey as f64]);
            }
        }

        /// Float points move with the cells as positions do, in every grid shape.
        #[test]
        fn float_points_move_as_positions(
            rows in 1usize..9, cols in 1usize..9, x in -3i32..12, y in -3i32..12,
        ) {
            let frame = GridShape::new(rows, cols);
            for &g in D4::elements() {
                let moved = Pos::new(x, y).act_in(g, frame);
                let expected = [moved.x as f64, moved.y as f64];
                prop_assert_eq!([x as f64, y as f64].act_in(g, frame), expected);
                prop_assert_eq!([x as f32, y as f32].act_in(g, frame), expected.map(|c| c as f32));
            }
        }
    }

    #[test]
    fn a_quarter_turn_takes_each_compass_offset_as_dir_does() {
        for d in Dir::ALL {
            let Vec2 { dx, dy } = d.offset();
            let image = d.act_vector(D4::rotation(1)).offset();
            assert_eq!(
                [dx as f32, dy as f32].act_vector(D4::rotation(1)),
                [image.dx as f32, image.dy as f32],
                "{d:?}"
            );
        }
        assert_eq!([1.0f32, 0.0].act_vector(D4::rotation(1)), [0.0, -1.0]);
    }
}
