//! What the commands share: the problem a user named, and how a design
//! and a task are shown.

use robopt_protocol::{Design, Problem};
use serde_json::json;

use crate::cli::ProblemArgs;
use crate::input::{load_problem, LoadedProblem};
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
