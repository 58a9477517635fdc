//! `robopt cost`: the robust (or deterministic) cost of one design, corner
//! by corner.

use std::fmt::Write as _;

use robopt_worker::CostModel;
use serde_json::json;

use super::common::{describe_task, design_json, problem_of};
use crate::cli::CostArgs;
use crate::input::parse_design;
use crate::report::reconstructed_note;
use crate::RunError;

/// `robopt cost`: the robust (or deterministic) cost of one design.
pub fn cost(args: &CostArgs) -> Result<String, RunError> {
    let loaded = problem_of(&args.problem)?;
    let problem = &loaded.problem;
    let design = parse_design(&args.design, "--design")?;
    let evaluation = CostModel::new(problem, args.seed).evaluate(design, 0);
    let feasible = evaluation.feasibility.is_feasible();
    if args.json {
        let value = json!({
            "feasible": feasible,
            "violation": evaluation.feasibility.violation,
            "reasons": evaluation.feasibility.reasons,
            "design": design_json(&design),
            "corner_designs": evaluation.corner_designs.iter().map(design_json).collect::<Vec<_>>(),
            "corner_errors_m": evaluation.corner_errors_m,
            "mean_error_m": evaluation.mean_error_m,
            "deterministic": problem.is_deterministic(),
            "seed": args.seed,
            "problem_source": loaded.source,
            "problem": problem,
            "note": reconstructed_note(problem),
        });
        return Ok(serde_json::to_string_pretty(&value).unwrap_or_default());
    }
    let mut out = String::new();
    let _ = writeln!(out, "task      {} ({})", loaded.source, describe_task(problem));
    let _ = writeln!(out, "design    {design}");
    let _ = writeln!(
        out,
        "feasible  {}",
        if feasible {
            "yes".to_string()
        } else {
            format!("no (violation {:.6})", evaluation.feasibility.violation)
        }
    );
    for reason in &evaluation.feasibility.reasons {
        let _ = writeln!(out, "          {reason}");
    }
    let kind = if problem.is_deterministic() {
        "deterministic: one nominal simulation, no disturbance"
    } else {
        "L8 corners, ±tolerance, each with its own disturbance"
    };
    let _ = writeln!(out, "corners   {kind}");
    for (i, d) in evaluation.corner_designs.iter().enumerate() {
        let error = evaluation
            .corner_errors_m
            .get(i)
            .map_or("-".to_string(), |e| format!("{e:.6e} m"));
        let _ = writeln!(
            out,
            "  {:>2}  l1 {:.6}  l2 {:.6}  m1 {:.6}  m2 {:.6}  error {error}",
            i + 1,
            d.l1,
            d.l2,
            d.m1,
            d.m2
        );
    }
    match evaluation.mean_error_m {
        Some(mean) => {
            let _ = writeln!(out, "cost      {mean:.6e} m (mean error, seed {})", args.seed);
        }
        None => {
            let _ = writeln!(out, "cost      none: the design cannot reach the task");
        }
    }
    if let Some(note) = reconstructed_note(problem) {
        let _ = writeln!(out, "note      {note}");
    }
    Ok(out)
}
