//! What the camera sees from every cell: one bit mask per cell over the square footprint.

use crate::uav_cpp::bitgrid::{BitGrid, BitIter};
use crate::uav_cpp::config::Occlusion;
use symrl_core::grid::{GridPoint, GridShape, GridVector, Pos, Vec2};
use symrl_core::group::{Group, D4};
use symrl_core::GroupAction;

/// The square camera footprint of half length `h`: `(2h+1)^2` cells around the drone.
///
/// A view mask has bit `(dy + h) * (2h + 1) + (dx + h)` set when the cell at offset
/// `(dx, dy)` is visible (uavSim's layout of `view_masks`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ViewWindow {
    half: i32,
}

impl ViewWindow {
    /// The footprint of half length `half` (at most 3, so that a mask fits 64 bits).
    ///
    /// # Panics
    /// When `half > 3`.
    pub fn new(half: u32) -> Self {
        assert!(
            half <= 3,
            "camera half length {half} does not fit a 64-bit view mask"
        );
        ViewWindow { half: half as i32 }
    }

    /// The half length.
    pub fn half(self) -> i32 {
        self.half
    }

    /// The side, `2h + 1`.
    pub fn side(self) -> u32 {
        2 * self.half as u32 + 1
    }

    /// The bit of offset `(dx, dy)`, or `None` outside the footprint.
    pub fn bit(self, offset: Vec2) -> Option<u32> {
        let h = self.half;
        (offset.dx.abs() <= h && offset.dy.abs() <= h)
            .then(|| ((offset.dy + h) * (2 * h + 1) + offset.dx + h) as u32)
    }

    /// The offset of a bit.
    pub fn offset(self, bit: u32) -> Vec2 {
        let side = self.side();
        Vec2::new(
            (bit % side) as i32 - self.half,
            (bit / side) as i32 - self.half,
        )
    }

    /// The cells of a view mask seen from `from`.
    pub fn cells(self, from: Pos, mask: u64) -> impl Iterator<Item = Pos> {
        BitIter(mask).map(move |b| {
            let d = self.offset(b);
            from.offset(d.dx, d.dy)
        })
    }
}

/// The view masks of every cell of a map with the given obstacles, under `occlusion`.
pub fn view_masks(obstacle: &BitGrid, window: ViewWindow, occlusion: Occlusion) -> Vec<u64> {
    match occlusion {
        Occlusion::Reference => reference_view_masks(obstacle, window),
        Occlusion::Symmetric => symmetric_view_masks(obstacle, window),
    }
}

/// uavSim's visibility, bit for bit.
///
/// From every non-obstacle cell `s` a ray is walked to every border cell of the map with
/// a 4-connected Bresenham walk (`err = dx - dy`; step in x when `2 err + dy > dx - 2 err`,
/// else in y). The walk stops at the first obstacle, which is not visible; `s` and every
/// cell walked before it are. Obstacle cells see nothing. The result is clipped to the
/// footprint. Since the walk never turns back, it is cut short once it leaves the
/// footprint.
pub fn reference_view_masks(obstacle: &BitGrid, window: ViewWindow) -> Vec<u64> {
    let shape = obstacle.shape();
    let (w, h) = (shape.cols as i32, shape.rows as i32);
    let border: Vec<Pos> = (0..w)
        .flat_map(|k| [Pos::new(k, 0), Pos::new(k, h - 1)])
        .chain((0..h).flat_map(|k| [Pos::new(0, k), Pos::new(w - 1, k)]))
        .collect();
    shape
        .positions()
        .map(|s| {
            if obstacle.get(s) {
                return 0;
            }
            let center = window
                .bit(Vec2::new(0, 0))
                .expect("the centre is in the footprint");
            border.iter().fold(1u64 << center, |mask, &e| {
                mask | walk(obstacle, window, s, e)
            })
        })
        .collect()
}

/// The footprint cells one ray from `s` towards `e` reaches.
fn walk(obstacle: &BitGrid, window: ViewWindow, s: Pos, e: Pos) -> u64 {
    let (dx, dy) = ((e.x - s.x).abs(), (e.y - s.y).abs());
    let (sx, sy) = ((e.x - s.x).signum(), (e.y - s.y).signum());
    let (mut x, mut y, mut err) = (s.x, s.y, dx - dy);
    let mut mask = 0;
    while x != e.x || y != e.y {
        if 2 * err + dy > dx - 2 * err {
            err -= dy;
            x += sx;
        } else {
            err += dx;
            y += sy;
        }
        let p = Pos::new(x, y);
        if obstacle.get(p) {
            break;
        }
        match window.bit(Vec2::new(x - s.x, y - s.y)) {
            Some(b) => mask |= 1 << b,
            None => break,
        }
    }
    mask
}

