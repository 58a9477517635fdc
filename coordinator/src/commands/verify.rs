//! `robopt verify`: the Monte Carlo check of one design.

use robopt_worker::CostModel;
use serde_json::json;

use super::common::{design_json, json_report, problem_of, TextReport};
use crate::input::parse_design;
use crate::RunError;

/// `robopt verify`: the Monte Carlo check of one design.
pub fn verify(args: &crate::cli::VerifyArgs) -> Result<String, RunError> {
    let loaded = problem_of(&args.problem)?;
    let problem = &loaded.problem;
    let design = parse_design(&args.design, "--design")?;
    if args.mc == 0 {
        return Err(RunError::bad_input(
            "--mc 0: the Monte Carlo check needs at least one sample",
        ));
    }
    let stats = crate::interrupt::monte_carlo(problem, design, args.mc, args.seed, |e| {
        RunError::bad_input(format!("{e} (in --design)"))
    })?;
    let corners = CostModel::new(problem, args.seed).evaluate(design, 0).mean_error_m;
    if args.json {
        let fields = json!({
            "design": design_json(&design),
            "mc": stats,
            "corner_cost_m": corners,
        });
        return Ok(json_report(fields, &loaded, args.seed));
    }
    let mut text = TextReport::new(&loaded);
    text.line("design", design);
    text.line(
        "Monte Carlo",
        format_args!(
            "{} samples, l, m ~ N(nominal, (tol/3)²), fresh disturbance each (seed {})",
            stats.samples, args.seed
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
            format_args!("{c:.4e} m (L8, common random numbers, seed {})", args.seed),
        );
    }
    Ok(text.finish())
}
