//! SVG plots of `rliable`'s figures (Agarwal et al., NeurIPS 2021): interval estimates of
//! aggregate scores, performance profiles with bands, and probabilities of improvement.
//!
//! Plain data in, one SVG file out; the numbers come from `symrl_examples::stats`.

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::error::Error;
use std::path::Path;

/// Colours by position, in the order the agents (or pairs) are listed: seaborn's deep
/// palette, in every figure of the examples, so that agents keep their colours.
pub const PALETTE: [RGBColor; 5] = [
    RGBColor(76, 114, 176),
    RGBColor(221, 132, 82),
    RGBColor(85, 168, 104),
    RGBColor(196, 78, 82),
    RGBColor(129, 114, 179),
];

/// The coordinates of a panel of horizontal bars: values across, rows (at integers) up.
type BarCoord = Cartesian2d<RangedCoordf64, RangedCoordf64>;

/// Pixels beside a chart for row names at 14 px (estimated: plotters has no font metrics
/// without `ttf`); none without names.
fn names_width<S: AsRef<str>>(names: &[S]) -> u32 {
    names
        .iter()
        .map(|s| s.as_ref().chars().count() as u32)
        .max()
        .map_or(0, |chars| (chars * 8).max(40) + 12)
}

/// Writes `label` centred in a strip along the bottom of `root` (`height` pixels high) and
/// returns the area above it.
fn with_footer<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (width, height): (u32, u32),
    label: &str,
) -> Result<DrawingArea<DB, Shift>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let (body, footer) = root.split_vertically(height - 24);
    let style =
        TextStyle::from(("sans-serif", 15).into_font()).pos(Pos::new(HPos::Center, VPos::Top));
    footer.draw(&Text::new(label.to_owned(), ((width / 2) as i32, 2), style))?;
    Ok(body)
}

/// The horizontal range of intervals `[lo, hi]` with a margin; `(0, 1)` when empty.
fn x_range(intervals: impl Iterator<Item = (f64, f64)>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for (l, h) in intervals {
        lo = lo.min(l);
        hi = hi.max(h);
    }
    if !lo.is_finite() || !hi.is_finite() {
        return (0.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-3);
    (lo - pad, hi + pad)
}

/// Row `i` of `n` from the top, as a vertical coordinate (row 0 highest).
fn row_y(i: usize, n: usize) -> f64 {
    (n - 1 - i) as f64
}

/// One row of horizontal interval bars: a bar from `lo` to `hi` in `colour`, a black tick
/// at `point`.
fn interval_bar<DB: DrawingBackend>(
    chart: &mut ChartContext<'_, DB, BarCoord>,
    y: f64,
    (point, lo, hi): (f64, f64, f64),
    colour: RGBColor,
) -> Result<(), Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let h = 0.3;
    chart.draw_series(std::iter::once(Rectangle::new(
        [(lo, y - h), (hi, y + h)],
        colour.mix(0.75).filled(),
    )))?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(point, y - 1.2 * h), (point, y + 1.2 * h)],
        BLACK.mix(0.7).stroke_width(2),
    )))?;
    Ok(())
}

/// Builds the chart of one panel of horizontal bars on `area` of `root`: `rows` rows, `x`
/// from `x_min` to `x_max`, the rows named (top row first) on the left by `left` and on the
/// right by `right` (no names when empty).
fn bar_chart<'a, DB: DrawingBackend, S: AsRef<str>>(
    root: &DrawingArea<DB, Shift>,
    area: &'a DrawingArea<DB, Shift>,
    title: &str,
    (x_min, x_max): (f64, f64),
    (left, right): (&[S], &[S]),
    rows: usize,
) -> Result<ChartContext<'a, DB, BarCoord>, Box<dyn Error>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(names_width(left))
        .right_y_label_area_size(names_width(right))
        .build_cartesian_2d(x_min..x_max, -0.6..(rows as f64 - 0.4))?;
    chart
        .configure_mesh()
        .disable_y_mesh()
        .y_labels(0)
        .x_labels(6)
        .light_line_style(BLACK.mix(0.04))
        .label_style(("sans-serif", 14))
        .draw()?;
    // Row names beside the plotting area, at the rows' centres.
    let font = ("sans-serif", 14).into_font();
    for (names, x, gap, h) in [
        (left, x_min, -8, HPos::Right),
        (right, x_max, 8, HPos::Left),
    ] {
        let style = TextStyle::from(font.clone()).pos(Pos::new(h, VPos::Center));
        for (i, name) in names.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(x, row_y(i, rows)));
            root.draw(&Text::new(
                name.as_ref().to_owned(),
                (px + gap, py),
                style.clone(),
            ))?;
        }
    }
    Ok(chart)
}

