//! `robopt run`: one optimisation (or the continuation of a killed one),
//! with progress and checkpoints hooked into the run loop.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use super::common::problem_of;
use crate::checkpoint::{has_checkpoint, remove_checkpoints, Checkpoint, Checkpointer};
use crate::cli::{PoolPlan, RunArgs};
use crate::evaluator::InProcess;
use crate::pool::PoolEvaluator;
use crate::progress::Progress;
use crate::report::{self, RunReport};
use crate::run::{run_to_end, GenerationRecord, RunObserver, RunState};
use crate::RunError;

/// Progress and checkpoints, after every generation.
struct Hooks {
    progress: Progress,
    checkpoint: Checkpointer,
}

impl RunObserver for Hooks {
    fn generation_done(&mut self, record: &GenerationRecord, state: &RunState) -> Result<(), RunError> {
        self.checkpoint.generation_done(record, state)?;
        self.progress.generation_done(record, state)
    }
}

/// `robopt run`: one optimisation, or the continuation of a killed one.
pub fn run(args: &RunArgs) -> Result<String, RunError> {
    // Everything is checked, and the initial population drawn, before the
    // output folder is touched or a worker started.
    let (label, source, problem, mut state, out_dir, pool_from_checkpoint) = match &args.resume {
        Some(dir) => {
            let checkpoint = Checkpoint::load(dir)?;
            let problem = checkpoint
                .problem()
                .map_err(|e| RunError::bad_input(format!("--resume {}: {e}", dir.display())))?;
            (
                checkpoint.label,
                checkpoint.source,
                problem,
                checkpoint.state,
                dir.clone(),
                checkpoint.pool,
            )
        }
        None => {
            let loaded = problem_of(&args.problem)?;
            let file = &loaded.optimizer;
            let optimizer = args
                .optimizer
                .or(file.name)
                .unwrap_or(crate::optimizer::OptimizerKind::De);
            let dimension = loaded.problem.variables().len();
            let settings = args.budget.settings(optimizer, dimension, args.seed, file)?;
            let given = file.settings_with(&args.settings).map_err(RunError::bad_input)?;
            crate::run::check_memory(settings.population, loaded.problem.steps(), args.pool.spawned())?;
            let state = RunState::with_settings(&loaded.problem, &settings, &given)?;
            let out_dir = args.out.clone().unwrap_or_else(|| {
                PathBuf::from("runs").join(format!("{}-{}-s{}", loaded.label, settings.optimizer, settings.seed))
            });
            (loaded.label, loaded.source, loaded.problem, state, out_dir, None)
        }
    };
    let problem = &problem;
    crate::prework::check_and_warn(problem, None)?;
    let settings = state.settings;
    let pool_text = args.pool.pool.clone().or(pool_from_checkpoint.clone());
    let PoolPlan { workers, options } = args.pool.resolve(pool_from_checkpoint)?;
    let created_folder = !out_dir.exists();
    if args.resume.is_none() {
        report::prepare_output(&out_dir, args.force)?;
    }
    let mut execute = || -> Result<String, RunError> {
        let started = Instant::now();
        let cpu_start = report::cpu_seconds();
        let mut hooks = Hooks {
            progress: Progress::new(&state),
            checkpoint: Checkpointer::new(
                &out_dir,
                Checkpoint::new(&label, &source, problem, pool_text.clone(), state.clone()),
            ),
        };
        let (outcome, pool_report) = if let Some(options) = &options {
            let mut evaluator = PoolEvaluator::start(problem, settings.seed, options)?;
            let outcome = run_to_end(problem, &mut state, &mut evaluator, &mut hooks);
            // The workers say goodbye and exit while the last checkpoint and
            // the history are written (the checkpoint first: a checkpoint
            // that could not be written is the first failure, said as such).
            evaluator.stop_workers();
            let history = outcome.as_ref().ok().map(|o| {
                hooks
                    .checkpoint
                    .finish()
                    .and_then(|()| report::write_history(&out_dir, &label, &settings, &o.history))
            });
            let pool_report = evaluator.finish();
            let outcome = outcome?;
            history.unwrap_or(Ok(()))?;
            (outcome, Some(pool_report))
        } else {
            let mut evaluator = InProcess::new(problem, settings.seed);
            let outcome = run_to_end(problem, &mut state, &mut evaluator, &mut hooks)?;
            // A checkpoint that could not be written (a full disk) is the
            // first failure and is said as such, before the history tries.
            hooks.checkpoint.finish()?;
            report::write_history(&out_dir, &label, &settings, &outcome.history)?;
            (outcome, None)
        };
        hooks.progress.bar.finish_and_clear();
        let wall_s = started.elapsed().as_secs_f64();
        let cpu_s = report::cpu_seconds() - cpu_start;
        let mut report = RunReport::new(&label, &source, problem, &settings, workers, outcome, wall_s, cpu_s);
        report.pool = pool_report;
        report.optimizer_settings = state.optimizer.settings_json();
        report.resumed = args.resume.is_some();
        let path = report::write_result(&out_dir, &report)?;
        // The result supersedes the checkpoint.
        remove_checkpoints(&out_dir);

        let mut out = String::new();
        let _ = writeln!(
            out,
            "{} on {} (seed {}): best cost {:.6e} {}{} after {} evaluations ({} corner simulations) in {wall_s:.2} s",
            settings.optimizer.name().to_uppercase(),
            source,
            settings.seed,
            report.outcome.best_cost_m,
            problem.robust().objective.unit(),
            super::common::objective_note(problem, report.outcome.best_cost_m),
            report.outcome.nof,
            report.outcome.corner_simulations
        );
        let _ = writeln!(
            out,
            "best design  {}",
            super::common::show_design(problem, &report.outcome.best_design)
        );
        for flag in &report.at_bounds {
            let _ = writeln!(out, "at a bound   {flag}: the optimum may lie outside the box");
        }
        let nominal = report.nominal["nominal_error_m"].as_f64();
        let _ = writeln!(
            out,
            "nominal      {}",
            super::cost::nominal_line(problem, nominal.or(Some(f64::INFINITY)), report.best_mean_error_m)
        );
        if let Some(warning) = report::nominal_warning(problem, nominal, report.best_mean_error_m) {
            eprintln!("warning: {warning}");
        }
        let _ = writeln!(out, "wrote        {} (and history.csv, history.svg)", path.display());
        if let Some(note) = report.note {
            let _ = writeln!(out, "note         {note}");
        }
        let _ = std::io::stderr().flush();
        Ok(out)
    };
    execute().map_err(|error| after_failure(error, &out_dir, created_folder))
}

/// A run that failed or was stopped: with a checkpoint, the error says how
/// to continue; without one (it failed before its first generation),
/// nothing is left behind — not even the output folder it made.
fn after_failure(error: RunError, out_dir: &std::path::Path, created_folder: bool) -> RunError {
    if has_checkpoint(out_dir) {
        let resume = format!("robopt run --resume {}", out_dir.display());
        return match error {
            RunError::Interrupted { signal, .. } => RunError::Interrupted {
                signal,
                continue_with: Some(resume),
            },
            RunError::Failed { message, source } => RunError::Failed {
                message: format!("{message} (the last checkpoint stays: {resume} continues the run)"),
                source,
            },
            // A checkpoint, history or result that could not be written
            // (a full disk): the checkpoint before it stands.
            RunError::Io { context, source } => RunError::Io {
                context: format!("{context} (the last checkpoint stays: {resume} continues the run)"),
                source,
            },
            other => other,
        };
    }
    if created_folder {
        // Only an empty folder goes.
        let _ = std::fs::remove_dir(out_dir);
    }
    error
}
