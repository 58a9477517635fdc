//! `robopt verify`: the Monte Carlo check of one design.

use robopt_worker::CostModel;
use serde_json::json;

use super::common::{design_json, json_report, subject, Subject, TextReport};
use crate::RunError;

/// `robopt verify`: the Monte Carlo check of one design.
pub fn verify(args: &crate::cli::VerifyArgs) -> Result<String, RunError> {
    let Subject { loaded, design, seed } = subject(&args.problem, &args.design, args.seed)?;
    let problem = &loaded.problem;
    if args.mc == 0 {
        return Err(RunError::bad_input(
            "--mc 0: the Monte Carlo check needs at least one sample",
        ));
    }
    let stats = crate::interrupt::monte_carlo(problem, design, args.mc, seed, |e| {
        RunError::bad_input(format!("{e} (in --design)"))
    })?;
    let corners = CostModel::new(problem, seed).evaluate(design, 0).mean_error_m;
    if args.json {
        let fields = json!({
            "design": design_json(&design),
            "mc": stats,
            "corner_cost_m": corners,
        });
        return Ok(json_report(fields, &loaded, seed));
    }
    let mut text = TextReport::new(&loaded);
    text.line("design", design);
    text.line(
        "Monte Carlo",
        format_args!(
            "{} samples, l, m ~ N(nominal, (tol/3)²), fresh disturbance each (seed {})",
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
            "8-corner cost",
            format_args!("{c:.4e} m (L8, common random numbers, seed {})", seed),
        );
    }
    Ok(text.finish())
}
