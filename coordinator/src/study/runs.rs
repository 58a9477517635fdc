//! Running a study: every case with every optimizer over the seeds, on one
//! worker pool, then its outputs.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use robopt_protocol::paper::{self, RECONSTRUCTED_NOTE};
use robopt_protocol::Design;

use crate::cli::StudyArgs;
use crate::evaluator::{Evaluator, InProcess};
use crate::input::write_atomically;
use crate::optimizer::OptimizerKind;
use crate::pool::{PoolEvaluator, PoolOptions};
use crate::report;
use crate::run::{optimise, GenerationRecord, RunObserver, RunSettings, RunState};
use crate::stats::quantile;
use crate::RunError;

use super::report::{SeedRun, StudyEntry, StudyReport};
use super::{figures, tables::tables};

struct Bar(indicatif::ProgressBar);

impl RunObserver for Bar {
    fn generation_done(&mut self, _record: &GenerationRecord, _state: &RunState) -> Result<(), RunError> {
        self.0.inc(1);
        Ok(())
    }
}

fn median_iqr(values: &[f64]) -> (f64, f64) {
    (quantile(values, 0.5), quantile(values, 0.75) - quantile(values, 0.25))
}

/// `robopt study paper`.
pub fn study(args: &StudyArgs) -> Result<String, RunError> {
    if args.name != "paper" {
        return Err(RunError::bad_input(format!(
            "study {:?}: the one study built in is \"paper\"",
            args.name
        )));
    }
    if args.seeds == 0 {
        return Err(RunError::bad_input(
            "--seeds 0: a study needs at least one seed per case",
        ));
    }
    if args.mc == 0 {
        return Err(RunError::bad_input(
            "--mc 0: the Monte Carlo check needs at least one sample",
        ));
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs/study-paper"));
    if out.join("study.json").exists() && !args.force {
        return Err(RunError::bad_input(format!(
            "--out {}: it already holds a finished study; pass --force to overwrite it",
            out.display()
        )));
    }
    report::prepare_output(&out, true)?;
    let workers = args
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let cases = paper::case_names();
    let (population, generations) = (40usize, 50usize);

    let started = Instant::now();
    let total_generations = (cases.len() * 2 * args.seeds * (generations + 1)) as u64;
    let bar = indicatif::ProgressBar::new(total_generations);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} generations  {msg}  {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut progress = Bar(bar);
    let first = paper::case("paper:det-cubic").map_err(RunError::failed)?;
    let listen = args.listen.resolve(workers)?;
    let mut pool = if workers > 0 || listen.is_some() {
        Some(PoolEvaluator::start(
            &first,
            1,
            &PoolOptions {
                pool: None,
                workers,
                spawn: true,
                join_timeout: Duration::from_secs(60),
                listen,
            },
        )?)
    } else {
        None
    };

    let mut entries = Vec::new();
    for case in &cases {
        let problem = paper::case(case).map_err(RunError::failed)?;
        let robust = !problem.is_deterministic();
        let centre = Design::from_array(problem.bounds.centre());
        let mc_centre = if robust {
            Some(crate::interrupt::monte_carlo(
                &problem,
                centre,
                args.mc,
                1,
                RunError::failed,
            )?)
        } else {
            None
        };
        for optimizer in [OptimizerKind::De, OptimizerKind::Ga] {
            progress.0.set_message(format!("{case} {optimizer}"));
            let mut runs: Vec<SeedRun> = Vec::with_capacity(args.seeds);
            let mut last = None;
            for seed in 1..=args.seeds as u64 {
                let settings = RunSettings {
                    optimizer,
                    population,
                    generations,
                    seed,
                };
                let (wall0, cpu0) = (Instant::now(), report::cpu_seconds());
                let (outcome, worker_cpu) = match pool.as_mut() {
                    Some(pool) => {
                        pool.retarget(&problem, seed);
                        let before = pool.worker_compute_s();
                        let outcome = optimise(&problem, &settings, pool, &mut progress)?;
                        (outcome, pool.worker_compute_s() - before)
                    }
                    None => {
                        let mut evaluator = InProcess::new(&problem, seed);
                        (
                            optimise(&problem, &settings, &mut evaluator as &mut dyn Evaluator, &mut progress)?,
                            0.0,
                        )
                    }
                };
                runs.push(SeedRun {
                    seed,
                    best_design: outcome.best_design,
                    best_cost_m: outcome.best_cost_m,
                    wall_s: wall0.elapsed().as_secs_f64(),
                    cpu_s: report::cpu_seconds() - cpu0 + worker_cpu,
                    history: outcome.history.clone(),
                });
                last = Some(outcome);
            }
            let outcome = last.ok_or_else(|| RunError::failed("no seed ran"))?;
            let best = runs
                .iter()
                .min_by(|a, b| a.best_cost_m.total_cmp(&b.best_cost_m))
                .cloned()
                .ok_or_else(|| RunError::failed("no seed ran"))?;
            let costs: Vec<f64> = runs.iter().map(|r| r.best_cost_m).collect();
            let (median, iqr) = median_iqr(&costs);
            let mc = if robust {
                Some(crate::interrupt::monte_carlo(
                    &problem,
                    best.best_design,
                    args.mc,
                    best.seed,
                    RunError::failed,
                )?)
            } else {
                None
            };
            entries.push(StudyEntry {
                case: case.clone(),
                optimizer: optimizer.name().to_string(),
                seed: best.seed,
                best_design: best.best_design,
                best_cost_m: best.best_cost_m,
                nof: outcome.nof,
                corner_simulations: outcome.corner_simulations,
                wall_s: best.wall_s,
                cpu_s: best.cpu_s,
                seed_best_costs_m: costs,
                median_cost_m: median,
                iqr_cost_m: iqr,
                mc,
                mc_centre,
                history_monotone: runs
                    .iter()
                    .all(|r| r.history.windows(2).all(|w| w[1].best_cost_m <= w[0].best_cost_m)),
                best_history: best.history,
            });
        }
    }
    if let Some(mut pool) = pool.take() {
        pool.finish();
    }
    progress.0.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let study = StudyReport {
        version: env!("CARGO_PKG_VERSION"),
        note: RECONSTRUCTED_NOTE,
        seeds: args.seeds,
        mc_samples: args.mc,
        workers,
        wall_s,
        entries,
    };
    write_outputs(&out, &study)?;
    Ok(format!(
        "study of {} cases × DE, GA × {} seeds (Monte Carlo {} samples) in {wall_s:.1} s\nwrote {}/study.json, tables.md and figures\n",
        cases.len(),
        args.seeds,
        args.mc,
        out.display()
    ))
}

fn write_outputs(out: &Path, study: &StudyReport) -> Result<(), RunError> {
    let json = serde_json::to_string_pretty(study).map_err(RunError::because("cannot encode the study"))?;
    figures::write_figures(out, study)?;
    write_atomically(&out.join("tables.md"), tables(study).as_bytes())
        .map_err(RunError::io(format!("cannot write tables.md in {}", out.display())))?;
    write_atomically(&out.join("study.json"), json.as_bytes())
        .map_err(RunError::io(format!("cannot write study.json in {}", out.display())))
}
