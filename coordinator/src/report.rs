//! What a run leaves in its output folder: `result.json` (docs/model.md §5 keys),
//! `history.csv` and `history.svg`. `result.json` is written last and
//! atomically, so its presence means a finished run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use robopt_protocol::{paper::RECONSTRUCTED_NOTE, Problem};
use serde::Serialize;

use crate::input::write_atomically;
use crate::plot;
use crate::run::{GenerationRecord, RunOutcome, RunSettings};
use crate::RunError;

pub const RESULT_FILE: &str = "result.json";

/// A design with its variables' names: an object by name in JSON.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedDesign {
    pub names: Vec<String>,
    /// In the problem's order.
    pub values: Vec<f64>,
}

impl NamedDesign {
    pub fn new(problem: &Problem, values: &[f64]) -> NamedDesign {
        NamedDesign {
            names: problem.variable_names(),
            values: values.to_vec(),
        }
    }

    /// The value of variable `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.names.iter().position(|n| n == name).map(|i| self.values[i])
    }
}

impl Serialize for NamedDesign {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = serializer.serialize_map(Some(self.names.len()))?;
        for (name, value) in self.names.iter().zip(&self.values) {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    pub version: &'static str,
    pub task: String,
    pub source: String,
    /// optimizer, population, generations, seed.
    #[serde(flatten)]
    pub settings: RunSettings,
    /// The optimizer's own settings, defaults filled in.
    pub optimizer_settings: serde_json::Value,
    pub workers: usize,
    /// The variables of the best design by name.
    pub best_design: NamedDesign,
    /// best_cost_m, best_replicate, nof, corner_simulations,
    /// infeasible_candidates, history.
    #[serde(flatten)]
    pub outcome: RunOutcome,
    pub wall_s: f64,
    pub cpu_s: f64,
    /// Peak resident memory of the coordinator, kB.
    pub peak_rss_kb: u64,
    /// Peak resident memory of the largest worker process it started, kB.
    pub worker_peak_rss_kb: u64,
    pub evaluations_per_s: f64,
    /// How each candidate was costed: estimator, objective, simulations.
    pub robust: serde_json::Value,
    /// The problem in the schema of its file, defaults filled in.
    pub problem: serde_json::Value,
    /// Variables of the best design at (within 1 % of the range of) a bound.
    pub at_bounds: Vec<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<&'static str>,
    /// Whether this result came from a run continued with --resume.
    pub resumed: bool,
    /// What the worker pool did (absent with --workers 0).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pool: Option<crate::pool::PoolReport>,
    /// The best design's nominal error (docs/model.md §8; [`nominal_json`]).
    #[serde(flatten)]
    pub nominal: serde_json::Value,
    /// The best design's mean error over its runs, m (the share's base).
    pub best_mean_error_m: Option<f64>,
}

/// How a candidate of `problem` is costed, for result.json and `cost
/// --json`: the estimator ("nominal" for the one run of a deterministic
/// problem), its samples and replicates, the objective (its name, its label
/// and k or q), the unit of the cost, the simulations per candidate and the
/// redraw rule; with `cost` given under objective `sn`, its S/N in dB.
pub fn robust_json(problem: &Problem, cost: Option<f64>) -> serde_json::Value {
    let robust = problem.robust();
    let mut value = serde_json::json!({
        "estimator": if problem.is_deterministic() { "nominal" } else { robust.estimator.name() },
        "samples": robust.samples,
        "replicates": robust.replicates,
        "objective": robust.objective,
        "objective_label": robust.objective.label(),
        "cost_unit": robust.objective.unit(),
        "simulations_per_candidate": robopt_worker::cost::runs(problem),
        "common_random_numbers": problem.redraw(),
    });
    if let (robopt_protocol::Objective::Sn, Some(cost), Some(map)) = (robust.objective, cost, value.as_object_mut()) {
        map.insert("sn_db".into(), serde_json::json!(robopt_worker::sn_db(cost)));
    }
    value
}

/// The nominal error beside a cost (docs/model.md §8), for every report:
/// `nominal_error_m` (the design's own error: every noise factor nominal,
/// no disturbance; null where it cannot be simulated or diverged), its
/// share of the mean error (null under `spread`, whose runs measure the
/// variation about the design's own end point: the nominal error is then
/// its bias, apart), and the error measure.
pub fn nominal_json(problem: &Problem, nominal_error_m: Option<f64>, mean_error_m: Option<f64>) -> serde_json::Value {
    let nominal = nominal_error_m.filter(|e| e.is_finite());
    // Under spread the mean is of another quantity (the variation, not the
    // error): no share.
    let spread = problem.error_measure() == robopt_protocol::ErrorMeasure::Spread;
    let share = match (nominal, mean_error_m) {
        (Some(n), Some(mean)) if mean > 0.0 && mean.is_finite() && !spread => Some(n / mean),
        _ => None,
    };
    serde_json::json!({
        "nominal_error_m": nominal,
        "nominal_share_of_mean_error": share,
        "error_measure": problem.error_measure(),
    })
}

/// The one line said on standard error where the nominal error is more
/// than half of the mean error: then the cost measures mostly the arm
/// itself (the drift of an uncorrected feed-forward, a controller's lag, or
/// the integrator's error), not what the tolerances and the disturbance do;
/// with what would separate the parts. None under `spread` (the parts are
/// apart already) and below half.
pub fn nominal_warning(problem: &Problem, nominal_error_m: Option<f64>, mean_error_m: Option<f64>) -> Option<String> {
    if problem.error_measure() == robopt_protocol::ErrorMeasure::Spread {
        return None;
    }
    let (nominal, mean) = (nominal_error_m?, mean_error_m?);
    if !(nominal.is_finite() && mean.is_finite() && mean > 0.0 && nominal > 0.5 * mean) {
        return None;
    }
    let cause = if problem.control().is_open_loop() {
        "an open-loop arm's own drift: the feed-forward torque, held over each period, integrated without correction"
    } else {
        "the controlled arm's own tracking error and the integration error"
    };
    let integrator = match problem.integrator() {
        robopt_protocol::Integrator::Rk4 => String::new(),
        other => format!(", [simulation] integrator = \"rk4\" (now \"{}\")", other.name()),
    };
    let controller = if problem.control().is_open_loop() {
        "[control] kind = \"pd\" with gains, "
    } else {
        ""
    };
    Some(format!(
        "the nominal error {nominal:.4e} m (the design itself: no tolerance, no disturbance) is {} of the mean \
         error {mean:.4e} m, so the cost measures mostly {cause}, not the tolerances and the disturbance. To separate \
         the parts: {controller}[task] error = \"spread\" (the variation about the design's own end point; its bias is \
         nominal_error_m), [simulation] substeps or a smaller dt{integrator}",
        crate::commands::cost::percent(nominal / mean)
    ))
}

/// Whether an output rests on the reconstructed defaults of docs/model.md §3.
/// (The planar arm's reconstructed bounds, tolerances or disturbance; a
/// DH problem is the user's own throughout.)
pub fn reconstructed_note(problem: &Problem) -> Option<&'static str> {
    let problem = problem.planar()?;
    let defaults = robopt_protocol::PlanarProblem::default();
    let rests = problem.bounds == defaults.bounds
        || problem.tolerance == defaults.tolerance
        || problem.disturbance.torque_sigma == defaults.disturbance.torque_sigma;
    rests.then_some(RECONSTRUCTED_NOTE)
}

