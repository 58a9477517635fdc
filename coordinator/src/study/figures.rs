//! The study's figures: cost histories per trajectory law and optimizer,
//! the deterministic cases, DE against GA per case, and the optimal arm
//! moving.

use std::path::Path;

use robopt_protocol::paper::{self};

use crate::plot::{self, Abscissa, Series, PALETTE};
use crate::RunError;

use super::report::{entry, StudyEntry, StudyReport};

/// Writes every figure of `study` into `out`.
pub(crate) fn write_figures(out: &Path, study: &StudyReport) -> Result<(), RunError> {
    for (name, law) in [("cubic", "cubic"), ("quintic", "quintic")] {
        for optimizer in ["de", "ga"] {
            let series: Vec<Series> = study
                .entries
                .iter()
                .filter(|e| e.optimizer == optimizer && e.case.starts_with(&format!("{law}-")))
                .enumerate()
                .map(|(i, e)| {
                    let points = e
                        .best_history
                        .iter()
                        .map(|r| (r.generation as f64, r.best_cost_m))
                        .collect();
                    Series::new(
                        format!("task {}", e.case.trim_start_matches(&format!("{law}-"))),
                        points,
                        PALETTE[i % 8],
                        false,
                    )
                })
                .collect();
            let title = format!(
                "{} trajectories, {} (best seed): best cost per generation",
                name,
                optimizer.to_uppercase()
            );
            plot::cost_history(&out.join(format!("history-{name}-{optimizer}.svg")), &title, &series)?;
        }
        let det: Vec<Series> = ["de", "ga"]
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                entry(study, &format!("det-{law}"), o).map(|e| {
                    let points = e
                        .best_history
                        .iter()
                        .map(|r| (r.generation as f64, r.best_cost_m))
                        .collect();
                    Series::new(o.to_uppercase(), points, PALETTE[i], i == 1)
                })
            })
            .collect();
        let title = format!("deterministic case, {name} trajectory: computational error per generation");
        plot::cost_history(&out.join(format!("history-det-{name}.svg")), &title, &det)?;
    }
    for case in paper::case_names() {
        let optimizers: Vec<plot::OptimizerRuns> = ["de", "ga"]
            .iter()
            .filter_map(|o| entry(study, &case, o).map(|e| (o.to_uppercase(), seed_histories(e))))
            .collect();
        if optimizers.is_empty() {
            continue;
        }
        let shown = optimizers.iter().map(|(_, seeds)| seeds.len()).max().unwrap_or(0);
        let which = if shown < study.seeds {
            format!(" (best of {} seeds only)", study.seeds)
        } else {
            String::new()
        };
        let title = format!("{case}: DE and GA, best cost per function evaluation{which}");
        plot::optimizer_comparison(
            &out.join(format!("compare-{case}.svg")),
            &title,
            Abscissa::Evaluations,
            &optimizers,
        )?;
    }
    if let (Some(e), Ok(problem)) = (entry(study, "cubic-i", "de"), paper::case("paper:cubic-i")) {
        plot::arm_motion(&out.join("arm-cubic-i-de.svg"), &problem, e.best_design, e.seed)?;
    }
    Ok(())
}

/// The (NOF, best cost) histories of `e`'s seeds. A StudyEntry keeps only
/// its best seed's history (study/runs.rs drops the others), so until it
/// keeps them all the band over seeds has that one seed.
fn seed_histories(e: &StudyEntry) -> Vec<Vec<(f64, f64)>> {
    vec![e.best_history.iter().map(|r| (r.nof as f64, r.best_cost_m)).collect()]
}
