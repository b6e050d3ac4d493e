//! The static layers derived from a map: distances, camera visibility, solvability.
//!
//! All functions here work on one unpadded map (a grid of the map's own shape); positions
//! are cells of that grid and per-cell results are row-major vectors.

mod distance;
mod solvable;
mod visibility;

pub use distance::{bfs_distances, landing_distances};
pub use solvable::unsolvable_cells;
pub use visibility::{
    asymmetry, reference_view_masks, symmetric_view_masks, view_masks, Asymmetry, ViewWindow,
};
