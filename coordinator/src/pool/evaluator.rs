//! [`PoolEvaluator`]: the run loop's [`Evaluator`] backed by worker
//! processes; its start-up is in `startup.rs`, the supervision of its
//! workers in `supervise.rs`.

use std::process::Child;
use std::time::{Duration, Instant};

use robopt_protocol::messages::{ItemStatus, WireProblem, WorkItem};
use robopt_protocol::services::PoolName;
use robopt_protocol::Problem;
use robopt_worker::mean_error;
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
    /// Remote workers to wait for before the first generation (more may
    /// join at any time).
    pub wait_for: usize,
}

/// What the zenoh side of the pool did, for result.json.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RemoteReport {
    pub listen: String,
    pub authenticated: bool,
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
    pub(super) corner_count: usize,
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

    /// Costs later jobs for `problem` under `seed` (the pool stays up).
    pub fn retarget(&mut self, problem: &Problem, seed: u64) {
        self.corner_count = robopt_worker::cost::corner_count(problem);
        self.problem = problem.clone();
        self.seed = seed;
        self.fallback = None;
        if let Some(transport) = self.transport.as_mut() {
            transport.set_run(seed, WireProblem::from(problem));
        }
        if let Some(remote) = self.remote.as_mut() {
            remote.set_run(seed, WireProblem::from(problem));
        }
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
        let mut items: Vec<WorkItem> = jobs
            .iter()
            .map(|job| WorkItem {
                design: job.design.to_array(),
                replicate: job.replicate,
                // Every corner of the cost.
                corner_mask: (1u32 << self.corner_count) - 1,
                ..WorkItem::EMPTY
            })
            .collect();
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
            Ok(results) => {
                let n = self.corner_count;
                Ok(results
                    .iter()
                    .map(|r| match r.status() {
                        Some(ItemStatus::Diverged) => f64::INFINITY,
                        _ => mean_error(&r.errors_m[..n]),
                    })
                    .collect())
            }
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

    fn corner_count(&self) -> usize {
        self.corner_count
    }
}
