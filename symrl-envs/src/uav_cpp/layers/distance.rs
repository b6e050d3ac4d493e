//! Breadth-first distances through the cells that are not no-fly zones.

use crate::uav_cpp::bitgrid::BitGrid;
use std::collections::VecDeque;
use symrl_core::grid::{GridShape, Pos};

/// The *L* map: for every cell, the number of cells on a shortest 4-connected path to the
/// nearest landing cell, counting the landing cell itself (so landing cells have 1), through
/// cells outside the no-fly zone; `-1` for no-fly cells and cells with no such path.
/// Obstacles do not block.
pub fn landing_distances(landing: &BitGrid, nfz: &BitGrid) -> Vec<i32> {
    let sources = landing.ones().filter(|&p| !nfz.get(p));
    let mut dist = multi_source_bfs(nfz, sources);
    for d in dist.iter_mut().filter(|d| **d >= 0) {
        *d += 1;
    }
    dist
}

/// Step distances from `source` to every cell through cells outside the no-fly zone
/// (`0` at the source, `-1` where unreachable). A source inside the no-fly zone reaches
/// nothing, not even itself.
pub fn bfs_distances(nfz: &BitGrid, source: Pos) -> Vec<i32> {
    let mut out = vec![-1; nfz.shape().cells()];
    bfs_distances_into(nfz, source, &mut out);
    out
}

/// [`bfs_distances`] into a reused buffer of one entry per cell.
pub(crate) fn bfs_distances_into(nfz: &BitGrid, source: Pos, out: &mut [i32]) {
    out.fill(-1);
    if nfz.shape().contains(source) && !nfz.get(source) {
        bfs_fill(nfz, std::iter::once(source), out);
    }
}

fn multi_source_bfs(nfz: &BitGrid, sources: impl Iterator<Item = Pos>) -> Vec<i32> {
    let mut dist = vec![-1; nfz.shape().cells()];
    bfs_fill(nfz, sources, &mut dist);
    dist
}

/// Breadth-first search from `sources` (distance 0) into `dist`, which holds `-1` for
/// every unvisited cell.
fn bfs_fill(nfz: &BitGrid, sources: impl Iterator<Item = Pos>, dist: &mut [i32]) {
    let shape: GridShape = nfz.shape();
    let mut queue = VecDeque::new();
    for s in sources {
        let i = shape.index_of(s).expect("source inside the map");
        if dist[i] < 0 {
            dist[i] = 0;
            queue.push_back(s);
        }
    }
    while let Some(p) = queue.pop_front() {
        let d = dist[shape.index_of(p).expect("queued cells are inside")];
        for (dx, dy) in [(1, 0), (0, 1), (-1, 0), (0, -1)] {
            let n = p.offset(dx, dy);
            if let Some(j) = shape.index_of(n) {
                if dist[j] < 0 && !nfz.get(n) {
                    dist[j] = d + 1;
                    queue.push_back(n);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn landing_map_counts_the_landing_cell_and_skips_nfz() {
        // . L . N .
        let shape = GridShape::new(1, 5);
        let landing = BitGrid::from_fn(shape, |p| p.x == 1);
        let nfz = BitGrid::from_fn(shape, |p| p.x == 3);
        assert_eq!(landing_distances(&landing, &nfz), [2, 1, 2, -1, -1]);
        assert_eq!(bfs_distances(&nfz, Pos::new(0, 0)), [0, 1, 2, -1, -1]);
        assert_eq!(bfs_distances(&nfz, Pos::new(3, 0)), [-1; 5]);
    }
}
