//! The multi-channel grid.

use super::{GridLike, GridPoint, GridShape, Pos};
use crate::action::GroupAction;
use crate::group::{GridSymmetry, D4};
use serde::{Deserialize, Serialize};

/// Why values do not make a [`Grid`]: their number is not the cells times the channels.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("a {shape} grid with {channels} channels needs {} values, got {got}", shape.cells() * channels)]
pub struct GridSizeError {
    shape: GridShape,
    channels: usize,
    got: usize,
}

/// A `rows x cols x channels` grid of values, row-major, the channels of one cell
/// contiguous (`data[(y * cols + x) * channels + c]`).
///
/// Under a group element the grid turns and mirrors as an image, and a quarter turn swaps
/// rows and columns; a value at `pos` moves to `pos.act_in(g, shape)`.
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Grid<T> {
    shape: GridShape,
    channels: usize,
    data: Vec<T>,
}

impl<T: Clone> Grid<T> {
    /// A grid filled with `value`.
    pub fn filled(shape: GridShape, channels: usize, value: T) -> Self {
        Grid {
            shape,
            channels,
            data: vec![value; shape.cells() * channels],
        }
    }

    /// A grid whose channel `c` at `pos` is `f(pos, c)`.
    pub fn from_fn(shape: GridShape, channels: usize, mut f: impl FnMut(Pos, usize) -> T) -> Self {
        let data = shape
            .positions()
            .flat_map(|p| (0..channels).map(move |c| (p, c)))
            .map(|(p, c)| f(p, c))
            .collect();
        Grid {
            shape,
            channels,
            data,
        }
    }
}

impl<T> Grid<T> {
    /// A grid over existing data, laid out as documented on [`Grid`].
    ///
    /// # Errors
    /// [`GridSizeError`] when `data.len() != shape.cells() * channels`.
    pub fn from_vec(
        shape: GridShape,
        channels: usize,
        data: Vec<T>,
    ) -> Result<Self, GridSizeError> {
        if data.len() != shape.cells() * channels {
            return Err(GridSizeError {
                shape,
                channels,
                got: data.len(),
            });
        }
        Ok(Grid {
            shape,
            channels,
            data,
        })
    }

    /// Rows and columns.
    pub fn shape(&self) -> GridShape {
        self.shape
    }

    /// Number of rows.
    pub fn rows(&self) -> usize {
        self.shape.rows
    }

    /// Number of columns.
    pub fn cols(&self) -> usize {
        self.shape.cols
    }

    /// Number of channels per cell.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// The values, laid out as documented on [`Grid`].
    pub fn as_slice(&self) -> &[T] {
        &self.data
    }

    /// The values, mutably.
    pub fn as_mut_slice(&mut self) -> &mut [T] {
        &mut self.data
    }

    /// The channels of the cell at `pos`, or `None` outside the grid.
    pub fn cell(&self, pos: Pos) -> Option<&[T]> {
        let i = self.shape.index_of(pos)?;
        Some(&self.data[i * self.channels..(i + 1) * self.channels])
    }

    /// The channels of the cell at `pos`, mutably, or `None` outside the grid.
    pub fn cell_mut(&mut self, pos: Pos) -> Option<&mut [T]> {
        let i = self.shape.index_of(pos)?;
        Some(&mut self.data[i * self.channels..(i + 1) * self.channels])
    }

    /// Channel `channel` at `pos`, or `None` outside the grid.
    ///
    /// # Panics
    /// When `channel >= self.channels()`.
    pub fn get(&self, pos: Pos, channel: usize) -> Option<&T> {
        assert!(channel < self.channels, "channel {channel} out of range");
        self.cell(pos).map(|c| &c[channel])
    }

    /// Channel `channel` at `pos`, mutably, or `None` outside the grid.
    ///
    /// # Panics
    /// When `channel >= self.channels()`.
    pub fn get_mut(&mut self, pos: Pos, channel: usize) -> Option<&mut T> {
        assert!(channel < self.channels, "channel {channel} out of range");
        self.cell_mut(pos).map(|c| &mut c[channel])
    }

    /// Writes the grid channel-major (`channels x rows x cols`, as convolutions take it)
    /// into `out`.
    ///
    /// # Panics
    /// When `out.len()` differs from the number of values.
    pub fn write_channels_first(&self, out: &mut [T])
    where
        T: Copy,
    {
        assert_eq!(out.len(), self.data.len(), "output has the wrong length");
        let cells = self.shape.cells();
        for (i, cell) in self.data.chunks_exact(self.channels.max(1)).enumerate() {
            for (c, &v) in cell.iter().enumerate() {
                out[c * cells + i] = v;
            }
        }
    }
}

impl<T: Clone> GridLike for Grid<T> {
    fn shape(&self) -> GridShape {
        self.shape
    }

    fn act_grid(&self, g: D4) -> Self {
        if g == D4::IDENTITY {
            return self.clone();
        }
        let out_shape = self.shape.act(g);
        // The source of output cell (x', y') is the inverse image, an affine function of
        // (x', y'): start at the source of (0, 0) and step by the images of the unit steps.
        let inv = crate::group::Group::inverse(g);
        let origin = Pos::new(0, 0).act_in(inv, out_shape);
        let (sx, sy) = inv.apply_vector(1, 0);
        let (tx, ty) = inv.apply_vector(0, 1);
        let (c, cols) = (self.channels as i64, self.shape.cols as i64);
        let step_x = (sy * cols + sx) * c;
        let step_y = (ty * cols + tx) * c;
        let start = (origin.y as i64 * cols + origin.x as i64) * c;
        let mut data = Vec::with_capacity(self.data.len());
        for row in 0..out_shape.rows as i64 {
            let mut src = start + row * step_y;
            for _ in 0..out_shape.cols {
                let s = src as usize;
                data.extend_from_slice(&self.data[s..s + self.channels]);
                src += step_x;
            }
        }
        Grid {
            shape: out_shape,
            channels: self.channels,
            data,
        }
    }
}

impl<G: GridSymmetry, T: Clone> GroupAction<G> for Grid<T> {
    fn act(&self, g: G) -> Self {
        self.act_grid(g.to_d4())
    }
}
