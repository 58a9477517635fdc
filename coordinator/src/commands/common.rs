//! What the commands share: the problem a user named, and how a design
//! and a task are shown.

use std::fmt::Write as _;

use robopt_protocol::dh::TaskPoints;
use robopt_protocol::Problem;
use serde_json::json;

use crate::cli::{DesignArgs, ProblemArgs};
use crate::input::{design_from_object, load_problem, parse_design, LoadedProblem};
use crate::report::reconstructed_note;
use crate::RunError;

pub(crate) fn problem_of(args: &ProblemArgs) -> Result<LoadedProblem, RunError> {
    let mut loaded = load_problem(args.problem.as_deref(), args.task.as_deref())?;
    apply_robust_flags(&mut loaded.problem, args)?;
    Ok(loaded)
}

/// `--estimator`, `--samples`, `--replicates`, `--objective`, `--k`, `--q`
/// over the problem's `[robust]` section: a new estimator drops the
/// section's samples, a new objective its k and q, unless given too. The
/// result is validated as the section would be.
pub fn apply_robust_flags(problem: &mut Problem, args: &ProblemArgs) -> Result<(), RunError> {
    use toml::Value;
    let flags = [
        ("estimator", args.estimator.clone().map(Value::String)),
        ("samples", args.samples.map(Value::Integer)),
        ("replicates", args.replicates.map(Value::Integer)),
        ("objective", args.objective.clone().map(Value::String)),
        ("k", args.k.map(Value::Float)),
        ("q", args.q.map(Value::Float)),
    ];
    if flags.iter().all(|(_, v)| v.is_none()) {
        return Ok(());
    }
    let mut table = problem.robust().to_table();
    if args.estimator.is_some() {
        table.remove("samples");
    }
    if args.objective.is_some() {
        table.remove("k");
        table.remove("q");
    }
    for (key, value) in flags {
        if let Some(value) = value {
            table.insert(key.to_string(), value);
        }
    }
    let robust =
        robopt_protocol::Robust::from_toml(Some(&Value::Table(table)), problem.noise_factor_count()).map_err(|e| {
            RunError::bad_input(format!(
                "{e} (from --estimator/--samples/--replicates/--objective/--k/--q)"
            ))
        })?;
    problem.set_robust(robust);
    Ok(())
}

/// What `simulate`, `cost` and `verify` look at: the problem, the design and
/// the seed.
pub struct Subject {
    pub loaded: LoadedProblem,
    /// The problem's variables in order.
    pub design: Vec<f64>,
    pub seed: u64,
}

/// The subject of a command: `--design` on the named problem, or the best
/// design of a finished run (`--design-from`) with the run's problem and
/// seed unless others are named; `--seed` defaults to 1.
pub(crate) fn subject(problem: &ProblemArgs, design: &DesignArgs, seed: Option<u64>) -> Result<Subject, RunError> {
    let named = problem.problem.is_some() || problem.task.is_some();
    match (&design.design, &design.design_from) {
        (Some(text), _) => {
            let loaded = problem_of(problem)?;
            let design = parse_design(text, "--design", &loaded.problem)?;
            Ok(Subject {
                loaded,
                design,
                seed: seed.unwrap_or(1),
            })
        }
        (None, Some(run)) => {
            let finished = FinishedRun::read(run)?;
            let loaded = if named {
                problem_of(problem)?
            } else {
                let mut loaded = finished.loaded;
                apply_robust_flags(&mut loaded.problem, problem)?;
                loaded
            };
            crate::input::check_design(&loaded.problem, &finished.design, &format!("--design-from {}", run.display()))
                .map_err(|e| RunError::bad_input(format!("{e} (the run's design does not fit the problem named)")))?;
            Ok(Subject {
                loaded,
                design: finished.design,
                seed: seed.unwrap_or(finished.seed),
            })
        }
        (None, None) => Err(RunError::bad_input(
            "give --design (the variables' values in order, or name=value: L1,L2,M1,M2 for the planar arm) or --design-from RUN",
        )),
    }
}