/// Interval estimates, `rliable`'s `plot_interval_estimates`: one panel per metric (e.g.
/// "IQM", "Mean", "Optimality gap"), side by side, one row per agent (named on the first
/// panel), a bar over the confidence interval and a tick at the point estimate.
///
/// `metrics[k] = (metric name, rows)`, `rows[i] = (agent, point, lo, hi)`; every metric
/// lists the same agents in the same order. `x_label` goes under the panels.
///
/// # Errors
/// Any error of the SVG backend or of writing `path`.
pub fn interval_estimates<S, R>(
    path: &Path,
    x_label: &str,
    metrics: &[(&str, R)],
) -> Result<(), Box<dyn Error>>
where
    S: AsRef<str>,
    R: AsRef<[(S, f64, f64, f64)]>,
{
    let agents: Vec<&str> = metrics
        .first()
        .map(|(_, rows)| rows.as_ref().iter().map(|r| r.0.as_ref()).collect())
        .unwrap_or_default();
    let n = agents.len().max(1);
    let names_px = names_width(&agents);
    let panels = metrics.len().max(1) as u32;
    let size = (names_px + 300 * panels, 90 + 40 * n as u32);
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let body = with_footer(&root, size, x_label)?;
    let (first, rest) = body.split_horizontally(names_px + 300);
    let mut areas = vec![first];
    areas.extend(rest.split_evenly((1, metrics.len().saturating_sub(1).max(1))));
    let none: [&str; 0] = [];
    for (k, ((metric, rows), area)) in metrics.iter().zip(&areas).enumerate() {
        let rows = rows.as_ref();
        let range = x_range(rows.iter().map(|r| (r.2.min(r.1), r.3.max(r.1))));
        let left: &[&str] = if k == 0 { &agents } else { &none };
        let mut chart = bar_chart(&root, area, metric, range, (left, &none), rows.len())?;
        for (i, row) in rows.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            interval_bar(
                &mut chart,
                row_y(i, rows.len()),
                (row.1, row.2, row.3),
                colour,
            )?;
        }
    }
    root.present()?;
    Ok(())
}

/// Performance profiles, `rliable`'s `plot_performance_profiles`: for each agent the
/// fraction of runs with a score above `tau`, a line with its confidence band.
///
/// `curves[i] = (agent, points)`, `points[j] = (tau, fraction, lo, hi)` in increasing `tau`.
/// `x_label` names the score (e.g. "solved ratio (τ)").
///
/// # Errors
/// Any error of the SVG backend or of writing `path`.
pub fn performance_profiles<S, P>(
    path: &Path,
    title: &str,
    x_label: &str,
    curves: &[(S, P)],
) -> Result<(), Box<dyn Error>>
where
    S: AsRef<str>,
    P: AsRef<[(f64, f64, f64, f64)]>,
{
    let axes = Axes {
        x: x_label,
        y: "fraction of runs with score > τ",
        y_range: Some((0.0, 1.0)),
        steps: false,
    };
    banded_curves(path, title, &axes, curves)
}

/// The labels and the vertical range of a chart of curves.
pub struct Axes<'a> {
    /// Under the horizontal axis.
    pub x: &'a str,
    /// Beside the vertical axis.
    pub y: &'a str,
    /// The vertical range shown (fitted to the bands when `None`).
    pub y_range: Option<(f64, f64)>,
    /// Whether `x` counts environment steps (labelled `10k`, `1.2M`).
    pub steps: bool,
}

/// A tick label for a step count.
fn steps_label(x: f64) -> String {
    match x.abs() {
        v if v >= 1e6 => format!("{:.1}M", x / 1e6),
        v if v >= 1e4 => format!("{:.0}k", x / 1e3),
        _ => format!("{x:.0}"),
    }
}

/// A point of a curve with its band: `(x, y, lo, hi)`.
pub type BandPoint = (f64, f64, f64, f64);

