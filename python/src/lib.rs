//! The native half of the Python package `robopt` (`robopt._robopt`); the
//! Python half (`python/robopt/__init__.py`) turns what it returns into
//! numpy arrays and dicts, and checks shapes and values first.
//!
//! Every number comes from the calls the `robopt` command line makes: a
//! cost from the workers' `CostModel`, a run from the coordinator's run
//! loop, a simulation and the Monte Carlo check from the `simulate` and
//! `verify` commands. So the package and the command line agree to the
//! bit. Work runs without the GIL; Ctrl-C stops it ([`parallel`]).
//!
//! Bad input is a `ValueError` naming the field and the value, a failed
//! run a `robopt.RunError`; nothing here panics on what a caller passes.

mod parallel;

use std::path::PathBuf;
use std::sync::Mutex;
use std::time::Instant;

use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyByteArray, PyDict, PyTuple};
use robopt_coordinator::cli::{BudgetArgs, DesignArgs, ProblemArgs, SimulateArgs, VerifyArgs};
use robopt_coordinator::commands::{apply_robust_flags, simulate_subject, verify_subject, Subject};
use robopt_coordinator::input::{check_design, load_problem, problem_from_json, LoadedProblem};
use robopt_coordinator::optimizer::{OptimizerKind, SettingsTable};
use robopt_coordinator::report::{cpu_seconds, RunReport};
use robopt_coordinator::run::{check_memory, RunState};
use robopt_worker::CostModel;

pyo3::create_exception!(
    robopt,
    RunError,
    PyRuntimeError,
    "A run, a cost or a check that failed after its input was accepted (a simulation that cannot go on, a write that failed)."
);

/// The coordinator's error as Python's: bad input is a `ValueError`, a stop
/// a `KeyboardInterrupt`, the rest a [`RunError`].
fn py_error(e: robopt_coordinator::RunError) -> PyErr {
    match e {
        e if e.is_bad_input() => PyValueError::new_err(e.to_string()),
        robopt_coordinator::RunError::Interrupted { .. } => PyKeyboardInterrupt::new_err(e.to_string()),
        e => RunError::new_err(e.to_string()),
    }
}

/// Above this much work (simulation steps × joints², about 4 ns each on
/// one core) a cost watches for Ctrl-C on a thread of its own; below it
/// (tens of milliseconds) it runs on the caller's.
const WATCHED_WORK: usize = 8_000_000;

/// A problem: the arm, the task, the tolerances, the disturbance, the
/// robust cost and the problem file's `[optimizer]` section.
#[pyclass(frozen, module = "robopt._robopt")]
struct NativeProblem {
    loaded: LoadedProblem,
    /// The cost models of the seed last costed, one per thread: their
    /// common random numbers and plans are kept between calls.
    models: Mutex<Option<(u64, Vec<CostModel>)>>,
}

impl NativeProblem {
    fn new(loaded: LoadedProblem) -> NativeProblem {
        NativeProblem {
            loaded,
            models: Mutex::new(None),
        }
    }

    fn problem(&self) -> &robopt_protocol::Problem {
        &self.loaded.problem
    }

    /// `threads` models of `seed`, the kept ones reused.
    fn take_models(&self, seed: u64, threads: usize) -> Vec<CostModel> {
        let kept = self.models.lock().unwrap_or_else(|e| e.into_inner()).take();
        let mut models = match kept {
            Some((s, models)) if s == seed => models,
            _ => Vec::new(),
        };
        models.truncate(threads);
        while models.len() < threads {
            models.push(CostModel::new(self.problem(), seed));
        }
        models
    }

    fn keep_models(&self, seed: u64, models: Vec<CostModel>) {
        *self.models.lock().unwrap_or_else(|e| e.into_inner()) = Some((seed, models));
    }

    /// The subject of `simulate` and `verify`, its design checked as the
    /// command line checks `--design`.
    fn subject(&self, design: Vec<f64>, seed: u64) -> PyResult<Subject> {
        check_design(self.problem(), &design, "design").map_err(py_error)?;
        Ok(Subject {
            loaded: self.loaded.clone(),
            design,
            seed,
        })
    }
}

