//! Running a study: every case with every optimizer over the seeds, on one
//! worker pool, the Monte Carlo check of every seed's optimum, then its
//! outputs. `robopt study paper` runs the source study's 13 cases;
//! `robopt study --problem my.toml` runs the same comparison on one's own.

use std::path::PathBuf;
use std::time::Instant;

use robopt_protocol::paper::{self, RECONSTRUCTED_NOTE};
use robopt_protocol::Problem;

use crate::cli::{PoolPlan, StudyArgs};
use crate::evaluator::{Evaluator, InProcess};
use crate::input::write_atomically;
use crate::optimizer::OptimizerKind;
use crate::pool::PoolEvaluator;
use crate::report;
use crate::run::{optimise, GenerationRecord, RunObserver, RunSettings, RunState};
use crate::stats::quantile;
use crate::RunError;

use super::report::{SeedRun, StudyEntry, StudyReport, CHOSEN_BY_COST, CHOSEN_BY_MONTE_CARLO};
use super::{figures, tables::tables};

struct Bar(indicatif::ProgressBar);

impl RunObserver for Bar {
    fn generation_done(&mut self, record: &GenerationRecord, state: &RunState) -> Result<(), RunError> {
        let before = state.history.iter().rev().nth(1).map_or(0, |r| r.nof);
        self.0.inc(record.nof - before);
        Ok(())
    }
}

fn median_iqr(values: &[f64]) -> (f64, f64) {
    (quantile(values, 0.5), quantile(values, 0.75) - quantile(values, 0.25))
}

/// The cases of a study: its name, a label for each case and its problem.
fn cases_of(args: &StudyArgs) -> Result<(String, Vec<(String, Problem)>), RunError> {
    let own = args.problem.problem.is_some() || args.problem.task.is_some();
    match (args.name.as_deref(), own) {
        (Some("paper" | "optimizers"), false) => {
            let cases = paper::case_names()
                .into_iter()
                .map(|name| paper::case(&name).map(|p| (name, p)))
                .collect::<Result<Vec<_>, _>>()
                .map_err(RunError::failed)?;
            Ok(("paper".to_string(), cases))
        }
        (Some("paper"), true) => Err(RunError::bad_input(
            "study paper runs the study's own 13 cases: leave out --problem/--task, or the name paper to study your problem",
        )),
        (Some("optimizers"), true) => {
            let loaded = crate::commands::common::problem_of(&args.problem)?;
            Ok((loaded.source, vec![(loaded.label, loaded.problem)]))
        }
        (Some(other), _) => Err(RunError::bad_input(format!(
            "study {other:?}: the studies built in are \"paper\", \"optimizers\" and \"estimators\"; for your own problem give --problem FILE (or --task NAME) without a name"
        ))),
        (None, true) => {
            let loaded = crate::commands::common::problem_of(&args.problem)?;
            Ok((loaded.source, vec![(loaded.label, loaded.problem)]))
        }
        (None, false) => Err(RunError::bad_input(
            "robopt study needs what to study: `paper` (the source study's 13 cases) or --problem FILE / --task NAME",
        )),
    }
}

/// What a study runs: its name, its cases, the optimizers (the first is
/// the one the others are tested against), seeds, Monte Carlo samples.
pub(crate) struct StudyPlan {
    pub name: String,
    pub cases: Vec<(String, Problem)>,
    pub optimizers: Vec<OptimizerKind>,
    pub seeds: usize,
    pub mc: usize,
}

impl StudyPlan {
    /// The settings of each optimizer's runs at the flags' budget, or at
    /// `budget_nof` when given: each optimizer starts from its own
    /// population (the flag's, or its authors' default for the box) and
    /// spends the same NOF.
    fn run_settings(&self, args: &StudyArgs, budget_nof: Option<u64>) -> Result<Vec<RunSettings>, RunError> {
        let dimension = self.cases[0].1.variables().len();
        let no_section = crate::input::OptimizerSection::default();
        let budget = crate::cli::BudgetArgs {
            nof: budget_nof.or(args.budget.nof),
            generations: if budget_nof.is_some() {
                None
            } else {
                args.budget.generations
            },
            ..args.budget.clone()
        };
        let mut plans = Vec::with_capacity(self.optimizers.len());
        for &optimizer in &self.optimizers {
            let settings = budget.settings(optimizer, dimension, 1, &no_section)?;
            crate::run::check_settings(&settings, &Default::default())?;
            plans.push(settings);
        }
        Ok(plans)
    }
}

