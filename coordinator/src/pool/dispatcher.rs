//! Hands work items to workers and collects their results, independent of
//! the transport (shared memory here; the same shape fits zenoh): credits per
//! worker, batches, re-sending the items of a worker that left or stopped
//! answering, and de-duplication (the first result for an item wins).

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use robopt_protocol::messages::{ItemStatus, ResultItem, WorkItem, MAX_BATCH_ITEMS};

use crate::RunError;

pub type WorkerId = u64;

/// Why a dispatch did not finish.
#[derive(Debug, thiserror::Error)]
pub enum DispatchError {
    /// No worker was left for the idle limit; `remaining` items were uncosted.
    #[error("no worker left in the pool with {remaining} items still to cost")]
    NoWorkers { remaining: usize },
    #[error(transparent)]
    Run(#[from] RunError),
}

/// What a transport observed.
#[derive(Debug, Clone, PartialEq)]
pub enum TransportEvent {
    Joined { worker: WorkerId, pid: u32, cores: u32 },
    Left { worker: WorkerId, died: bool },
    Results { worker: WorkerId, items: Vec<ResultItem> },
}

/// Moves work to workers and events back; knows nothing of optimizers.
pub trait Transport {
    /// Sends one batch to one worker.
    fn send(&mut self, worker: WorkerId, items: &[WorkItem]) -> Result<(), String>;
    /// Waits up to `timeout` for events; returns as soon as there are some.
    fn poll(&mut self, timeout: Duration) -> Result<Vec<TransportEvent>, RunError>;
}

#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct DispatchStats {
    pub items_sent: u64,
    pub results_used: u64,
    pub duplicate_results: u64,
    pub stray_results: u64,
    pub redispatched_items: u64,
    pub worker_failures: u64,
    pub workers_joined: u64,
}

#[derive(Debug)]
struct WorkerSlot {
    cores: u32,
    /// Item index → when it was sent.
    outstanding: BTreeMap<usize, Instant>,
    /// Missed a deadline and has not answered since: gets no new work while
    /// another worker can take it.
    suspect: bool,
}

/// Reports the first few messages dropped as untrustworthy on stderr (the
/// report counts them all).
pub fn log_dropped(count: u64, what: &str) {
    if count <= 5 {
        eprintln!("robopt: dropped {what}");
    }
}

/// The floor of the re-send deadline: a worker this late is presumed stuck.
pub const MIN_DEADLINE: Duration = Duration::from_secs(2);

#[derive(Debug, Default)]
pub struct Dispatcher {
    workers: BTreeMap<WorkerId, WorkerSlot>,
    next_item_id: u64,
    /// Seconds per item, smoothed over results (for the re-send deadline).
    item_seconds: Option<f64>,
    pub stats: DispatchStats,
}

impl Dispatcher {
    pub fn new() -> Dispatcher {
        Dispatcher {
            next_item_id: 1,
            ..Dispatcher::default()
        }
    }

    pub fn worker_count(&self) -> usize {
        self.workers.len()
    }

    /// Applies a join or leave outside a `run` (e.g. while waiting for the
    /// first workers).
    pub fn observe(&mut self, event: &TransportEvent) {
        match event {
            TransportEvent::Joined { worker, cores, .. } => {
                self.workers.entry(*worker).or_insert_with(|| WorkerSlot {
                    cores: (*cores).max(1),
                    outstanding: BTreeMap::new(),
                    suspect: false,
                });
                self.stats.workers_joined += 1;
            }
            TransportEvent::Left { worker, died } => {
                if self.workers.remove(worker).is_some() && *died {
                    self.stats.worker_failures += 1;
                }
            }
            TransportEvent::Results { .. } => {}
        }
    }

    fn deadline(&self, batch: usize) -> Duration {
        let expected = self.item_seconds.map_or(0.0, |s| s * batch as f64 * 10.0);
        MIN_DEADLINE.max(Duration::from_secs_f64(expected.min(3600.0)))
    }