/// Arguments of a command that takes its problem and design from a
/// [`Subject`]: the problem flags left empty.
fn no_problem_flags() -> ProblemArgs {
    ProblemArgs {
        problem: None,
        task: None,
        estimator: None,
        samples: None,
        replicates: None,
        objective: None,
        k: None,
        q: None,
    }
}

fn no_design_flags() -> DesignArgs {
    DesignArgs {
        design: None,
        design_from: None,
    }
}

/// One design's cost and what it is made of.
struct Costed {
    cost: f64,
    feasible: bool,
    diverged: bool,
    violation: f64,
    /// Each run's error (NaN where nothing was simulated); empty unless
    /// details were asked for.
    errors: Vec<f64>,
    /// The design's nominal error (NaN unless details were asked for and
    /// it was simulated).
    nominal_error_m: f64,
}

/// Refuses `count` results of 8 bytes that would not fit in half the memory
/// this machine has available: a `ValueError`, not an abort.
fn check_fits(count: usize, what: &str) -> PyResult<()> {
    let bytes = count as f64 * 8.0;
    match robopt_coordinator::run::available_memory_bytes() {
        Some(available) if bytes > 0.5 * available => Err(PyValueError::new_err(format!(
            "{what}: {count} values ({:.1} GB) would not fit in the {:.1} GB this machine has available; cost fewer designs at a time",
            bytes / 1e9,
            available / 1e9
        ))),
        _ => Ok(()),
    }
}

fn bytes_of(values: impl IntoIterator<Item = f64>) -> Vec<u8> {
    values.into_iter().flat_map(f64::to_ne_bytes).collect()
}

#[pymethods]
impl NativeProblem {
    /// A built-in task: `paper:cubic-i` … (as `--task`).
    #[staticmethod]
    fn from_task(name: &str) -> PyResult<NativeProblem> {
        load_problem(None, Some(name)).map(NativeProblem::new).map_err(py_error)
    }

    /// A problem file (as `--problem`).
    #[staticmethod]
    fn from_toml(path: PathBuf) -> PyResult<NativeProblem> {
        load_problem(Some(&path), None)
            .map(NativeProblem::new)
            .map_err(py_error)
    }

