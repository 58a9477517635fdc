//! [`PoolEvaluator`]: the run loop's [`Evaluator`] backed by worker
//! processes; its start-up is in `startup.rs`, the supervision of its
//! workers in `supervise.rs`.

use std::process::Child;
use std::time::{Duration, Instant};

use robopt_protocol::messages::{ItemStatus, ProblemMessage, ResultItem, WorkItem, RUNS_PER_ITEM};
use robopt_protocol::services::PoolName;
use robopt_protocol::Problem;
use robopt_worker::objective_value;
use serde::Serialize;

use super::dispatcher::{DispatchError, DispatchStats, Dispatcher, TransportEvent};
use super::remote::RemoteTransport;
use super::shm::{self, ShmTransport};
use super::spawn;
use crate::evaluator::{Evaluator, Job};
use crate::RunError;

use super::poll::poll_both;
use super::supervise::Supervised;

/// How the pool is formed.
#[derive(Debug, Clone)]
pub struct PoolOptions {
    /// `None`: a fresh pool name for this run.
    pub pool: Option<PoolName>,
    /// Workers to start; with `spawn` false, workers started separately join.
    pub workers: usize,
    pub spawn: bool,
    /// How long to wait for workers to join, and with none left, to return.
    pub join_timeout: Duration,
    /// Also accept workers on other hosts at a zenoh endpoint.
    pub listen: Option<Listen>,
    /// Say on stderr also what is harmless.
    pub verbose: bool,
}

/// Where and how remote workers join.
#[derive(Debug, Clone)]
pub struct Listen {
    pub endpoint: robopt_protocol::remote::Endpoint,
    /// Only sessions presenting these are admitted; `None` admits any.
    pub credentials: Option<robopt_protocol::remote::Credentials>,
    /// Over TLS: the CA, and this side's certificate and key.
    pub tls: Option<robopt_protocol::remote::TlsFiles>,
    /// Remote workers to wait for before the first generation (more may
    /// join at any time).
    pub wait_for: usize,
}

/// What the zenoh side of the pool did, for result.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RemoteReport {
    pub listen: String,
    pub authenticated: bool,
    /// The link is TLS, both ends authenticated by certificate.
    pub tls: bool,
    /// TLS connections refused (a certificate from another CA, expired, or
    /// none; a plain TCP connection or a port probe), as zenoh reported
    /// them; null without TLS, or when zenoh's reports could not be read.
    pub tls_refusals: Option<usize>,
    #[serde(flatten)]
    pub transport: shm::TransportStats,
}

/// What the pool did, for result.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct PoolReport {
    pub pool: String,
    pub spawned_workers: usize,
    /// Pids of the workers this run started (all stopped and reaped at its end).
    pub spawned_pids: Vec<u32>,
    /// What the dispatcher did.
    #[serde(flatten)]
    pub dispatch: DispatchStats,
    /// What the transport saw besides work.
    #[serde(flatten)]
    pub transport: shm::TransportStats,
    /// Workers started to replace ones that died.
    pub replacement_workers: u64,
    /// Jobs costed in the coordinator because no worker was left.
    pub jobs_costed_in_process: u64,
    /// Generations dispatched to the pool.
    pub generations: u64,
    /// The zenoh side, with --listen.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remote: Option<RemoteReport>,
}

/// Once the first worker joined, the run starts at most this much later
/// even if others have not joined yet.
pub const LATE_JOIN_GRACE: Duration = Duration::from_secs(2);

/// With no worker left this long, the coordinator costs in-process.
pub const FALLBACK_AFTER: Duration = Duration::from_secs(5);

pub struct PoolEvaluator {
    pub(super) transport: Option<ShmTransport>,
    pub(super) remote: Option<RemoteTransport>,
    pub(super) dispatcher: Dispatcher,
    pub(super) children: Vec<Child>,
    /// Spawned mode: the workers to keep alive, and how many replacements
    /// may still be started.
    pub(super) target_workers: usize,
    pub(super) replacements: spawn::Replacements,
    /// Deaths of local workers not yet answered by a replacement (the
    /// death can be seen before its process is reaped).
    pub(super) owed_replacements: usize,
    /// Costs in this process when no worker is left.
    pub(super) fallback: Option<crate::evaluator::InProcess>,
    pub(super) problem: Problem,
    pub(super) seed: u64,
    pub(super) run_id: u64,
    /// Simulations one cost takes (the runs of the problem's array).
    pub(super) runs: usize,
    pub(super) join_timeout: Duration,
    pub(super) report: PoolReport,
    /// Stop was sent to the workers.
    pub(super) stop_sent: bool,
}

impl PoolEvaluator {
    pub(super) fn transport(&mut self) -> Result<&mut ShmTransport, RunError> {
        self.transport
            .as_mut()
            .ok_or_else(|| RunError::failed("the pool is already shut down"))
    }

