//! SVG plots of the study: training curves with bands over seeds, and bar charts of action
//! distributions.

use plotters::prelude::*;
use std::error::Error;
use std::path::Path;

/// Colours of the five agents, in the paper's order (seaborn's deep palette).
pub use crate::rliable_plots::PALETTE;

/// One line with its band: `(x, median, low, high)` points.
pub struct Curve {
    /// Legend entry.
    pub name: String,
    /// Points in increasing `x`.
    pub points: Vec<(f64, f64, f64, f64)>,
}

/// An axis label for a step count.
fn steps_label(x: f64) -> String {
    match x.abs() {
        v if v >= 1e6 => format!("{:.1}M", x / 1e6),
        v if v >= 1e4 => format!("{:.0}k", x / 1e3),
        _ => format!("{x:.0}"),
    }
}

/// Lines with shaded bands, one colour each; `y_range` fixes the vertical axis (otherwise
/// it fits the data).
pub fn curves(
    path: &Path,
    title: &str,
    y_label: &str,
    y_range: Option<(f64, f64)>,
    curves: &[Curve],
) -> Result<(), Box<dyn Error>> {
    let root = SVGBackend::new(path, (720, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let points = curves.iter().flat_map(|c| c.points.iter());
    let (mut x_max, mut y_min, mut y_max) = (1.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for &(x, _, lo, hi) in points {
        x_max = x_max.max(x);
        y_min = y_min.min(lo);
        y_max = y_max.max(hi);
    }
    if !y_min.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    if let Some(range) = y_range {
        (y_min, y_max) = range;
    }
    let pad = ((y_max - y_min) * 0.05).max(1e-3);
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, (y_min - pad)..(y_max + pad))?;
    chart
        .configure_mesh()
        .x_desc("environment steps")
        .y_desc(y_label)
        .x_label_formatter(&|x| steps_label(*x))
        .draw()?;
    for (i, curve) in curves.iter().enumerate() {
        let colour = PALETTE[i % PALETTE.len()];
        let band: Vec<(f64, f64)> = curve
            .points
            .iter()
            .map(|p| (p.0, p.3))
            .chain(curve.points.iter().rev().map(|p| (p.0, p.2)))
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            band,
            colour.mix(0.2).filled(),
        )))?;
        chart
            .draw_series(LineSeries::new(
                curve.points.iter().map(|p| (p.0, p.1)),
                colour.stroke_width(2),
            ))?
            .label(&curve.name)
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

/// One panel of a bar chart: groups of bars (e.g. one group per rotation, one bar per
/// action).
pub struct BarPanel {
    /// Title of the panel.
    pub title: String,
    /// `groups[g][b]`: height of bar `b` in group `g`.
    pub groups: Vec<Vec<f64>>,
}

/// Panels side by side; bars coloured by their index, with `bar_names` in the legend.
pub fn bars(
    path: &Path,
    panels: &[BarPanel],
    group_names: &[String],
    bar_names: &[&str],
) -> Result<(), Box<dyn Error>> {
    let root = SVGBackend::new(path, (260 * panels.len().max(1) as u32, 300)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for (panel, area) in panels.iter().zip(areas) {
        let bars_per_group = panel.groups.first().map_or(1, Vec::len).max(1);
        let width = panel.groups.len() * (bars_per_group + 1);
        let mut chart = ChartBuilder::on(&area)
            .caption(&panel.title, ("sans-serif", 16))
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(35)
            .build_cartesian_2d(0.0..width as f64, 0.0..1.0)?;
        chart.configure_mesh().disable_x_mesh().x_labels(0).draw()?;
        for (g, group) in panel.groups.iter().enumerate() {
            for (b, &height) in group.iter().enumerate() {
                let x = (g * (bars_per_group + 1) + b) as f64;
                let colour = PALETTE[b % PALETTE.len()];
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x, 0.0), (x + 0.9, height)],
                    colour.filled(),
                )))?;
            }
            let centre = (g * (bars_per_group + 1)) as f64 + bars_per_group as f64 / 2.0;
            let (px, py) = chart.backend_coord(&(centre, 0.0));
            let (ox, oy) = area.get_base_pixel();
            let name = group_names.get(g).cloned().unwrap_or_default();
            area.draw(&Text::new(
                name,
                (px - ox - 12, py - oy + 6),
                ("sans-serif", 12),
            ))?;
        }
    }
    let legend = bar_names
        .iter()
        .enumerate()
        .map(|(i, n)| {
            format!(
                "{}: {n}",
                ["blue", "orange", "green", "red", "purple"][i % 5]
            )
        })
        .collect::<Vec<_>>()
        .join(", ");
    root.draw(&Text::new(legend, (10, 285), ("sans-serif", 12)))?;
    root.present()?;
    Ok(())
}