/// `robopt study`.
pub fn study(args: &StudyArgs) -> Result<String, RunError> {
    if args.name.as_deref() == Some("estimators") {
        return super::estimators::study(args);
    }
    if args.designs.is_some() || !args.simulations.is_empty() {
        return Err(RunError::bad_input(
            "--designs and --simulations belong to study estimators",
        ));
    }
    let optimizers_study = args.name.as_deref() == Some("optimizers");
    let (name, cases) = cases_of(args)?;
    let seeds = args.seeds.unwrap_or(if optimizers_study { 11 } else { 5 });
    if seeds == 0 {
        return Err(RunError::bad_input(
            "--seeds 0: a study needs at least one seed per case",
        ));
    }
    if args.mc == 0 {
        return Err(RunError::bad_input(
            "--mc 0: the Monte Carlo check needs at least one sample",
        ));
    }
    let chosen: &[OptimizerKind] = match (&args.optimizers[..], optimizers_study) {
        ([], true) => OptimizerKind::ALL,
        ([], false) => &[OptimizerKind::De, OptimizerKind::Ga],
        (given, _) => given,
    };
    let mut optimizers: Vec<OptimizerKind> = Vec::new();
    for &kind in chosen {
        if optimizers.contains(&kind) {
            return Err(RunError::bad_input(format!("--optimizers: {kind} is named twice")));
        }
        optimizers.push(kind);
    }
    let budgets: Vec<Option<u64>> = match (&args.budgets[..], optimizers_study) {
        ([], true) => vec![
            Some(crate::run::DEFAULT_BUDGET_NOF),
            Some(4 * crate::run::DEFAULT_BUDGET_NOF),
        ],
        ([], false) => vec![None],
        (_, false) => {
            return Err(RunError::bad_input(
                "--budgets: only the optimizers study runs several budgets; give one with --nof",
            ))
        }
        (given, true) => {
            let mut budgets = Vec::new();
            for &b in given {
                if budgets.contains(&Some(b)) {
                    return Err(RunError::bad_input(format!("--budgets: {b} is named twice")));
                }
                budgets.push(Some(b));
            }
            budgets
        }
    };
    let plan = StudyPlan {
        name,
        cases,
        optimizers,
        seeds,
        mc: args.mc,
    };
    let settings: Vec<Vec<RunSettings>> = budgets
        .iter()
        .map(|&b| plan.run_settings(args, b))
        .collect::<Result<_, _>>()?;
    let population = settings.iter().flatten().map(|s| s.population).max().unwrap_or(0);
    let steps = plan.cases.iter().map(|(_, p)| p.steps()).max().unwrap_or(0);
    crate::run::check_memory(population, steps, args.pool.spawned())?;
    let out = args.out.clone().unwrap_or_else(|| {
        PathBuf::from("runs").join(match (optimizers_study, plan.name.as_str()) {
            (true, "paper") => "study-optimizers".to_string(),
            (true, _) => format!("study-optimizers-{}", plan.cases[0].0),
            (false, "paper") => "study-paper".to_string(),
            (false, _) => format!("study-{}", plan.cases[0].0),
        })
    });
    let finished = if optimizers_study {
        "optimizers.json"
    } else {
        "study.json"
    };
    if out.join(finished).exists() && !args.force {
        return Err(RunError::bad_input(format!(
            "--out {}: it already holds a finished study; pass --force to overwrite it",
            out.display()
        )));
    }
    let PoolPlan { workers, options } = args.pool.resolve(None)?;
    report::prepare_output(&out, true)?;

    let started = Instant::now();
    let total_nof: u64 =
        settings.iter().flatten().map(|s| s.budget_nof).sum::<u64>() * (plan.cases.len() * plan.seeds) as u64;
    let bar = indicatif::ProgressBar::new(total_nof);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} evaluations  {msg}  {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut progress = Bar(bar);
    let mut pool = match &options {
        Some(options) => Some(PoolEvaluator::start(&plan.cases[0].1, 1, options)?),
        None => None,
    };
    let mut studies = Vec::with_capacity(settings.len());
    for runs in &settings {
        let study = run_study(&plan, runs, workers, &mut pool, &mut progress);
        let study = match study {
            Ok(study) => study,
            Err(e) => {
                if let Some(mut pool) = pool.take() {
                    pool.finish();
                }
                return Err(e);
            }
        };
        let folder = if optimizers_study {
            out.join(format!("nof-{}", runs[0].budget_nof))
        } else {
            out.clone()
        };
        if optimizers_study {
            report::prepare_output(&folder, true)?;
        }
        write_study(&folder, &study, &plan.cases)?;
        studies.push(study);
    }
    if let Some(mut pool) = pool.take() {
        pool.finish();
    }
    progress.0.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    if optimizers_study {
        super::optimizers::write_summary(&out, &studies, wall_s)?;
    }
    Ok(format!(
        "study of {} case{} × {} × {} seeds{} (Monte Carlo {} samples) in {wall_s:.1} s\nwrote {}/{}\n",
        plan.cases.len(),
        if plan.cases.len() == 1 { "" } else { "s" },
        plan.optimizers.iter().map(|o| o.name()).collect::<Vec<_>>().join(", "),
        plan.seeds,
        if optimizers_study {
            format!(
                " at NOF {}",
                settings
                    .iter()
                    .map(|s| s[0].budget_nof.to_string())
                    .collect::<Vec<_>>()
                    .join(" and ")
            )
        } else {
            String::new()
        },
        plan.mc,
        out.display(),
        if optimizers_study {
            "tables.md, optimizers.json, and per budget nof-*/ with study.json, tables.md and figures"
        } else {
            "study.json, tables.md and figures"
        }
    ))
}

