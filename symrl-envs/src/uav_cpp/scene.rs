//! A map placed in the square frame of an environment, with its static data precomputed.

use super::bitgrid::BitGrid;
use super::config::{CppConfig, Occlusion};
use super::layers::{landing_distances, view_masks, ViewWindow};
use super::map::{MapLayers, MAX_MAP_SIDE};
use symrl_core::grid::{GridShape, Pos};
use symrl_core::group::GridSymmetry;
use symrl_core::GroupAction;

/// The layers of a map placed in a square frame. Cells outside the map (`inside` unset)
/// are padding, stored as landing + obstacle as in uavSim: blocked for flight.
#[derive(Clone, Debug, PartialEq, Eq, GroupAction)]
pub struct SceneLayers {
    /// Landing zone.
    #[rotate(grid)]
    pub landing: BitGrid,
    /// No-fly zone.
    #[rotate(grid)]
    pub nfz: BitGrid,
    /// Obstacles.
    #[rotate(grid)]
    pub obstacle: BitGrid,
    /// The cells of the original map.
    #[rotate(grid)]
    pub inside: BitGrid,
}

/// Why maps cannot be placed in the frame of an environment ([`Scene::new`],
/// [`MapSet`](super::MapSet)).
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// A map set needs at least one map.
    #[error("a map set needs at least one map")]
    NoMaps,
    /// The map is larger than the frame.
    #[error("map {map} ({shape}) does not fit a {side}x{side} frame")]
    MapTooLarge {
        /// The map's name.
        map: String,
        /// Its rows and columns.
        shape: GridShape,
        /// The frame's side.
        side: usize,
    },
    /// The frame's side is out of range.
    #[error("a frame side of {side} is not in 1..={MAX_MAP_SIDE}")]
    Side {
        /// The side asked for.
        side: usize,
    },
    /// The camera does not fit a view mask.
    #[error(
        "camera_half_length {0} exceeds {max}",
        max = CppConfig::MAX_CAMERA_HALF_LENGTH
    )]
    CameraHalfLength(u32),
}

/// What the dynamics read about one cell, packed together.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct CellInfo {
    /// The camera's view mask from this cell.
    pub view: u64,
    /// A move onto this cell is allowed by the mask iff `budget > move_limit`: the L value
    /// on flyable map cells, `i32::MAX` on blocked cells and padding.
    pub move_limit: i32,
    /// The cell is a landing cell.
    pub landing: bool,
    /// Flight into this cell is infeasible (no-fly zone, or landing + obstacle).
    pub blocked: bool,
}

/// A map in the frame of an environment: its layers and everything the dynamics, the
/// observation and the heuristic precompute from them (landing distances, view masks,
/// start cells).
///
/// It acts as a group element by transforming its layers and recomputing the static data,
/// so that a rotated scene is exactly the scene of the rotated map (under the
/// [`Reference`](Occlusion::Reference) occlusion that differs slightly from rotating the
/// view masks; under [`Symmetric`](Occlusion::Symmetric) it does not).
#[derive(Clone, Debug)]
pub struct Scene {
    name: String,
    layers: SceneLayers,
    window: ViewWindow,
    occlusion: Occlusion,
    region: (Pos, GridShape),
    cells: Vec<CellInfo>,
    landing_distance: Vec<i32>,
    walls: BitGrid,
    start_cells: Vec<Pos>,
    obs_template: Vec<f32>,
}

impl PartialEq for Scene {
    /// Scenes are equal when their maps are: the static data follows from the layers.
    fn eq(&self, other: &Self) -> bool {
        self.name == other.name
            && self.layers == other.layers
            && self.window == other.window
            && self.occlusion == other.occlusion
    }
}

impl Scene {
    /// Places `map` at the top-left corner of a `side x side` frame, padding the rest.
    ///
    /// # Errors
    /// When the side is 0 or above [`MAX_MAP_SIDE`], the map is larger than the frame, or
    /// the camera half length of `config` is out of range (see [`CppConfig::validate`]).
    pub fn new(map: &MapLayers, side: usize, config: &CppConfig) -> Result<Self, FrameError> {
        let shape = map.shape();
        if !(1..=MAX_MAP_SIDE).contains(&side) {
            return Err(FrameError::Side { side });
        }
        if shape.rows > side || shape.cols > side {
            return Err(FrameError::MapTooLarge {
                map: map.name().to_owned(),
                shape,
                side,
            });
        }
        if config.camera_half_length > CppConfig::MAX_CAMERA_HALF_LENGTH {
            return Err(FrameError::CameraHalfLength(config.camera_half_length));
        }
        let frame = GridShape::square(side);
        let inside = BitGrid::from_fn(frame, |p| shape.contains(p));
        let layer = |l: &BitGrid, pad: bool| {
            BitGrid::from_fn(frame, |p| if shape.contains(p) { l.get(p) } else { pad })
        };
        let layers = SceneLayers {
            landing: layer(map.landing(), true),
            nfz: layer(map.nfz(), false),
            obstacle: layer(map.obstacle(), true),
            inside,
        };
        Ok(Self::from_layers(
            map.name().to_owned(),
            layers,
            config.camera_half_length,
            config.occlusion,
        ))
    }

