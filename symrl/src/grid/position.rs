//! Grid shapes and cell positions.

use super::GridPoint;
use crate::group::D4;
use serde::{Deserialize, Serialize};
use std::fmt;

/// The shape of a grid: number of rows (height) and columns (width).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridShape {
    /// Number of rows (the extent in `y`).
    pub rows: usize,
    /// Number of columns (the extent in `x`).
    pub cols: usize,
}

impl GridShape {
    /// A shape of `rows x cols`.
    pub const fn new(rows: usize, cols: usize) -> Self {
        GridShape { rows, cols }
    }

    /// A square shape of `n x n`.
    pub const fn square(n: usize) -> Self {
        GridShape { rows: n, cols: n }
    }

    /// Number of cells.
    pub const fn cells(self) -> usize {
        self.rows * self.cols
    }

    /// Whether `pos` lies inside the grid.
    pub fn contains(self, pos: Pos) -> bool {
        pos.x >= 0 && pos.y >= 0 && (pos.x as usize) < self.cols && (pos.y as usize) < self.rows
    }

    /// Row-major index of a position inside the grid, or `None` outside it.
    pub fn index_of(self, pos: Pos) -> Option<usize> {
        self.contains(pos)
            .then(|| pos.y as usize * self.cols + pos.x as usize)
    }

    /// The position with row-major index `index`.
    pub fn pos_of(self, index: usize) -> Pos {
        Pos::new((index % self.cols) as i32, (index / self.cols) as i32)
    }

    /// Every position, row by row.
    pub fn positions(self) -> impl Iterator<Item = Pos> {
        (0..self.rows).flat_map(move |y| (0..self.cols).map(move |x| Pos::new(x as i32, y as i32)))
    }

    /// The shape after transforming by `g`: a quarter turn swaps rows and columns.
    pub const fn act(self, g: D4) -> Self {
        if g.swaps_axes() {
            GridShape::new(self.cols, self.rows)
        } else {
            self
        }
    }
}

impl fmt::Display for GridShape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}x{}", self.rows, self.cols)
    }
}

/// A cell position: `x` is the column (east is `+x`), `y` the row (south is `+y`).
///
/// Positions outside the grid are representable (a move can target one); they transform
/// with the same affine map as the cells.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Pos {
    /// Column.
    pub x: i32,
    /// Row.
    pub y: i32,
}

impl Pos {
    /// The position `(x, y)`.
    pub const fn new(x: i32, y: i32) -> Self {
        Pos { x, y }
    }

    /// The position moved by an offset.
    pub const fn offset(self, dx: i32, dy: i32) -> Self {
        Pos::new(self.x + dx, self.y + dy)
    }

    /// Manhattan distance to `other`.
    pub const fn manhattan(self, other: Pos) -> u32 {
        self.x.abs_diff(other.x) + self.y.abs_diff(other.y)
    }
}

impl fmt::Debug for Pos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {})", self.x, self.y)
    }
}

impl GridPoint for Pos {
    fn act_in(&self, g: D4, frame: GridShape) -> Self {
        // Work in doubled coordinates centred on the grid, where the group acts linearly.
        let (w, h) = (frame.cols as i64, frame.rows as i64);
        let u = 2 * self.x as i64 - (w - 1);
        let v = 2 * self.y as i64 - (h - 1);
        let (u, v) = g.apply_vector(u, v);
        let out = frame.act(g);
        let x = (u + out.cols as i64 - 1) / 2;
        let y = (v + out.rows as i64 - 1) / 2;
        Pos::new(x as i32, y as i32)
    }
}