/// study.json, tables.md and the figures of `study` into `out`.
fn write_study(out: &std::path::Path, study: &StudyReport, cases: &[(String, Problem)]) -> Result<(), RunError> {
    let json = serde_json::to_string_pretty(study).map_err(RunError::because("cannot encode the study"))?;
    figures::write_figures(out, study, cases)?;
    write_atomically(&out.join("tables.md"), tables(study).as_bytes())
        .map_err(RunError::io(format!("cannot write tables.md in {}", out.display())))?;
    write_atomically(&out.join("study.json"), json.as_bytes())
        .map_err(RunError::io(format!("cannot write study.json in {}", out.display())))
}

/// Every case with every optimizer (its runs' settings in `runs`, in the
/// plan's order) over the seeds, and the Monte Carlo check of each optimum.
fn run_study(
    plan: &StudyPlan,
    runs: &[RunSettings],
    workers: usize,
    pool: &mut Option<PoolEvaluator>,
    progress: &mut Bar,
) -> Result<StudyReport, RunError> {
    let started = Instant::now();
    let mut entries = Vec::new();
    for (case, problem) in &plan.cases {
        let robust = !problem.is_deterministic();
        let centre: Vec<f64> = problem
            .variables()
            .iter()
            .map(|(_, _, [lo, hi])| 0.5 * (lo + hi))
            .collect();
        let mc_centre = if robust {
            Some(crate::interrupt::monte_carlo(
                problem,
                &centre,
                plan.mc,
                1,
                RunError::failed,
            )?)
        } else {
            None
        };
        for (&optimizer, settings) in plan.optimizers.iter().zip(runs) {
            progress
                .0
                .set_message(format!("{case} {optimizer} NOF {}", settings.budget_nof));
            let mut seed_runs: Vec<SeedRun> = Vec::with_capacity(plan.seeds);
            let mut last = None;
            for seed in 1..=plan.seeds as u64 {
                let settings = RunSettings { seed, ..*settings };
                let (wall0, cpu0) = (Instant::now(), report::cpu_seconds());
                let (outcome, worker_cpu) = match pool.as_mut() {
                    Some(pool) => {
                        pool.retarget(problem, seed)?;
                        let before = pool.worker_compute_s();
                        let outcome = optimise(problem, &settings, pool, progress)?;
                        (outcome, pool.worker_compute_s() - before)
                    }
                    None => {
                        let mut evaluator = InProcess::new(problem, seed);
                        (
                            optimise(problem, &settings, &mut evaluator as &mut dyn Evaluator, progress)?,
                            0.0,
                        )
                    }
                };
                // The truth of each seed's optimum: its errors over random
                // builds and fresh disturbances, not its 8 common draws.
                let mc = if robust {
                    Some(crate::interrupt::monte_carlo(
                        problem,
                        &outcome.best_design,
                        plan.mc,
                        seed,
                        RunError::failed,
                    )?)
                } else {
                    None
                };
                seed_runs.push(SeedRun {
                    seed,
                    best_design: crate::report::NamedDesign::new(problem, &outcome.best_design),
                    best_cost_m: outcome.best_cost_m,
                    mc,
                    wall_s: wall0.elapsed().as_secs_f64(),
                    cpu_s: report::cpu_seconds() - cpu0 + worker_cpu,
                    history: outcome.history.clone(),
                });
                last = Some(outcome);
            }
            let outcome = last.ok_or_else(|| RunError::failed("no seed ran"))?;
            entries.push(entry_of(case, problem, optimizer, seed_runs, &outcome, mc_centre));
        }
    }
    Ok(StudyReport {
        version: env!("CARGO_PKG_VERSION"),
        note: (plan.name == "paper" || plan.cases.iter().any(|(_, p)| report::reconstructed_note(p).is_some()))
            .then_some(RECONSTRUCTED_NOTE),
        study: plan.name.clone(),
        seeds: plan.seeds,
        optimizers: plan.optimizers.iter().map(|o| o.name().to_string()).collect(),
        populations: runs.iter().map(|s| s.population).collect(),
        budget_nof: runs.first().map_or(0, |s| s.budget_nof),
        mc_samples: plan.mc,
        workers,
        wall_s: started.elapsed().as_secs_f64(),
        entries,
    })
}

