//! Random target zones: a few overlapping shapes, in the spirit of scikit-image's
//! `random_shapes` as uavSim uses it.

use super::bitgrid::BitGrid;
use super::config::TargetConfig;
use super::scene::Scene;
use rand::Rng;
use symrl_core::grid::{GridShape, Pos};

/// How many draws may miss the coverage range before the next draw is taken as it is.
const RETRIES: usize = 100;

/// A random target zone of `scene`, in its frame.
///
/// Draws `shape_range` shapes (rectangles, circles, triangles, ellipses, overlapping
/// freely) over the map until their union covers a share of the map's area within
/// `coverage_range` (counting obstacle cells, as uavSim does); after 100 misses the next
/// draw is kept. Obstacle cells are then removed. uavSim's exact draws depend on numpy's
/// generator and cannot be reproduced; traces record the drawn target instead.
pub fn random_target(scene: &Scene, config: &TargetConfig, rng: &mut impl Rng) -> BitGrid {
    let (origin, shape) = scene.region();
    let area = shape.cells() as f64;
    let (lo, hi) = (
        config.coverage_range.0 * area,
        config.coverage_range.1 * area,
    );
    let mut shapes = random_shapes(shape, config, rng);
    for _ in 0..RETRIES {
        let covered = shapes.count_ones() as f64;
        if (lo..=hi).contains(&covered) {
            break;
        }
        shapes = random_shapes(shape, config, rng);
    }
    let obstacle = &scene.layers().obstacle;
    BitGrid::from_fn(scene.frame(), |p| {
        let local = Pos::new(p.x - origin.x, p.y - origin.y);
        shape.contains(local) && shapes.get(local) && !obstacle.get(p)
    })
}

/// The union of `shape_range` random shapes on a grid of `shape`.
fn random_shapes(shape: GridShape, config: &TargetConfig, rng: &mut impl Rng) -> BitGrid {
    let (min, max) = config.shape_range;
    let count = rng.gen_range(min..=max);
    let mut out = BitGrid::new(shape);
    for _ in 0..count {
        let kind = match rng.gen_range(0..4) {
            0 => Shape::rectangle(shape, rng),
            1 => Shape::circle(shape, rng),
            2 => Shape::triangle(shape, rng),
            _ => Shape::ellipse(shape, rng),
        };
        let (lo, hi) = kind.bounds(shape);
        for y in lo.y..=hi.y {
            for x in lo.x..=hi.x {
                let p = Pos::new(x, y);
                if kind.contains(p) {
                    out.set(p, true);
                }
            }
        }
    }
    out
}

/// One shape, in cell coordinates (cell centres at integer points).
enum Shape {
    Rectangle {
        x0: i32,
        y0: i32,
        x1: i32,
        y1: i32,
    },
    Ellipse {
        cx: f64,
        cy: f64,
        a: f64,
        b: f64,
        cos: f64,
        sin: f64,
    },
    Triangle {
        apex: (f64, f64),
        left: (f64, f64),
        right: (f64, f64),
    },
}

impl Shape {
    fn rectangle(shape: GridShape, rng: &mut impl Rng) -> Self {
        let (w, h) = (
            rng.gen_range(2..=shape.cols.max(2)),
            rng.gen_range(2..=shape.rows.max(2)),
        );
        let x0 = rng.gen_range(0..=shape.cols.saturating_sub(w)) as i32;
        let y0 = rng.gen_range(0..=shape.rows.saturating_sub(h)) as i32;
        Shape::Rectangle {
            x0,
            y0,
            x1: x0 + w as i32 - 1,
            y1: y0 + h as i32 - 1,
        }
    }

    fn circle(shape: GridShape, rng: &mut impl Rng) -> Self {
        let r = rng.gen_range(1..=(shape.rows.min(shape.cols) / 2).max(1)) as f64;
        Self::placed_ellipse(shape, r, r, 0.0, rng)
    }