    /// A scene from placed layers, computing the static data.
    ///
    /// # Panics
    /// When the layers' shapes differ, the `inside` cells are not a non-empty rectangle,
    /// or `camera_half_length > 3`.
    pub fn from_layers(
        name: String,
        layers: SceneLayers,
        camera_half_length: u32,
        occlusion: Occlusion,
    ) -> Self {
        let frame = layers.inside.shape();
        for l in [&layers.landing, &layers.nfz, &layers.obstacle] {
            assert_eq!(
                l.shape(),
                frame,
                "the layers of scene {name} have different shapes"
            );
        }
        let region = bounding_rectangle(&layers.inside)
            .unwrap_or_else(|| panic!("the inside cells of scene {name} are not a rectangle"));
        let window = ViewWindow::new(camera_half_length);

        // Visibility is computed on the map alone: its rays end at the map's own border.
        let (origin, shape) = region;
        let local = BitGrid::from_fn(shape, |p| layers.obstacle.get(p.offset(origin.x, origin.y)));
        let local_views = view_masks(&local, window, occlusion);

        let walls = BitGrid::from_fn(frame, |p| layers.nfz.get(p) || !layers.inside.get(p));
        let landing_inside =
            BitGrid::from_fn(frame, |p| layers.landing.get(p) && layers.inside.get(p));
        let landing_distance = landing_distances(&landing_inside, &walls);

        let cells = frame
            .positions()
            .map(|p| {
                let i = frame.index_of(p).expect("frame position");
                let landing = layers.landing.get(p);
                let blocked = layers.nfz.get(p) || (landing && layers.obstacle.get(p));
                let view = shape
                    .index_of(p.offset(-origin.x, -origin.y))
                    .map_or(0, |j| local_views[j]);
                let flyable = layers.inside.get(p) && !blocked;
                CellInfo {
                    view,
                    move_limit: if flyable {
                        landing_distance[i]
                    } else {
                        i32::MAX
                    },
                    landing,
                    blocked,
                }
            })
            .collect();
        let start_cells = frame
            .positions()
            .filter(|&p| layers.inside.get(p) && layers.landing.get(p) && !layers.obstacle.get(p))
            .collect();
        let obs_template = frame
            .positions()
            .flat_map(|p| {
                let bit = |l: &BitGrid| if l.get(p) { 1.0 } else { 0.0 };
                [
                    bit(&layers.landing),
                    bit(&layers.nfz),
                    bit(&layers.obstacle),
                    0.0,
                    0.0,
                    0.0,
                ]
            })
            .collect();
        Scene {
            name,
            layers,
            window,
            occlusion,
            region,
            cells,
            landing_distance,
            walls,
            start_cells,
            obs_template,
        }
    }

    /// The map's name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The same scene under another name.
    pub fn renamed(mut self, name: impl Into<String>) -> Self {
        self.name = name.into();
        self
    }

    /// The square frame.
    pub fn frame(&self) -> GridShape {
        self.layers.inside.shape()
    }

    /// The placed layers.
    pub fn layers(&self) -> &SceneLayers {
        &self.layers
    }

    /// The top-left cell and the shape of the original map inside the frame.
    pub fn region(&self) -> (Pos, GridShape) {
        self.region
    }

    /// The camera footprint.
    pub fn window(&self) -> ViewWindow {
        self.window
    }

    /// The occlusion model of the view masks.
    pub fn occlusion(&self) -> Occlusion {
        self.occlusion
    }

    /// The camera's view mask from `pos` (0 outside the map).
    pub fn view(&self, pos: Pos) -> u64 {
        self.frame().index_of(pos).map_or(0, |i| self.cells[i].view)
    }

    /// The cells visible from `pos`.
    pub fn visible_cells(&self, pos: Pos) -> impl Iterator<Item = Pos> {
        self.window.cells(pos, self.view(pos))
    }

    /// The L map: steps to the nearest landing cell counting that cell (1 on landing cells,
    /// `-1` where unreachable or outside the map), indexed like the frame.
    pub fn landing_distance(&self) -> &[i32] {
        &self.landing_distance
    }

    /// The L value at `pos` (`-1` outside the map).
    pub fn landing_distance_at(&self, pos: Pos) -> i32 {
        self.frame()
            .index_of(pos)
            .map_or(-1, |i| self.landing_distance[i])
    }

    /// The cells breadth-first distances may not cross: no-fly zone and everything outside
    /// the map.
    pub fn walls(&self) -> &BitGrid {
        &self.walls
    }

    /// The cells where episodes start: landing and not obstacle, inside the map.
    pub fn start_cells(&self) -> &[Pos] {
        &self.start_cells
    }

    pub(crate) fn cell(&self, index: usize) -> &CellInfo {
        &self.cells[index]
    }

    /// The static observation channels (landing, no-fly, obstacle; the other three zero),
    /// laid out like the observation grid.
    pub(crate) fn obs_template(&self) -> &[f32] {
        &self.obs_template
    }
}

impl<G: GridSymmetry> GroupAction<G> for Scene {
    /// The scene of the transformed map: the layers move, the static data is recomputed.
    fn act(&self, g: G) -> Self {
        Scene::from_layers(
            self.name.clone(),
            self.layers.act(g),
            self.window.half() as u32,
            self.occlusion,
        )
    }
}

/// The top-left cell and shape of the set cells, if they form a non-empty rectangle.
fn bounding_rectangle(cells: &BitGrid) -> Option<(Pos, GridShape)> {
    let (mut lo, mut hi) = (Pos::new(i32::MAX, i32::MAX), Pos::new(i32::MIN, i32::MIN));
    for p in cells.ones() {
        lo = Pos::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Pos::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    if lo.x > hi.x {
        return None;
    }
    let shape = GridShape::new((hi.y - lo.y + 1) as usize, (hi.x - lo.x + 1) as usize);
    (cells.count_ones() == shape.cells()).then_some((lo, shape))
}