/// One case × optimizer from its seeds' runs: the reported design is the
/// seed whose optimum is truly best (Monte Carlo mean; in a deterministic
/// case the exact cost), not the one whose noise draw was luckiest.
fn entry_of(
    case: &str,
    problem: &Problem,
    optimizer: OptimizerKind,
    runs: Vec<SeedRun>,
    outcome: &crate::run::RunOutcome,
    mc_centre: Option<robopt_worker::montecarlo::McStats>,
) -> StudyEntry {
    let chosen = (0..runs.len())
        .min_by(|&a, &b| runs[a].truth_m().total_cmp(&runs[b].truth_m()))
        .unwrap_or(0);
    let costs: Vec<f64> = runs.iter().map(|r| r.best_cost_m).collect();
    let (median, iqr) = median_iqr(&costs);
    let mut by_cost: Vec<usize> = (0..runs.len()).collect();
    by_cost.sort_by(|&a, &b| runs[a].best_cost_m.total_cmp(&runs[b].best_cost_m));
    let median_seed = by_cost
        .get(runs.len().saturating_sub(1) / 2)
        .map_or(1, |&i| runs[i].seed);
    let best = &runs[chosen];
    StudyEntry {
        case: case.to_string(),
        optimizer: optimizer.name().to_string(),
        seed: best.seed,
        chosen_by: if best.mc.is_some() {
            CHOSEN_BY_MONTE_CARLO
        } else {
            CHOSEN_BY_COST
        },
        median_seed,
        best_design: best.best_design.clone(),
        best_cost_m: best.best_cost_m,
        nominal_error_m: robopt_worker::CostModel::new(problem, best.seed)
            .nominal_error(&best.best_design.values)
            .ok()
            .filter(|e| e.is_finite()),
        at_bounds: report::at_bounds(problem, &best.best_design.values),
        nof: outcome.nof,
        corner_simulations: outcome.corner_simulations,
        wall_s: runs.iter().map(|r| r.wall_s).sum(),
        cpu_s: runs.iter().map(|r| r.cpu_s).sum(),
        mc: best.mc,
        seed_best_costs_m: costs,
        median_cost_m: median,
        iqr_cost_m: iqr,
        mc_centre,
        history_monotone: runs
            .iter()
            .all(|r| r.history.windows(2).all(|w| w[1].best_cost_m <= w[0].best_cost_m)),
        seed_runs: runs,
    }
}
