//! Costing on several threads of this process, each with its own cost
//! model, and a long call that Ctrl-C in Python stops.
//!
//! A cost is a pure function of the design, the seed and the draw (a
//! model's caches only remember what it computed), so which thread costs
//! which design changes no number: results are the same for any count.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use pyo3::prelude::*;
use robopt_coordinator::evaluator::{Evaluator, Job};
use robopt_coordinator::interrupt;
use robopt_coordinator::RunError;
use robopt_protocol::Problem;
use robopt_worker::CostModel;

/// How often a long call looks at Python's signals (Ctrl-C).
const SIGNAL_POLL: Duration = Duration::from_millis(50);

/// The signal a Ctrl-C in Python stands for in the coordinator's loops.
const SIGINT: i32 = 2;

/// `work(model, i)` for every item `i < count`, in item order, on one
/// thread per model (the calling thread alone for one model or one item).
/// Items are handed out one at a time, so a slow design holds up only its
/// own thread. `None` once a stop was asked for ([`interrupt::request`]).
pub fn map<R: Send>(
    models: &mut [CostModel],
    count: usize,
    work: &(dyn Fn(&mut CostModel, usize) -> R + Sync),
) -> Result<Option<Vec<R>>, RunError> {
    let next = AtomicUsize::new(0);
    let abandoned = AtomicBool::new(false);
    let run = |model: &mut CostModel| -> Vec<(usize, R)> {
        let mut done = Vec::new();
        while interrupt::requested().is_none() && !abandoned.load(Ordering::Relaxed) {
            let i = next.fetch_add(1, Ordering::Relaxed);
            if i >= count {
                break;
            }
            done.push((i, work(model, i)));
        }
        done
    };
    // No more threads than items.
    let threads = models.len().min(count.max(1));
    let parts: Vec<Vec<(usize, R)>> = match &mut models[..threads] {
        [] => return Err(RunError::failed("no cost model to cost with")),
        [model] => vec![run(model)],
        models => std::thread::scope(|scope| {
            let mut handles = Vec::with_capacity(models.len());
            for model in models.iter_mut() {
                let handle = std::thread::Builder::new()
                    .name("robopt-cost".into())
                    .spawn_scoped(scope, || run(model))
                    .map_err(RunError::because("cannot start a costing thread"));
                match handle {
                    Ok(handle) => handles.push(handle),
                    Err(e) => {
                        // The started threads stop at their next item.
                        abandoned.store(true, Ordering::Relaxed);
                        for handle in handles {
                            let _ = handle.join();
                        }
                        return Err(e);
                    }
                }
            }
            handles
                .into_iter()
                .map(|h| h.join().map_err(|_| RunError::failed("a costing thread panicked")))
                .collect::<Result<Vec<_>, _>>()
        })?,
    };
    let mut slots: Vec<Option<R>> = (0..count).map(|_| None).collect();
    for (i, value) in parts.into_iter().flatten() {
        slots[i] = Some(value);
    }
    Ok(slots.into_iter().collect())
}

/// Runs `work` without the GIL on a thread of its own while this thread
/// watches Python's signals: a Ctrl-C (KeyboardInterrupt) asks the
/// coordinator's loops to stop ([`interrupt::request`]), waits for `work`
/// to unwind, and is raised. Other Python threads run meanwhile.
pub fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce() -> T + Send) -> PyResult<T> {
    py.detach(|| {
        let caller = std::thread::current();
        let finished = AtomicBool::new(false);
        std::thread::scope(|scope| {
            let handle = scope.spawn(|| {
                let value = work();
                finished.store(true, Ordering::Release);
                caller.unpark();
                value
            });
            let mut stopped: Option<PyErr> = None;
            while !finished.load(Ordering::Acquire) {
                std::thread::park_timeout(SIGNAL_POLL);
                if stopped.is_none() && !finished.load(Ordering::Acquire) {
                    if let Err(e) = Python::attach(|py| py.check_signals()) {
                        interrupt::request(SIGINT);
                        stopped = Some(e);
                    }
                }
            }
            let value = handle
                .join()
                .map_err(|_| crate::RunError::new_err("robopt's work panicked (a bug: please report it)"));
            if let Some(e) = stopped {
                interrupt::clear();
                return Err(e);
            }
            value
        })
    })
}

/// The run loop's evaluator: a generation's candidates costed on
/// `models.len()` threads, as [`robopt_coordinator::evaluator::InProcess`]
/// costs them on one.
pub struct Threads {
    models: Vec<CostModel>,
    corners: Vec<usize>,
}

impl Threads {
    pub fn new(problem: &Problem, seed: u64, threads: usize) -> Threads {
        let models: Vec<CostModel> = (0..threads.max(1)).map(|_| CostModel::new(problem, seed)).collect();
        let corners = (0..models[0].runs()).collect();
        Threads { models, corners }
    }
}

impl Evaluator for Threads {
    fn evaluate(&mut self, jobs: &[Job]) -> Result<Vec<f64>, RunError> {
        let corners = &self.corners;
        let work = |model: &mut CostModel, i: usize| -> Result<f64, RunError> {
            let mut errors = vec![0.0; corners.len()];
            robopt_coordinator::evaluator::cost_job(model, &jobs[i], corners, &mut errors)
        };
        match map(&mut self.models, jobs.len(), &work)? {
            Some(costs) => costs.into_iter().collect(),
            None => interrupt::check().and(Err(RunError::failed("the costing stopped"))),
        }
    }

    fn runs(&self) -> usize {
        self.corners.len()
    }
}
