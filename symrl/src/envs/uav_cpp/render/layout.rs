//! Where the parts of a picture go (header, map, legend, battery plot) and how each is
//! drawn onto a [`Picture`]: of an episode's track, or of a map alone.

use super::font::{GLYPH_HEIGHT, LINE_HEIGHT};
use super::picture::Picture;
use super::{Rgb, BUILDING, CRASH, FREE, GRID_LINE, LANDING, LOW_OBSTACLE, NFZ, SEEN, TARGET};
use crate::envs::uav_cpp::action::CppAction;
use crate::envs::uav_cpp::scene::{Scene, SceneLayers};
use crate::envs::uav_cpp::state::CppState;
use crate::grid::{GridShape, Pos};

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
pub(super) fn counted(n: usize, thing: &str) -> String {
    let s = if n == 1 { "" } else { "s" };
    format!("{n} {thing}{s}")
}

/// What a map holds at a cell, as the pictures colour it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Terrain {
    Free,
    Landing,
    NoFly,
    LowObstacle,
    TallObstacle,
}

impl Terrain {
    /// Every kind, in the legend's order.
    const ALL: [Terrain; 5] = [
        Terrain::Free,
        Terrain::Landing,
        Terrain::NoFly,
        Terrain::LowObstacle,
        Terrain::TallObstacle,
    ];

    /// The terrain of `layers` at `pos`.
    fn at(layers: &SceneLayers, pos: Pos) -> Self {
        match (layers.nfz.get(pos), layers.obstacle.get(pos)) {
            (true, true) => Terrain::TallObstacle,
            (false, true) => Terrain::LowObstacle,
            (true, false) => Terrain::NoFly,
            (false, false) if layers.landing.get(pos) => Terrain::Landing,
            _ => Terrain::Free,
        }
    }

    fn colour(self) -> Rgb {
        match self {
            Terrain::Free => FREE,
            Terrain::Landing => LANDING,
            Terrain::NoFly => NFZ,
            Terrain::LowObstacle => LOW_OBSTACLE,
            Terrain::TallObstacle => BUILDING,
        }
    }

    /// Its legend's label.
    fn label(self) -> &'static str {
        match self {
            Terrain::Free => "free cell",
            Terrain::Landing => "landing zone (start, charge)",
            Terrain::NoFly => "no-fly zone",
            Terrain::LowObstacle => "low obstacle (blocks view)",
            Terrain::TallObstacle => "tall obstacle (no-fly)",
        }
    }
}

/// The cells of `scene`'s map: each one's place in the map and in the scene's frame.
fn map_cells(scene: &Scene) -> impl Iterator<Item = (Pos, Pos)> {
    let (origin, shape) = scene.region();
    shape
        .positions()
        .map(move |local| (local, local.offset(origin.x, origin.y)))
}

/// The legend's entries of the terrain kinds on `scene`'s map.
fn terrain_legend(scene: &Scene) -> Vec<(Swatch, &'static str)> {
    let mut present = [false; Terrain::ALL.len()];
    for (_, pos) in map_cells(scene) {
        present[Terrain::at(scene.layers(), pos) as usize] = true;
    }
    Terrain::ALL
        .into_iter()
        .filter(|&t| present[t as usize])
        .map(|t| (Swatch::Cell(t.colour()), t.label()))
        .collect()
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

    /// The state before the first action.
    pub(super) fn start(&self) -> &CppState {
        &self.start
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
    let mut entries = terrain_legend(scene);
    let (mut unseen, mut covered, mut on_zone) = (false, false, false);
    for (_, p) in map_cells(scene).filter(|&(_, p)| track.start.target().get(p)) {
        let unseen_at_start = view == View::Animation && track.start.remaining().get(p);
        unseen |= track.last.remaining().get(p) || unseen_at_start;
        covered |= !track.last.remaining().get(p);
        on_zone |= Terrain::at(scene.layers(), p) != Terrain::Free;
    }
    let targets = [
        (unseen, (Swatch::Cell(TARGET), "target, not yet seen")),
        (covered, (Swatch::Cell(SEEN), "covered target")),
        (
            on_zone,
            (
                Swatch::TargetOnZone(if unseen { TARGET } else { SEEN }),
                "target on a zone (inner square)",
            ),
        ),
    ];
    entries.extend(
        targets
            .into_iter()
            .filter_map(|(shown, entry)| shown.then_some(entry)),
    );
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
        let (_, shape) = track.start.scene().region();
        let battery_top = (view != View::State).then(|| track.capacity().to_string());
        Layout::place(
            shape,
            legend(track, view),
            headers,
            battery_top.as_deref(),
            cell,
        )
    }

    /// The layout of a picture of `scene`'s map alone, with `header` above it.
    pub(super) fn of_map(scene: &Scene, header: &[String], cell: u32) -> Self {
        let (_, shape) = scene.region();
        Layout::place(shape, terrain_legend(scene), &[header.to_vec()], None, cell)
    }

    /// Places the headers' lines, a map of `shape`, `legend` beside it and, when
    /// `battery_top` gives the label of the battery's top tick, the battery plot below.
    fn place(
        shape: GridShape,
        legend: Vec<(Swatch, &'static str)>,
        headers: &[Vec<String>],
        battery_top: Option<&str>,
        cell: u32,
    ) -> Self {
        let episode = battery_top.is_some();
        let cell = cell.max(2);
        let (map_width, map_height) = (
            shape.cols as i64 * i64::from(cell),
            shape.rows as i64 * i64::from(cell),
        );
        let left = match battery_top {
            Some(label) => MARGIN + Picture::text_width(label, SCALE) as i64 + 6,
            None => MARGIN,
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

    /// Width and height of the pictures, in pixels.
    pub(super) fn size(&self) -> (u32, u32) {
        (self.width, self.height)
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
        let mut p = self.canvas(header);
        self.draw_map(&mut p, state.scene(), Some(state));
        let frames = &track.frames[..=step];
        if self.battery {
            self.draw_path(&mut p, track, frames);
            self.draw_battery(&mut p, track, frames);
        }
        self.draw_drone(&mut p, state);
        self.draw_legend(&mut p);
        p
    }

    /// The picture of `scene`'s map alone (no targets, no drone), with `header` above it.
    pub(super) fn draw_scene(&self, header: &[String], scene: &Scene) -> Picture {
        let mut p = self.canvas(header);
        self.draw_map(&mut p, scene, None);
        self.draw_legend(&mut p);
        p
    }

    /// A blank picture with `header`'s lines at its top (the first as the title).
    fn canvas(&self, header: &[String]) -> Picture {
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

    /// The terrain of `scene`, cropped to the original map, and the targets of `targets`
    /// (a state on that scene) when given.
    fn draw_map(&self, p: &mut Picture, scene: &Scene, targets: Option<&CppState>) {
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
        for (local, pos) in map_cells(scene) {
            let terrain = Terrain::at(layers, pos);
            let zone = terrain.colour();
            let (x, y) = (
                self.left + local.x as i64 * cell + inset,
                self.map_top + local.y as i64 * cell + inset,
            );
            let side = cell - inset;
            let target = targets.filter(|s| s.target().get(pos)).map(|s| {
                if s.remaining().get(pos) {
                    TARGET
                } else {
                    SEEN
                }
            });
            match target {
                Some(t) if terrain == Terrain::Free => p.rect(x, y, side, side, t),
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
