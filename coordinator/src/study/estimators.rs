//! `robopt study estimators`: how good is each robust-cost estimator, judged
//! by the Monte Carlo truth? On each robust case and for each estimator at
//! each budget of simulations per candidate:
//! (a) the Spearman rank correlation between the estimator's cost and the
//!     Monte Carlo mean error over designs drawn uniformly in the bounds;
//! (b) DE with that estimator over the seeds, and the Monte Carlo mean error
//!     of each seed's optimum: which estimator finds the truly most robust
//!     design per simulation spent.
//!
//! A budget S is reached by the sampling estimators with N = S samples, by
//! the arrays with S / runs replicates (the L8 at S = 16 is the L8 under two
//! disturbance realisations); an estimator that cannot spend exactly S
//! (the 16-corner full factorial at S = 8) is left out there.

use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use robopt_protocol::{paper, Estimator, Objective, Problem, Redraw, Robust};
use serde::Serialize;

use crate::cli::{PoolPlan, StudyArgs};
use crate::evaluator::{Evaluator, InProcess};
use crate::input::write_atomically;
use crate::optimizer::OptimizerKind;
use crate::pool::PoolEvaluator;
use crate::run::{optimise, RunSettings, Silent};
use crate::stats::quantile;
use crate::RunError;

/// The budgets of simulations per candidate when `--simulations` is not
/// given.
pub const DEFAULT_SIMULATIONS: [usize; 3] = [8, 16, 64];

/// Designs per case the rank correlation is taken over, by default.
pub const DEFAULT_DESIGNS: usize = 200;

/// An estimator as the study compares it: the `[robust]` estimator and
/// when its draws are renewed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Variant {
    estimator: Estimator,
    redraw: Redraw,
}

impl Variant {
    fn label(self) -> String {
        match self.redraw {
            Redraw::Never => self.estimator.to_string(),
            Redraw::PerGeneration => format!("{} per-generation", self.estimator),
            Redraw::PerEvaluation => format!("{} per-evaluation", self.estimator),
        }
    }
}

/// Every estimator under common random numbers, and the study's L8 with
/// its disturbance redrawn every generation.
const VARIANTS: [Variant; 6] = [
    Variant {
        estimator: Estimator::Oa,
        redraw: Redraw::Never,
    },
    Variant {
        estimator: Estimator::FullFactorial,
        redraw: Redraw::Never,
    },
    Variant {
        estimator: Estimator::Mc,
        redraw: Redraw::Never,
    },
    Variant {
        estimator: Estimator::Lhs,
        redraw: Redraw::Never,
    },
    Variant {
        estimator: Estimator::Sobol,
        redraw: Redraw::Never,
    },
    Variant {
        estimator: Estimator::Oa,
        redraw: Redraw::PerGeneration,
    },
];

/// `problem` costed by `variant` at exactly `simulations` per candidate
/// (objective mean), or None when the estimator cannot spend exactly that.
fn at_budget(problem: &Problem, variant: Variant, simulations: usize) -> Option<Problem> {
    let factors = problem.noise_factor_count();
    let shape = Robust {
        estimator: variant.estimator,
        samples: if variant.estimator.is_sampling() {
            Some(u32::try_from(simulations).ok()?)
        } else {
            None
        },
        replicates: 1,
        objective: Objective::Mean,
    };
    let runs = shape.runs(factors, robopt_protocol::robust::array_runs(factors));
    if runs == 0 || !simulations.is_multiple_of(runs) {
        return None;
    }
    let robust = Robust {
        replicates: u32::try_from(simulations / runs).ok()?,
        ..shape
    };
    robust.validate(factors).ok()?;
    let mut p = problem.clone();
    p.set_robust(robust);
    match &mut p {
        Problem::Planar(q) => q.disturbance.common_random_numbers = variant.redraw,
        Problem::Dh(q) => q.common_random_numbers = variant.redraw,
    }
    (robopt_worker::cost::runs(&p) == simulations).then_some(p)
}

