//! uavSim's solvability check of a map.

use crate::uav_cpp::bitgrid::BitGrid;
use crate::uav_cpp::layers::ViewWindow;
use symrl_core::grid::Pos;

/// The cells that make a map unsolvable, as uavSim's `is_solvable` decides (empty when
/// solvable).
///
/// With `max_steps = max_budget / 2 - 1`, a cell is *reachable* when `1 <= L <= max_steps`
/// (`landing` is the L map). Every non-obstacle cell that is not reachable (no-fly cells
/// included) must see at least one reachable cell in its own view; the cells that do not
/// are returned, row by row.
pub fn unsolvable_cells(
    obstacle: &BitGrid,
    landing: &[i32],
    views: &[u64],
    window: ViewWindow,
    max_budget: u32,
) -> Vec<Pos> {
    let shape = obstacle.shape();
    let max_steps = (max_budget / 2) as i32 - 1;
    let reachable = |p: Pos| {
        shape
            .index_of(p)
            .is_some_and(|i| (1..=max_steps).contains(&landing[i]))
    };
    shape
        .positions()
        .zip(views)
        .filter(|&(p, &view)| {
            !obstacle.get(p) && !reachable(p) && !window.cells(p, view).any(reachable)
        })
        .map(|(p, _)| p)
        .collect()
}
