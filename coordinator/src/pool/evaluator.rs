//! [`PoolEvaluator`]: the run loop's [`Evaluator`] backed by worker processes.

use std::process::Child;
use std::time::{Duration, Instant};

use robopt_protocol::messages::{WireProblem, WorkItem};
use robopt_protocol::services::PoolName;
use robopt_protocol::Problem;
use robopt_worker::mean_error;
use serde::Serialize;

use super::dispatcher::{DispatchError, DispatchStats, Dispatcher, Transport, TransportEvent, WorkerId};
use super::remote::{self, RemoteTransport};
use super::shm::{self, ShmTransport};
use super::spawn;
use crate::evaluator::{Evaluator, Job};
use crate::RunError;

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
    transport: Option<ShmTransport>,
    remote: Option<RemoteTransport>,
    dispatcher: Dispatcher,
    children: Vec<Child>,
    /// Spawned mode: the workers to keep alive, and how many replacements
    /// may still be started.
    target_workers: usize,
    replacements: spawn::Replacements,
    /// Deaths of local workers not yet answered by a replacement (the
    /// death can be seen before its process is reaped).
    owed_replacements: usize,
    /// Costs in this process when no worker is left.
    fallback: Option<crate::evaluator::InProcess>,
    problem: Problem,
    seed: u64,
    corner_count: usize,
    join_timeout: Duration,
    report: PoolReport,
    /// Stop was sent to the workers.
    stop_sent: bool,
}

/// A pool name of its own for this run: pid and start time, at most 18
/// characters ("r" + 10 pid digits at most + "-" + 6 hex digits).
fn fresh_pool_name() -> Result<PoolName, RunError> {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    Ok(PoolName::parse(&format!("r{}-{:06x}", std::process::id(), nanos & 0xff_ffff))?)
}

impl PoolEvaluator {
    pub fn start(problem: &Problem, seed: u64, options: &PoolOptions) -> Result<PoolEvaluator, RunError> {
        let pool = match &options.pool {
            Some(pool) => pool.clone(),
            None => fresh_pool_name()?,
        };
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos())
            .unwrap_or(1);
        let run_id = (u64::from(std::process::id()) << 40) ^ (nanos as u64) | 1;
        let corner_count = robopt_worker::cost::corner_count(problem);
        // The zenoh side first: it can fail on what the user gave (the
        // endpoint), and then nothing else exists yet to clean up.
        let remote = match &options.listen {
            Some(listen) => Some(RemoteTransport::open(
                listen.endpoint.clone(),
                listen.credentials.as_ref(),
                run_id,
                seed,
                WireProblem::from(problem),
            )?),
            None => None,
        };
        // Workers first, so their start-up (process, node, own channel)
        // overlaps the coordinator's; but they open the pool's services only
        // once these exist: a worker that opens a service while it is being
        // created waits out iceoryx2's 25 ms retry tick (seen as 20–30 ms
        // joins).
        let mut children = if options.spawn {
            spawn::spawn_workers(&pool, options.workers, spawn::Gate::Closed)?
        } else {
            Vec::new()
        };
        let transport = match ShmTransport::open(pool.clone(), run_id, seed, WireProblem::from(problem)) {
            Ok(transport) => transport,
            Err(e) => {
                spawn::stop_children(&mut children, Duration::ZERO);
                return Err(e);
            }
        };
        spawn::open_gates(&mut children);
        let mut evaluator = PoolEvaluator {
            transport: Some(transport),
            remote,
            dispatcher: Dispatcher::new(),
            children,
            target_workers: if options.spawn { options.workers } else { 0 },
            replacements: spawn::Replacements {
                left: if options.spawn { 2 * options.workers + 2 } else { 0 },
                started: 0,
            },
            owed_replacements: 0,
            fallback: None,
            problem: problem.clone(),
            seed,
            corner_count,
            join_timeout: options.join_timeout,
            report: PoolReport {
                pool: pool.as_str().to_string(),
                remote: options.listen.as_ref().map(|listen| RemoteReport {
                    listen: listen.endpoint.to_string(),
                    authenticated: listen.credentials.is_some(),
                    ..RemoteReport::default()
                }),
                ..PoolReport::default()
            },
            stop_sent: false,
        };
        let remote_wait = options.listen.as_ref().map_or(0, |l| l.wait_for);
        if let Some(listen) = &options.listen {
            eprintln!(
                "robopt: accepting remote workers at {} (robopt-worker --connect {}{})",
                listen.endpoint,
                listen.endpoint,
                if listen.credentials.is_some() {
                    " --credentials FILE"
                } else {
                    ""
                }
            );
        }
        if options.spawn {
            evaluator.report.spawned_workers = options.workers;
            evaluator.report.spawned_pids = evaluator.children.iter().map(|c| c.id()).collect();
            evaluator.wait_for_workers(options.workers + remote_wait)?;
        } else {
            eprintln!(
                "robopt: waiting for workers to join pool {} (robopt-worker --pool {})",
                pool.as_str(),
                pool.as_str()
            );
            evaluator.wait_for_workers(options.workers.max(1))?;
        }
        Ok(evaluator)
    }

    fn transport(&mut self) -> Result<&mut ShmTransport, RunError> {
        self.transport
            .as_mut()
            .ok_or_else(|| RunError::failed("the pool is already shut down"))
    }

    /// Events of both transports, waiting up to `timeout` for the first.
    fn poll(&mut self, timeout: Duration) -> Result<Vec<TransportEvent>, RunError> {
        let shm = self
            .transport
            .as_mut()
            .ok_or_else(|| RunError::failed("the pool is already shut down"))?;
        poll_both(shm, self.remote.as_mut(), timeout)
    }

    /// Waits until `count` workers joined; once one has, at most
    /// [`LATE_JOIN_GRACE`] longer (the others join when they can, or are
    /// replaced). A spawned worker that exits before joining is replaced
    /// while the replacement budget lasts.
    fn wait_for_workers(&mut self, count: usize) -> Result<(), RunError> {
        let started = Instant::now();
        let mut first_joined: Option<Instant> = None;
        while self.dispatcher.worker_count() < count {
            let exited = spawn::exited(&mut self.children);
            if !exited.is_empty() {
                self.children.retain(|c| !exited.contains(&c.id()));
                let pool = self.transport()?.pool.clone();
                for _ in &exited {
                    if !self.replacements.replace_one(&pool, &mut self.children)? {
                        return Err(RunError::failed(format!(
                            "{} worker process(es) exited before joining the pool, and no replacement is left",
                            exited.len()
                        )));
                    }
                }
            }
            if first_joined.is_some_and(|t| t.elapsed() > LATE_JOIN_GRACE) {
                break;
            }
            if started.elapsed() > self.join_timeout {
                return Err(RunError::failed(format!(
                    "only {} of {count} workers joined pool {} within {:.0} s",
                    self.dispatcher.worker_count(),
                    self.report.pool,
                    self.join_timeout.as_secs_f64()
                )));
            }
            let events = self.poll(Duration::from_millis(50))?;
            for event in &events {
                self.dispatcher.observe(event);
            }
            if self.dispatcher.worker_count() > 0 && first_joined.is_none() {
                first_joined = Some(Instant::now());
            }
        }
        Ok(())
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
            if let Some(transport) = &self.transport {
                transport.stop_all();
            }
            if let Some(remote) = &self.remote {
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
                transport.exited_pids.extend(spawn::exited(&mut self.children));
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

/// The events of the shared-memory transport and, with --listen, of the
/// zenoh one: one wait for both (zenoh's arrivals wake the wait set).
fn poll_both(
    shm: &mut ShmTransport,
    mut remote: Option<&mut RemoteTransport>,
    timeout: Duration,
) -> Result<Vec<TransportEvent>, RunError> {
    let mut events = shm.drain()?;
    if let Some(remote) = remote.as_deref_mut() {
        events.extend(remote.drain()?);
    }
    if events.is_empty() {
        shm.wait(timeout, remote.as_deref().map(|r| &r.wake))?;
        events = shm.drain()?;
        if let Some(remote) = remote {
            events.extend(remote.drain()?);
        }
    }
    events.extend(shm.liveness_events());
    Ok(events)
}

/// Both transports behind one, with the pool's spawned workers under
/// supervision: exits of children count as deaths, and a dead local worker
/// is replaced while the replacement budget lasts.
struct Supervised<'a> {
    shm: &'a mut ShmTransport,
    remote: Option<&'a mut RemoteTransport>,
    children: &'a mut Vec<Child>,
    target: usize,
    replacements: &'a mut spawn::Replacements,
    owed: &'a mut usize,
}

impl Supervised<'_> {
    /// Forgets spawned workers that exited, and tells the shared-memory side.
    fn reap(&mut self) {
        let exited = spawn::exited(self.children);
        if !exited.is_empty() {
            self.children.retain(|c| !exited.contains(&c.id()));
            self.shm.exited_pids.extend(exited);
        }
    }
}

