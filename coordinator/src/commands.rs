//! The user's commands: `simulate`, `cost` and `run`. Each checks all its
//! input first, then works, then prints; the binary maps the result to an
//! exit code.

use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use robopt_protocol::{Design, Problem};
use robopt_worker::{disturbance, simulate_observed, Arm, CommandPlan, CostModel};
use serde_json::json;

use crate::checkpoint::{remove_checkpoints, Checkpoint, Checkpointer};
use crate::cli::{CostArgs, ProblemArgs, RunArgs, SimulateArgs};
use crate::evaluator::InProcess;
use crate::input::{load_problem, parse_design, read_torque_noise, write_atomically, LoadedProblem};
use crate::pool::{PoolEvaluator, PoolOptions};
use crate::report::{self, reconstructed_note, RunReport};
use crate::run::{run_to_end, GenerationRecord, RunObserver, RunSettings, RunState};
use crate::RunError;
use robopt_protocol::services::PoolName;
use std::time::Duration;

fn problem_of(args: &ProblemArgs) -> Result<LoadedProblem, RunError> {
    load_problem(args.problem.as_deref(), args.task.as_deref())
}

fn design_json(d: &Design) -> serde_json::Value {
    json!([d.l1, d.l2, d.m1, d.m2])
}

fn describe_task(problem: &Problem) -> String {
    let t = &problem.task;
    format!(
        "{} from ({}, {}) to ({}, {}) m in {} s, elbow {:+}, {} steps of {} s",
        t.trajectory,
        t.start[0],
        t.start[1],
        t.destination[0],
        t.destination[1],
        t.duration,
        t.elbow_sign,
        problem.steps(),
        problem.simulation.dt
    )
}

/// `robopt simulate`: one experiment.
pub fn simulate(args: &SimulateArgs) -> Result<String, RunError> {
    let loaded = problem_of(&args.problem)?;
    let problem = &loaded.problem;
    let design = parse_design(&args.design, "--design")?;
    let actual = match &args.actual {
        Some(text) => parse_design(text, "--actual")?,
        None => design,
    };
    let steps = problem.steps();
    let (noise, noise_source) = match &args.torque_noise_file {
        Some(path) => (
            Some(read_torque_noise(path, steps)?),
            format!("file {}", path.display()),
        ),
        None if problem.disturbance.is_off() => (None, "none".to_string()),
        None => {
            let d = &problem.disturbance;
            (
                Some(disturbance::realisation(args.seed, 0, 0, d.torque_sigma, d.phi, steps)),
                format!(
                    "AR(1), στ = {:?} N·m, φ = {}, stream (seed {}, corner 0, replicate 0)",
                    d.torque_sigma, d.phi, args.seed
                ),
            )
        }
    };
    let plan = CommandPlan::new(problem, design).map_err(|e| RunError::bad_input(format!("{e} (in --design)")))?;
    let arm = Arm::new(actual, &problem.simulation);

    let mut trajectory_rows = args.trajectory_csv.as_ref().map(|_| String::with_capacity(steps * 120));
    if let Some(csv) = trajectory_rows.as_mut() {
        csv.push_str("t_s,theta1_rad,theta2_rad,theta1_dot_rad_s,theta2_dot_rad_s,tau1_nm,tau2_nm,x_m,y_m\n");
    }
    let dt = problem.simulation.dt;
    let outcome = simulate_observed(&plan, &arm, noise.as_deref(), |record| {
        if let Some(csv) = trajectory_rows.as_mut() {
            let [x, y] = robopt_worker::kinematics::forward_kinematics(actual.l1, actual.l2, record.q);
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{}",
                record.step as f64 * dt,
                record.q[0],
                record.q[1],
                record.qd[0],
                record.qd[1],
                record.applied_torque[0],
                record.applied_torque[1],
                x,
                y
            );
        }
    });
    if let (Some(path), Some(mut csv)) = (&args.trajectory_csv, trajectory_rows) {
        // The final state has no torque: the motion is over.
        let [x, y] = outcome.final_position;
        let _ = writeln!(
            csv,
            "{},{},{},{},{},,,{},{}",
            steps as f64 * dt,
            outcome.final_q[0],
            outcome.final_q[1],
            outcome.final_qd[0],
            outcome.final_qd[1],
            x,
            y
        );
        write_atomically(path, csv.as_bytes())
            .map_err(|e| RunError::failed(format!("cannot write --trajectory-csv {}: {e}", path.display())))?;
    }

    if args.json {
        let value = json!({
            "final_error_m": outcome.final_error_m,
            "final_q": [outcome.final_q[0], outcome.final_q[1]],
            "final_qd": [outcome.final_qd[0], outcome.final_qd[1]],
            "final_position": outcome.final_position,
            "design": design_json(&design),
            "actual": design_json(&actual),
            "steps": steps,
            "seed": args.seed,
            "disturbance": noise_source,
            "problem_source": loaded.source,
            "problem": problem,
            "note": reconstructed_note(problem),
        });
        return Ok(serde_json::to_string_pretty(&value).unwrap_or_default());
    }
    let mut out = String::new();
    let _ = writeln!(out, "task          {} ({})", loaded.source, describe_task(problem));
    let _ = writeln!(out, "commanded     {design}");
    let _ = writeln!(out, "as built      {actual}");
    let _ = writeln!(out, "disturbance   {noise_source}");
    let _ = writeln!(
        out,
        "final angles  θ1 = {:.9} rad, θ2 = {:.9} rad",
        outcome.final_q[0], outcome.final_q[1]
    );
    let _ = writeln!(
        out,
        "final rates   θ̇1 = {:.6e} rad/s, θ̇2 = {:.6e} rad/s",
        outcome.final_qd[0], outcome.final_qd[1]
    );
    let _ = writeln!(
        out,
        "final point   ({:.9}, {:.9}) m",
        outcome.final_position[0], outcome.final_position[1]
    );
    let _ = writeln!(out, "final error   {:.6e} m", outcome.final_error_m);
    if let Some(note) = reconstructed_note(problem) {
        let _ = writeln!(out, "note          {note}");
    }
    Ok(out)
}

