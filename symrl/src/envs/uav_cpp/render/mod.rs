//! Pictures of a state, of a whole episode or of a map alone (PNG or SVG), and GIF
//! animations of an episode.
//!
//! Every picture explains itself: a title line (map, scenario seed, who flies, rotation),
//! the outcome (steps, solved, coverage, landings and charge steps), the map, a legend of
//! the cell kinds and path styles it shows, and for an episode the battery over time with
//! labelled axes. The map is drawn cell by cell: free cells light grey, landing zones blue,
//! no-fly zones red, low obstacles dark green, tall obstacles (no-fly + obstacle) dark
//! olive; target cells not seen yet orange, seen ones green (an inner square on a zone's
//! cell). An episode adds the trajectory (pale to dark blue as time goes on, white rings
//! where the drone landed, a black ring at the start) and the battery below the map (black
//! line; shaded while landed; a red bar marks a crash). An animation
//! ([`render_animation`]) shows the same picture after every step, with the step and the
//! battery in its header. A map's preview ([`render_map`]) shows its cells alone, titled
//! with its name and size, with the legend of the cell kinds it holds.
//!
//! A render is a [`Picture`], written as PNG or SVG by [`Picture::save`]; text is drawn in
//! a bitmap font the module carries, so that the PNG and GIF forms need no system font.

mod animation;
mod font;
mod image;
mod layout;
mod picture;

pub use animation::Animation;
pub use image::Image;
pub use picture::Picture;

use super::action::CppAction;
use super::scene::Scene;
use super::state::CppState;
use layout::{counted, Layout, Track, View};

/// A colour: red, green, blue.
pub type Rgb = [u8; 3];

const FREE: Rgb = [235, 235, 235];
const LANDING: Rgb = [70, 110, 230];
const NFZ: Rgb = [230, 120, 120];
const LOW_OBSTACLE: Rgb = [40, 100, 40];
const BUILDING: Rgb = [110, 100, 30];
const TARGET: Rgb = [250, 165, 40];
const SEEN: Rgb = [120, 200, 110];
const GRID_LINE: Rgb = [200, 200, 200];
const CRASH: Rgb = [200, 0, 0];

/// Pixels per cell of the pictures, by default.
pub const DEFAULT_CELL_PIXELS: u32 = 12;

/// The largest scale that programs should offer: a 256x256 map at this scale is a
/// 16384-pixel square.
pub const MAX_CELL_PIXELS: u32 = 64;

/// What a picture's title line names: the map, the scenario's seed, who flies (an agent's
/// name or the heuristic) and the quarter turns applied to the scenario.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Caption {
    title: String,
}

impl Caption {
    /// `map <map>, seed <seed>, <pilot>, rotation <90 * quarter_turns>°`.
    pub fn new(map: &str, seed: u64, pilot: &str, quarter_turns: u8) -> Self {
        Caption {
            title: format!(
                "map {map}, seed {seed}, {pilot}, rotation {}°",
                u32::from(quarter_turns % 4) * 90
            ),
        }
    }

    /// The title line.
    pub fn title(&self) -> &str {
        &self.title
    }
}

/// The picture of a state: the map, the targets (seen and not), the drone (a dark disc;
/// white ring when landed; red when crashed), its battery and coverage, and a legend.
pub fn render_state(state: &CppState, caption: &Caption, cell_pixels: u32) -> Picture {
    let track = Track::record(state, &[]);
    let status = format!(
        "{} steps, battery {}/{}, {}, coverage {:.2}",
        state.steps(),
        state.budget(),
        state.config().max_budget(),
        if state.landed() { "landed" } else { "flying" },
        state.collection_ratio()
    );
    let header = vec![caption.title().to_owned(), status];
    let layout = Layout::new(
        &track,
        std::slice::from_ref(&header),
        View::State,
        cell_pixels,
    );
    layout.draw(&header, &track, state, 0)
}

/// The picture of an episode: `start` stepped through `actions`. The map shows the final
/// coverage and the whole trajectory; the battery over time runs below it. Steps after the
/// episode ended are applied too (they change nothing after a crash).
pub fn render_episode(
    start: &CppState,
    actions: &[CppAction],
    caption: &Caption,
    cell_pixels: u32,
) -> Picture {
    let track = Track::record(start, actions);
    let header = vec![caption.title().to_owned(), track.outcome()];
    let layout = Layout::new(
        &track,
        std::slice::from_ref(&header),
        View::Episode,
        cell_pixels,
    );
    layout.draw(&header, &track, track.last_state(), track.len() - 1)
}

/// The animation of an episode: `start` stepped through `actions`, one frame for the start
/// and one after each action. Each frame is the picture of [`render_episode`] up to that
/// step (coverage, path and battery so far), with the step and the battery in its header;
/// the frames are drawn when the animation is written ([`Animation::frames`]).
pub fn render_animation(
    start: &CppState,
    actions: &[CppAction],
    caption: &Caption,
    cell_pixels: u32,
) -> Animation {
    let track = Track::record(start, actions);
    let headers: Vec<Vec<String>> = (0..track.len())
        .map(|step| {
            vec![
                caption.title().to_owned(),
                track.progress(step),
                track.outcome(),
            ]
        })
        .collect();
    let layout = Layout::new(&track, &headers, View::Animation, cell_pixels);
    Animation::new(track, actions, headers, layout)
}

/// The preview of `scene`'s map: its cells (cropped to the map, without targets or drone),
/// a title line with the map's name and size (`map <name>, <cols>x<rows> cells`), its start
/// cells counted, and a legend of every cell kind the map holds.
pub fn render_map(scene: &Scene, cell_pixels: u32) -> Picture {
    let (_, shape) = scene.region();
    let header = vec![
        format!("map {}, {}x{} cells", scene.name(), shape.cols, shape.rows),
        format!(
            "{} (landing zones, where episodes start)",
            counted(scene.start_cells().len(), "start cell")
        ),
    ];
    Layout::of_map(scene, &header, cell_pixels).draw_scene(&header, scene)
}