/// The best design of a finished run, read from its result.json.
struct FinishedRun {
    loaded: LoadedProblem,
    design: Vec<f64>,
    seed: u64,
}

impl FinishedRun {
    /// `path` is a result.json or the folder holding one.
    fn read(path: &std::path::Path) -> Result<FinishedRun, RunError> {
        let file = if path.is_dir() {
            path.join(crate::report::RESULT_FILE)
        } else {
            path.to_path_buf()
        };
        let shown = file.display().to_string();
        let text = std::fs::read_to_string(&file)
            .map_err(|e| RunError::bad_input(format!("--design-from {shown}: cannot read it: {e}")))?;
        let result: serde_json::Value = serde_json::from_str(&text)
            .map_err(|e| RunError::bad_input(format!("--design-from {shown}: not a robopt result.json ({e})")))?;
        let key = |name: &str| {
            result.get(name).ok_or_else(|| {
                RunError::bad_input(format!(
                    "--design-from {shown}: no key {name:?}: not a robopt result.json"
                ))
            })
        };
        let seed = key("seed")?
            .as_u64()
            .ok_or_else(|| RunError::bad_input(format!("--design-from {shown}: key \"seed\": not a whole number")))?;
        let problem = Problem::from_json(key("problem")?).map_err(|e| match e {
            robopt_protocol::ProblemError::Invalid { .. } => {
                RunError::bad_input(format!("{e} (in the problem of --design-from {shown})"))
            }
            other => RunError::bad_input(format!("--design-from {shown}: key \"problem\": {other}")),
        })?;
        let design = design_from_object(
            &problem,
            key("best_design")?,
            &format!("--design-from {shown}: key \"best_design\""),
        )?;
        let label = result.get("task").and_then(|t| t.as_str()).unwrap_or("run").to_string();
        Ok(FinishedRun {
            loaded: LoadedProblem {
                problem,
                label,
                source: format!("the run {}", path.display()),
                optimizer: Default::default(),
            },
            design,
            seed,
        })
    }
}

/// A number for people: six decimals, or six digits after the point of an
/// exponent when fixed notation would hide it or run to hundreds of digits
/// (a design typed as 1e308 or 5e-324).
pub(crate) fn show_number(value: f64) -> String {
    let magnitude = value.abs();
    if value == 0.0 || !value.is_finite() || (1e-4..1e7).contains(&magnitude) {
        format!("{value:.6}")
    } else {
        format!("{value:.6e}")
    }
}

/// A design for people: `l1 = 0.400000 m, …, m2 = 1.500000 kg`.
pub(crate) fn show_design(problem: &Problem, design: &[f64]) -> String {
    problem
        .variables()
        .iter()
        .zip(design)
        .map(|((name, unit, _), value)| format!("{name} = {} {unit}", show_number(*value)))
        .collect::<Vec<_>>()
        .join(", ")
}

/// How the runs are simulated, in a few words (docs/model.md §8): the
/// controller, the integrator and its substeps, the hold, the error
/// measure; "open loop, Euler" for the study's.
pub(crate) fn describe_scheme(problem: &Problem) -> String {
    let control = problem.control();
    let mut parts = vec![match control.kind {
        robopt_protocol::ControlKind::OpenLoop => "open loop".to_string(),
        robopt_protocol::ControlKind::Pd => "PD".to_string(),
    }];
    if control.torque_limit.is_some() {
        parts.push("torque limits".to_string());
    }
    let integrator = match problem.integrator() {
        robopt_protocol::Integrator::Euler => "Euler",
        robopt_protocol::Integrator::SemiImplicit => "semi-implicit Euler",
        robopt_protocol::Integrator::Rk4 => "RK4",
    };
    parts.push(match problem.substeps() {
        1 => integrator.to_string(),
        s => format!("{integrator} ×{s} a period"),
    });
    if problem.settle() > 0.0 {
        parts.push(format!("hold {} s", problem.settle()));
    }
    if problem.error_measure() != robopt_protocol::ErrorMeasure::Final {
        parts.push(format!("{} error", problem.error_measure()));
    }
    parts.join(", ")
}

