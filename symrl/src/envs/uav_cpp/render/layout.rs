//! Where the parts of a picture go (header, map, legend, battery plot) and how each is
//! drawn onto a [`Picture`].

use super::font::{GLYPH_HEIGHT, LINE_HEIGHT};
use super::picture::Picture;
use super::{Rgb, BUILDING, CRASH, FREE, GRID_LINE, LANDING, LOW_OBSTACLE, NFZ, SEEN, TARGET};
use crate::envs::uav_cpp::action::CppAction;
use crate::envs::uav_cpp::state::CppState;
use crate::grid::Pos;

const WHITE: Rgb = [255, 255, 255];
const INK: Rgb = [0, 0, 0];
const SUBTEXT: Rgb = [70, 70, 70];
const AXIS: Rgb = [120, 120, 120];
const DRONE: Rgb = [20, 20, 60];
const LANDED_BAND: Rgb = [205, 220, 250];
const PATH_EARLY: Rgb = [150, 190, 255];
const PATH_LATE: Rgb = [10, 20, 120];
/// Shades of the trajectory between early and late (few, so that a GIF's frames share
/// one palette).
const PATH_SHADES: f64 = 8.0;

/// Scale of the text: each font pixel a 2x2 square.
const SCALE: u32 = 2;
/// Height of a line of text.
const LINE: i64 = (LINE_HEIGHT * SCALE) as i64;
/// Space around and between the parts.
const MARGIN: i64 = 10;
/// Side of a legend's swatch.
const SWATCH: i64 = LINE - 6;
/// The least width of the battery plot, however narrow the map.
const MIN_PLOT_WIDTH: i64 = 240;

fn mix(a: Rgb, b: Rgb, t: f64) -> Rgb {
    std::array::from_fn(|i| (a[i] as f64 + (b[i] as f64 - a[i] as f64) * t).round() as u8)
}

/// `n` and `thing`, plural unless `n` is 1.
fn counted(n: usize, thing: &str) -> String {
    let s = if n == 1 { "" } else { "s" };
    format!("{n} {thing}{s}")
}

/// One recorded state of an episode.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Frame {
    position: Pos,
    budget: u32,
    landed: bool,
    crashed: bool,
    coverage: f64,
}

impl Frame {
    fn of(state: &CppState) -> Self {
        Frame {
            position: state.position(),
            budget: state.budget(),
            landed: state.landed(),
            crashed: state.crashed(),
            coverage: state.collection_ratio(),
        }
    }
}

/// An episode as the pictures need it: the start, every state after it, and the end.
pub(super) struct Track {
    start: CppState,
    frames: Vec<Frame>,
    last: CppState,
}

impl Track {
    /// `start` stepped through `actions`.
    pub(super) fn record(start: &CppState, actions: &[CppAction]) -> Self {
        let mut last = start.clone();
        let mut frames = vec![Frame::of(&last)];
        for &a in actions {
            last.step(a);
            frames.push(Frame::of(&last));
        }
        Track {
            start: start.clone(),
            frames,
            last,
        }
    }

    /// Number of states: the start and one per action.
    pub(super) fn len(&self) -> usize {
        self.frames.len()
    }

    /// The state after the last action.
    pub(super) fn last_state(&self) -> &CppState {
        &self.last
    }

    /// Times the drone landed after the start.
    fn landings(&self) -> usize {
        self.frames
            .windows(2)
            .filter(|w| w[1].landed && !w[0].landed)
            .count()
    }

    fn capacity(&self) -> u32 {
        self.start.config().max_budget().max(1)
    }

    /// How the episode ended: steps, solved or not (or crashed), coverage, landings and
    /// charge steps.
    pub(super) fn outcome(&self) -> String {
        let last = &self.last;
        let verdict = match (last.crashed(), last.task_solved()) {
            (true, _) => "crashed",
            (false, true) => "solved",
            (false, false) => "not solved",
        };
        format!(
            "{}, {verdict}, coverage {:.2}, {}, {}",
            counted(last.steps() as usize, "step"),
            last.collection_ratio(),
            counted(self.landings(), "landing"),
            counted(last.charging_steps() as usize, "charge step")
        )
    }

