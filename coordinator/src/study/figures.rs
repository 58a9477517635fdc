//! The study's figures: the optimizers compared per case (median and
//! interquartile band over seeds), for the source study's cases also the
//! median cost histories per trajectory law and optimizer and the
//! deterministic cases, and the reported arm moving with its error at the
//! destination.

use std::path::Path;

use robopt_protocol::Problem;

use crate::plot::{self, Abscissa, Series, PALETTE};
use crate::RunError;

use super::report::{entry, StudyEntry, StudyReport};

/// The median best cost over seeds per generation.
fn median_history(e: &StudyEntry) -> Vec<(f64, f64)> {
    let seeds: Vec<Vec<(f64, f64)>> = e
        .seed_runs
        .iter()
        .map(|r| r.history.iter().map(|g| (g.generation as f64, g.best_cost_m)).collect())
        .collect();
    plot::seed_quartiles(&seeds)
        .into_iter()
        .map(|(x, [_, median, _])| (x, median))
        .collect()
}

/// Writes every figure of `study` (whose cases are `cases`) into `out`.
pub(crate) fn write_figures(out: &Path, study: &StudyReport, cases: &[(String, Problem)]) -> Result<(), RunError> {
    for (case, problem) in cases {
        let optimizers: Vec<plot::OptimizerRuns> = study
            .optimizers
            .iter()
            .filter_map(|o| entry(study, case, o).map(|e| (o.to_uppercase(), e.seed_histories())))
            .collect();
        if optimizers.is_empty() {
            continue;
        }
        let names: Vec<&str> = optimizers.iter().map(|(name, _)| name.as_str()).collect();
        let listed = match names.split_last() {
            Some((last, rest)) if !rest.is_empty() => format!("{} and {last}", rest.join(", ")),
            _ => names.join(""),
        };
        let title = format!("{case}: {listed}, best cost per function evaluation");
        let name = if study.is_paper() {
            format!("compare-{case}.svg")
        } else {
            "compare.svg".to_string()
        };
        plot::optimizer_comparison(&out.join(name), &title, Abscissa::Evaluations, &optimizers)?;
        // The reported design of every optimizer of one's own problem; of
        // the first for each of the study's robust cases.
        for (i, optimizer) in study.optimizers.iter().enumerate() {
            let Some(e) = entry(study, case, optimizer) else {
                continue;
            };
            let wanted = !study.is_paper() || (i == 0 && !problem.is_deterministic());
            if wanted {
                let name = if study.is_paper() {
                    format!("arm-{case}-{optimizer}.svg")
                } else {
                    format!("arm-{optimizer}.svg")
                };
                plot::arm_motion(&out.join(name), problem, &e.best_design.values, e.seed)?;
            }
        }
    }
    if !study.is_paper() {
        return Ok(());
    }
    for law in ["cubic", "quintic"] {
        for optimizer in &study.optimizers {
            let series: Vec<Series> = study
                .entries
                .iter()
                .filter(|e| &e.optimizer == optimizer && e.case.starts_with(&format!("{law}-")))
                .enumerate()
                .map(|(i, e)| {
                    Series::new(
                        format!("task {}", e.case.trim_start_matches(&format!("{law}-"))),
                        median_history(e),
                        PALETTE[i % PALETTE.len()],
                        false,
                    )
                })
                .collect();
            let title = format!(
                "{law} trajectories, {}: median best cost over {} seeds per generation",
                optimizer.to_uppercase(),
                study.seeds
            );
            plot::cost_history(&out.join(format!("history-{law}-{optimizer}.svg")), &title, &series)?;
        }
        let det: Vec<Series> = study
            .optimizers
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                entry(study, &format!("det-{law}"), o).map(|e| {
                    Series::new(
                        o.to_uppercase(),
                        median_history(e),
                        PALETTE[i % PALETTE.len()],
                        i % 2 == 1,
                    )
                })
            })
            .collect();
        let title = format!(
            "deterministic case, {law} trajectory: median computational error over {} seeds",
            study.seeds
        );
        plot::cost_history(&out.join(format!("history-det-{law}.svg")), &title, &det)?;
    }
    Ok(())
}
