//! SVG plots of the study: training curves with bands over seeds, and bar charts of action
//! distributions.

use plotters::prelude::*;
use std::error::Error;
use std::path::Path;

/// Colours of the five agents, in the paper's order (seaborn's deep palette).
pub use crate::rliable_plots::PALETTE;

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