    /// Costs `items` (their ids are assigned here) and returns one result per
    /// item, in order. Waits while there is no worker, up to `idle_limit`,
    /// then gives up with [`DispatchError::NoWorkers`].
    pub fn run(
        &mut self,
        transport: &mut dyn Transport,
        items: &mut [WorkItem],
        idle_limit: Duration,
    ) -> Result<Vec<ResultItem>, DispatchError> {
        let base = self.next_item_id;
        self.next_item_id += items.len() as u64;
        for (i, item) in items.iter_mut().enumerate() {
            item.item_id = base + i as u64;
        }
        let mut done: Vec<Option<ResultItem>> = vec![None; items.len()];
        let mut remaining = items.len();
        let mut pending: VecDeque<usize> = (0..items.len()).collect();
        let mut idle_since = Instant::now();

        while remaining > 0 {
            self.assign(transport, items, &mut pending, &done)?;
            let events = transport.poll(Duration::from_millis(50))?;
            for event in events {
                match event {
                    TransportEvent::Results { worker, items: results } => {
                        for result in results {
                            self.accept(worker, base, result, &mut done, &mut remaining)?;
                        }
                    }
                    TransportEvent::Left { worker, died } => {
                        if let Some(slot) = self.workers.remove(&worker) {
                            if died {
                                self.stats.worker_failures += 1;
                            }
                            for (&index, _) in slot.outstanding.iter().rev() {
                                if done[index].is_none() && !pending.contains(&index) {
                                    pending.push_front(index);
                                    self.stats.redispatched_items += 1;
                                }
                            }
                        }
                    }
                    joined @ TransportEvent::Joined { .. } => self.observe(&joined),
                }
            }
            if self.workers.is_empty() {
                if idle_since.elapsed() > idle_limit {
                    return Err(DispatchError::NoWorkers { remaining });
                }
            } else {
                idle_since = Instant::now();
                self.resend_overdue(items, &mut pending, &done);
            }
        }
        for slot in self.workers.values_mut() {
            slot.outstanding.clear();
        }
        Ok(done.into_iter().map(|r| r.unwrap_or(ResultItem::EMPTY)).collect())
    }

    /// Items per batch: about sixteen batches per core per call, so the tail
    /// of a generation is shared out finely (40 candidates on 2 cores: 2
    /// items, about 0.6 ms of work against a 60 µs event round trip; on the
    /// heavy case 4-item batches gave 1.5×, 1-item batches 1.8× with 2
    /// workers against 1).
    fn batch_size(&self, total: usize) -> usize {
        let cores: usize = self.workers.values().map(|w| w.cores as usize).sum::<usize>().max(1);
        total.div_ceil(16 * cores).clamp(1, MAX_BATCH_ITEMS)
    }

    fn assign(
        &mut self,
        transport: &mut dyn Transport,
        items: &[WorkItem],
        pending: &mut VecDeque<usize>,
        done: &[Option<ResultItem>],
    ) -> Result<(), RunError> {
        let batch = self.batch_size(items.len());
        let ids: Vec<WorkerId> = self.workers.keys().copied().collect();
        let all_suspect = self.workers.values().all(|w| w.suspect);
        for id in ids {
            let Some(slot) = self.workers.get_mut(&id) else {
                continue;
            };
            if slot.suspect && !all_suspect {
                continue;
            }
            // Two batches per core in flight keep a worker busy across the
            // round trip.
            let credit = 2 * batch * slot.cores as usize;
            while slot.outstanding.len() < credit && !pending.is_empty() {
                let mut chosen = Vec::with_capacity(batch);
                while chosen.len() < batch.min(credit - slot.outstanding.len()) {
                    match pending.pop_front() {
                        Some(index) if done[index].is_none() => chosen.push(index),
                        Some(_) => {}
                        None => break,
                    }
                }
                if chosen.is_empty() {
                    break;
                }
                let batch_items: Vec<WorkItem> = chosen.iter().map(|&i| items[i]).collect();
                transport.send(id, &batch_items).map_err(RunError::failed)?;
                let now = Instant::now();
                for index in chosen {
                    slot.outstanding.insert(index, now);
                }
                self.stats.items_sent += batch_items.len() as u64;
            }
        }
        Ok(())
    }

