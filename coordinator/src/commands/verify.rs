//! `robopt verify`: the Monte Carlo check of one design.

use robopt_protocol::{Estimator, Problem, Robust};
use robopt_worker::montecarlo::{objective_truth, McStats};
use robopt_worker::CostModel;
use serde_json::json;

use super::common::{json_report, show_design, subject, Subject, TextReport};
use crate::input::design_object;
use crate::RunError;

/// The most samples `verify` takes: 800 MB of errors.
pub const MAX_MC_SAMPLES: usize = 100_000_000;

/// `robopt verify`: the Monte Carlo check of one design.
pub fn verify(args: &crate::cli::VerifyArgs) -> Result<String, RunError> {
    verify_subject(args, subject(&args.problem, &args.design, args.seed)?)
}

/// `robopt verify` of a subject already read (the Python package's
/// `Problem.verify`): `args`' problem, design and seed are not looked at.
pub fn verify_subject(args: &crate::cli::VerifyArgs, subject: Subject) -> Result<String, RunError> {
    let Subject { loaded, design, seed } = subject;
    let problem = &loaded.problem;
    crate::prework::check_and_warn(problem, Some(&design))?;
    if args.mc == 0 {
        return Err(RunError::bad_input(
            "--mc 0: the Monte Carlo check needs at least one sample",
        ));
    }
    if args.mc > MAX_MC_SAMPLES {
        return Err(RunError::bad_input(format!(
            "--mc {}: at most {MAX_MC_SAMPLES} samples (every sample's error is kept for the percentiles)",
            args.mc
        )));
    }
    let mut errors = crate::interrupt::monte_carlo_errors(problem, &design, args.mc, seed, |e| {
        RunError::bad_input(format!("{e} (in --design)"))
    })?;
    let objective = problem.robust().objective;
    let truth = objective_truth(&objective, &errors);
    let stats = McStats::of(&mut errors);
    let evaluation = CostModel::new(problem, seed).evaluate(&design, 0);
    let corners = evaluation.mean_error_m;
    let estimates = estimator_costs(problem, &design, seed)?;
    let nominal = evaluation.nominal_error_m;
    if let Some(warning) = crate::report::nominal_warning(problem, nominal, Some(stats.mean_m)) {
        eprintln!("warning: {warning}");
    }
    if args.json {
        let mut fields = json!({
            "design": design_object(problem, &design),
            "mc": stats,
            "corner_cost_m": corners,
            "objective": objective,
            "cost_unit": objective.unit(),
            "truth": truth,
            "estimators": estimates,
        });
        super::cost::merge(
            &mut fields,
            crate::report::nominal_json(problem, nominal, Some(stats.mean_m)),
        );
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
                "{c:.4e} m (mean of the {} simulations of the problem's estimator, common random numbers, seed {})",
                evaluation.run_errors_m.len(),
                seed
            ),
        );
    }
    text.line(
        "nominal error",
        super::cost::nominal_line(problem, nominal, Some(stats.mean_m)),
    );
    let unit = objective.unit();
    let interval = match (truth.low, truth.high) {
        (Some(low), Some(high)) => format!(", 95 % CI [{low:.4e}, {high:.4e}] {unit}"),
        _ => " (the sample's largest: no population value, no interval)".to_string(),
    };
    text.line(
        "truth",
        format_args!(
            "{} of the error: {:.4e} {unit}{interval}, from the {} Monte Carlo samples",
            objective.label(),
            truth.value,
            stats.samples
        ),
    );
    text.line(
        "estimators",
        format_args!("{} of each, seed {seed}, common random numbers:", objective.label()),
    );
    for e in &estimates {
        let shown = match (e.cost, &e.refused) {
            (_, Some(why)) => format!("n/a: {why}"),
            (Some(cost), None) if !truth.value.is_finite() => {
                format!(
                    "{cost:.4e} {unit}  (the truth is +∞: {} Monte Carlo samples diverged)",
                    stats.diverged
                )
            }
            (Some(cost), None) => {
                let off = cost - truth.value;
                let inside = matches!((truth.low, truth.high), (Some(l), Some(h)) if (l..=h).contains(&cost));
                format!(
                    "{cost:.4e} {unit}  {off:+.3e} ({:+.1} %) from the truth{}",
                    100.0 * off / truth.value,
                    if inside { ", inside its CI" } else { "" }
                )
            }
            (None, None) => "diverged".to_string(),
        };
        text.more(format_args!(
            "{:<16} {:>6} simulations  {shown}",
            e.estimator, e.simulations
        ));
    }
    Ok(text.finish())
}

/// One estimator's cost of the design, for `verify`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct EstimatorCost {
    /// "oa", "mc 8" …
    pub estimator: String,
    pub simulations: usize,
    /// The objective's value (None where a simulation diverged).
    pub cost: Option<f64>,
    /// Why this estimator cannot take the problem's objective or factors.
    pub refused: Option<String>,
}

/// The design's cost under every estimator with the problem's objective
/// and replicates; the sampling estimators take the problem's N (8 if its
/// estimator is an array).
fn estimator_costs(problem: &Problem, design: &[f64], seed: u64) -> Result<Vec<EstimatorCost>, RunError> {
    let own = *problem.robust();
    let samples = own.samples.unwrap_or(robopt_protocol::robust::DEFAULT_SAMPLES);
    let mut out = Vec::new();
    for estimator in Estimator::ALL {
        let robust = Robust {
            estimator,
            samples: estimator.is_sampling().then_some(if estimator == Estimator::Sobol {
                samples.next_power_of_two()
            } else {
                samples
            }),
            ..own
        };
        let label = match robust.samples {
            Some(n) => format!("{estimator} {n}"),
            None => estimator.to_string(),
        };
        if let Err(e) = robust.validate(problem.noise_factor_count()) {
            out.push(EstimatorCost {
                estimator: label,
                simulations: 0,
                cost: None,
                refused: Some(e.to_string()),
            });
            continue;
        }
        let mut variant = problem.clone();
        variant.set_robust(robust);
        crate::interrupt::check()?;
        let evaluation = CostModel::new(&variant, seed).evaluate(design, 0);
        out.push(EstimatorCost {
            estimator: label,
            simulations: evaluation.run_errors_m.len(),
            cost: evaluation.cost,
            refused: None,
        });
    }
    Ok(out)
}
