//! `robopt cost`: the robust (or deterministic) cost of one design, corner
//! by corner.

use robopt_worker::CostModel;
use serde_json::json;

use super::common::{design_json, json_report, subject, Subject, TextReport};
use crate::cli::CostArgs;
use crate::RunError;

/// `robopt cost`: the robust (or deterministic) cost of one design.
pub fn cost(args: &CostArgs) -> Result<String, RunError> {
    let Subject { loaded, design, seed } = subject(&args.problem, &args.design, args.seed)?;
    let problem = &loaded.problem;
    let evaluation = CostModel::new(problem, seed).evaluate(design, 0);
    let feasible = evaluation.feasibility.is_feasible();
    if args.json {
        let fields = json!({
            "feasible": feasible,
            "violation": evaluation.feasibility.violation,
            "reasons": evaluation.feasibility.reasons,
            "design": design_json(&design),
            "corner_designs": evaluation.corner_designs.iter().map(design_json).collect::<Vec<_>>(),
            "corner_errors_m": evaluation.corner_errors_m,
            "mean_error_m": evaluation.mean_error_m,
            "deterministic": problem.is_deterministic(),
        });
        return Ok(json_report(fields, &loaded, seed));
    }
    let mut text = TextReport::new(&loaded);
    text.line("design", design);
    text.line(
        "feasible",
        if feasible {
            "yes".to_string()
        } else {
            format!("no (violation {:.6})", evaluation.feasibility.violation)
        },
    );
    for reason in &evaluation.feasibility.reasons {
        text.more(reason);
    }
    let kind = if problem.is_deterministic() {
        "deterministic: one nominal simulation, no disturbance"
    } else {
        "L8 corners, ±tolerance, each with its own disturbance"
    };
    text.line("corners", kind);
    for (i, d) in evaluation.corner_designs.iter().enumerate() {
        let error = evaluation
            .corner_errors_m
            .get(i)
            .map_or("-".to_string(), |e| format!("{e:.6e} m"));
        text.more(format_args!(
            "{:>2}  l1 {:.6}  l2 {:.6}  m1 {:.6}  m2 {:.6}  error {error}",
            i + 1,
            d.l1,
            d.l2,
            d.m1,
            d.m2
        ));
    }
    match evaluation.mean_error_m {
        Some(mean) => text.line("cost", format_args!("{mean:.6e} m (mean error, seed {})", seed)),
        None => text.line("cost", "none: the design cannot reach the task"),
    }
    Ok(text.finish())
}