/// `robopt cost`: the robust (or deterministic) cost of one design.
pub fn cost(args: &CostArgs) -> Result<String, RunError> {
    let loaded = problem_of(&args.problem)?;
    let problem = &loaded.problem;
    let design = parse_design(&args.design, "--design")?;
    let evaluation = CostModel::new(problem, args.seed).evaluate(design, 0);
    let feasible = evaluation.feasibility.is_feasible();
    if args.json {
        let value = json!({
            "feasible": feasible,
            "violation": evaluation.feasibility.violation,
            "reasons": evaluation.feasibility.reasons,
            "design": design_json(&design),
            "corner_designs": evaluation.corner_designs.iter().map(design_json).collect::<Vec<_>>(),
            "corner_errors_m": evaluation.corner_errors_m,
            "mean_error_m": evaluation.mean_error_m,
            "deterministic": problem.is_deterministic(),
            "seed": args.seed,
            "problem_source": loaded.source,
            "problem": problem,
            "note": reconstructed_note(problem),
        });
        return Ok(serde_json::to_string_pretty(&value).unwrap_or_default());
    }
    let mut out = String::new();
    let _ = writeln!(out, "task      {} ({})", loaded.source, describe_task(problem));
    let _ = writeln!(out, "design    {design}");
    let _ = writeln!(
        out,
        "feasible  {}",
        if feasible {
            "yes".to_string()
        } else {
            format!("no (violation {:.6})", evaluation.feasibility.violation)
        }
    );
    for reason in &evaluation.feasibility.reasons {
        let _ = writeln!(out, "          {reason}");
    }
    let kind = if problem.is_deterministic() {
        "deterministic: one nominal simulation, no disturbance"
    } else {
        "L8 corners, ±tolerance, each with its own disturbance"
    };
    let _ = writeln!(out, "corners   {kind}");
    for (i, d) in evaluation.corner_designs.iter().enumerate() {
        let error = evaluation
            .corner_errors_m
            .get(i)
            .map_or("-".to_string(), |e| format!("{e:.6e} m"));
        let _ = writeln!(
            out,
            "  {:>2}  l1 {:.6}  l2 {:.6}  m1 {:.6}  m2 {:.6}  error {error}",
            i + 1,
            d.l1,
            d.l2,
            d.m1,
            d.m2
        );
    }
    match evaluation.mean_error_m {
        Some(mean) => {
            let _ = writeln!(out, "cost      {mean:.6e} m (mean error, seed {})", args.seed);
        }
        None => {
            let _ = writeln!(out, "cost      none: the design cannot reach the task");
        }
    }
    if let Some(note) = reconstructed_note(problem) {
        let _ = writeln!(out, "note      {note}");
    }
    Ok(out)
}

/// Progress on stderr (hidden when stderr is not a terminal).
struct Progress {
    bar: indicatif::ProgressBar,
    started: Instant,
    nof_at_start: u64,
}

impl Progress {
    fn new(state: &RunState) -> Progress {
        let bar = indicatif::ProgressBar::new(state.settings.generations as u64 + 1);
        bar.set_position(state.next_generation as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} generation {pos}/{len}  {msg}  {eta} left")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Progress {
            bar,
            started: Instant::now(),
            nof_at_start: state.nof,
        }
    }
}

