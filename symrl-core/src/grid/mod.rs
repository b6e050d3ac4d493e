//! Spatial types of the square grid and how the grid groups act on them.
//!
//! - [`Grid<T>`]: a multi-channel image, `rows x cols x channels`, row-major with the
//!   channels of a cell contiguous. A quarter turn swaps its rows and columns.
//! - [`Pos`]: a cell position `(x, y)` (column, row). A position only moves meaningfully
//!   together with the grid it lives in, so it implements [`GridPoint`] (acts given the
//!   frame's shape) rather than `GroupAction`; [`Framed`] bundles it with its frame.
//! - [`Dir`] (the eight compass directions) and [`Vec2`] (integer offsets): vectors,
//!   independent of any frame.
//! - Float 2-vectors `[f32; 2]` and `[f64; 2]`: vectors (a force, a velocity) under the
//!   same convention, and points in a grid's cell coordinates.
//!
//! All of them act through [`D4`]; see the [`group`](crate::group) conventions.

mod direction;
mod float;
mod framed;
mod image;
mod position;

pub use direction::{Dir, Directional, Vec2};
pub use framed::Framed;
pub use image::{Grid, GridSizeError};
pub use position::{GridShape, Pos};

use crate::group::D4;

/// A grid-shaped value that turns and mirrors as an image: `#[rotate(grid)]` fields.
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a grid",
    label = "`#[rotate(grid)]` needs a field whose type implements `GridLike`",
    note = "use `symrl::grid::Grid<T>`, or mark the field `#[rotate(nested)]` if its type implements `GroupAction`"
)]
pub trait GridLike: Sized {
    /// The shape before any transformation.
    fn shape(&self) -> GridShape;
    /// The transformed grid (its shape is `self.shape().act(g)`).
    fn act_grid(&self, g: D4) -> Self;
}

/// A value located in the cells of a grid of a given shape: `#[rotate(point)]` fields.
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a grid position",
    label = "`#[rotate(point)]` needs a field whose type implements `GridPoint`",
    note = "use `symrl::grid::Pos` or a float `[f32; 2]` / `[f64; 2]` (or a Vec / Option / array of them)"
)]
pub trait GridPoint: Sized {
    /// The image under `g` of a point living in a grid of shape `frame`.
    fn act_in(&self, g: D4, frame: GridShape) -> Self;
}

/// A direction or offset, independent of any frame: `#[rotate(vector)]` fields.
#[diagnostic::on_unimplemented(
    message = "`{Self}` is not a grid vector",
    label = "`#[rotate(vector)]` needs a field whose type implements `GridVector`",
    note = "use `symrl::grid::Dir`, `symrl::grid::Vec2` or a float `[f32; 2]` / `[f64; 2]` (or a Vec / Option / array of them)"
)]
pub trait GridVector: Sized {
    /// The image under the linear part of `g`.
    fn act_vector(&self, g: D4) -> Self;
}

macro_rules! lift_containers {
    ($trait:ident :: $method:ident ($($arg:ident : $ty:ty),*)) => {
        impl<T: $trait> $trait for Vec<T> {
            fn $method(&self, $($arg: $ty),*) -> Self {
                self.iter().map(|x| x.$method($($arg),*)).collect()
            }
        }
        impl<T: $trait> $trait for Option<T> {
            fn $method(&self, $($arg: $ty),*) -> Self {
                self.as_ref().map(|x| x.$method($($arg),*))
            }
        }
        impl<T: $trait, const N: usize> $trait for [T; N] {
            fn $method(&self, $($arg: $ty),*) -> Self {
                std::array::from_fn(|i| self[i].$method($($arg),*))
            }
        }
    };
}

lift_containers!(GridPoint::act_in(g: D4, frame: GridShape));
lift_containers!(GridVector::act_vector(g: D4));