    /// Where the episode stands after `step` actions.
    pub(super) fn progress(&self, step: usize) -> String {
        let f = &self.frames[step];
        format!(
            "step {step}/{}, battery {}/{}, coverage {:.2}{}",
            self.len() - 1,
            f.budget,
            self.capacity(),
            f.coverage,
            if f.landed { ", landed" } else { "" }
        )
    }
}

/// What a legend's entry shows beside its label.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Swatch {
    /// A cell of this colour.
    Cell(Rgb),
    /// A zone's cell with a target's inner square of this colour.
    TargetOnZone(Rgb),
    /// The trajectory, early to late.
    Path,
    /// A ring (first colour) on a cell (second colour).
    Ring(Rgb, Rgb),
    /// A disc on a free cell.
    Disc(Rgb),
    /// A horizontal line.
    Line(Rgb),
    /// A narrow vertical bar.
    Bar(Rgb),
}

/// What a picture shows of its track.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum View {
    /// A state: the map and the drone.
    State,
    /// The whole episode: the final coverage, the path and the battery.
    Episode,
    /// An animation's frames: every coverage from the start to the end.
    Animation,
}

/// The legend of what pictures of `track` show: the cell kinds on its map, the targets
/// as the view shows them, and (for an episode) the path and battery styles.
fn legend(track: &Track, view: View) -> Vec<(Swatch, &'static str)> {
    let episode = view != View::State;
    let scene = track.start.scene();
    let (origin, shape) = scene.region();
    let layers = scene.layers();
    let mut kinds = [false; 8];
    for local in shape.positions() {
        let p = local.offset(origin.x, origin.y);
        let kind = match (layers.nfz.get(p), layers.obstacle.get(p)) {
            (true, true) => 4,
            (false, true) => 3,
            (true, false) => 2,
            (false, false) if layers.landing.get(p) => 1,
            _ => 0,
        };
        kinds[kind] = true;
        if track.start.target().get(p) {
            let unseen_at_start = view == View::Animation && track.start.remaining().get(p);
            kinds[5] |= track.last.remaining().get(p) || unseen_at_start;
            kinds[6] |= !track.last.remaining().get(p);
            kinds[7] |= kind != 0;
        }
    }
    let cells = [
        (Swatch::Cell(FREE), "free cell"),
        (Swatch::Cell(LANDING), "landing zone (start, charge)"),
        (Swatch::Cell(NFZ), "no-fly zone"),
        (Swatch::Cell(LOW_OBSTACLE), "low obstacle (blocks view)"),
        (Swatch::Cell(BUILDING), "tall obstacle (no-fly)"),
        (Swatch::Cell(TARGET), "target, not yet seen"),
        (Swatch::Cell(SEEN), "covered target"),
        (
            Swatch::TargetOnZone(if kinds[5] { TARGET } else { SEEN }),
            "target on a zone (inner square)",
        ),
    ];
    let mut entries: Vec<_> = cells
        .into_iter()
        .zip(kinds)
        .filter_map(|(entry, shown)| shown.then_some(entry))
        .collect();
    let ever_landed = track.frames.iter().skip(1).any(|f| f.landed);
    let crashed = track.last.crashed();
    if episode {
        entries.push((Swatch::Path, "path, early to late"));
        entries.push((Swatch::Ring(INK, FREE), "start"));
    }
    if (episode && track.landings() > 0) || (!episode && track.last.landed()) {
        entries.push((Swatch::Ring(WHITE, LANDING), "landed"));
    }
    entries.push((Swatch::Disc(DRONE), "drone"));
    if crashed {
        entries.push((Swatch::Disc(CRASH), "crashed drone"));
    }
    if episode {
        entries.push((Swatch::Line(INK), "battery"));
        if ever_landed {
            entries.push((Swatch::Cell(LANDED_BAND), "battery while landed"));
        }
        if crashed {
            entries.push((Swatch::Bar(CRASH), "crash"));
        }
    }
    entries
}