impl RunObserver for Progress {
    fn generation_done(&mut self, record: &GenerationRecord, _state: &RunState) -> Result<(), RunError> {
        let rate = (record.nof - self.nof_at_start) as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        self.bar
            .set_message(format!("best {:.4e} m  {rate:.0} evaluations/s", record.best_cost_m));
        self.bar.inc(1);
        Ok(())
    }
}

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
            (
                checkpoint.label,
                checkpoint.source,
                checkpoint.problem,
                checkpoint.state,
                dir.clone(),
                checkpoint.pool,
            )
        }
        None => {
            let loaded = problem_of(&args.problem)?;
            let settings = RunSettings {
                optimizer: args.optimizer,
                population: args.population,
                generations: args.generations,
                seed: args.seed,
            };
            let state = RunState::new(&loaded.problem, &settings)?;
            let out_dir = args.out.clone().unwrap_or_else(|| {
                PathBuf::from("runs").join(format!("{}-{}-s{}", loaded.label, settings.optimizer, settings.seed))
            });
            (loaded.label, loaded.source, loaded.problem, state, out_dir, None)
        }
    };
    let problem = &problem;
    let settings = state.settings;
    // With --no-spawn, --workers is how many external workers to wait for
    // before the first generation (default 1; more may join at any time).
    let workers = match (args.workers, args.no_spawn) {
        (Some(0), true) => {
            return Err(RunError::bad_input(
                "--workers 0 with --no-spawn: an external pool needs at least one worker to wait for",
            ));
        }
        (Some(n), _) => n,
        (None, true) => 1,
        (None, false) => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    if workers > robopt_protocol::services::MAX_WORKERS {
        return Err(RunError::bad_input(format!(
            "--workers {workers}: a pool takes at most {}",
            robopt_protocol::services::MAX_WORKERS
        )));
    }
    let pool_text = args.pool.clone().or(pool_from_checkpoint);
    let pool_name = pool_text
        .as_deref()
        .map(PoolName::parse)
        .transpose()
        .map_err(RunError::bad_input)?;
    if !(args.join_timeout_s.is_finite() && args.join_timeout_s > 0.0) {
        return Err(RunError::bad_input(format!(
            "--join-timeout-s {}: must be a positive number of seconds",
            args.join_timeout_s
        )));
    }
    let listen = args.listen.resolve(if args.no_spawn { 1 } else { workers })?;
    let use_pool = workers > 0 || args.no_spawn || listen.is_some();
    if args.resume.is_none() {
        report::prepare_output(&out_dir, args.force)?;
    }

    let started = Instant::now();
    let cpu_start = report::cpu_seconds();
    let mut hooks = Hooks {
        progress: Progress::new(&state),
        checkpoint: Checkpointer::new(
            &out_dir,
            Checkpoint::new(&label, &source, problem, pool_text.clone(), state.clone()),
        ),
    };
    let (outcome, pool_report) = if use_pool {
        let options = PoolOptions {
            pool: pool_name,
            workers,
            spawn: !args.no_spawn,
            join_timeout: Duration::from_secs_f64(args.join_timeout_s),
            listen,
        };
        let mut evaluator = PoolEvaluator::start(problem, settings.seed, &options)?;
        let outcome = run_to_end(problem, &mut state, &mut evaluator, &mut hooks);
        // The workers say goodbye and exit while the history is written.
        evaluator.stop_workers();
        let history = outcome
            .as_ref()
            .ok()
            .map(|o| report::write_history(&out_dir, &label, &settings, &o.history));
        let pool_report = evaluator.finish();
        let outcome = outcome?;
        history.unwrap_or(Ok(()))?;
        (outcome, Some(pool_report))
    } else {
        let mut evaluator = InProcess::new(problem, settings.seed);
        let outcome = run_to_end(problem, &mut state, &mut evaluator, &mut hooks)?;
        report::write_history(&out_dir, &label, &settings, &outcome.history)?;
        (outcome, None)
    };
    hooks.progress.bar.finish_and_clear();
    hooks.checkpoint.finish()?;
    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = report::cpu_seconds() - cpu_start;
    let mut report = RunReport::new(&label, &source, problem, &settings, workers, outcome, wall_s, cpu_s);
    report.pool = pool_report;
    report.resumed = args.resume.is_some();
    let path = report::write_result(&out_dir, &report)?;
    // The result supersedes the checkpoint.
    remove_checkpoints(&out_dir);

    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} on {} (seed {}): best cost {:.6e} m after {} evaluations ({} corner simulations) in {wall_s:.2} s",
        settings.optimizer.name().to_uppercase(),
        source,
        settings.seed,
        report.outcome.best_cost_m,
        report.outcome.nof,
        report.outcome.corner_simulations
    );
    let _ = writeln!(out, "best design  {}", report.outcome.best_design);
    let _ = writeln!(out, "wrote        {} (and history.csv, history.svg)", path.display());
    if let Some(note) = report.note {
        let _ = writeln!(out, "note         {note}");
    }
    let _ = std::io::stderr().flush();
    Ok(out)
}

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
