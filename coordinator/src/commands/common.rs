//! What the commands share: the problem a user named, and how a design
//! and a task are shown.

use std::fmt::Write as _;

use robopt_protocol::{Design, Problem};
use serde_json::json;

use crate::cli::ProblemArgs;
use crate::input::{load_problem, LoadedProblem};
use crate::report::reconstructed_note;
use crate::RunError;

pub(crate) fn problem_of(args: &ProblemArgs) -> Result<LoadedProblem, RunError> {
    load_problem(args.problem.as_deref(), args.task.as_deref())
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
