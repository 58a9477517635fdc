//! Cost per generation, one line per series: a run's best and mean cost,
//! or the study's tasks side by side.

use std::path::Path;

use plotters::prelude::*;

use super::axis::CostAxis;
use super::frame::{
    beside_legend, cost_chart, draw_frame, draw_legend, font, frame_of, legend_size, render, write_svg, Area,
    CountAxis, Drawn, LegendEntry, Mark, LEGEND_GAP, PALETTE, TITLE_PX,
};
use crate::run::GenerationRecord;
use crate::RunError;

/// One line of a history figure.
pub struct Series {
    pub label: String,
    /// (generation, cost in m); a non-finite cost is left out.
    pub points: Vec<(f64, f64)>,
    pub colour: RGBColor,
    pub dashed: bool,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>, colour: RGBColor, dashed: bool) -> Self {
        Series {
            label: label.into(),
            points,
            colour,
            dashed,
        }
    }
}

/// Size of a history figure, px.
pub const HISTORY_SIZE: (u32, u32) = (1000, 620);

/// What a cost axis of this crate's figures measures.
pub const COST_QUANTITY: &str = "mean final error at the destination";

/// The points of `s` that can be drawn.
fn finite(s: &Series) -> impl Iterator<Item = (f64, f64)> + '_ {
    s.points.iter().copied().filter(|p| p.0.is_finite() && p.1.is_finite())
}

/// The SVG of [`cost_history`].
pub fn cost_history_svg(title: &str, series: &[Series]) -> Result<String, RunError> {
    let cost = CostAxis::fit(series.iter().flat_map(|s| finite(s).map(|p| p.1)));
    let generations = CountAxis::fit(series.iter().flat_map(|s| finite(s).map(|p| p.0)));
    let entries: Vec<LegendEntry> = series
        .iter()
        .map(|s| {
            LegendEntry::new(
                s.label.clone(),
                Mark::Line {
                    colour: s.colour,
                    dashed: s.dashed,
                },
            )
        })
        .collect();
    render("the cost history", HISTORY_SIZE, |root: &Area| -> Drawn {
        let body = root.titled(title, font(TITLE_PX))?;
        let (legend_w, _) = legend_size(&entries);
        let (left, _) = beside_legend(&body, legend_w);
        let mut chart = cost_chart(&left, &generations, "generation", &cost, &cost.title(COST_QUANTITY))?;
        for s in series {
            let style = s.colour.stroke_width(2);
            let points: Vec<(f64, f64)> = finite(s).filter_map(|(g, c)| Some((g, cost.coord(c)?))).collect();
            if points.len() == 1 {
                // One generation: a line of one point draws nothing.
                chart.draw_series(points.iter().map(|&p| Circle::new(p, 4, s.colour.filled())))?;
            } else if s.dashed {
                chart.draw_series(DashedLineSeries::new(points, 8, 5, style))?;
            } else {
                chart.draw_series(LineSeries::new(points, style))?;
            }
        }
        let frame = frame_of(chart.plotting_area().get_pixel_range());
        draw_frame(root, frame)?;
        draw_legend(root, (frame[1].0 + LEGEND_GAP, frame[0].1), &entries)?;
        Ok(())
    })
}

/// Cost per generation, one line per series. The cost axis is linear, or
/// logarithmic (and says so) when the costs span more than a factor of
/// ten; the legend stands right of the plot.
pub fn cost_history(path: &Path, title: &str, series: &[Series]) -> Result<(), RunError> {
    write_svg(path, &cost_history_svg(title, series)?)
}

/// The title of a run's history: task, optimizer and seed.
pub fn run_title(task: &str, optimizer: &str, seed: u64) -> String {
    format!("{task} — {}, seed {seed}", optimizer.to_uppercase())
}

/// The two series of one run: best cost so far and population mean.
pub fn run_series(history: &[GenerationRecord]) -> [Series; 2] {
    let best = history.iter().map(|r| (r.generation as f64, r.best_cost_m)).collect();
    let mean = history.iter().map(|r| (r.generation as f64, r.mean_cost_m)).collect();
    [
        Series::new("best cost so far", best, PALETTE[0], false),
        Series::new("population mean (feasible)", mean, PALETTE[1], true),
    ]
}

/// The figure of one run: best and mean cost per generation.
pub fn run_history(path: &Path, title: &str, history: &[GenerationRecord]) -> Result<(), RunError> {
    cost_history(path, title, &run_series(history))
}