    fn accept(
        &mut self,
        worker: WorkerId,
        base: u64,
        result: ResultItem,
        done: &mut [Option<ResultItem>],
        remaining: &mut usize,
    ) -> Result<(), RunError> {
        let index = result.item_id.wrapping_sub(base) as usize;
        if result.item_id < base || index >= done.len() {
            self.stats.stray_results += 1;
            log_dropped(
                self.stats.stray_results,
                &format!("a result for unknown item {} from worker {worker:016x}", result.item_id),
            );
            return Ok(());
        }
        let sent_at = self.workers.get_mut(&worker).and_then(|slot| {
            slot.suspect = false;
            slot.outstanding.remove(&index)
        });
        if done[index].is_some() {
            self.stats.duplicate_results += 1;
            return Ok(());
        }
        match result.status() {
            Some(ItemStatus::Ok) => {}
            Some(ItemStatus::Unreachable) => {
                return Err(RunError::failed(format!(
                    "worker {worker:016x} found item {} unreachable although it was checked feasible",
                    result.item_id
                )));
            }
            _ => {
                return Err(RunError::failed(format!(
                    "worker {worker:016x} rejected item {}: its message was not usable",
                    result.item_id
                )));
            }
        }
        let corners_ok = (0..result.errors_m.len())
            .filter(|r| result.corner_mask & (1 << r) != 0)
            .all(|r| result.errors_m[r].is_finite());
        if !corners_ok {
            // A non-finite error without a failure status is not trusted.
            self.stats.stray_results += 1;
            log_dropped(
                self.stats.stray_results,
                &format!(
                    "a non-finite error for item {} from worker {worker:016x}",
                    result.item_id
                ),
            );
            return Ok(());
        }
        if let Some(sent_at) = sent_at {
            let seconds = sent_at.elapsed().as_secs_f64();
            self.item_seconds = Some(self.item_seconds.map_or(seconds, |s| 0.9 * s + 0.1 * seconds));
        }
        done[index] = Some(result);
        *remaining -= 1;
        self.stats.results_used += 1;
        Ok(())
    }

