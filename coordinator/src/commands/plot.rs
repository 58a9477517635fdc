//! `robopt plot DIR`: the figures of a finished run, drawn again from its
//! `result.json` — the cost history and the arm with its error at the
//! destination.

use std::path::{Path, PathBuf};

use clap::Args;
use robopt_protocol::Problem;
use serde_json::Value;

use crate::plot;
use crate::report::RESULT_FILE;
use crate::run::GenerationRecord;
use crate::RunError;

#[derive(Debug, Clone, Args)]
pub struct PlotArgs {
    /// A run's output folder, holding the result.json that `robopt run` wrote.
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Where to write history.svg and arm.svg (default: DIR).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// What the figures need of a result.json.
struct RunResult {
    title: String,
    design: Vec<f64>,
    seed: u64,
    history: Vec<GenerationRecord>,
    problem: Problem,
}

/// `key` of the result object, or an error naming the file and the key.
fn key<'a>(file: &Path, result: &'a Value, key: &str, what: &str) -> Result<&'a Value, RunError> {
    result.get(key).ok_or_else(|| {
        RunError::bad_input(format!(
            "{}: no key \"{key}\" ({what}; robopt run writes it)",
            file.display()
        ))
    })
}

fn refused(file: &Path, key: &str, why: impl std::fmt::Display) -> RunError {
    RunError::bad_input(format!("{}: key \"{key}\": {why}", file.display()))
}

/// A cost of the history: a number, or null where none was finite.
fn cost(file: &Path, record: &Value, at: &str, name: &str) -> Result<f64, RunError> {
    match record.get(name) {
        Some(Value::Null) => Ok(f64::NAN),
        Some(v) => v
            .as_f64()
            .ok_or_else(|| refused(file, &format!("{at}.{name}"), format!("{v} is not a cost in m"))),
        None => Err(refused(file, &format!("{at}.{name}"), "missing")),
    }
}

fn read_result(file: &Path) -> Result<RunResult, RunError> {
    let text = std::fs::read_to_string(file).map_err(|e| {
        RunError::bad_input(format!(
            "{}: cannot read it ({e}); give the folder of a finished robopt run",
            file.display()
        ))
    })?;
    let result: Value =
        serde_json::from_str(&text).map_err(|e| RunError::bad_input(format!("{}: not JSON ({e})", file.display())))?;
    if !result.is_object() {
        return Err(RunError::bad_input(format!(
            "{}: not a result object (robopt run writes {{\"best_design\": …, \"history\": …}})",
            file.display()
        )));
    }
    let design_value = key(file, &result, "best_design", "the design's variables by name")?;
    let seed = key(file, &result, "seed", "the run's seed")?;
    let seed = seed
        .as_u64()
        .ok_or_else(|| refused(file, "seed", format!("{seed} is not a whole number ≥ 0")))?;
    let problem = Problem::from_json(key(file, &result, "problem", "the problem as run")?)
        .map_err(|e| refused(file, "problem", e))?;
    let design = crate::input::design_from_object(
        &problem,
        design_value,
        &format!("{}: key \"best_design\"", file.display()),
    )?;
    let reach = robopt_worker::cost::feasibility(&problem, &design);
    if let Some(why) = reach.unreachable {
        return Err(refused(file, "best_design", why));
    }
    let records = key(file, &result, "history", "one record per generation")?
        .as_array()
        .ok_or_else(|| refused(file, "history", "not a list of generations"))?;
    if records.is_empty() {
        return Err(refused(file, "history", "no generation recorded"));
    }
    let history = records
        .iter()
        .enumerate()
        .map(|(i, record)| {
            let at = format!("history[{i}]");
            let generation = record
                .get("generation")
                .ok_or_else(|| refused(file, &format!("{at}.generation"), "missing"))?;
            let generation = generation.as_u64().ok_or_else(|| {
                refused(
                    file,
                    &format!("{at}.generation"),
                    format!("{generation} is not a generation number"),
                )
            })? as usize;
            Ok(GenerationRecord {
                generation,
                best_cost_m: cost(file, record, &at, "best_cost_m")?,
                mean_cost_m: cost(file, record, &at, "mean_cost_m")?,
                worst_cost_m: f64::NAN,
                feasible: 0,
                nof: 0,
            })
        })
        .collect::<Result<Vec<_>, RunError>>()?;
    let text_of = |name: &str| result.get(name).and_then(Value::as_str);
    let title = plot::run_title(
        text_of("task").unwrap_or("run"),
        text_of("optimizer").unwrap_or("optimizer"),
        seed,
    );
    Ok(RunResult {
        title,
        design,
        seed,
        history,
        problem,
    })
}

/// `robopt plot DIR [--out DIR]`: checks DIR/result.json, draws both
/// figures in memory, and only then writes them.
pub fn plot(args: &PlotArgs) -> Result<String, RunError> {
    if !args.dir.is_dir() {
        return Err(RunError::bad_input(format!(
            "{}: no such folder (give the output folder of a robopt run)",
            args.dir.display()
        )));
    }
    let file = args.dir.join(RESULT_FILE);
    let run = read_result(&file)?;
    let history = plot::cost_history_svg(&run.title, &plot::run_series(&run.history))?;
    let arm = plot::arm_motion_svg(&run.problem, &run.design, run.seed)?;
    let out = args.out.clone().unwrap_or_else(|| args.dir.clone());
    std::fs::create_dir_all(&out)
        .map_err(|e| RunError::bad_input(format!("--out {}: cannot create the folder: {e}", out.display())))?;
    let written = [("history.svg", history), ("arm.svg", arm)].map(|(name, svg)| (out.join(name), svg));
    for (path, svg) in &written {
        crate::input::write_atomically(path, svg.as_bytes())
            .map_err(RunError::io(format!("cannot write {}", path.display())))?;
    }
    Ok(format!(
        "wrote {} and {} (from {})",
        written[0].0.display(),
        written[1].0.display(),
        file.display()
    ))
}