    /// Events of both transports, waiting up to `timeout` for the first.
    pub(super) fn poll(&mut self, timeout: Duration) -> Result<Vec<TransportEvent>, RunError> {
        let shm = self
            .transport
            .as_mut()
            .ok_or_else(|| RunError::failed("the pool is already shut down"))?;
        poll_both(shm, self.remote.as_mut(), timeout)
    }

    /// Costs later jobs for `problem` under `seed` (the pool stays up; the
    /// workers are sent the problem now).
    pub fn retarget(&mut self, problem: &Problem, seed: u64) -> Result<(), RunError> {
        let message = problem_message(self.run_id, problem)?;
        self.runs = robopt_worker::cost::runs(problem);
        self.problem = problem.clone();
        self.seed = seed;
        self.fallback = None;
        if let Some(transport) = self.transport.as_mut() {
            transport.set_run(seed, message.clone());
        }
        if let Some(remote) = self.remote.as_mut() {
            remote.set_run(seed, message);
        }
        Ok(())
    }

    /// Seconds the workers spent costing, as they report it.
    pub fn worker_compute_s(&self) -> f64 {
        self.dispatcher.stats.worker_compute_s
    }

    /// Tells every worker the run is over, without waiting: they say
    /// goodbye and exit while this process does other things (writes its
    /// history files); [`Self::finish`] then collects them.
    pub fn stop_workers(&mut self) {
        if !self.stop_sent {
            self.stop_sent = true;
            if let Some(transport) = &mut self.transport {
                transport.stop_all();
            }
            if let Some(remote) = &mut self.remote {
                remote.stop_all();
            }
        }
    }

    /// Stops the workers, waits for them, removes the pool's files, and
    /// returns what the pool did. Also runs on drop.
    pub fn finish(&mut self) -> PoolReport {
        self.stop_workers();
        if let Some(mut transport) = self.transport.take() {
            let mut remote = self.remote.take();
            // Collect goodbyes for a little while, so the workers' own counts
            // reach the report.
            let deadline = Instant::now() + Duration::from_secs(3);
            let members = |t: &ShmTransport, r: &mut Option<RemoteTransport>| {
                t.worker_count() + r.as_mut().map_or(0, |r| r.goodbyes_due())
            };
            while members(&transport, &mut remote) > 0 && Instant::now() < deadline {
                transport.children_exited(spawn::exited(&mut self.children));
                // Short waits: of two goodbyes sent within a millisecond,
                // the second woke a 2 ms wait only at its timeout here, in
                // every one of a dozen traced runs.
                if poll_both(&mut transport, remote.as_mut(), Duration::from_micros(250)).is_err() {
                    break;
                }
            }
            if let Some(remote) = remote.take() {
                if let Some(report) = self.report.remote.as_mut() {
                    report.transport = remote.stats;
                    report.tls_refusals = remote.tls_refusals();
                }
                remote.close();
            }
            spawn::stop_children(&mut self.children, Duration::from_secs(2));
            let pool = transport.pool.clone();
            self.report.dispatch = self.dispatcher.stats;
            self.report.replacement_workers = self.replacements.started;
            self.report.transport = transport.stats;
            drop(transport);
            robopt_worker::serve::remove_pool_files_if_last(&pool);
        }
        self.report.clone()
    }
}

impl Drop for PoolEvaluator {
    fn drop(&mut self) {
        self.finish();
    }
}

impl Evaluator for PoolEvaluator {
    fn evaluate(&mut self, jobs: &[Job]) -> Result<Vec<f64>, RunError> {
        let mut items = work_items(jobs, self.runs);
        let shm = self
            .transport
            .as_mut()
            .ok_or_else(|| RunError::failed("the pool is already shut down"))?;
        if self.fallback.is_some() && self.dispatcher.responsive_workers() == 0 {
            // Already costing here: take any worker that joined (or woke)
            // meanwhile, without waiting for one.
            for event in poll_both(shm, self.remote.as_mut(), Duration::ZERO)? {
                self.dispatcher.observe(&event);
            }
            if self.dispatcher.responsive_workers() == 0 {
                self.report.jobs_costed_in_process += jobs.len() as u64;
                return self.fallback.as_mut().map_or(Ok(Vec::new()), |f| f.evaluate(jobs));
            }
        }
        let mut transport = Supervised {
            shm,
            remote: self.remote.as_mut(),
            children: &mut self.children,
            target: self.target_workers,
            replacements: &mut self.replacements,
            owed: &mut self.owed_replacements,
        };
        self.report.generations += 1;
        match self.dispatcher.run(&mut transport, &mut items, FALLBACK_AFTER) {
            Ok(results) => Ok(costs(&results, self.runs, &self.problem.robust().objective)),
            Err(DispatchError::NoWorkers { remaining }) => {
                // The same library, so the same numbers: re-cost the whole
                // generation here rather than hang.
                eprintln!(
                    "robopt: no worker left in pool {} for {:.0} s ({remaining} items uncosted): costing in this process",
                    self.report.pool,
                    FALLBACK_AFTER.as_secs_f64()
                );
                self.report.jobs_costed_in_process += jobs.len() as u64;
                let (problem, seed) = (&self.problem, self.seed);
                self.fallback
                    .get_or_insert_with(|| crate::evaluator::InProcess::new(problem, seed))
                    .evaluate(jobs)
            }
            Err(DispatchError::Run(e)) => Err(e),
        }
    }