/// The task in one line: the kind of arm, the motion, the steps.
pub(crate) fn describe_task(problem: &Problem) -> String {
    match problem {
        Problem::Planar(p) => {
            let t = &p.task;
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
                problem.dt()
            )
        }
        Problem::Dh(p) => {
            let points = match &p.task.points {
                TaskPoints::Cartesian { start, destination, .. } => format!(
                    "from ({}, {}, {}) to ({}, {}, {}) m",
                    start[0], start[1], start[2], destination[0], destination[1], destination[2]
                ),
                TaskPoints::Joints { start_q, destination_q } => {
                    let q = |v: &[f64]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(", ");
                    format!("from q = ({}) to ({}) rad", q(start_q), q(destination_q))
                }
            };
            format!(
                "{}-joint DH arm, {} {points} in {} s, {} steps of {} s",
                p.joints(),
                p.task.trajectory,
                p.task.duration,
                problem.steps(),
                problem.dt()
            )
        }
    }
}

/// A command's JSON: its own `fields`, then what every command states: the
/// seed, where the problem came from, the problem as run (defaults filled
/// in) and the note on reconstructed defaults.
/// What a cost is beyond the study's mean, for text output: "" for the
/// mean; " (mean+3s over 64 simulations of sobol)" otherwise; with the S/N
/// in dB for `sn`.
pub(crate) fn objective_note(problem: &robopt_protocol::Problem, cost: f64) -> String {
    let robust = problem.robust();
    let default = robopt_protocol::Robust::default();
    if problem.is_deterministic() || *robust == default {
        return String::new();
    }
    let what = match robust.objective {
        robopt_protocol::Objective::Sn => format!("mean square error, S/N {:.2} dB", robopt_worker::sn_db(cost)),
        other => other.label(),
    };
    format!(
        " ({what} over {} simulations: {} × {} replicate{})",
        robopt_worker::cost::runs(problem),
        match robust.samples {
            Some(n) => format!("{} {n}", robust.estimator),
            None => robust.estimator.to_string(),
        },
        robust.replicates,
        if robust.replicates == 1 { "" } else { "s" }
    )
}

pub(crate) fn json_report(mut fields: serde_json::Value, loaded: &LoadedProblem, seed: u64) -> String {
    if let Some(map) = fields.as_object_mut() {
        map.insert("seed".into(), json!(seed));
        map.insert("problem_source".into(), json!(loaded.source));
        map.insert("problem".into(), loaded.problem.to_json());
        map.insert("note".into(), json!(reconstructed_note(&loaded.problem)));
    }
    serde_json::to_string_pretty(&fields).unwrap_or_default()
}

/// A command's text for people: the task first, then the command's labelled
/// lines in one column, the note on reconstructed defaults last.
pub(crate) struct TextReport<'a> {
    loaded: &'a LoadedProblem,
    out: String,
}

/// Width of the label column.
const LABEL: usize = 14;

impl<'a> TextReport<'a> {
    pub(crate) fn new(loaded: &'a LoadedProblem) -> TextReport<'a> {
        let mut report = TextReport {
            loaded,
            out: String::new(),
        };
        report.line(
            "task",
            format!(
                "{} ({}; {})",
                loaded.source,
                describe_task(&loaded.problem),
                describe_scheme(&loaded.problem)
            ),
        );
        report
    }

    /// `label` in the label column, then `text`.
    pub(crate) fn line(&mut self, label: &str, text: impl std::fmt::Display) {
        let _ = writeln!(self.out, "{label:<LABEL$}{text}");
    }

    /// A line under the previous one, in the text column.
    pub(crate) fn more(&mut self, text: impl std::fmt::Display) {
        self.line("", text);
    }

    pub(crate) fn finish(mut self) -> String {
        if let Some(note) = reconstructed_note(&self.loaded.problem) {
            self.line("note", note);
        }
        self.out
    }
}
