//! A seeded procedural map generator: city blocks with tall and low buildings, no-fly
//! zones and landing zones, always valid and solvable.

use super::bitgrid::BitGrid;
use super::config::CppConfig;
use super::map::{MapLayers, MapRules, MAX_MAP_SIDE};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use symrl_core::grid::{GridShape, Pos};

/// The knobs of the generator. Counts are per 1000 cells, so one configuration serves
/// every map size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeneratorConfig {
    /// Map side, in cells.
    pub side: usize,
    /// Buildings per 1000 cells.
    pub building_density: f64,
    /// Building sides, `[min, max]` cells.
    pub building_size: (usize, usize),
    /// Share of buildings that are low (obstacle only: flyable, block the view); the
    /// others are tall (no-fly + obstacle).
    pub low_building_share: f64,
    /// No-fly zones (no flight, free view) per 1000 cells.
    pub nfz_density: f64,
    /// No-fly zone sides, `[min, max]` cells.
    pub nfz_size: (usize, usize),
    /// Landing zones per 1000 cells (at least one is always placed).
    pub landing_density: f64,
    /// Landing zone sides, `[min, max]` cells.
    pub landing_size: (usize, usize),
}

impl Default for GeneratorConfig {
    fn default() -> Self {
        GeneratorConfig {
            side: 32,
            building_density: 16.0,
            building_size: (2, 5),
            low_building_share: 0.3,
            nfz_density: 2.0,
            nfz_size: (2, 5),
            landing_density: 1.0,
            landing_size: (2, 3),
        }
    }
}

/// Why the generator cannot draw a map: the offending parameter and its value.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum GeneratorError {
    /// The side is 0 or above [`MAX_MAP_SIDE`].
    #[error("map side {0} is not in the allowed range 1..={MAX_MAP_SIDE}")]
    Side(usize),
    /// A density is negative, not finite, or above one item per cell.
    #[error("{field} {value} is not in [0, 1000] (items per 1000 cells)")]
    Density {
        /// The field.
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// `low_building_share` is not a probability.
    #[error("low_building_share {0} is not in [0, 1]")]
    LowBuildingShare(f64),
    /// The rules' camera half length is above [`CppConfig::MAX_CAMERA_HALF_LENGTH`].
    #[error(
        "camera_half_length {0} exceeds {max}",
        max = CppConfig::MAX_CAMERA_HALF_LENGTH
    )]
    CameraHalfLength(u32),
    /// The battery is too small for any cell to be within reach.
    #[error("no map is solvable with a battery of {0} (at least 4 is needed)")]
    Budget(u32),
}

impl GeneratorConfig {
    /// Checks that a map can be drawn with these values.
    ///
    /// # Errors
    /// The first parameter out of range.
    pub fn validate(&self) -> Result<(), GeneratorError> {
        if !(1..=MAX_MAP_SIDE).contains(&self.side) {
            return Err(GeneratorError::Side(self.side));
        }
        for (field, value) in [
            ("building_density", self.building_density),
            ("nfz_density", self.nfz_density),
            ("landing_density", self.landing_density),
        ] {
            if !(0.0..=1000.0).contains(&value) {
                return Err(GeneratorError::Density { field, value });
            }
        }
        if !(0.0..=1.0).contains(&self.low_building_share) {
            return Err(GeneratorError::LowBuildingShare(self.low_building_share));
        }
        Ok(())
    }
}

/// How many draws the generator tries before falling back to a map it knows is valid.
const ATTEMPTS: u64 = 200;

/// A map drawn from `seed`, named `name`; valid under `rules` (it has a start cell and is
/// solvable). The same seed and configuration always give the same map.
///
/// Draws are retried until one validates; should none, the last draw is stripped of its
/// buildings and no-fly zones and landing zones are added on a lattice, which always
/// validates.
///
/// # Errors
/// When a parameter is out of range ([`GeneratorConfig::validate`]), or
/// `rules.max_budget < 4` (then nothing is in reach and no map is solvable).
pub fn generate(
    name: &str,
    config: &GeneratorConfig,
    seed: u64,
    rules: &MapRules,
) -> Result<MapLayers, GeneratorError> {
    config.validate()?;
    if rules.camera_half_length > CppConfig::MAX_CAMERA_HALF_LENGTH {
        return Err(GeneratorError::CameraHalfLength(rules.camera_half_length));
    }
    let shape = GridShape::square(config.side);
    for attempt in 0..ATTEMPTS {
        let mut rng = SmallRng::seed_from_u64(
            seed.wrapping_mul(0x9e37_79b9_7f4a_7c15)
                .wrapping_add(attempt),
        );
        if let Some(map) = draw(shape, config, &mut rng).validate(name, rules) {
            return Ok(map);
        }
    }
    fallback(name, shape, rules).ok_or(GeneratorError::Budget(rules.max_budget))
}