/// How close to a bound a variable counts as at it: this fraction of its
/// range.
pub const AT_BOUND_FRACTION: f64 = 0.01;

/// The variables of `design` at (within [`AT_BOUND_FRACTION`] of the range
/// of) a bound of `problem`, e.g. "l2 = 0.5991 m at its upper bound 0.6": an
/// optimum there may lie beyond the box the user set.
pub fn at_bounds(problem: &Problem, design: &[f64]) -> Vec<String> {
    problem
        .variables()
        .into_iter()
        .zip(design)
        .filter_map(|((name, unit, [lower, upper]), &value)| {
            let near = AT_BOUND_FRACTION * (upper - lower);
            if value - lower <= near {
                Some(format!("{name} = {value:.4} {unit} at its lower bound {lower}"))
            } else if upper - value <= near {
                Some(format!("{name} = {value:.4} {unit} at its upper bound {upper}"))
            } else {
                None
            }
        })
        .collect()
}

impl RunReport {
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        label: &str,
        source: &str,
        problem: &Problem,
        settings: &RunSettings,
        workers: usize,
        outcome: RunOutcome,
        wall_s: f64,
        cpu_s: f64,
    ) -> RunReport {
        let (peak_rss_kb, worker_peak_rss_kb) = peak_rss_kb();
        let flags = at_bounds(problem, &outcome.best_design);
        let outcome_cost = outcome.best_cost_m;
        // The best design once more, in-process: its nominal error and the
        // mean error it is a share of (one cost; the same bits as the
        // pool's).
        let best = robopt_worker::CostModel::new(problem, settings.seed)
            .evaluate(&outcome.best_design, outcome.best_replicate);
        RunReport {
            version: env!("CARGO_PKG_VERSION"),
            task: label.to_string(),
            source: source.to_string(),
            settings: *settings,
            optimizer_settings: serde_json::Value::Null,
            workers,
            best_design: NamedDesign::new(problem, &outcome.best_design),
            evaluations_per_s: if wall_s > 0.0 { outcome.nof as f64 / wall_s } else { 0.0 },
            outcome,
            wall_s,
            cpu_s,
            peak_rss_kb,
            worker_peak_rss_kb,
            robust: robust_json(problem, Some(outcome_cost)),
            problem: problem.to_json(),
            at_bounds: flags,
            note: reconstructed_note(problem),
            resumed: false,
            pool: None,
            nominal: nominal_json(problem, best.nominal_error_m, best.mean_error_m),
            best_mean_error_m: best.mean_error_m,
        }
    }
}