impl Transport for Supervised<'_> {
    fn send(&mut self, worker: WorkerId, items: &[WorkItem]) -> Result<(), RunError> {
        match self.remote.as_deref_mut() {
            Some(remote) if remote::is_remote(worker) => remote.send(worker, items),
            _ => self.shm.send(worker, items),
        }
    }

    fn poll(&mut self, timeout: Duration) -> Result<Vec<TransportEvent>, RunError> {
        self.reap();
        let events = poll_both(self.shm, self.remote.as_deref_mut(), timeout)?;
        // Remote workers are the remote hosts' to restart.
        *self.owed += events
            .iter()
            .filter(|e| matches!(e, TransportEvent::Left { died: true, worker } if !remote::is_remote(*worker)))
            .count();
        // A death may be reported before its process is reaped: the debt
        // waits until the child count shows the gap.
        self.reap();
        while *self.owed > 0 && self.children.len() < self.target {
            *self.owed -= 1;
            match self.replacements.replace_one(&self.shm.pool, self.children) {
                Ok(true) => {}
                Ok(false) => *self.owed = 0,
                Err(e) => eprintln!(
                    "robopt: cannot start a replacement worker: {}",
                    robopt_protocol::error::cause_chain(&e)
                ),
            }
        }
        Ok(events)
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
                Ok(results.iter().map(|r| mean_error(&r.errors_m[..n])).collect())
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

#[cfg(test)]
mod tests {
    #[test]
    fn fresh_pool_names_are_valid_and_differ_over_time() {
        let a = super::fresh_pool_name().unwrap();
        std::thread::sleep(std::time::Duration::from_micros(50));
        let b = super::fresh_pool_name().unwrap();
        assert_ne!(a, b);
        assert!(a.as_str().starts_with(&format!("r{}-", std::process::id())));
    }
}
