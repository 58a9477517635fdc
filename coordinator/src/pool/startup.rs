//! Forming a run's pool: the zenoh side first (it can fail on what the user
//! gave), then the workers and the shared services, then waiting for the
//! first workers to join.

use std::time::{Duration, Instant};

use robopt_protocol::services::PoolName;
use robopt_protocol::Problem;

use super::dispatcher::Dispatcher;
use super::remote::RemoteTransport;
use super::shm::ShmTransport;
use super::spawn;
use crate::RunError;

use super::evaluator::{PoolEvaluator, PoolOptions, PoolReport, RemoteReport, LATE_JOIN_GRACE};

/// A pool name of its own for this run: pid and start time, at most 18
/// characters ("r" + 10 pid digits at most + "-" + 6 hex digits).
pub(super) fn fresh_pool_name() -> Result<PoolName, RunError> {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    Ok(PoolName::parse(&format!(
        "r{}-{:06x}",
        std::process::id(),
        nanos & 0xff_ffff
    ))?)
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
        let runs = robopt_worker::cost::runs(problem);
        let message = super::evaluator::problem_message(run_id, problem)?;
        // The zenoh side first: it can fail on what the user gave (the
        // endpoint), and then nothing else exists yet to clean up.
        let remote = match &options.listen {
            Some(listen) => Some(RemoteTransport::open(
                listen.endpoint.clone(),
                listen.credentials.as_ref(),
                listen.tls.as_ref(),
                run_id,
                seed,
                message.clone(),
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
        let transport = match ShmTransport::open(pool.clone(), run_id, seed, message) {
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
            dispatcher: Dispatcher::new(options.verbose),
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
            run_id,
            runs,
            join_timeout: options.join_timeout,
            report: PoolReport {
                pool: pool.as_str().to_string(),
                remote: options.listen.as_ref().map(|listen| RemoteReport {
                    listen: listen.endpoint.to_string(),
                    authenticated: listen.credentials.is_some() || listen.tls.is_some(),
                    tls: listen.tls.is_some(),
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