    /// Items out longer than the deadline go back to the queue, to be sent
    /// to whichever worker has room (possibly again the slow one: the first
    /// result wins either way).
    fn resend_overdue(&mut self, items: &[WorkItem], pending: &mut VecDeque<usize>, done: &[Option<ResultItem>]) {
        let deadline = self.deadline(self.batch_size(items.len()));
        for slot in self.workers.values_mut() {
            let overdue: Vec<usize> = slot
                .outstanding
                .iter()
                .filter(|(&index, sent)| done[index].is_none() && sent.elapsed() > deadline)
                .map(|(&index, _)| index)
                .collect();
            slot.suspect |= !overdue.is_empty();
            for index in overdue {
                slot.outstanding.remove(&index);
                if !pending.contains(&index) {
                    pending.push_back(index);
                    self.stats.redispatched_items += 1;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A transport in memory: workers answer after a number of polls, may
    /// die, may never answer, and every item's answer is a function of it.
    struct FakeTransport {
        joined: Vec<TransportEvent>,
        queue: Vec<(WorkerId, Vec<WorkItem>)>,
        silent: Vec<WorkerId>,
        kill_after_first_batch: Option<WorkerId>,
        sent_per_worker: BTreeMap<WorkerId, usize>,
    }

    fn answer(item: &WorkItem) -> ResultItem {
        let mut r = ResultItem {
            item_id: item.item_id,
            status: 0,
            corner_mask: item.corner_mask,
            errors_m: [0.0; 8],
        };
        r.errors_m[0] = item.design[0] * 2.0;
        r
    }

    impl Transport for FakeTransport {
        fn send(&mut self, worker: WorkerId, items: &[WorkItem]) -> Result<(), String> {
            *self.sent_per_worker.entry(worker).or_default() += items.len();
            self.queue.push((worker, items.to_vec()));
            Ok(())
        }
        fn poll(&mut self, _timeout: Duration) -> Result<Vec<TransportEvent>, RunError> {
            let mut events = std::mem::take(&mut self.joined);
            for (worker, items) in std::mem::take(&mut self.queue) {
                if self.kill_after_first_batch == Some(worker) {
                    events.push(TransportEvent::Left { worker, died: true });
                    self.kill_after_first_batch = None;
                    continue;
                }
                if self.silent.contains(&worker) {
                    continue;
                }
                // Every result twice: duplicates must be ignored.
                let results: Vec<ResultItem> = items.iter().map(answer).collect();
                events.push(TransportEvent::Results {
                    worker,
                    items: results.clone(),
                });
                events.push(TransportEvent::Results { worker, items: results });
            }
            Ok(events)
        }
    }

    fn items(n: usize) -> Vec<WorkItem> {
        (0..n)
            .map(|i| WorkItem {
                design: [i as f64, 0.0, 0.0, 0.0],
                corner_mask: 1,
                ..WorkItem::EMPTY
            })
            .collect()
    }

    fn transport(workers: &[WorkerId]) -> FakeTransport {
        FakeTransport {
            joined: workers
                .iter()
                .map(|&w| TransportEvent::Joined {
                    worker: w,
                    pid: 1,
                    cores: 1,
                })
                .collect(),
            queue: Vec::new(),
            silent: Vec::new(),
            kill_after_first_batch: None,
            sent_per_worker: BTreeMap::new(),
        }
    }

    #[test]
    fn every_item_gets_exactly_its_own_result_once() {
        let mut t = transport(&[1, 2]);
        let mut d = Dispatcher::new();
        let mut work = items(40);
        let results = d.run(&mut t, &mut work, Duration::from_secs(1)).unwrap();
        for (i, r) in results.iter().enumerate() {
            assert_eq!(r.errors_m[0], i as f64 * 2.0);
            assert_eq!(r.item_id, work[i].item_id);
        }
        assert_eq!(d.stats.results_used, 40);
        assert_eq!(d.stats.duplicate_results, 40);
        assert_eq!(d.stats.items_sent, 40);
        assert!(
            t.sent_per_worker.values().all(|&n| n > 0),
            "both workers got work: {:?}",
            t.sent_per_worker
        );
        // Item ids never repeat across generations.
        let mut next = items(3);
        d.run(&mut t, &mut next, Duration::from_secs(1)).unwrap();
        assert!(next[0].item_id > work[39].item_id);
    }

    #[test]
    fn the_items_of_a_dead_worker_go_to_another() {
        let mut t = transport(&[1, 2]);
        t.kill_after_first_batch = Some(1);
        let mut d = Dispatcher::new();
        let results = d.run(&mut t, &mut items(20), Duration::from_secs(1)).unwrap();
        assert!(results.iter().enumerate().all(|(i, r)| r.errors_m[0] == i as f64 * 2.0));
        assert_eq!(d.stats.worker_failures, 1);
        assert!(d.stats.redispatched_items > 0);
        assert_eq!(d.worker_count(), 1);
    }

    #[test]
    fn a_silent_worker_has_its_items_resent_after_the_deadline() {
        let mut t = transport(&[1, 2]);
        t.silent = vec![1];
        let mut d = Dispatcher::new();
        let started = Instant::now();
        let results = d.run(&mut t, &mut items(8), Duration::from_secs(1)).unwrap();
        assert!(results.iter().enumerate().all(|(i, r)| r.errors_m[0] == i as f64 * 2.0));
        assert!(started.elapsed() >= MIN_DEADLINE);
        assert!(d.stats.redispatched_items > 0);
    }

    #[test]
    fn with_no_worker_the_run_fails_after_the_idle_limit() {
        let mut t = transport(&[]);
        let e = Dispatcher::new()
            .run(&mut t, &mut items(2), Duration::from_millis(10))
            .unwrap_err();
        assert!(e.to_string().contains("no worker"), "{e}");
    }

    #[test]
    fn stray_and_non_finite_results_are_not_trusted() {
        let mut d = Dispatcher::new();
        let mut done = vec![None; 2];
        let mut remaining = 2;
        let mut bad = ResultItem {
            item_id: 10,
            status: 0,
            corner_mask: 1,
            errors_m: [0.0; 8],
        };
        d.accept(1, 1, bad, &mut done, &mut remaining).unwrap();
        bad.item_id = 1;
        bad.errors_m[0] = f64::NAN;
        d.accept(1, 1, bad, &mut done, &mut remaining).unwrap();
        assert_eq!((remaining, d.stats.stray_results), (2, 2));
    }
}