/// The places of a picture's parts.
pub(super) struct Layout {
    legend: Vec<(Swatch, &'static str)>,
    /// Whether the battery plot runs below the map.
    battery: bool,
    cell: u32,
    /// Left edge of the map and of the battery plot.
    left: i64,
    map_top: i64,
    map_width: i64,
    map_height: i64,
    plot_width: i64,
    plot_top: i64,
    plot_height: i64,
    legend_left: i64,
    width: u32,
    height: u32,
}

impl Layout {
    /// The layout of `view`s of `track`, with room above the map for each of `headers`
    /// (one per picture; their lines are the same in number).
    pub(super) fn new(track: &Track, headers: &[Vec<String>], view: View, cell: u32) -> Self {
        let episode = view != View::State;
        let cell = cell.max(2);
        let (_, shape) = track.start.scene().region();
        let (map_width, map_height) = (
            shape.cols as i64 * i64::from(cell),
            shape.rows as i64 * i64::from(cell),
        );
        let capacity = track.capacity().to_string();
        let left = if episode {
            MARGIN + Picture::text_width(&capacity, SCALE) as i64 + 6
        } else {
            MARGIN
        };
        let header_lines = headers.iter().map(Vec::len).max().unwrap_or(0) as i64;
        let header_width = headers
            .iter()
            .flatten()
            .map(|l| Picture::text_width(l, SCALE))
            .max()
            .unwrap_or(0) as i64;
        let map_top = MARGIN + header_lines * LINE + MARGIN / 2;
        let plot_top = map_top + map_height + MARGIN + LINE;
        let plot_height = (map_height / 4).max(60);
        let plot_width = if episode {
            map_width.max(MIN_PLOT_WIDTH)
        } else {
            0
        };
        let bottom = if episode {
            plot_top + plot_height + 4 + LINE
        } else {
            map_top + map_height
        };
        let legend = legend(track, view);
        let legend_left = left + map_width.max(plot_width) + 2 * MARGIN;
        let legend_width = legend
            .iter()
            .map(|(_, label)| Picture::text_width(label, SCALE))
            .max()
            .unwrap_or(0) as i64
            + SWATCH
            + 8;
        let width = (legend_left + legend_width).max(MARGIN + header_width) + MARGIN;
        let height = bottom.max(map_top + legend.len() as i64 * LINE) + MARGIN;
        Layout {
            legend,
            battery: episode,
            cell,
            left,
            map_top,
            map_width,
            map_height,
            plot_width,
            plot_top,
            plot_height,
            legend_left,
            width: width as u32,
            height: height as u32,
        }
    }

    /// The picture of `track` after `step` actions, `state` being the state then, with
    /// `header` above the map.
    pub(super) fn draw(
        &self,
        header: &[String],
        track: &Track,
        state: &CppState,
        step: usize,
    ) -> Picture {
        let mut p = Picture::new(self.width, self.height, WHITE);
        for (i, line) in header.iter().enumerate() {
            let colour = if i == 0 { INK } else { SUBTEXT };
            p.text(
                MARGIN,
                MARGIN + i as i64 * LINE,
                line.as_str(),
                SCALE,
                colour,
            );
        }
        self.draw_map(&mut p, state);
        let frames = &track.frames[..=step];
        if self.battery {
            self.draw_path(&mut p, track, frames);
            self.draw_battery(&mut p, track, frames);
        }
        self.draw_drone(&mut p, state);
        self.draw_legend(&mut p);
        p
    }

