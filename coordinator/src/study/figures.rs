//! The study's figures: cost histories per trajectory law and optimizer,
//! the deterministic cases, and the optimal arm moving.

use std::path::Path;

use robopt_protocol::paper::{self};

use crate::plot::{self, Series, PALETTE};
use crate::RunError;

use super::report::{entry, StudyReport};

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
    if let (Some(e), Ok(problem)) = (entry(study, "cubic-i", "de"), paper::case("paper:cubic-i")) {
        plot::arm_motion(&out.join("arm-cubic-i-de.svg"), &problem, e.best_design, e.seed)?;
    }
    Ok(())
}