struct Layers {
    landing: BitGrid,
    nfz: BitGrid,
    obstacle: BitGrid,
}

impl Layers {
    fn new(shape: GridShape) -> Self {
        Layers {
            landing: BitGrid::new(shape),
            nfz: BitGrid::new(shape),
            obstacle: BitGrid::new(shape),
        }
    }

    fn validate(self, name: &str, rules: &MapRules) -> Option<MapLayers> {
        MapLayers::new(name, self.landing, self.nfz, self.obstacle, rules).ok()
    }
}

/// Number of items for a density per 1000 cells (the fraction drawn at random), at
/// least `min`.
fn count(shape: GridShape, density: f64, min: usize, rng: &mut impl Rng) -> usize {
    let mean = density.max(0.0) * shape.cells() as f64 / 1000.0;
    let whole = mean.floor() as usize + usize::from(rng.gen_bool(mean.fract()));
    whole.max(min)
}

/// A random length in `[lo, hi]`, both clipped to `len`.
fn length(len: usize, (lo, hi): (usize, usize), rng: &mut impl Rng) -> usize {
    let hi = hi.clamp(1, len);
    rng.gen_range(lo.clamp(1, hi)..=hi)
}

/// The cells of a random rectangle with sides in `size` inside `shape`.
fn rectangle(shape: GridShape, size: (usize, usize), rng: &mut impl Rng) -> Vec<Pos> {
    let (w, h) = (length(shape.cols, size, rng), length(shape.rows, size, rng));
    let x = rng.gen_range(0..=shape.cols - w) as i32;
    let y = rng.gen_range(0..=shape.rows - h) as i32;
    GridShape::new(h, w)
        .positions()
        .map(|p| p.offset(x, y))
        .collect()
}

/// Landing zones first (with a free margin), then buildings and no-fly zones where they
/// do not touch a landing zone.
fn draw(shape: GridShape, config: &GeneratorConfig, rng: &mut impl Rng) -> Layers {
    let mut layers = Layers::new(shape);
    let mut keep_free = BitGrid::new(shape);
    for _ in 0..count(shape, config.landing_density, 1, rng) {
        for p in rectangle(shape, config.landing_size, rng) {
            layers.landing.set(p, true);
            for (dx, dy) in [
                (0, 0),
                (1, 0),
                (0, 1),
                (-1, 0),
                (0, -1),
                (1, 1),
                (-1, 1),
                (1, -1),
                (-1, -1),
            ] {
                let q = p.offset(dx, dy);
                if shape.contains(q) {
                    keep_free.set(q, true);
                }
            }
        }
    }
    let mut blocks = Vec::new();
    for _ in 0..count(shape, config.building_density, 0, rng) {
        let tall = !rng.gen_bool(config.low_building_share.clamp(0.0, 1.0));
        blocks.push((rectangle(shape, config.building_size, rng), true, tall));
    }
    for _ in 0..count(shape, config.nfz_density, 0, rng) {
        blocks.push((rectangle(shape, config.nfz_size, rng), false, true));
    }
    for (cells, obstacle, nfz) in blocks {
        if cells.iter().any(|&p| keep_free.get(p)) {
            continue;
        }
        for p in cells {
            layers.obstacle.set(p, layers.obstacle.get(p) || obstacle);
            layers.nfz.set(p, layers.nfz.get(p) || nfz);
        }
    }
    layers
}

/// A map without buildings: landing zones on a lattice close enough for every cell to be
/// within reach, else landing everywhere; `None` when not even that is solvable.
fn fallback(name: &str, shape: GridShape, rules: &MapRules) -> Option<MapLayers> {
    let spacing = ((rules.max_budget / 2) as i32 - 2).clamp(1, 24);
    let mut lattice = Layers::new(shape);
    for p in shape
        .positions()
        .filter(|p| p.x % spacing == 0 && p.y % spacing == 0)
    {
        lattice.landing.set(p, true);
    }
    if let Some(map) = lattice.validate(name, rules) {
        return Some(map);
    }
    let mut everywhere = Layers::new(shape);
    for p in shape.positions() {
        everywhere.landing.set(p, true);
    }
    everywhere.validate(name, rules)
}
