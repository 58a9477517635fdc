//! `robopt cost`: the robust (or deterministic) cost of one design, corner
//! by corner.

use robopt_worker::CostModel;
use serde_json::json;

use super::common::{json_report, show_design, show_number, subject, Subject, TextReport};
use crate::cli::CostArgs;
use crate::input::design_object;
use crate::RunError;

/// `robopt cost`: the robust (or deterministic) cost of one design.
pub fn cost(args: &CostArgs) -> Result<String, RunError> {
    let Subject { loaded, design, seed } = subject(&args.problem, &args.design, args.seed)?;
    let problem = &loaded.problem;
    crate::prework::check_and_warn(problem, Some(&design))?;
    let evaluation = CostModel::new(problem, seed).evaluate(&design, 0);
    let feasible = evaluation.feasibility.is_feasible();
    if let Some(warning) = crate::report::nominal_warning(problem, evaluation.nominal_error_m, evaluation.mean_error_m)
    {
        eprintln!("warning: {warning}");
    }
    if args.json {
        let fields = json!({
            "feasible": feasible,
            "violation": evaluation.feasibility.violation,
            "reasons": evaluation.feasibility.reasons,
            "design": design_object(problem, &design),
            "array": evaluation.array,
            "columns": evaluation.columns,
            "corner_parameters": evaluation.parameter_names,
            "corner_designs": evaluation.run_parameters,
            "corner_errors_m": evaluation.run_errors_m.iter().map(|e| e.is_finite().then_some(*e)).collect::<Vec<_>>(),
            "diverged_corners": evaluation.diverged_runs,
            "mean_error_m": evaluation.mean_error_m,
            "cost": evaluation.cost,
            "robust": crate::report::robust_json(problem, evaluation.cost),
            "deterministic": problem.is_deterministic(),
        });
        let mut fields = fields;
        merge(
            &mut fields,
            crate::report::nominal_json(problem, evaluation.nominal_error_m, evaluation.mean_error_m),
        );
        return Ok(json_report(fields, &loaded, seed));
    }
    let mut text = TextReport::new(&loaded);
    text.line("design", show_design(problem, &design));
    text.line(
        "feasible",
        if feasible {
            "yes".to_string()
        } else {
            format!("no (violation {})", show_number(evaluation.feasibility.violation))
        },
    );
    for reason in &evaluation.feasibility.reasons {
        text.more(reason);
    }
    let robust = problem.robust();
    let kind = if problem.is_deterministic() {
        "deterministic: one nominal simulation, no disturbance".to_string()
    } else if robust.estimator != robopt_protocol::Estimator::Oa || robust.replicates > 1 {
        let points = match robust.estimator {
            robopt_protocol::Estimator::Oa => format!("the corners of {}", evaluation.array),
            robopt_protocol::Estimator::FullFactorial => "all 2^k corners ±tolerance".to_string(),
            robopt_protocol::Estimator::Mc => "Monte Carlo samples of N(nominal, (tol/3)²)".to_string(),
            robopt_protocol::Estimator::Lhs => "a Latin hypercube over N(nominal, (tol/3)²)".to_string(),
            robopt_protocol::Estimator::Sobol => "scrambled Sobol' points through N(nominal, (tol/3)²)".to_string(),
        };
        format!(
            "{} simulations: {points}, {} replicate{} each, each with its own disturbance",
            evaluation.run_parameters.len(),
            robust.replicates,
            if robust.replicates == 1 { "" } else { "s" }
        )
    } else {
        let columns: Vec<String> = evaluation
            .parameter_names
            .iter()
            .zip(&evaluation.columns)
            .map(|(name, column)| format!("{name}→{column}"))
            .collect();
        format!(
            "{} corners of {} ({}), ±tolerance, each with its own disturbance",
            evaluation.run_parameters.len(),
            evaluation.array,
            columns.join(" ")
        )
    };
    text.line("corners", kind);
    for (i, values) in evaluation.run_parameters.iter().enumerate() {
        let error = match evaluation.run_errors_m.get(i) {
            None => "-".to_string(),
            Some(e) if !e.is_finite() => "diverged".to_string(),
            Some(e) => format!("{e:.6e} m"),
        };
        let parameters: Vec<String> = evaluation
            .parameter_names
            .iter()
            .zip(values)
            .map(|(name, v)| format!("{name} {}", show_number(*v)))
            .collect();
        text.more(format_args!("{:>2}  {}  error {error}", i + 1, parameters.join("  ")));
    }
    match (evaluation.cost, evaluation.mean_error_m) {
        (Some(cost), Some(mean)) if *robust != robopt_protocol::Robust::default() => text.line(
            "cost",
            format_args!(
                "{cost:.6e} {}{} (seed {seed}); mean error {mean:.6e} m",
                robust.objective.unit(),
                super::common::objective_note(problem, cost)
            ),
        ),
        (_, Some(mean)) => text.line("cost", format_args!("{mean:.6e} m (mean error, seed {})", seed)),
        _ if !evaluation.diverged_runs.is_empty() => text.line(
            "cost",
            format_args!(
                "none: the simulation of corner(s) {} diverged (try a smaller dt)",
                evaluation
                    .diverged_runs
                    .iter()
                    .map(|r| (r + 1).to_string())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ),
        _ => text.line("cost", "none: the design cannot reach the task"),
    }
    text.line(
        "nominal error",
        nominal_line(problem, evaluation.nominal_error_m, evaluation.mean_error_m),
    );
    Ok(text.finish())
}

/// The nominal error for people: its value and share, or why there is none.
pub(crate) fn nominal_line(
    problem: &robopt_protocol::Problem,
    nominal_error_m: Option<f64>,
    mean_error_m: Option<f64>,
) -> String {
    let measure = problem.error_measure();
    let what = if measure == robopt_protocol::ErrorMeasure::Spread {
        "the design itself, no tolerance and no disturbance: its final error, the bias the spread leaves out"
            .to_string()
    } else {
        format!("the design itself, no tolerance and no disturbance ({measure} error)")
    };
    match nominal_error_m {
        None => "none: the design cannot be simulated".to_string(),
        Some(e) if !e.is_finite() => format!("diverged: {what}"),
        Some(e) => match mean_error_m {
            Some(mean) if mean > 0.0 && mean.is_finite() && measure != robopt_protocol::ErrorMeasure::Spread => {
                format!("{e:.6e} m = {} of the mean error: {what}", percent(e / mean))
            }
            _ => format!("{e:.6e} m: {what}"),
        },
    }
}

/// A share as a percentage: whole above 10 %, one decimal above 0.1 %,
/// two significant digits below.
pub(crate) fn percent(share: f64) -> String {
    let p = 100.0 * share;
    if p >= 10.0 {
        format!("{p:.0} %")
    } else if p >= 0.1 {
        format!("{p:.1} %")
    } else {
        format!("{p:.1e} %")
    }
}

/// `extra`'s fields added to the object `fields`.
pub(crate) fn merge(fields: &mut serde_json::Value, extra: serde_json::Value) {
    if let (Some(map), serde_json::Value::Object(more)) = (fields.as_object_mut(), extra) {
        map.extend(more);
    }
}
