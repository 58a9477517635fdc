//! What the commands share: the problem a user named, and how a design
//! and a task are shown.

use std::fmt::Write as _;

use robopt_protocol::{Design, Problem};
use serde_json::json;

use crate::cli::{DesignArgs, ProblemArgs};
use crate::input::{load_problem, parse_design, LoadedProblem};
use crate::report::reconstructed_note;
use crate::RunError;

pub(crate) fn problem_of(args: &ProblemArgs) -> Result<LoadedProblem, RunError> {
    load_problem(args.problem.as_deref(), args.task.as_deref())
}

/// What `simulate`, `cost` and `verify` look at: the problem, the design and
/// the seed.
pub(crate) struct Subject {
    pub loaded: LoadedProblem,
    pub design: Design,
    pub seed: u64,
}

/// The subject of a command: `--design` on the named problem, or the best
/// design of a finished run (`--design-from`) with the run's problem and
/// seed unless others are named; `--seed` defaults to 1.
pub(crate) fn subject(problem: &ProblemArgs, design: &DesignArgs, seed: Option<u64>) -> Result<Subject, RunError> {
    let named = problem.problem.is_some() || problem.task.is_some();
    match (&design.design, &design.design_from) {
        (Some(text), _) => Ok(Subject {
            loaded: problem_of(problem)?,
            design: parse_design(text, "--design")?,
            seed: seed.unwrap_or(1),
        }),
        (None, Some(run)) => {
            let finished = FinishedRun::read(run)?;
            Ok(Subject {
                loaded: if named { problem_of(problem)? } else { finished.loaded },
                design: finished.design,
                seed: seed.unwrap_or(finished.seed),
            })
        }
        (None, None) => Err(RunError::bad_input("give --design L1,L2,M1,M2 or --design-from RUN")),
    }
}

/// The best design of a finished run, read from its result.json.
struct FinishedRun {
    loaded: LoadedProblem,
    design: Design,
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
        let design: Design = serde_json::from_value(key("best_design")?.clone())
            .map_err(|e| RunError::bad_input(format!("--design-from {shown}: key \"best_design\": {e}")))?;
        design
            .check_physical(&format!("--design-from {shown}"))
            .map_err(RunError::bad_input)?;
        let seed = key("seed")?
            .as_u64()
            .ok_or_else(|| RunError::bad_input(format!("--design-from {shown}: key \"seed\": not a whole number")))?;
        let problem: Problem = serde_json::from_value(key("problem")?.clone())
            .map_err(|e| RunError::bad_input(format!("--design-from {shown}: key \"problem\": {e}")))?;
        problem
            .validate()
            .map_err(|e| RunError::bad_input(format!("{e} (in the problem of --design-from {shown})")))?;
        let label = result.get("task").and_then(|t| t.as_str()).unwrap_or("run").to_string();
        Ok(FinishedRun {
            loaded: LoadedProblem {
                problem,
                label,
                source: format!("the run {}", path.display()),
            },
            design,
            seed,
        })
    }
}

pub(crate) fn design_json(d: &Design) -> serde_json::Value {
    json!([d.l1, d.l2, d.m1, d.m2])
}

pub(crate) fn describe_task(problem: &Problem) -> String {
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

/// A command's JSON: its own `fields`, then what every command states: the
/// seed, where the problem came from, the problem as run (defaults filled
/// in) and the note on reconstructed defaults.
pub(crate) fn json_report(mut fields: serde_json::Value, loaded: &LoadedProblem, seed: u64) -> String {
    if let Some(map) = fields.as_object_mut() {
        map.insert("seed".into(), json!(seed));
        map.insert("problem_source".into(), json!(loaded.source));
        map.insert("problem".into(), json!(loaded.problem));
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
            format!("{} ({})", loaded.source, describe_task(&loaded.problem)),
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