/// A named curve with its band, in increasing `x`.
pub type Banded = (String, Vec<BandPoint>);

/// Lines with shaded bands, one colour each (learning curves with their intervals,
/// performance profiles): `curves[i] = (name, points)`, `points[j] = (x, y, lo, hi)` in
/// increasing `x`.
///
/// # Errors
/// Any error of the SVG backend or of writing `path`.
pub fn banded_curves<S, P>(
    path: &Path,
    title: &str,
    axes: &Axes,
    curves: &[(S, P)],
) -> Result<(), Box<dyn Error>>
where
    S: AsRef<str>,
    P: AsRef<[(f64, f64, f64, f64)]>,
{
    let root = SVGBackend::new(path, (720, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let points = curves.iter().flat_map(|(_, p)| p.as_ref().iter());
    let (mut x_min, mut x_max) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut y_min, mut y_max) = (f64::INFINITY, f64::NEG_INFINITY);
    for &(x, _, lo, hi) in points {
        (x_min, x_max) = (x_min.min(x), x_max.max(x));
        (y_min, y_max) = (y_min.min(lo), y_max.max(hi));
    }
    if x_min >= x_max || !x_min.is_finite() {
        (x_min, x_max) = if x_min.is_finite() {
            (x_min - 0.5, x_min + 0.5)
        } else {
            (0.0, 1.0)
        };
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    if let Some(range) = axes.y_range {
        (y_min, y_max) = range;
    }
    let pad = ((y_max - y_min) * 0.05).max(1e-3);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(x_min..x_max, (y_min - pad)..(y_max + pad))?;
    let steps = |x: &f64| steps_label(*x);
    let plain = |x: &f64| format!("{x}");
    let formatter: &dyn Fn(&f64) -> String = if axes.steps { &steps } else { &plain };
    chart
        .configure_mesh()
        .x_desc(axes.x)
        .y_desc(axes.y)
        .x_label_formatter(formatter)
        .label_style(("sans-serif", 14))
        .light_line_style(BLACK.mix(0.05))
        .draw()?;
    for (i, (name, points)) in curves.iter().enumerate() {
        let points = points.as_ref();
        let colour = PALETTE[i % PALETTE.len()];
        let band: Vec<(f64, f64)> = points
            .iter()
            .map(|p| (p.0, p.3))
            .chain(points.iter().rev().map(|p| (p.0, p.2)))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            band,
            colour.mix(0.2).filled(),
        )))?;
        chart
            .draw_series(LineSeries::new(
                points.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))?
            .label(name.as_ref())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()?;
    root.present()?;
    Ok(())
}

/// Probabilities of improvement, `rliable`'s `plot_probability_of_improvement`: one row
/// per pair, agent X named on the left, agent Y on the right, a bar over the confidence
/// interval of `P(X > Y)` and a tick at the estimate, on `[0, 1]` with a dashed line at
/// 1/2 (no difference).
///
/// `pairs[i] = (X, Y, point, lo, hi)`.
///
/// # Errors
/// Any error of the SVG backend or of writing `path`.
pub fn probability_of_improvement<S: AsRef<str>>(
    path: &Path,
    title: &str,
    pairs: &[(S, S, f64, f64, f64)],
) -> Result<(), Box<dyn Error>> {
    let xs: Vec<&str> = pairs.iter().map(|p| p.0.as_ref()).collect();
    let ys: Vec<&str> = pairs.iter().map(|p| p.1.as_ref()).collect();
    let size = (
        names_width(&xs) + names_width(&ys) + 360,
        110 + 36 * pairs.len().max(1) as u32,
    );
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    let body = with_footer(&root, size, "P(X > Y)")?;
    let rows = pairs.len();
    let mut chart = bar_chart(&root, &body, title, (0.0, 1.0), (&xs, &ys), rows)?;
    chart.draw_series(DashedLineSeries::new(
        [(0.5, -0.6), (0.5, rows as f64 - 0.4)],
        6,
        4,
        BLACK.mix(0.5).stroke_width(1),
    ))?;
    for (i, pair) in pairs.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        interval_bar(&mut chart, row_y(i, rows), (pair.2, pair.3, pair.4), colour)?;
    }
    root.present()?;
    Ok(())
}