    /// The schema of a problem file as JSON text.
    #[staticmethod]
    fn from_json(text: &str) -> PyResult<NativeProblem> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| PyValueError::new_err(format!("problem: not JSON-like data: {e}")))?;
        problem_from_json(&value, "dict", "dict")
            .map(NativeProblem::new)
            .map_err(py_error)
    }

    /// The problem in its file's schema as JSON text, defaults filled in,
    /// its `[optimizer]` section included when it has one.
    fn to_json(&self) -> String {
        let mut value = self.problem().to_json();
        let section = self.loaded.optimizer.to_table();
        if let (Some(map), false) = (value.as_object_mut(), section.is_empty()) {
            map.insert("optimizer".into(), serde_json::to_value(section).unwrap_or_default());
        }
        value.to_string()
    }

    #[getter]
    fn label(&self) -> &str {
        &self.loaded.label
    }

    #[getter]
    fn source(&self) -> &str {
        &self.loaded.source
    }

    #[getter]
    fn kind(&self) -> &'static str {
        self.problem().kind()
    }

    #[getter]
    fn steps(&self) -> usize {
        self.problem().steps()
    }

    #[getter]
    fn joints(&self) -> usize {
        self.problem().joints()
    }

    #[getter]
    fn deterministic(&self) -> bool {
        self.problem().is_deterministic()
    }

    /// Simulations one cost takes.
    #[getter]
    fn simulations(&self) -> usize {
        robopt_worker::cost::runs(self.problem())
    }

    /// (name, unit, lower, upper) of each variable, in design order.
    fn variables(&self) -> Vec<(String, &'static str, f64, f64)> {
        self.problem()
            .variables()
            .into_iter()
            .map(|(name, unit, [lower, upper])| (name, unit, lower, upper))
            .collect()
    }

    /// The robust-cost JSON of result.json (estimator, objective, unit …).
    fn robust_json(&self) -> String {
        robopt_coordinator::report::robust_json(self.problem(), None).to_string()
    }

    /// This problem with its `[robust]` section changed as the command
    /// line's `--estimator … --q` change it.
    #[pyo3(signature = (estimator=None, samples=None, replicates=None, objective=None, k=None, q=None))]
    fn with_robust(
        &self,
        estimator: Option<String>,
        samples: Option<i64>,
        replicates: Option<i64>,
        objective: Option<String>,
        k: Option<f64>,
        q: Option<f64>,
    ) -> PyResult<NativeProblem> {
        let flags = ProblemArgs {
            estimator,
            samples,
            replicates,
            objective,
            k,
            q,
            ..no_problem_flags()
        };
        let mut loaded = self.loaded.clone();
        apply_robust_flags(&mut loaded.problem, &flags).map_err(py_error)?;
        Ok(NativeProblem::new(loaded))
    }

    /// The costs of `rows` designs (`designs`: rows × variables f64 in
    /// native byte order) under `seed` on `workers` threads. Returns byte
    /// arrays: costs, and with `details` feasible (u8), diverged (u8),
    /// violation and the runs' errors (rows × simulations).
    fn cost<'py>(
        &self,
        py: Python<'py>,
        designs: &[u8],
        rows: usize,
        seed: u64,
        workers: usize,
        details: bool,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let d = self.problem().variables().len();
        if designs.len() != rows.saturating_mul(d).saturating_mul(8) {
            return Err(PyValueError::new_err(format!(
                "designs: {} bytes for {rows} designs of {d} variables",
                designs.len()
            )));
        }
        let values: Vec<f64> = designs
            .chunks_exact(8)
            .map(|c| f64::from_ne_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect();
        let runs = self.simulations();
        let all: Vec<usize> = (0..runs).collect();
        let work = |model: &mut CostModel, i: usize| -> Costed {
            let design = &values[i * d..(i + 1) * d];
            let feasibility = model.feasibility(design);
            let not_simulated = || if details { vec![f64::NAN; runs] } else { Vec::new() };
            // The design's own error, for the details (docs/model.md §8).
            let nominal = |model: &mut CostModel| {
                if details {
                    model.nominal_error(design).unwrap_or(f64::NAN)
                } else {
                    f64::NAN
                }
            };
            if !feasibility.is_feasible() {
                return Costed {
                    cost: f64::INFINITY,
                    feasible: false,
                    diverged: false,
                    violation: feasibility.violation,
                    errors: not_simulated(),
                    nominal_error_m: f64::NAN,
                };
            }
            let mut errors = vec![0.0; runs];
            match model.corner_errors(design, 0, &all, &mut errors) {
                Ok(()) => {
                    let diverged = errors.iter().any(|e| !e.is_finite());
                    Costed {
                        cost: if diverged {
                            f64::INFINITY
                        } else {
                            model.cost_of(&errors)
                        },
                        feasible: true,
                        diverged,
                        violation: 0.0,
                        errors: if details { errors } else { Vec::new() },
                        nominal_error_m: nominal(model),
                    }
                }
                // Feasible yet not simulated: ranked as a diverged design is.
                Err(_) => Costed {
                    cost: f64::INFINITY,
                    feasible: false,
                    diverged: false,
                    violation: robopt_coordinator::run::DIVERGED_VIOLATION,
                    errors: not_simulated(),
                    nominal_error_m: f64::NAN,
                },
            }
        };
        if details {
            check_fits(rows.saturating_mul(runs), "designs × simulations of return_details")?;
        }
        let threads = workers.clamp(1, rows.max(1));
        let costing = || {
            let mut models = self.take_models(seed, threads);
            let costed = parallel::map(&mut models, rows, &work);
            self.keep_models(seed, models);
            costed
        };
        let joints = self.problem().joints();
        let work_size = rows
            .saturating_mul(runs)
            .saturating_mul(self.problem().steps())
            .saturating_mul(joints * joints);
        let result = if work_size > WATCHED_WORK {
            parallel::interruptible(py, costing)
        } else {
            Ok(py.detach(costing))
        };
        let costed = match result?.map_err(py_error)? {
            Some(costed) => costed,
            None => return Err(PyKeyboardInterrupt::new_err("the cost was stopped")),
        };
        let array = |bytes: Vec<u8>| PyByteArray::new(py, &bytes).into_any();
        let costs = array(bytes_of(costed.iter().map(|c| c.cost)));
        if !details {
            return PyTuple::new(py, [costs]);
        }
        let feasible: Vec<u8> = costed.iter().map(|c| u8::from(c.feasible)).collect();
        let diverged: Vec<u8> = costed.iter().map(|c| u8::from(c.diverged)).collect();
        PyTuple::new(
            py,
            [
                costs,
                array(feasible),
                array(diverged),
                array(bytes_of(costed.iter().map(|c| c.violation))),
                array(bytes_of(costed.iter().flat_map(|c| c.errors.iter().copied()))),
                array(bytes_of(costed.iter().map(|c| c.nominal_error_m))),
            ],
        )
    }

    /// `robopt simulate --json` of `design`: `actual` as `--actual` takes
    /// it, `torque_noise` step-major (steps × joints), the trajectory CSV
    /// when asked for. Returns (JSON, CSV or None).
    #[pyo3(signature = (design, seed, actual=None, torque_noise=None, trajectory=false))]
    fn simulate(
        &self,
        py: Python<'_>,
        design: Vec<f64>,
        seed: u64,
        actual: Option<String>,
        torque_noise: Option<Vec<f64>>,
        trajectory: bool,
    ) -> PyResult<(String, Option<String>)> {
        let subject = self.subject(design, seed)?;
        let folder =
            tempfile::tempdir().map_err(|e| RunError::new_err(format!("cannot make a scratch folder: {e}")))?;
        let noise_file = match torque_noise {
            Some(values) => {
                let joints = self.problem().joints().max(1);
                let mut csv = String::with_capacity(values.len() * 24);
                for row in values.chunks(joints) {
                    let cells: Vec<String> = row.iter().map(|v| format!("{v:?}")).collect();
                    csv.push_str(&cells.join(","));
                    csv.push('\n');
                }
                let path = folder.path().join("torque_noise.csv");
                std::fs::write(&path, csv).map_err(|e| {
                    RunError::new_err(format!("cannot write the torque noise to {}: {e}", path.display()))
                })?;
                Some(path)
            }
            None => None,
        };
        let trajectory_csv = trajectory.then(|| folder.path().join("trajectory.csv"));
        let args = SimulateArgs {
            problem: no_problem_flags(),
            design: no_design_flags(),
            actual,
            torque_noise_file: noise_file,
            seed: Some(seed),
            json: true,
            trajectory_csv: trajectory_csv.clone(),
        };
        let json = parallel::interruptible(py, || simulate_subject(&args, subject))?.map_err(py_error)?;
        let csv = match trajectory_csv {
            Some(path) => Some(
                std::fs::read_to_string(&path)
                    .map_err(|e| RunError::new_err(format!("cannot read the trajectory back: {e}")))?,
            ),
            None => None,
        };
        Ok((json, csv))
    }

    /// `robopt verify --json` of `design` with `mc` samples.
    fn verify(&self, py: Python<'_>, design: Vec<f64>, mc: usize, seed: u64) -> PyResult<String> {
        let subject = self.subject(design, seed)?;
        let args = VerifyArgs {
            problem: no_problem_flags(),
            design: no_design_flags(),
            mc,
            seed: Some(seed),
            json: true,
        };
        parallel::interruptible(py, || verify_subject(&args, subject))?.map_err(py_error)
    }
}