    fn ellipse(shape: GridShape, rng: &mut impl Rng) -> Self {
        let half = (shape.rows.min(shape.cols) / 2).max(1);
        let (a, b) = (
            rng.gen_range(1..=half) as f64,
            rng.gen_range(1..=half) as f64,
        );
        let angle = rng.gen_range(0.0..std::f64::consts::PI);
        Self::placed_ellipse(shape, a, b, angle, rng)
    }

    /// An ellipse with semi-axes `a`, `b` turned by `angle`, placed where its bounding box
    /// fits the grid.
    fn placed_ellipse(shape: GridShape, a: f64, b: f64, angle: f64, rng: &mut impl Rng) -> Self {
        let (cos, sin) = (angle.cos(), angle.sin());
        let ex = (a * a * cos * cos + b * b * sin * sin).sqrt();
        let ey = (a * a * sin * sin + b * b * cos * cos).sqrt();
        let cx = centre(ex, shape.cols, rng);
        let cy = centre(ey, shape.rows, rng);
        Shape::Ellipse {
            cx,
            cy,
            a,
            b,
            cos,
            sin,
        }
    }

    fn triangle(shape: GridShape, rng: &mut impl Rng) -> Self {
        let side = rng.gen_range(2..=shape.rows.min(shape.cols).max(2)) as f64;
        let height = side * 3f64.sqrt() / 2.0;
        let x0 = rng.gen_range(0.0..=(shape.cols as f64 - side).max(0.0));
        let y0 = rng.gen_range(0.0..=(shape.rows as f64 - height).max(0.0));
        Shape::Triangle {
            apex: (x0 + side / 2.0, y0),
            left: (x0, y0 + height),
            right: (x0 + side, y0 + height),
        }
    }

    /// The corners of a box of cells that holds the shape, clipped to the grid.
    fn bounds(&self, shape: GridShape) -> (Pos, Pos) {
        let (x0, y0, x1, y1) = match *self {
            Shape::Rectangle { x0, y0, x1, y1 } => (x0 as f64, y0 as f64, x1 as f64, y1 as f64),
            Shape::Ellipse { cx, cy, a, b, .. } => {
                let r = a.max(b);
                (cx - r, cy - r, cx + r, cy + r)
            }
            Shape::Triangle { apex, left, right } => (left.0, apex.1, right.0, left.1),
        };
        let clip = |v: f64, len: usize| (v.clamp(0.0, len as f64 - 1.0)) as i32;
        (
            Pos::new(clip(x0.floor(), shape.cols), clip(y0.floor(), shape.rows)),
            Pos::new(clip(x1.ceil(), shape.cols), clip(y1.ceil(), shape.rows)),
        )
    }

    fn contains(&self, p: Pos) -> bool {
        let (x, y) = (p.x as f64, p.y as f64);
        match *self {
            Shape::Rectangle { x0, y0, x1, y1 } => {
                (x0..=x1).contains(&p.x) && (y0..=y1).contains(&p.y)
            }
            Shape::Ellipse {
                cx,
                cy,
                a,
                b,
                cos,
                sin,
            } => {
                let (u, v) = (x - cx, y - cy);
                let (s, t) = (u * cos + v * sin, -u * sin + v * cos);
                (s / a).powi(2) + (t / b).powi(2) <= 1.0
            }
            Shape::Triangle { apex, left, right } => {
                let edge = |(ax, ay): (f64, f64), (bx, by): (f64, f64)| {
                    (bx - ax) * (y - ay) - (by - ay) * (x - ax)
                };
                let (d0, d1, d2) = (edge(apex, right), edge(right, left), edge(left, apex));
                (d0 >= 0.0 && d1 >= 0.0 && d2 >= 0.0) || (d0 <= 0.0 && d1 <= 0.0 && d2 <= 0.0)
            }
        }
    }
}

/// A random centre for an extent of half width `half` along an axis of `len` cells.
fn centre(half: f64, len: usize, rng: &mut impl Rng) -> f64 {
    let (lo, hi) = (half, len as f64 - 1.0 - half);
    if lo >= hi {
        (len as f64 - 1.0) / 2.0
    } else {
        rng.gen_range(lo..=hi)
    }
}
