//! `robopt verify`: the Monte Carlo check of one design.

use robopt_worker::CostModel;
use serde_json::json;

use super::common::{json_report, show_design, subject, Subject, TextReport};
use crate::input::design_object;
use crate::RunError;

/// `robopt verify`: the Monte Carlo check of one design.
pub fn verify(args: &crate::cli::VerifyArgs) -> Result<String, RunError> {
    let Subject { loaded, design, seed } = subject(&args.problem, &args.design, args.seed)?;
    let problem = &loaded.problem;
    crate::prework::check_and_warn(problem, Some(&design))?;
    if args.mc == 0 {
        return Err(RunError::bad_input(
            "--mc 0: the Monte Carlo check needs at least one sample",
        ));
    }
    let stats = crate::interrupt::monte_carlo(problem, &design, args.mc, seed, |e| {
        RunError::bad_input(format!("{e} (in --design)"))
    })?;
    let evaluation = CostModel::new(problem, seed).evaluate(&design, 0);
    let corners = evaluation.mean_error_m;
    if args.json {
        let fields = json!({
            "design": design_object(problem, &design),
            "mc": stats,
            "corner_cost_m": corners,
        });
        return Ok(json_report(fields, &loaded, seed));
    }
    let mut text = TextReport::new(&loaded);
    text.line("design", show_design(problem, &design));
    let parameters = if evaluation.parameter_names.is_empty() {
        "no toleranced parameter".to_string()
    } else {
        format!("{} ~ N(nominal, (tol/3)²)", evaluation.parameter_names.join(", "))
    };
    text.line(
        "Monte Carlo",
        format_args!(
            "{} samples, {parameters}, fresh disturbance each (seed {})",
            stats.samples, seed
        ),
    );
    text.line(
        "error",
        format_args!(
            "mean {:.4e} m, std {:.3e} m, p95 {:.4e} m, p99 {:.4e} m, max {:.4e} m",
            stats.mean_m, stats.std_m, stats.p95_m, stats.p99_m, stats.max_m
        ),
    );
    if let Some(c) = corners {
        text.line(
            "corner cost",
            format_args!(
                "{c:.4e} m ({} runs of {}, common random numbers, seed {})",
                evaluation.run_errors_m.len(),
                evaluation.array,
                seed
            ),
        );
    }
    Ok(text.finish())
}