/// One optimisation, as `robopt run` does it, on `workers` threads of this
/// process. `settings` is the optimizer's own settings as JSON text;
/// `callback(record)` after each generation stops the run when it returns
/// something true. Returns result.json's content as JSON text.
#[pyfunction]
#[pyo3(signature = (problem, optimizer, seed, workers, population=None, generations=None, nof=None, settings=None, callback=None))]
#[allow(clippy::too_many_arguments)]
fn run(
    py: Python<'_>,
    problem: &NativeProblem,
    optimizer: Option<&str>,
    seed: u64,
    workers: usize,
    population: Option<usize>,
    generations: Option<usize>,
    nof: Option<u64>,
    settings: Option<&str>,
    callback: Option<Bound<'_, PyAny>>,
) -> PyResult<String> {
    let loaded = &problem.loaded;
    let file = &loaded.optimizer;
    let kind = match optimizer {
        None => file.name.unwrap_or(OptimizerKind::De),
        Some(name) => OptimizerKind::from_name(name).ok_or_else(|| {
            let names: Vec<&str> = OptimizerKind::ALL.iter().map(|k| k.name()).collect();
            PyValueError::new_err(format!("optimizer = {name:?}: the optimizers are {}", names.join(", ")))
        })?,
    };
    if generations.is_some() && nof.is_some() {
        return Err(PyValueError::new_err(
            "generations and nof: give the budget one way, not both",
        ));
    }
    let budget = BudgetArgs {
        population,
        generations,
        nof,
    };
    let dimension = loaded.problem.variables().len();
    let run_settings = budget.settings(kind, dimension, seed, file).map_err(py_error)?;
    let mut given: SettingsTable = file.settings.clone();
    if let Some(text) = settings {
        let extra: SettingsTable = serde_json::from_str(text).map_err(|e| {
            PyValueError::new_err(format!(
                "settings = {text}: not a table of the optimizer's settings: {e}"
            ))
        })?;
        given.extend(extra);
    }
    let problem_ref = &loaded.problem;
    check_memory(run_settings.population, problem_ref.steps(), 0).map_err(py_error)?;
    robopt_coordinator::prework::check_and_warn(problem_ref, None).map_err(py_error)?;

    let started = Instant::now();
    let cpu_start = cpu_seconds();
    let mut state = parallel::interruptible(py, || RunState::with_settings(problem_ref, &run_settings, &given))?
        .map_err(py_error)?;
    let mut evaluator = parallel::Threads::new(problem_ref, run_settings.seed, workers);
    let names = problem_ref.variable_names();
    let mut stopped = false;
    while !state.is_finished() {
        let record = parallel::interruptible(py, || state.step(problem_ref, &mut evaluator))?.map_err(py_error)?;
        let Some(callback) = &callback else { continue };
        let info = PyDict::new(py);
        info.set_item("generation", record.generation)?;
        info.set_item("best_cost", record.best_cost_m)?;
        info.set_item("mean_cost", record.mean_cost_m)?;
        info.set_item("worst_cost", record.worst_cost_m)?;
        info.set_item("feasible", record.feasible)?;
        info.set_item("nof", record.nof)?;
        if let Some(best) = &state.best {
            let design = PyDict::new(py);
            for (name, value) in names.iter().zip(&best.design) {
                design.set_item(name, value)?;
            }
            info.set_item("best_design", design)?;
        }
        if callback.call1((info,))?.is_truthy()? {
            stopped = !state.is_finished();
            break;
        }
    }
    use robopt_coordinator::evaluator::Evaluator as _;
    let outcome = state.outcome(evaluator.runs() as u64).map_err(py_error)?;
    let wall_s = started.elapsed().as_secs_f64();
    let cpu_s = cpu_seconds() - cpu_start;
    let mut report = RunReport::new(
        &loaded.label,
        &loaded.source,
        problem_ref,
        &run_settings,
        workers,
        outcome,
        wall_s,
        cpu_s,
    );
    report.optimizer_settings = state.optimizer.settings_json();
    let mut value =
        serde_json::to_value(&report).map_err(|e| RunError::new_err(format!("cannot encode the result: {e}")))?;
    if let Some(map) = value.as_object_mut() {
        map.insert("stopped_by_callback".into(), serde_json::Value::Bool(stopped));
        map.insert("threads".into(), serde_json::Value::from(workers));
    }
    Ok(value.to_string())
}

/// The names of the optimizers `run` takes.
#[pyfunction]
fn optimizers() -> Vec<&'static str> {
    OptimizerKind::ALL.iter().map(|k| k.name()).collect()
}

/// The built-in tasks `Problem.from_task` takes.
#[pyfunction]
fn tasks() -> Vec<String> {
    robopt_protocol::paper::case_names()
        .into_iter()
        .map(|name| format!("paper:{name}"))
        .collect()
}

#[pymodule]
fn _robopt(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<NativeProblem>()?;
    m.add_function(wrap_pyfunction!(run, m)?)?;
    m.add_function(wrap_pyfunction!(optimizers, m)?)?;
    m.add_function(wrap_pyfunction!(tasks, m)?)?;
    m.add("RunError", m.py().get_type::<RunError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
