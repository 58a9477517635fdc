//! `robopt verify`: the Monte Carlo check of one design.

use std::fmt::Write as _;

use robopt_worker::CostModel;
use serde_json::json;

use super::common::{describe_task, design_json, problem_of};
use crate::input::parse_design;
use crate::report::reconstructed_note;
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
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let stats = robopt_worker::montecarlo::monte_carlo(problem, design, args.mc, args.seed, threads)
        .map_err(|e| RunError::bad_input(format!("{e} (in --design)")))?;
    let corners = CostModel::new(problem, args.seed).evaluate(design, 0).mean_error_m;
    if args.json {
        let value = json!({
            "design": design_json(&design),
            "mc": stats,
            "corner_cost_m": corners,
            "seed": args.seed,
            "problem_source": loaded.source,
            "note": reconstructed_note(problem),
        });
        return Ok(serde_json::to_string_pretty(&value).unwrap_or_default());
    }
    let mut out = String::new();
    let _ = writeln!(out, "task          {} ({})", loaded.source, describe_task(problem));
    let _ = writeln!(out, "design        {design}");
    let _ = writeln!(
        out,
        "Monte Carlo   {} samples, l, m ~ N(nominal, (tol/3)²), fresh disturbance each (seed {})",
        stats.samples, args.seed
    );
    let _ = writeln!(
        out,
        "error         mean {:.4e} m, std {:.3e} m, p95 {:.4e} m, p99 {:.4e} m, max {:.4e} m",
        stats.mean_m, stats.std_m, stats.p95_m, stats.p99_m, stats.max_m
    );
    if let Some(c) = corners {
        let _ = writeln!(
            out,
            "8-corner cost {c:.4e} m (L8, common random numbers, seed {})",
            args.seed
        );
    }
    if let Some(note) = reconstructed_note(problem) {
        let _ = writeln!(out, "note          {note}");
    }
    Ok(out)
}