/// The union of the reference visibility over the eight transforms of the map: a cell is
/// visible from `s` when it is visible under [`reference_view_masks`] in some rotated or
/// mirrored copy of the map (from the image of `s`). Symmetric under `D4` by construction.
pub fn symmetric_view_masks(obstacle: &BitGrid, window: ViewWindow) -> Vec<u64> {
    let shape = obstacle.shape();
    let mut out = vec![0u64; shape.cells()];
    for &g in D4::elements() {
        let turned: BitGrid = obstacle.act(g);
        let turned_shape: GridShape = turned.shape();
        let masks = reference_view_masks(&turned, window);
        for (s, mask) in shape.positions().zip(out.iter_mut()) {
            let image = s.act_in(g, shape);
            let seen = masks[turned_shape
                .index_of(image)
                .expect("images stay in the map")];
            for b in 0..window.side().pow(2) {
                let d = window.offset(b).act_vector(g);
                let bit = window.bit(d).expect("D4 keeps the square footprint");
                if seen >> bit & 1 == 1 {
                    *mask |= 1 << b;
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_obstacle_shadows_the_cells_behind_it() {
        // 5x5, obstacle right of the centre: the centre cannot see past it to the east.
        let shape = GridShape::square(5);
        let obstacle = BitGrid::from_fn(shape, |p| p == Pos::new(3, 2));
        let window = ViewWindow::new(2);
        let masks = reference_view_masks(&obstacle, window);
        let from_centre = masks[shape.index_of(Pos::new(2, 2)).unwrap()];
        let sees = |x, y| from_centre >> window.bit(Vec2::new(x - 2, y - 2)).unwrap() & 1 == 1;
        assert!(
            !sees(3, 2) && !sees(4, 2),
            "the obstacle and the cell behind it"
        );
        assert!(sees(2, 2) && sees(1, 2) && sees(4, 0));
        assert_eq!(masks[shape.index_of(Pos::new(3, 2)).unwrap()], 0);
        // Without obstacles every in-map footprint cell is visible.
        let open = reference_view_masks(&BitGrid::new(shape), window);
        assert_eq!(open[shape.index_of(Pos::new(2, 2)).unwrap()], (1 << 25) - 1);
        assert_eq!(open[0].count_ones(), 9);
    }
}

/// How far the reference occlusion of a map is from commuting with a transform `g`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Asymmetry {
    /// Cells compared: the cells that are not obstacles (they have a view).
    pub cells: usize,
    /// Cells whose view in the transformed map differs from their transformed view.
    pub differing: usize,
}

impl Asymmetry {
    /// `differing / cells`, in percent.
    pub fn percent(self) -> f64 {
        100.0 * self.differing as f64 / self.cells.max(1) as f64
    }
}

/// Compares, for every non-obstacle cell `s`, the view from `g s` in the map transformed by `g`
/// with the transformed view from `s` under `occlusion` (zero differing cells for
/// [`Occlusion::Symmetric`]).
pub fn asymmetry(obstacle: &BitGrid, window: ViewWindow, occlusion: Occlusion, g: D4) -> Asymmetry {
    let shape = obstacle.shape();
    let views = view_masks(obstacle, window, occlusion);
    let turned: BitGrid = obstacle.act(g);
    let turned_views = view_masks(&turned, window, occlusion);
    let mut result = Asymmetry {
        cells: 0,
        differing: 0,
    };
    for (s, &view) in shape.positions().zip(&views) {
        if obstacle.get(s) {
            continue;
        }
        let image = s.act_in(g, shape);
        let expected = turned_views[turned
            .shape()
            .index_of(image)
            .expect("images stay in the map")];
        let moved = BitIter(view).fold(0u64, |m, b| {
            m | 1
                << window
                    .bit(window.offset(b).act_vector(g))
                    .expect("D4 keeps the footprint")
        });
        result.cells += 1;
        result.differing += usize::from(moved != expected);
    }
    result
}