    fn centre(&self, state: &CppState, pos: Pos) -> (f64, f64) {
        let (origin, _) = state.scene().region();
        let cell = f64::from(self.cell);
        (
            self.left as f64 + ((pos.x - origin.x) as f64 + 0.5) * cell,
            self.map_top as f64 + ((pos.y - origin.y) as f64 + 0.5) * cell,
        )
    }

    /// Terrain and targets of `state`, cropped to the original map.
    fn draw_map(&self, p: &mut Picture, state: &CppState) {
        let scene = state.scene();
        let (origin, shape) = scene.region();
        let layers = scene.layers();
        p.rect(
            self.left,
            self.map_top,
            self.map_width,
            self.map_height,
            GRID_LINE,
        );
        let cell = i64::from(self.cell);
        let inset = i64::from(self.cell > 4);
        for local in shape.positions() {
            let pos = local.offset(origin.x, origin.y);
            let zone = match (layers.nfz.get(pos), layers.obstacle.get(pos)) {
                (true, true) => BUILDING,
                (false, true) => LOW_OBSTACLE,
                (true, false) => NFZ,
                (false, false) if layers.landing.get(pos) => LANDING,
                _ => FREE,
            };
            let (x, y) = (
                self.left + local.x as i64 * cell + inset,
                self.map_top + local.y as i64 * cell + inset,
            );
            let side = cell - inset;
            let target = state.target().get(pos).then(|| {
                if state.remaining().get(pos) {
                    TARGET
                } else {
                    SEEN
                }
            });
            match target {
                Some(t) if zone == FREE => p.rect(x, y, side, side, t),
                Some(t) => {
                    p.rect(x, y, side, side, zone);
                    let q = (side / 4).max(1);
                    p.rect(x + q, y + q, side - 2 * q, side - 2 * q, t);
                }
                None => p.rect(x, y, side, side, zone),
            }
        }
    }

    fn draw_drone(&self, p: &mut Picture, state: &CppState) {
        let c = self.centre(state, state.position());
        let cell = f64::from(self.cell);
        let colour = if state.crashed() { CRASH } else { DRONE };
        p.disc(c, cell * 0.35, colour);
        if state.landed() {
            p.ring(c, cell * 0.42, 2.0, WHITE);
        }
    }

    /// The trajectory through `frames`: pale to dark as time goes on over the whole
    /// episode; rings where the drone landed; a black ring at the start.
    fn draw_path(&self, p: &mut Picture, track: &Track, frames: &[Frame]) {
        let state = &track.start;
        let cell = f64::from(self.cell);
        let n = (track.len().max(2) - 1) as f64;
        for (i, pair) in frames.windows(2).enumerate() {
            let (a, b) = (
                self.centre(state, pair[0].position),
                self.centre(state, pair[1].position),
            );
            let shade = (i as f64 / n * PATH_SHADES).round() / PATH_SHADES;
            if a != b {
                p.line(
                    a,
                    b,
                    (cell / 5.0).max(1.0),
                    mix(PATH_EARLY, PATH_LATE, shade),
                );
            }
            if pair[1].landed && !pair[0].landed {
                p.ring(b, cell * 0.42, 2.0, WHITE);
            }
        }
        p.ring(
            self.centre(state, frames[0].position),
            cell * 0.45,
            2.0,
            INK,
        );
    }