/// Makes sure `dir` can take a result before any work starts: refuses a
/// finished result unless `force`, and proves the folder writable.
pub fn prepare_output(dir: &Path, force: bool) -> Result<(), RunError> {
    let result = dir.join(RESULT_FILE);
    if result.exists() && !force {
        return Err(RunError::bad_input(format!(
            "--out {}: it already holds a finished result ({}); pass --force to overwrite it or choose another folder",
            dir.display(),
            result.display()
        )));
    }
    if crate::checkpoint::has_checkpoint(dir) && !force {
        return Err(RunError::bad_input(format!(
            "--out {}: it holds the checkpoint of a run that did not finish; continue it with robopt run --resume {}, or pass --force to start over",
            dir.display(),
            dir.display()
        )));
    }
    let created = !dir.exists();
    std::fs::create_dir_all(dir)
        .map_err(|e| RunError::bad_input(format!("--out {}: cannot create the folder: {e}", dir.display())))?;
    // With --force the old run's files go now: a run that then fails or is
    // stopped must not sit beside another run's result.
    for old in [RESULT_FILE, "history.csv", "history.svg"] {
        let _ = std::fs::remove_file(dir.join(old));
    }
    crate::checkpoint::remove_checkpoints(dir);
    let probe = dir.join(".robopt-write-probe");
    std::fs::write(&probe, b"")
        .and_then(|()| std::fs::remove_file(&probe))
        .map_err(|e| {
            // A refused run leaves nothing, not even the folder it made.
            if created {
                let _ = std::fs::remove_dir(dir);
            }
            RunError::bad_input(format!("--out {}: the folder is not writable: {e}", dir.display()))
        })
}

pub fn history_csv(history: &[GenerationRecord]) -> String {
    let mut csv = String::from("generation,best_cost_m,mean_cost_m,worst_cost_m,feasible,nof\n");
    for r in history {
        let _ = writeln!(
            csv,
            "{},{},{},{},{},{}",
            r.generation, r.best_cost_m, r.mean_cost_m, r.worst_cost_m, r.feasible, r.nof
        );
    }
    csv
}

/// Writes `history.csv` and `history.svg` of a run of `task` under
/// `settings`.
pub fn write_history(
    dir: &Path,
    task: &str,
    settings: &RunSettings,
    history: &[GenerationRecord],
) -> Result<(), RunError> {
    let csv = dir.join("history.csv");
    write_atomically(&csv, history_csv(history).as_bytes())
        .map_err(RunError::io(format!("cannot write {}", csv.display())))?;
    let title = plot::run_title(task, settings.optimizer.name(), settings.seed);
    plot::run_history(&dir.join("history.svg"), &title, history)
}

/// Writes `result.json` (after the history files: it is written last).
/// Returns its path.
pub fn write_result(dir: &Path, report: &RunReport) -> Result<PathBuf, RunError> {
    let json = serde_json::to_string_pretty(report).map_err(RunError::because("cannot encode the result"))?;
    let path = dir.join(RESULT_FILE);
    write_atomically(&path, json.as_bytes()).map_err(RunError::io(format!("cannot write {}", path.display())))?;
    Ok(path)
}

/// getrusage of this process or of its waited-for children; None if the
/// call fails.
fn rusage(who: libc::c_int) -> Option<libc::rusage> {
    // SAFETY: getrusage only writes into the struct we hand it.
    let mut r: libc::rusage = unsafe { std::mem::zeroed() };
    (unsafe { libc::getrusage(who, &mut r) } == 0).then_some(r)
}

/// Peak resident memory of this process and of its largest waited-for
/// child (a worker), kB.
pub fn peak_rss_kb() -> (u64, u64) {
    let max_rss = |who| rusage(who).map_or(0, |r| r.ru_maxrss.max(0) as u64);
    (max_rss(libc::RUSAGE_SELF), max_rss(libc::RUSAGE_CHILDREN))
}

/// CPU time of this process and its waited-for children, s.
pub fn cpu_seconds() -> f64 {
    let seconds = |tv: libc::timeval| tv.tv_sec as f64 + tv.tv_usec as f64 * 1e-6;
    let usage = |who| rusage(who).map_or(0.0, |r| seconds(r.ru_utime) + seconds(r.ru_stime));
    usage(libc::RUSAGE_SELF) + usage(libc::RUSAGE_CHILDREN)
}
