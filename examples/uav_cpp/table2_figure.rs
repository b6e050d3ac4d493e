//! The picture of Table II for one state: the state (map, legend, title) and, per arm, the
//! probabilities of the four moves of each ensemble member (the network on each
//! transformed state, read back into the original frame) and of their mean, the ensemble.
//!
//! It is drawn with the environment's own [`Picture`], so that the PNG and the SVG are the
//! same picture and the PNG needs no system font (plotters' bitmap backend would).

use symrl_envs::uav_cpp::render::{Picture, Rgb};
use symrl_examples::rliable_plots::PALETTE;

/// The moves, in the order of the probabilities, with the letters under their bars.
const MOVES: [(&str, &str); 4] = [("E", "east"), ("S", "south"), ("W", "west"), ("N", "north")];

const WHITE: Rgb = [255, 255, 255];
const INK: Rgb = [0, 0, 0];
const SUBTEXT: Rgb = [70, 70, 70];
const AXIS: Rgb = [150, 150, 150];
const MARGIN: i64 = 10;
/// Scale of titles and of the moves' legend; the labels under the bars are at scale 1.
const SCALE: u32 = 2;
const LINE: i64 = 20;
const BAR: i64 = 10;
/// Gap between two groups of bars.
const GAP: i64 = 14;
const PLOT_HEIGHT: i64 = 90;
/// Room left of the bars for the probability axis' labels.
const AXIS_ROOM: i64 = 30;

/// One arm's policies on the state.
pub struct ArmPolicies {
    /// The arm's name.
    pub arm: String,
    /// Whether the arm acts with the ensemble (otherwise with the identity member).
    pub acts_with_ensemble: bool,
    /// Each member's probabilities of east, south, west, north, members in the group's
    /// order (the rotations, then for D4 the rotations after a flip).
    pub members: Vec<[f64; 4]>,
    /// The ensemble's probabilities: the members' mean.
    pub ensemble: [f64; 4],
    /// `|V - mean V|` of the arm's value over the rotations of the state.
    pub value_deviation: Vec<f64>,
}

/// The name of member `m`: its rotation, and ` flip` for the second half of D4's elements.
fn member_name(m: usize) -> String {
    let flip = if m >= 4 { " flip" } else { "" };
    format!("{}°{flip}", (m % 4) * 90)
}

fn colour(k: usize) -> Rgb {
    let c = PALETTE[k % PALETTE.len()];
    [c.0, c.1, c.2]
}

/// The Table II picture: `state` on the left, the arms' panels in a column on its right
/// under a legend of the moves' colours.
pub fn figure(state: &Picture, arms: &[ArmPolicies]) -> Picture {
    let groups = arms.iter().map(|a| a.members.len() + 1).max().unwrap_or(1) as i64;
    let widest_name = (0..groups as usize - 1)
        .map(member_name)
        .chain(["ensemble".to_owned()])
        .map(|n| Picture::text_width(&n, 1) as i64)
        .max()
        .unwrap_or(0);
    let group_width = (4 * BAR).max(widest_name) + GAP;
    let panel_width = AXIS_ROOM + groups * group_width;
    let panel_height = LINE + PLOT_HEIGHT + 4 + 2 * 10 + LINE + MARGIN;
    let panels_left = i64::from(state.width()) + MARGIN;
    let titles = arms
        .iter()
        .map(|a| Picture::text_width(&panel_title(a), SCALE) as i64)
        .max()
        .unwrap_or(0);
    let moves_legend = Picture::text_width("moves: ", SCALE) as i64
        + MOVES
            .iter()
            .map(|(_, name)| LINE + Picture::text_width(name, SCALE) as i64 + 12)
            .sum::<i64>();
    let width = panels_left + panel_width.max(titles).max(moves_legend) + MARGIN;
    let height =
        (i64::from(state.height())).max(MARGIN + LINE + arms.len() as i64 * panel_height + MARGIN);
    let mut p = Picture::new(width as u32, height as u32, WHITE);
    p.place(state, 0, 0);
    let mut x = panels_left;
    p.text(x, MARGIN, "moves:", SCALE, INK);
    x += Picture::text_width("moves: ", SCALE) as i64;
    for (k, (_, name)) in MOVES.iter().enumerate() {
        p.rect(x, MARGIN, LINE - 6, LINE - 6, colour(k));
        x += LINE;
        p.text(x, MARGIN, *name, SCALE, INK);
        x += Picture::text_width(name, SCALE) as i64 + 12;
    }
    for (i, arm) in arms.iter().enumerate() {
        let top = MARGIN + LINE + i as i64 * panel_height;
        draw_panel(&mut p, arm, (panels_left, top), group_width);
    }
    p
}

fn panel_title(arm: &ArmPolicies) -> String {
    let acts = if arm.acts_with_ensemble {
        "the ensemble"
    } else {
        "the 0° member"
    };
    format!("{} (acts with {acts})", arm.arm)
}

/// A one-pixel axis line from `from` to `to` (pixels).
fn rule(p: &mut Picture, from: (i64, i64), to: (i64, i64)) {
    let point = |(x, y): (i64, i64)| (x as f64, y as f64);
    p.line(point(from), point(to), 1.0, AXIS);
}

/// One arm's panel with its top left corner at `(left, top)`: its title, a group of bars
/// per member and one for the ensemble (`group_width` apart), each bar's move under it and
/// each group's name under the moves, then the value's deviations.
fn draw_panel(p: &mut Picture, arm: &ArmPolicies, (left, top): (i64, i64), group_width: i64) {
    p.text(left, top + 4, panel_title(arm), SCALE, INK);
    let plot_top = top + LINE + 4;
    let bottom = plot_top + PLOT_HEIGHT;
    let axis = left + AXIS_ROOM - 4;
    for (label, value) in [("1", 1.0), ("0.5", 0.5), ("0", 0.0)] {
        let y = bottom - (value * PLOT_HEIGHT as f64).round() as i64;
        let x = axis - 3 - Picture::text_width(label, 1) as i64;
        p.text(x, y - 3, label, 1, SUBTEXT);
        rule(p, (axis - 2, y), (axis, y));
    }
    rule(p, (axis, plot_top), (axis, bottom));
    let groups = arm
        .members
        .iter()
        .enumerate()
        .map(|(m, probs)| (member_name(m), probs))
        .chain(std::iter::once(("ensemble".to_owned(), &arm.ensemble)));
    let mut right = axis;
    for (g, (name, probs)) in groups.enumerate() {
        let x0 = left + AXIS_ROOM + g as i64 * group_width;
        if g == arm.members.len() {
            let x = x0 - GAP / 2;
            rule(p, (x, plot_top), (x, bottom));
        }
        for (k, &prob) in probs.iter().enumerate() {
            let h = (prob.clamp(0.0, 1.0) * PLOT_HEIGHT as f64).round() as i64;
            let x = x0 + k as i64 * BAR;
            p.rect(x, bottom - h, BAR - 1, h, colour(k));
            p.text(x + 2, bottom + 4, MOVES[k].0, 1, SUBTEXT);
        }
        let centre = x0 + (4 * BAR - Picture::text_width(&name, 1) as i64) / 2;
        p.text(centre, bottom + 14, name, 1, INK);
        right = x0 + 4 * BAR;
    }
    rule(p, (axis, bottom), (right, bottom));
    let deviations = arm
        .value_deviation
        .iter()
        .map(|v| format!("{v:.3}"))
        .collect::<Vec<_>>()
        .join(" ");
    p.text(
        left,
        bottom + 28,
        format!("|V - mean V| over the rotations: {deviations}"),
        1,
        SUBTEXT,
    );
}
