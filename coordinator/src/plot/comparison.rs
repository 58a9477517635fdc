//! Optimizers side by side over seeds: per optimizer, the median best cost
//! over its seeds as a line and the interquartile range (25–75 %) shaded.

use std::path::Path;

use plotters::prelude::*;

use super::axis::CostAxis;
use super::frame::{
    beside_legend, cost_chart, draw_frame, draw_legend, font, frame_of, legend_size, render, write_svg, Area,
    CountAxis, Drawn, LegendEntry, Mark, BAND_OPACITY, LEGEND_GAP, PALETTE, TITLE_PX,
};
use super::history::{COST_QUANTITY, HISTORY_SIZE};
use crate::stats::quantile;
use crate::RunError;

/// What the horizontal axis of a comparison counts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Abscissa {
    Generation,
    /// Function evaluations (NOF): fair between optimizers that cost
    /// different numbers of candidates per generation.
    Evaluations,
    /// Simulations each candidate's cost takes (an estimator's budget).
    Simulations,
}

impl Abscissa {
    pub fn title(self) -> &'static str {
        match self {
            Abscissa::Generation => "generation",
            Abscissa::Evaluations => "function evaluations (NOF)",
            Abscissa::Simulations => "simulations per candidate",
        }
    }
}

/// One optimizer's runs: its name and one history per seed, each a list
/// of (generation or NOF, best cost so far in m), ascending in x.
pub type OptimizerRuns = (String, Vec<Vec<(f64, f64)>>);

/// The 25 %, 50 % and 75 % quantiles (type 7) over seeds of one
/// optimizer's best cost, at each x where every seed has a value: the
/// union of the seeds' x from the last seed's first x to the first seed's
/// last, each seed contributing its latest value at or before x (a best
/// cost so far holds between records). Non-finite costs are left out of
/// the quantiles; an x with none left is skipped.
pub fn seed_quartiles(seeds: &[Vec<(f64, f64)>]) -> Vec<(f64, [f64; 3])> {
    let runs: Vec<&Vec<(f64, f64)>> = seeds.iter().filter(|s| !s.is_empty()).collect();
    if runs.is_empty() {
        return Vec::new();
    }
    let from = runs.iter().map(|s| s[0].0).fold(f64::NEG_INFINITY, f64::max);
    let to = runs.iter().map(|s| s[s.len() - 1].0).fold(f64::INFINITY, f64::min);
    let mut xs: Vec<f64> = runs
        .iter()
        .flat_map(|s| s.iter().map(|p| p.0))
        .filter(|x| (from..=to).contains(x))
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    xs.into_iter()
        .filter_map(|x| {
            let at: Vec<f64> = runs
                .iter()
                .filter_map(|s| s.iter().take_while(|p| p.0 <= x).last().map(|p| p.1))
                .filter(|c| c.is_finite())
                .collect();
            (!at.is_empty()).then(|| (x, [quantile(&at, 0.25), quantile(&at, 0.5), quantile(&at, 0.75)]))
        })
        .collect()
}

/// The SVG of [`optimizer_comparison`].
pub fn optimizer_comparison_svg(
    title: &str,
    abscissa: Abscissa,
    optimizers: &[OptimizerRuns],
) -> Result<String, RunError> {
    comparison_svg(title, abscissa, COST_QUANTITY, optimizers)
}