    fn runs(&self) -> usize {
        self.runs
    }
}

/// The problem of run `run_id` as its workers are sent it.
pub(super) fn problem_message(run_id: u64, problem: &Problem) -> Result<Box<ProblemMessage>, RunError> {
    ProblemMessage::new(run_id, problem).map(Box::new).ok_or_else(|| {
        RunError::bad_input(format!(
            "the problem's text is longer than the {} bytes a worker is sent",
            robopt_protocol::messages::MAX_PROBLEM_BYTES
        ))
    })
}

/// The work items of `jobs`, each job's runs in order, at most
/// [`RUNS_PER_ITEM`] to an item: `ceil(runs / 8)` consecutive items a job.
fn work_items(jobs: &[Job], runs: usize) -> Vec<WorkItem> {
    let per_job = runs.div_ceil(RUNS_PER_ITEM);
    let mut items = Vec::with_capacity(jobs.len() * per_job);
    for job in jobs {
        for first in (0..runs).step_by(RUNS_PER_ITEM) {
            let count = (runs - first).min(RUNS_PER_ITEM);
            let mask = (1u32 << count) - 1;
            items.push(WorkItem::new(&job.design, job.replicate, first as u32, mask));
        }
    }
    items
}

/// Each job's cost from its items' results (in [`work_items`]' order): the
/// objective of its simulation errors in simulation order, the reduction
/// `--workers 0` uses; +∞ where a run diverged.
fn costs(results: &[ResultItem], runs: usize, objective: &robopt_protocol::Objective) -> Vec<f64> {
    let per_job = runs.div_ceil(RUNS_PER_ITEM).max(1);
    let mut errors = Vec::with_capacity(runs);
    results
        .chunks(per_job)
        .map(|job| {
            if job.iter().any(|r| r.status() == Some(ItemStatus::Diverged)) {
                return f64::INFINITY;
            }
            errors.clear();
            for r in job {
                let count = (runs - r.first_run as usize).min(RUNS_PER_ITEM);
                errors.extend_from_slice(&r.errors_m[..count]);
            }
            objective_value(objective, &errors)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use robopt_protocol::Objective;

    fn job(x: f64) -> Job {
        Job {
            design: vec![x, 0.3, 2.0, 1.5],
            replicate: 0,
        }
    }

    /// What a worker would answer: run r's error is design[0] + r.
    fn answer(item: &WorkItem) -> ResultItem {
        let mut r = ResultItem {
            item_id: item.item_id,
            run_mask: item.run_mask,
            first_run: item.first_run,
            ..ResultItem::EMPTY
        };
        for k in (0..RUNS_PER_ITEM).filter(|k| item.run_mask & (1 << k) != 0) {
            r.errors_m[k] = item.design()[0] + (item.first_run as usize + k) as f64;
        }
        r
    }

    #[test]
    fn a_large_array_is_split_into_items_of_eight_runs_and_reassembled_in_run_order() {
        for runs in [1, 8, 16, 27, 64] {
            let jobs = [job(0.5), job(1.5), job(2.5)];
            let items = work_items(&jobs, runs);
            assert_eq!(items.len(), 3 * runs.div_ceil(8), "{runs} runs");
            let covered: u32 = items[..runs.div_ceil(8)].iter().map(|i| i.run_mask.count_ones()).sum();
            assert_eq!(covered as usize, runs);
            let results: Vec<ResultItem> = items.iter().map(answer).collect();
            for objective in [
                Objective::Mean,
                Objective::Max,
                Objective::Sn,
                Objective::MeanKs { k: 2.0 },
            ] {
                let got = costs(&results, runs, &objective);
                for (j, job) in jobs.iter().enumerate() {
                    let errors: Vec<f64> = (0..runs).map(|r| job.design[0] + r as f64).collect();
                    let want = objective_value(&objective, &errors);
                    assert_eq!(got[j].to_bits(), want.to_bits(), "{runs} runs, job {j}, {objective:?}");
                }
            }
        }
    }

    #[test]
    fn a_job_with_a_diverged_item_costs_infinity() {
        let items = work_items(&[job(0.5), job(1.5)], 16);
        let mut results: Vec<ResultItem> = items.iter().map(answer).collect();
        results[1].status = ItemStatus::Diverged as u32;
        let got = costs(&results, 16, &Objective::Mean);
        assert!(got[0].is_infinite());
        assert!(got[1].is_finite());
    }
}