    /// The battery through `frames` over the steps of the whole episode, with its axes.
    fn draw_battery(&self, p: &mut Picture, track: &Track, frames: &[Frame]) {
        let (top, height) = (self.plot_top, self.plot_height);
        let bottom = top + height;
        let width = self.plot_width as f64;
        let n = (track.len().max(2) - 1) as f64;
        let capacity = f64::from(track.capacity());
        let x_of = |i: usize| self.left as f64 + i as f64 / n * (width - 1.0);
        let y_of = |b: u32| top as f64 + height as f64 * (1.0 - (f64::from(b) / capacity).min(1.0));
        p.text(self.left, top - LINE, "battery", SCALE, INK);
        for (i, _) in frames.iter().enumerate().filter(|(_, f)| f.landed) {
            let x0 = x_of(i).floor() as i64;
            let x1 = x_of(i + 1).ceil() as i64;
            p.rect(x0, top, (x1 - x0).max(1), height + 1, LANDED_BAND);
        }
        p.line(
            (self.left as f64, top as f64),
            (self.left as f64, bottom as f64),
            1.0,
            AXIS,
        );
        p.line(
            (self.left as f64, bottom as f64),
            (self.left as f64 + width, bottom as f64),
            1.0,
            AXIS,
        );
        for pair in frames.windows(2).enumerate() {
            let (i, pair) = pair;
            p.line(
                (x_of(i), y_of(pair[0].budget)),
                (x_of(i + 1), y_of(pair[1].budget)),
                1.5,
                INK,
            );
        }
        if let Some(i) = frames.iter().position(|f| f.crashed) {
            let x = x_of(i).round() as i64;
            p.rect(x - 1, top, 3, height + 1, CRASH);
        }
        let glyph = i64::from(GLYPH_HEIGHT * SCALE);
        let right_aligned =
            |text: &str, right: i64| right - Picture::text_width(text, SCALE) as i64;
        let capacity = track.capacity().to_string();
        p.text(
            right_aligned(&capacity, self.left - 4),
            top,
            capacity.as_str(),
            SCALE,
            SUBTEXT,
        );
        p.text(
            right_aligned("0", self.left - 4),
            bottom - glyph,
            "0",
            SCALE,
            SUBTEXT,
        );
        let last = (track.len() - 1).to_string();
        let ticks = bottom + 4;
        p.text(self.left, ticks, "0", SCALE, SUBTEXT);
        p.text(
            right_aligned(&last, self.left + self.plot_width),
            ticks,
            last.as_str(),
            SCALE,
            SUBTEXT,
        );
        let label = "steps";
        let centre = self.left + (self.plot_width - Picture::text_width(label, SCALE) as i64) / 2;
        p.text(centre, ticks, label, SCALE, SUBTEXT);
    }

    fn draw_legend(&self, p: &mut Picture) {
        for (i, &(swatch, label)) in self.legend.iter().enumerate() {
            let (x, y) = (self.legend_left, self.map_top + i as i64 * LINE);
            let centre = ((x + SWATCH / 2) as f64, (y + SWATCH / 2) as f64);
            let r = SWATCH as f64 / 2.0;
            match swatch {
                Swatch::Cell(c) => p.rect(x, y, SWATCH, SWATCH, c),
                Swatch::TargetOnZone(c) => {
                    p.rect(x, y, SWATCH, SWATCH, LANDING);
                    p.rect(x + 3, y + 3, SWATCH - 6, SWATCH - 6, c);
                }
                Swatch::Path => {
                    let mid = (x + SWATCH / 2) as f64;
                    let row = centre.1;
                    p.line((x as f64, row), (mid, row), 3.0, PATH_EARLY);
                    p.line((mid, row), ((x + SWATCH) as f64, row), 3.0, PATH_LATE);
                }
                Swatch::Ring(c, cell) => {
                    p.rect(x, y, SWATCH, SWATCH, cell);
                    p.ring(centre, r * 0.8, 2.0, c);
                }
                Swatch::Disc(c) => {
                    p.rect(x, y, SWATCH, SWATCH, FREE);
                    p.disc(centre, r * 0.7, c);
                }
                Swatch::Line(c) => p.line(
                    (x as f64, centre.1),
                    ((x + SWATCH) as f64, centre.1),
                    1.5,
                    c,
                ),
                Swatch::Bar(c) => p.rect(x + SWATCH / 2 - 1, y, 3, SWATCH, c),
            }
            p.text(
                x + SWATCH + 8,
                y + (SWATCH - i64::from(GLYPH_HEIGHT * SCALE)) / 2,
                label,
                SCALE,
                INK,
            );
        }
    }
}