/// Series compared over seeds (optimizers, estimators): per series the
/// median over its seeds of `quantity` (m) as a line and its interquartile
/// range shaded.
pub fn comparison_svg(
    title: &str,
    abscissa: Abscissa,
    quantity: &str,
    optimizers: &[OptimizerRuns],
) -> Result<String, RunError> {
    let quartiles: Vec<Vec<(f64, [f64; 3])>> = optimizers.iter().map(|(_, seeds)| seed_quartiles(seeds)).collect();
    let cost = CostAxis::fit(quartiles.iter().flatten().flat_map(|(_, q)| q.iter().copied()));
    let x = CountAxis::fit(quartiles.iter().flatten().map(|(x, _)| *x));
    let mut entries: Vec<LegendEntry> = optimizers
        .iter()
        .enumerate()
        .map(|(i, (name, seeds))| {
            let n = seeds.iter().filter(|s| !s.is_empty()).count();
            let plural = if n == 1 { "" } else { "s" };
            LegendEntry::new(
                format!("{name}, {n} seed{plural}"),
                Mark::Band {
                    colour: PALETTE[i % PALETTE.len()],
                },
            )
        })
        .collect();
    entries.push(LegendEntry::new("line: median over seeds", Mark::Note));
    entries.push(LegendEntry::new("band: 25–75 % of seeds", Mark::Note));
    render("the optimizer comparison", HISTORY_SIZE, |root: &Area| -> Drawn {
        let body = root.titled(title, font(TITLE_PX))?;
        let (legend_w, _) = legend_size(&entries);
        let (left, _) = beside_legend(&body, legend_w);
        let mut chart = cost_chart(&left, &x, abscissa.title(), &cost, &cost.title(quantity))?;
        let coords = |q: &[(f64, [f64; 3])], k: usize| -> Vec<(f64, f64)> {
            q.iter().filter_map(|(x, v)| Some((*x, cost.coord(v[k])?))).collect()
        };
        for (i, q) in quartiles.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let mut band = coords(q, 2);
            band.extend(coords(q, 0).into_iter().rev());
            if band.len() >= 3 {
                chart.draw_series(std::iter::once(Polygon::new(band, colour.mix(BAND_OPACITY).filled())))?;
            }
        }
        for (i, q) in quartiles.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let median = coords(q, 1);
            if median.len() == 1 {
                // One record: a line of one point draws nothing.
                chart.draw_series(median.iter().map(|&p| Circle::new(p, 4, colour.filled())))?;
            } else {
                chart.draw_series(LineSeries::new(median, colour.stroke_width(3)))?;
            }
        }
        let frame = frame_of(chart.plotting_area().get_pixel_range());
        draw_frame(root, frame)?;
        draw_legend(root, (frame[1].0 + LEGEND_GAP, frame[0].1), &entries)?;
        Ok(())
    })
}

/// Optimizers compared over seeds: per optimizer (name, one history per
/// seed) the median best cost as a line and its interquartile range
/// shaded, one colour each; the legend names each optimizer and its seed
/// count.
pub fn optimizer_comparison(
    path: &Path,
    title: &str,
    abscissa: Abscissa,
    optimizers: &[OptimizerRuns],
) -> Result<(), RunError> {
    write_svg(path, &optimizer_comparison_svg(title, abscissa, optimizers)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quartiles_are_taken_over_seeds_at_each_x() {
        let seeds = vec![
            vec![(0.0, 5.0), (1.0, 4.0), (2.0, 1.0)],
            vec![(0.0, 6.0), (1.0, 2.0), (2.0, 2.0)],
            vec![(0.0, 7.0), (1.0, 3.0), (2.0, 3.0)],
        ];
        let q = seed_quartiles(&seeds);
        assert_eq!(
            q,
            vec![(0.0, [5.5, 6.0, 6.5]), (1.0, [2.5, 3.0, 3.5]), (2.0, [1.5, 2.0, 2.5])]
        );
        assert_eq!(seed_quartiles(&[vec![(3.0, 1.0)]]), vec![(3.0, [1.0, 1.0, 1.0])]);
        assert!(seed_quartiles(&[]).is_empty());
    }

    #[test]
    fn seeds_recorded_at_other_x_hold_their_last_value_over_the_common_span() {
        let seeds = vec![
            vec![(0.0, 4.0), (10.0, 2.0), (20.0, 1.0)],
            vec![(5.0, 3.0), (25.0, 1.0)],
        ];
        let q = seed_quartiles(&seeds);
        let x: Vec<f64> = q.iter().map(|p| p.0).collect();
        assert_eq!(x, vec![5.0, 10.0, 20.0]);
        assert_eq!(q[1].1[1], 2.5, "median of 2 (seed 1 at 10) and 3 (seed 2 since 5)");
        let with_infinite = vec![vec![(0.0, f64::INFINITY), (1.0, 2.0)], vec![(0.0, 3.0), (1.0, 3.0)]];
        assert_eq!(seed_quartiles(&with_infinite)[0], (0.0, [3.0, 3.0, 3.0]));
    }
}