/// Spearman's rank correlation of `a` and `b` (average ranks for ties;
/// +∞ ranks last): Pearson's correlation of the ranks.
pub fn spearman(a: &[f64], b: &[f64]) -> f64 {
    fn ranks(x: &[f64]) -> Vec<f64> {
        let mut order: Vec<usize> = (0..x.len()).collect();
        order.sort_by(|&i, &j| x[i].total_cmp(&x[j]));
        let mut r = vec![0.0; x.len()];
        let mut i = 0;
        while i < order.len() {
            let mut j = i;
            while j + 1 < order.len() && x[order[j + 1]] == x[order[i]] {
                j += 1;
            }
            for &k in &order[i..=j] {
                r[k] = (i + j) as f64 / 2.0 + 1.0;
            }
            i = j + 1;
        }
        r
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let n = ra.len() as f64;
    let (ma, mb) = (ra.iter().sum::<f64>() / n, rb.iter().sum::<f64>() / n);
    let cov: f64 = ra.iter().zip(&rb).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f64 = ra.iter().map(|x| (x - ma) * (x - ma)).sum();
    let vb: f64 = rb.iter().map(|y| (y - mb) * (y - mb)).sum();
    cov / (va * vb).sqrt()
}

#[derive(Debug, Clone, Serialize)]
pub struct Correlation {
    pub case: String,
    pub estimator: String,
    pub simulations: usize,
    /// Spearman ρ of the estimator's cost and the Monte Carlo mean.
    pub spearman: f64,
    /// Wall time of costing one candidate in this process, µs.
    pub us_per_candidate: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SeedOptimum {
    pub seed: u64,
    pub best_design: Vec<f64>,
    /// The optimizer's own best cost (the estimator's), m.
    pub best_cost_m: f64,
    /// The Monte Carlo mean error of the optimum, m.
    pub truth_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct Optima {
    pub case: String,
    pub estimator: String,
    pub simulations: usize,
    pub seeds: Vec<SeedOptimum>,
    pub median_truth_m: f64,
    pub iqr_truth_m: f64,
    pub median_cost_m: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct EstimatorsReport {
    pub version: &'static str,
    pub cases: Vec<String>,
    pub estimators: Vec<String>,
    pub simulations: Vec<usize>,
    pub designs: usize,
    pub seeds: usize,
    pub mc_samples: usize,
    pub budget_nof: u64,
    pub workers: usize,
    pub wall_s: f64,
    pub correlations: Vec<Correlation>,
    pub optima: Vec<Optima>,
}

fn median_iqr(values: &[f64]) -> (f64, f64) {
    (quantile(values, 0.5), quantile(values, 0.75) - quantile(values, 0.25))
}

/// The cases: the user's problem, or the study's robust ones.
fn cases_of(args: &StudyArgs) -> Result<Vec<(String, Problem)>, RunError> {
    if args.problem.problem.is_some() || args.problem.task.is_some() {
        let loaded = crate::commands::common::problem_of(&args.problem)?;
        if loaded.problem.is_deterministic() {
            return Err(RunError::bad_input(format!(
                "study estimators: {} has no tolerance and no disturbance, so every estimator is its one nominal simulation",
                loaded.source
            )));
        }
        return Ok(vec![(loaded.label, loaded.problem)]);
    }
    paper::case_names()
        .into_iter()
        .map(|name| paper::case(&name).map(|p| (name, p)))
        .filter(|c| c.as_ref().map_or(true, |(_, p)| !p.is_deterministic()))
        .collect::<Result<Vec<_>, _>>()
        .map_err(RunError::failed)
}

/// `robopt study estimators`.
pub fn study(args: &StudyArgs) -> Result<String, RunError> {
    let cases = cases_of(args)?;
    let seeds = args.seeds.unwrap_or(5);
    if seeds == 0 {
        return Err(RunError::bad_input(
            "--seeds 0: a study needs at least one seed per case",
        ));
    }
    if args.mc < 2 {
        return Err(RunError::bad_input(format!(
            "--mc {}: the Monte Carlo truth needs at least 2 samples",
            args.mc
        )));
    }
    let designs = args.designs.unwrap_or(DEFAULT_DESIGNS);
    if designs < 3 {
        return Err(RunError::bad_input(format!(
            "--designs {designs}: a rank correlation needs at least 3 designs"
        )));
    }
    let mut simulations: Vec<usize> = if args.simulations.is_empty() {
        DEFAULT_SIMULATIONS.to_vec()
    } else {
        args.simulations.clone()
    };
    simulations.sort_unstable();
    simulations.dedup();
    if let Some(&s) = simulations
        .iter()
        .find(|&&s| !(2..=robopt_protocol::robust::MAX_SIMULATIONS).contains(&s))
    {
        return Err(RunError::bad_input(format!(
            "--simulations {s}: a budget is 2 … {} simulations per candidate",
            robopt_protocol::robust::MAX_SIMULATIONS
        )));
    }
    let p = &args.problem;
    if p.estimator.is_some() || p.samples.is_some() || p.replicates.is_some() || p.objective.is_some() {
        return Err(RunError::bad_input(
            "study estimators compares every estimator at each of --simulations with objective mean: leave out --estimator, --samples, --replicates and --objective",
        ));
    }
    if !args.budgets.is_empty() || !args.optimizers.is_empty() {
        return Err(RunError::bad_input(
            "study estimators runs DE at one budget: give it with --nof (default 2040), not --budgets or --optimizers",
        ));
    }
    let dimension = cases[0].1.variables().len();
    let settings = args.budget.settings(
        OptimizerKind::De,
        dimension,
        1,
        &crate::input::OptimizerSection::default(),
    )?;
    crate::run::check_settings(&settings, &Default::default())?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| std::path::PathBuf::from("runs").join("study-estimators"));
    if out.join("estimators.json").exists() && !args.force {
        return Err(RunError::bad_input(format!(
            "--out {}: it already holds a finished study; pass --force to overwrite it",
            out.display()
        )));
    }
    let PoolPlan { workers, options } = args.pool.resolve(None)?;
    crate::report::prepare_output(&out, true)?;

    let started = Instant::now();
    let mut pool = match &options {
        Some(options) => Some(PoolEvaluator::start(&cases[0].1, 1, options)?),
        None => None,
    };
    let result = run_all(&cases, &simulations, &settings, seeds, designs, args.mc, &mut pool);
    if let Some(mut pool) = pool.take() {
        pool.finish();
    }
    let (correlations, optima) = result?;
    let report = EstimatorsReport {
        version: env!("CARGO_PKG_VERSION"),
        cases: cases.iter().map(|(c, _)| c.clone()).collect(),
        estimators: VARIANTS.iter().map(|v| v.label()).collect(),
        simulations,
        designs,
        seeds,
        mc_samples: args.mc,
        budget_nof: settings.budget_nof,
        workers,
        wall_s: started.elapsed().as_secs_f64(),
        correlations,
        optima,
    };
    write_report(&out, &report)?;
    Ok(format!(
        "study of {} estimators on {} case{} at {} simulations per candidate ({designs} designs, DE × {seeds} seeds at NOF {}, Monte Carlo {} samples) in {:.1} s\nwrote {}/tables.md, estimators.json and truth-*.svg\n",
        VARIANTS.len(),
        report.cases.len(),
        if report.cases.len() == 1 { "" } else { "s" },
        report.simulations.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
        report.budget_nof,
        report.mc_samples,
        report.wall_s,
        out.display()
    ))
}

type Results = (Vec<Correlation>, Vec<Optima>);

fn run_all(
    cases: &[(String, Problem)],
    simulations: &[usize],
    settings: &RunSettings,
    seeds: usize,
    designs: usize,
    mc: usize,
    pool: &mut Option<PoolEvaluator>,
) -> Result<Results, RunError> {
    let mut correlations = Vec::new();
    let mut optima = Vec::new();
    for (case, problem) in cases {
        eprintln!("robopt: study estimators: {case}: the Monte Carlo truth of {designs} designs");
        // (a) Designs uniform in the bounds (feasible), their truth.
        let bounds = crate::run::search_box(problem);
        let mut rng = crate::optimizer::optimizer_rng(0x0E57_1A70);
        let points = crate::run::initial_population(problem, &bounds, designs, &mut rng)?;
        let mut truth = Vec::with_capacity(points.len());
        for p in &points {
            truth.push(crate::interrupt::monte_carlo(problem, p, mc, 1, RunError::failed)?.mean_m);
        }
        for &variant in &VARIANTS[..5] {
            for &s in simulations {
                let Some(costed) = at_budget(problem, variant, s) else {
                    continue;
                };
                let mut evaluator = InProcess::new(&costed, 1);
                let jobs: Vec<crate::evaluator::Job> = points
                    .iter()
                    .map(|p| crate::evaluator::Job {
                        design: p.clone(),
                        replicate: 0,
                    })
                    .collect();
                let clock = Instant::now();
                let costs = evaluator.evaluate(&jobs)?;
                let us = clock.elapsed().as_secs_f64() * 1e6 / jobs.len() as f64;
                correlations.push(Correlation {
                    case: case.clone(),
                    estimator: variant.label(),
                    simulations: s,
                    spearman: spearman(&costs, &truth),
                    us_per_candidate: us,
                });
            }
        }
        // (b) DE with each estimator, the truth of its optima.
        for &variant in &VARIANTS {
            for &s in simulations {
                let Some(costed) = at_budget(problem, variant, s) else {
                    continue;
                };
                eprintln!(
                    "robopt: study estimators: {case}: DE with {} at {s} simulations",
                    variant.label()
                );
                let mut runs = Vec::with_capacity(seeds);
                for seed in 1..=seeds as u64 {
                    let settings = RunSettings { seed, ..*settings };
                    let outcome = match pool.as_mut() {
                        Some(pool) => {
                            pool.retarget(&costed, seed)?;
                            optimise(&costed, &settings, pool, &mut Silent)?
                        }
                        None => {
                            let mut evaluator = InProcess::new(&costed, seed);
                            optimise(&costed, &settings, &mut evaluator as &mut dyn Evaluator, &mut Silent)?
                        }
                    };
                    let mc = crate::interrupt::monte_carlo(problem, &outcome.best_design, mc, seed, RunError::failed)?;
                    runs.push(SeedOptimum {
                        seed,
                        best_design: outcome.best_design,
                        best_cost_m: outcome.best_cost_m,
                        truth_m: mc.mean_m,
                    });
                }
                let truths: Vec<f64> = runs.iter().map(|r| r.truth_m).collect();
                let costs: Vec<f64> = runs.iter().map(|r| r.best_cost_m).collect();
                let (median_truth_m, iqr_truth_m) = median_iqr(&truths);
                optima.push(Optima {
                    case: case.clone(),
                    estimator: variant.label(),
                    simulations: s,
                    seeds: runs,
                    median_truth_m,
                    iqr_truth_m,
                    median_cost_m: quantile(&costs, 0.5),
                });
            }
        }
    }
    Ok((correlations, optima))
}

fn write_report(out: &Path, report: &EstimatorsReport) -> Result<(), RunError> {
    for case in &report.cases {
        let series: Vec<crate::plot::OptimizerRuns> = report
            .estimators
            .iter()
            .map(|estimator| {
                let mine: Vec<&Optima> = report
                    .optima
                    .iter()
                    .filter(|o| &o.case == case && &o.estimator == estimator)
                    .collect();
                let seeds = (0..report.seeds)
                    .map(|k| {
                        mine.iter()
                            .filter_map(|o| o.seeds.get(k).map(|r| (o.simulations as f64, r.truth_m)))
                            .collect()
                    })
                    .collect();
                (estimator.clone(), seeds)
            })
            .collect();
        let title = format!(
            "{case}: the truth of DE's optima by estimator (NOF {})",
            report.budget_nof
        );
        let svg = crate::plot::comparison_svg(
            &title,
            crate::plot::Abscissa::Simulations,
            "Monte Carlo mean error of the optimum",
            &series,
        )?;
        let name = format!("truth-{}.svg", case.strip_prefix("paper:").unwrap_or(case));
        crate::plot::write_svg(&out.join(name), &svg)?;
    }
    let json = serde_json::to_string_pretty(report).map_err(RunError::because("cannot encode the study"))?;
    write_atomically(&out.join("tables.md"), tables(report).as_bytes())
        .map_err(RunError::io(format!("cannot write tables.md in {}", out.display())))?;
    write_atomically(&out.join("estimators.json"), json.as_bytes()).map_err(RunError::io(format!(
        "cannot write estimators.json in {}",
        out.display()
    )))
}

fn short(case: &str) -> &str {
    case.strip_prefix("paper:").unwrap_or(case)
}

/// The head of a table with one column per budget.
fn budget_header(md: &mut String, simulations: &[usize]) {
    let _ = write!(md, "| estimator |");
    for s in simulations {
        let _ = write!(md, " S = {s} |");
    }
    let _ = writeln!(md);
    let _ = write!(md, "|---|");
    for _ in simulations {
        let _ = write!(md, "---:|");
    }
    let _ = writeln!(md);
}

/// tables.md: the rank correlations, the truth of the optima, the cost
/// per candidate, and which estimator wins where.
pub fn tables(report: &EstimatorsReport) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# How good is the robust cost? Estimators judged by Monte Carlo\n");
    let _ = writeln!(
        md,
        "{} case{}; budgets of {} simulations per candidate; {} designs per case for the rank correlation; DE at NOF {} over {} seeds; the truth is the mean final error over {} Monte Carlo samples (parameters from N(nominal, (tol/3)²), a fresh disturbance each). {:.0} s on {} worker{}.\n",
        report.cases.len(),
        if report.cases.len() == 1 { "" } else { "s" },
        report.simulations.iter().map(|s| s.to_string()).collect::<Vec<_>>().join(", "),
        report.designs,
        report.budget_nof,
        report.seeds,
        report.mc_samples,
        report.wall_s,
        report.workers,
        if report.workers == 1 { "" } else { "s" }
    );
    let header = |md: &mut String, first: &str| {
        let _ = write!(md, "| {first} | S |");
        for case in &report.cases {
            let _ = write!(md, " {} |", short(case));
        }
        let _ = writeln!(md, " median |");
        let _ = write!(md, "|---|---:|");
        for _ in 0..=report.cases.len() {
            let _ = write!(md, "---:|");
        }
        let _ = writeln!(md);
    };

    let _ = writeln!(md, "## (a) Does the estimator rank designs as the truth does?\n");
    let _ = writeln!(
        md,
        "Spearman ρ between the estimator's cost (seed 1, common random numbers) and the Monte Carlo mean, over {} designs uniform in the bounds. 1 is a perfect ranking.\n",
        report.designs
    );
    header(&mut md, "estimator");
    for estimator in &report.estimators {
        for &s in &report.simulations {
            let row: Vec<Option<f64>> = report
                .cases
                .iter()
                .map(|c| {
                    report
                        .correlations
                        .iter()
                        .find(|r| &r.case == c && &r.estimator == estimator && r.simulations == s)
                        .map(|r| r.spearman)
                })
                .collect();
            if row.iter().all(Option::is_none) {
                continue;
            }
            let _ = write!(md, "| {estimator} | {s} |");
            for v in &row {
                let _ = write!(md, " {} |", v.map_or("—".to_string(), |v| format!("{v:.3}")));
            }
            let present: Vec<f64> = row.iter().flatten().copied().collect();
            let _ = writeln!(md, " {:.3} |", quantile(&present, 0.5));
        }
    }

    let _ = writeln!(md, "\n## (b) Which estimator finds the truly most robust design?\n");
    let _ = writeln!(
        md,
        "Monte Carlo mean error of DE's optimum, mm: median over {} seeds [interquartile range]. **Bold**: the lowest median of the case at that budget.\n",
        report.seeds
    );
    header(&mut md, "estimator");
    let best = |case: &str, s: usize| {
        report
            .optima
            .iter()
            .filter(|o| o.case == case && o.simulations == s)
            .map(|o| o.median_truth_m)
            .fold(f64::INFINITY, f64::min)
    };
    for estimator in &report.estimators {
        for &s in &report.simulations {
            let row: Vec<Option<&Optima>> = report
                .cases
                .iter()
                .map(|c| {
                    report
                        .optima
                        .iter()
                        .find(|o| &o.case == c && &o.estimator == estimator && o.simulations == s)
                })
                .collect();
            if row.iter().all(Option::is_none) {
                continue;
            }
            let _ = write!(md, "| {estimator} | {s} |");
            for o in &row {
                let cell = match o {
                    None => "—".to_string(),
                    Some(o) => {
                        let text = format!("{:.4} [{:.4}]", o.median_truth_m * 1e3, o.iqr_truth_m * 1e3);
                        if o.median_truth_m == best(&o.case, s) {
                            format!("**{text}**")
                        } else {
                            text
                        }
                    }
                };
                let _ = write!(md, " {cell} |");
            }
            let present: Vec<f64> = row.iter().flatten().map(|o| o.median_truth_m * 1e3).collect();
            let _ = writeln!(md, " {:.4} |", quantile(&present, 0.5));
        }
    }

    let _ = writeln!(md, "\n## Where each estimator is best\n");
    let _ = writeln!(
        md,
        "Cases (of {}) in which the estimator's optimum has the lowest median truth at each budget.\n",
        report.cases.len()
    );
    budget_header(&mut md, &report.simulations);
    for estimator in &report.estimators {
        let _ = write!(md, "| {estimator} |");
        for &s in &report.simulations {
            let wins = report
                .cases
                .iter()
                .filter(|c| {
                    report.optima.iter().any(|o| {
                        &o.case == *c
                            && &o.estimator == estimator
                            && o.simulations == s
                            && o.median_truth_m == best(c, s)
                    })
                })
                .count();
            let _ = write!(md, " {wins} |");
        }
        let _ = writeln!(md);
    }

    let _ = writeln!(md, "\n## The cost of one candidate\n");
    let _ = writeln!(
        md,
        "Wall time of costing one candidate in one thread, µs (median over the cases; each the mean over the {} designs).\n",
        report.designs
    );
    budget_header(&mut md, &report.simulations);
    for estimator in &report.estimators[..5.min(report.estimators.len())] {
        let _ = write!(md, "| {estimator} |");
        for &s in &report.simulations {
            let us: Vec<f64> = report
                .correlations
                .iter()
                .filter(|r| &r.estimator == estimator && r.simulations == s)
                .map(|r| r.us_per_candidate)
                .collect();
            let _ = write!(
                md,
                " {} |",
                if us.is_empty() {
                    "—".to_string()
                } else {
                    format!("{:.0}", quantile(&us, 0.5))
                }
            );
        }
        let _ = writeln!(md);
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_is_one_for_any_increasing_map_and_minus_one_reversed() {
        let a = [0.3, 1.0, 2.5, 7.0, 9.0];
        let b: Vec<f64> = a.iter().map(|x: &f64| x.exp()).collect();
        assert!((spearman(&a, &b) - 1.0).abs() < 1e-12);
        let c: Vec<f64> = a.iter().map(|x| -x).collect();
        assert!((spearman(&a, &c) + 1.0).abs() < 1e-12);
        // scipy.stats.spearmanr([1, 2, 3, 4, 5], [5, 6, 7, 8, 7]) = 0.8207826816681233
        let r = spearman(&[1.0, 2.0, 3.0, 4.0, 5.0], &[5.0, 6.0, 7.0, 8.0, 7.0]);
        assert!((r - 0.8207826816681233).abs() < 1e-12, "{r}");
    }

    #[test]
    fn a_budget_is_met_exactly_or_the_estimator_is_left_out() {
        let problem = paper::case("paper:cubic-i").unwrap();
        let oa = |s| at_budget(&problem, VARIANTS[0], s).map(|p| *p.robust());
        assert_eq!(oa(8).unwrap().replicates, 1);
        assert_eq!(oa(64).unwrap().replicates, 8);
        assert!(oa(12).is_none());
        let ff = |s| at_budget(&problem, VARIANTS[1], s).map(|p| *p.robust());
        assert!(ff(8).is_none(), "16 corners cannot be 8 simulations");
        assert_eq!(ff(64).unwrap().replicates, 4);
        let sobol = at_budget(&problem, VARIANTS[4], 16).unwrap();
        assert_eq!(sobol.robust().samples, Some(16));
        assert!(at_budget(&problem, VARIANTS[4], 24).is_none());
        assert_eq!(
            at_budget(&problem, VARIANTS[5], 8).unwrap().redraw(),
            Redraw::PerGeneration
        );
    }
}
