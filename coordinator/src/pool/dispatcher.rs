//! Hands work items to workers and collects their results, independent of
//! the transport (iceoryx2 shared memory for workers on this host, zenoh for
//! workers on others, or both at once): credits per worker, batches sized to
//! each worker's speed and link, re-sending the items of a worker that left
//! or stopped answering, hedging a slow worker's items at a generation's
//! end, and de-duplication (the first result for an item wins).

use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

use robopt_protocol::messages::{ItemStatus, ResultItem, WorkItem, MAX_BATCH_ITEMS};

use crate::RunError;

pub type WorkerId = u64;

/// Why a dispatch did not finish.
#[derive(Debug, thiserror::Error)]
pub enum DispatchError {
    /// No worker was left, or none answered, for the idle limit; `remaining`
    /// items were uncosted.
    #[error("no worker left in the pool with {remaining} items still to cost")]
    NoWorkers { remaining: usize },
    #[error(transparent)]
    Run(#[from] RunError),
}

/// What a transport observed.
#[derive(Debug, Clone, PartialEq)]
pub enum TransportEvent {
    Joined {
        worker: WorkerId,
        pid: u32,
        cores: u32,
        /// Messages its queues hold (None: the transport never drops).
        queue: Option<usize>,
    },
    Left {
        worker: WorkerId,
        died: bool,
    },
    /// `compute_s`: the worker's own costing time for these items.
    Results {
        worker: WorkerId,
        items: Vec<ResultItem>,
        compute_s: f64,
    },
}

/// Moves work to workers and events back; knows nothing of optimizers.
pub trait Transport {
    /// Sends one batch to one worker.
    fn send(&mut self, worker: WorkerId, items: &[WorkItem]) -> Result<(), RunError>;
    /// Waits up to `timeout` for events; returns as soon as there are some.
    fn poll(&mut self, timeout: Duration) -> Result<Vec<TransportEvent>, RunError>;
}

#[derive(Debug, Default, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DispatchStats {
    /// Worker time spent costing, as reported with the results, s.
    pub worker_compute_s: f64,
    pub items_sent: u64,
    pub results_used: u64,
    pub duplicate_results: u64,
    /// Results for items of an earlier generation (a hedged or re-sent item
    /// answered twice, the second time late): harmless, counted, shown only
    /// with --verbose.
    pub late_duplicates: u64,
    pub stray_results: u64,
    pub redispatched_items: u64,
    /// Items also sent to an idle worker while a slower one still had them.
    pub hedged_items: u64,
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
    /// Seconds a batch spends in transit (there and back), besides its
    /// costing: falls at once to a lower sample, rises slowly.
    transit_s: Option<f64>,
    /// The first item of the last batch sent while nothing was outstanding:
    /// only its round trip measures the transit. A later batch also waits
    /// in the worker's queue for the ones before it; counted as transit,
    /// that wait made a worker's batches grow with their own size, until
    /// one of two workers took 4/5 of every generation and the other
    /// idled (seen on the UR5-like 6R: 2 workers no faster than 1).
    probe: Option<usize>,
    /// Answered anything during the current call.
    answered: bool,
    /// Messages its queues hold, if they can overflow.
    queue: Option<usize>,
}

impl WorkerSlot {
    fn new(cores: u32, queue: Option<usize>) -> WorkerSlot {
        WorkerSlot {
            queue,
            cores: cores.max(1),
            outstanding: BTreeMap::new(),
            suspect: false,
            transit_s: None,
            probe: None,
            answered: false,
        }
    }

    /// Sends `items[i]` for every `i` in `chosen` to this worker, `id`, as
    /// one batch, and holds them outstanding from now. Returns how many.
    fn send(
        &mut self,
        transport: &mut dyn Transport,
        id: WorkerId,
        items: &[WorkItem],
        chosen: &[usize],
    ) -> Result<u64, RunError> {
        let batch: Vec<WorkItem> = chosen.iter().map(|&i| items[i]).collect();
        transport.send(id, &batch)?;
        if self.outstanding.is_empty() {
            self.probe = chosen.first().copied();
        }
        let now = Instant::now();
        for &index in chosen {
            self.outstanding.insert(index, now);
        }
        Ok(chosen.len() as u64)
    }

    fn observe_transit(&mut self, seconds: f64) {
        let seconds = seconds.max(0.0);
        self.transit_s = Some(match self.transit_s {
            Some(t) if seconds >= t => 0.9 * t + 0.1 * seconds,
            _ => seconds,
        });
    }
}

/// The items waiting to be sent, in order, each at most once (a flag per
/// item, so re-queueing is O(1) in generations of any size).
struct Queue {
    order: VecDeque<usize>,
    queued: Vec<bool>,
}

impl Queue {
    /// Items 0 … n−1, in order.
    fn all(n: usize) -> Queue {
        Queue {
            order: (0..n).collect(),
            queued: vec![true; n],
        }
    }

    fn is_empty(&self) -> bool {
        self.order.is_empty()
    }

    fn pop_front(&mut self) -> Option<usize> {
        let index = self.order.pop_front()?;
        self.queued[index] = false;
        Some(index)
    }

    /// Queues `index` first unless it is queued; whether it was queued now.
    fn push_front(&mut self, index: usize) -> bool {
        let fresh = !std::mem::replace(&mut self.queued[index], true);
        if fresh {
            self.order.push_front(index);
        }
        fresh
    }

    /// Queues `index` last unless it is queued; whether it was queued now.
    fn push_back(&mut self, index: usize) -> bool {
        let fresh = !std::mem::replace(&mut self.queued[index], true);
        if fresh {
            self.order.push_back(index);
        }
        fresh
    }
}

/// Reports the first few messages dropped as untrustworthy on stderr (the
/// report counts them all).
pub fn log_dropped(count: u64, what: &str) {
    if count <= 5 {
        eprintln!("robopt: dropped {what}");
    }
}

/// The work one batch should carry.
pub const TARGET_BATCH: Duration = Duration::from_millis(5);

/// The floor of the re-send deadline: a worker this late is presumed stuck.
pub const MIN_DEADLINE: Duration = Duration::from_secs(2);

#[derive(Debug, Default)]
pub struct Dispatcher {
    /// Say on stderr also what is harmless (late duplicates).
    verbose: bool,
    workers: BTreeMap<WorkerId, WorkerSlot>,
    next_item_id: u64,
    /// Seconds of worker time per item, smoothed over results (sizes the
    /// batches and the re-send deadline).
    item_seconds: Option<f64>,
    pub stats: DispatchStats,
}

impl Dispatcher {
    /// `verbose`: say also what is harmless (late duplicates).
    pub fn new(verbose: bool) -> Dispatcher {
        Dispatcher {
            verbose,
            next_item_id: 1,
            ..Dispatcher::default()
        }
    }

    pub fn worker_count(&self) -> usize {
        self.workers.len()
    }

    /// Workers that have not missed a deadline since they last answered.
    pub fn responsive_workers(&self) -> usize {
        self.workers.values().filter(|w| !w.suspect).count()
    }

    /// Applies a join or leave outside a `run` (e.g. while waiting for the
    /// first workers).
    pub fn observe(&mut self, event: &TransportEvent) {
        match event {
            // A worker repeats its hello until welcomed: one join each.
            TransportEvent::Joined {
                worker, cores, queue, ..
            } => {
                if let std::collections::btree_map::Entry::Vacant(entry) = self.workers.entry(*worker) {
                    entry.insert(WorkerSlot::new(*cores, *queue));
                    self.stats.workers_joined += 1;
                }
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
        let mut pending = Queue::all(items.len());
        let mut idle_since = Instant::now();
        // Whatever an earlier, abandoned call left outstanding is void.
        for slot in self.workers.values_mut() {
            slot.outstanding.clear();
            slot.answered = false;
        }

        let mut hedged = vec![false; items.len()];
        while remaining > 0 {
            self.assign(transport, items, &mut pending, &done)?;
            if pending.is_empty() {
                self.hedge(transport, items, &done, &mut hedged)?;
            }
            let events = transport.poll(Duration::from_millis(50))?;
            for event in events {
                match event {
                    TransportEvent::Results {
                        worker,
                        items: results,
                        compute_s,
                    } => {
                        if !results.is_empty() && compute_s.is_finite() && compute_s >= 0.0 {
                            self.stats.worker_compute_s += compute_s;
                            let seconds = compute_s / results.len() as f64;
                            self.item_seconds = Some(self.item_seconds.map_or(seconds, |s| 0.8 * s + 0.2 * seconds));
                            self.observe_round_trip(worker, base, &results, compute_s);
                        }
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
                                if done[index].is_none() && pending.push_front(index) {
                                    self.stats.redispatched_items += 1;
                                }
                            }
                        }
                    }
                    joined @ TransportEvent::Joined { .. } => self.observe(&joined),
                }
            }
            // No worker, or only ones that stopped answering: after the idle
            // limit the caller costs the rest itself rather than hang.
            let all_suspect = !self.workers.is_empty() && self.workers.values().all(|w| w.suspect);
            if self.workers.is_empty() || all_suspect {
                if idle_since.elapsed() > idle_limit {
                    return Err(DispatchError::NoWorkers { remaining });
                }
            } else {
                idle_since = Instant::now();
            }
            if !self.workers.is_empty() {
                self.resend_overdue(items, &mut pending, &done);
            }
        }
        // A worker that held items all through the call and answered none
        // (others did them) is suspect: no new work while others can take
        // it, until it answers again.
        for slot in self.workers.values_mut() {
            slot.suspect |= !slot.answered && !slot.outstanding.is_empty();
            slot.outstanding.clear();
        }
        Ok(done.into_iter().map(|r| r.unwrap_or(ResultItem::EMPTY)).collect())
    }

    /// A batch came back: if it holds the probe, its round trip less its
    /// costing is the worker's transit time.
    fn observe_round_trip(&mut self, worker: WorkerId, base: u64, results: &[ResultItem], compute_s: f64) {
        let Some(slot) = self.workers.get_mut(&worker) else {
            return;
        };
        let Some(probe) = slot.probe else { return };
        if !results.iter().any(|r| r.item_id.wrapping_sub(base) as usize == probe) {
            return;
        }
        slot.probe = None;
        if let Some(sent) = slot.outstanding.get(&probe) {
            slot.observe_transit(sent.elapsed().as_secs_f64() - compute_s);
        }
    }

    /// Items per batch for a worker: enough for [`TARGET_BATCH`] of work
    /// (an event round trip costs about 60 µs on one host), or for twice
    /// its transit time when that is longer (a remote worker), so that its
    /// two batches per core in flight keep it busy across the link; but no
    /// more than an even share of the call per core, so every worker gets
    /// work. Before any item time is known, half a share.
    fn batch_size(&self, total: usize, transit_s: Option<f64>, queue: Option<usize>) -> usize {
        let cores: usize = self.workers.values().map(|w| w.cores as usize).sum::<usize>().max(1);
        let share = total.div_ceil(cores).max(1);
        let work_s = TARGET_BATCH.as_secs_f64().max(2.0 * transit_s.unwrap_or(0.0));
        let batch = match self.item_seconds {
            Some(seconds) if seconds > 0.0 => (work_s / seconds).ceil() as usize,
            _ => share.div_ceil(2),
        };
        // A transport splits a batch into messages of MAX_BATCH_ITEMS. Where
        // a worker's queues can overflow (a full one drops its oldest
        // message, whose items then wait out the re-send deadline), two
        // batches in flight per core take at most half of them.
        let cap = queue.map_or(usize::MAX, |q| (q / 4).max(1) * MAX_BATCH_ITEMS);
        batch.clamp(1, share.min(cap))
    }

    /// When every item is out and a worker is idle, it also takes the items
    /// a slower worker has held for three times its expected round trip
    /// (the first result wins, and both are the same numbers): a slow link
    /// or host does not hold up a generation while others wait.
    fn hedge(
        &mut self,
        transport: &mut dyn Transport,
        items: &[WorkItem],
        done: &[Option<ResultItem>],
        hedged: &mut [bool],
    ) -> Result<(), RunError> {
        let Some(item_s) = self.item_seconds.filter(|s| *s > 0.0) else {
            return Ok(());
        };
        let idle: Vec<WorkerId> = self
            .workers
            .iter()
            .filter(|(_, w)| !w.suspect && w.outstanding.is_empty())
            .map(|(&id, _)| id)
            .collect();
        for id in idle {
            let mut late = Vec::new();
            for (&other, slot) in &self.workers {
                if other == id {
                    continue;
                }
                let queued_s = slot.outstanding.len() as f64 * item_s / f64::from(slot.cores);
                let expected = 3.0 * (slot.transit_s.unwrap_or(0.0) + queued_s);
                late.extend(
                    slot.outstanding
                        .iter()
                        .filter(|(&i, sent)| done[i].is_none() && !hedged[i] && sent.elapsed().as_secs_f64() > expected)
                        .map(|(&i, _)| i),
                );
            }
            let Some(slot) = self.workers.get(&id) else { continue };
            let batch = self.batch_size(items.len(), slot.transit_s, slot.queue);
            late.truncate(2 * batch * slot.cores as usize);
            if late.is_empty() {
                continue;
            }
            let Some(slot) = self.workers.get_mut(&id) else {
                continue;
            };
            let sent = slot.send(transport, id, items, &late)?;
            for &i in &late {
                hedged[i] = true;
            }
            self.stats.items_sent += sent;
            self.stats.hedged_items += sent;
        }
        Ok(())
    }

    fn assign(
        &mut self,
        transport: &mut dyn Transport,
        items: &[WorkItem],
        pending: &mut Queue,
        done: &[Option<ResultItem>],
    ) -> Result<(), RunError> {
        let total = items.len();
        let all_suspect = self.workers.values().all(|w| w.suspect);
        let batches: BTreeMap<WorkerId, usize> = self
            .workers
            .iter()
            .map(|(&id, w)| (id, self.batch_size(total, w.transit_s, w.queue)))
            .collect();
        // Round robin, one batch per worker per pass, so no worker's credit
        // can swallow the whole call while another idles.
        loop {
            let mut sent_any = false;
            for (&id, slot) in self.workers.iter_mut() {
                if pending.is_empty() {
                    break;
                }
                // Two batches per core in flight keep a worker busy across
                // the round trip.
                let batch = batches.get(&id).copied().unwrap_or(1);
                let credit = 2 * batch * slot.cores as usize;
                if (slot.suspect && !all_suspect) || slot.outstanding.len() >= credit {
                    continue;
                }
                let mut chosen = Vec::with_capacity(batch);
                while chosen.len() < batch.min(credit - slot.outstanding.len()) {
                    match pending.pop_front() {
                        Some(index) if done[index].is_none() => chosen.push(index),
                        Some(_) => {}
                        None => break,
                    }
                }
                if chosen.is_empty() {
                    continue;
                }
                self.stats.items_sent += slot.send(transport, id, items, &chosen)?;
                sent_any = true;
            }
            if !sent_any || pending.is_empty() {
                break;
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
        // Any answer, even a late one, shows the worker is alive.
        if let Some(slot) = self.workers.get_mut(&worker) {
            slot.suspect = false;
            slot.answered = true;
        }
        if result.item_id < base && result.item_id >= 1 {
            // Issued in an earlier generation, whose first result won.
            self.stats.late_duplicates += 1;
            if self.verbose {
                log_dropped(
                    self.stats.late_duplicates,
                    &format!(
                        "a late duplicate result for item {} from worker {worker:016x}",
                        result.item_id
                    ),
                );
            }
            return Ok(());
        }
        if result.item_id < base || index >= done.len() {
            self.stats.stray_results += 1;
            log_dropped(
                self.stats.stray_results,
                &format!("a result for unknown item {} from worker {worker:016x}", result.item_id),
            );
            return Ok(());
        }
        if let Some(slot) = self.workers.get_mut(&worker) {
            slot.outstanding.remove(&index);
        }
        if done[index].is_some() {
            self.stats.duplicate_results += 1;
            return Ok(());
        }
        match result.status() {
            Some(ItemStatus::Ok) => {}
            // Counted as +∞ by the evaluator: the design is infeasible.
            Some(ItemStatus::Diverged) => {
                done[index] = Some(result);
                *remaining -= 1;
                self.stats.results_used += 1;
                return Ok(());
            }
            Some(ItemStatus::Unreachable) => {
                return Err(RunError::failed(format!(
                    "worker {worker:016x} found item {} unreachable although it was checked feasible",
                    result.item_id
                )));
            }
            Some(ItemStatus::BadProblem) => {
                return Err(RunError::failed(format!(
                    "worker {worker:016x} cannot read this run's problem (its stderr says why): is it another version of robopt?"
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
            .filter(|r| result.run_mask & (1 << r) != 0)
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
        done[index] = Some(result);
        *remaining -= 1;
        self.stats.results_used += 1;
        Ok(())
    }

    /// Items out longer than the deadline go back to the queue, to be sent
    /// to whichever worker has room (possibly again the slow one: the first
    /// result wins either way).
    fn resend_overdue(&mut self, items: &[WorkItem], pending: &mut Queue, done: &[Option<ResultItem>]) {
        let deadline = self.deadline(self.batch_size(items.len(), None, None));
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
                if pending.push_back(index) {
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
        queue: Vec<(WorkerId, Vec<WorkItem>, Instant)>,
        /// This worker answers only this long after a send.
        slow: Option<(WorkerId, Duration)>,
        /// Reported with every result (NaN: no usable costing time).
        compute_s: f64,
        silent: Vec<WorkerId>,
        kill_after_first_batch: Option<WorkerId>,
        sent_per_worker: BTreeMap<WorkerId, usize>,
    }

    fn answer(item: &WorkItem) -> ResultItem {
        let mut r = ResultItem {
            item_id: item.item_id,
            status: 0,
            run_mask: item.run_mask,
            ..ResultItem::EMPTY
        };
        r.errors_m[0] = item.design[0] * 2.0;
        r
    }

    impl Transport for FakeTransport {
        fn send(&mut self, worker: WorkerId, items: &[WorkItem]) -> Result<(), RunError> {
            *self.sent_per_worker.entry(worker).or_default() += items.len();
            self.queue.push((worker, items.to_vec(), Instant::now()));
            Ok(())
        }
        fn poll(&mut self, _timeout: Duration) -> Result<Vec<TransportEvent>, RunError> {
            let mut events = std::mem::take(&mut self.joined);
            for (worker, items, sent) in std::mem::take(&mut self.queue) {
                if self
                    .slow
                    .is_some_and(|(w, delay)| w == worker && sent.elapsed() < delay)
                {
                    self.queue.push((worker, items, sent));
                    continue;
                }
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
                    compute_s: self.compute_s,
                });
                events.push(TransportEvent::Results {
                    worker,
                    items: results,
                    compute_s: self.compute_s,
                });
            }
            Ok(events)
        }
    }

    fn items(n: usize) -> Vec<WorkItem> {
        (0..n)
            .map(|i| WorkItem::new(&[i as f64, 0.0, 0.0, 0.0], 0, 0, 1))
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
                    queue: None,
                })
                .collect(),
            queue: Vec::new(),
            slow: None,
            compute_s: 1e-4,
            silent: Vec::new(),
            kill_after_first_batch: None,
            sent_per_worker: BTreeMap::new(),
        }
    }

    #[test]
    fn every_item_gets_exactly_its_own_result_once() {
        let mut t = transport(&[1, 2]);
        let mut d = Dispatcher::new(false);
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
        let mut d = Dispatcher::new(false);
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
        // Without an item time no item is hedged: only the deadline helps.
        t.compute_s = f64::NAN;
        let mut d = Dispatcher::new(false);
        let started = Instant::now();
        let results = d.run(&mut t, &mut items(8), Duration::from_secs(1)).unwrap();
        assert!(results.iter().enumerate().all(|(i, r)| r.errors_m[0] == i as f64 * 2.0));
        assert!(started.elapsed() >= MIN_DEADLINE);
        assert!(d.stats.redispatched_items > 0);
    }

    #[test]
    fn an_idle_worker_takes_over_what_a_slow_one_holds() {
        let mut t = transport(&[1, 2]);
        t.slow = Some((2, Duration::from_millis(600)));
        let mut d = Dispatcher::new(false);
        let started = Instant::now();
        let results = d.run(&mut t, &mut items(16), Duration::from_secs(1)).unwrap();
        assert!(results.iter().enumerate().all(|(i, r)| r.errors_m[0] == i as f64 * 2.0));
        assert!(d.stats.hedged_items > 0, "{:?}", d.stats);
        assert!(
            started.elapsed() < Duration::from_millis(500),
            "waited {:?} for the slow worker",
            started.elapsed()
        );
        assert_eq!(d.stats.results_used, 16);
    }

    #[test]
    fn a_worker_silent_through_a_call_gets_no_work_in_the_next() {
        let mut t = transport(&[1, 2]);
        t.silent = vec![1];
        let mut d = Dispatcher::new(false);
        // The first call teaches the item time; in the second the silent
        // worker's items are hedged, and it turns suspect.
        for _ in 0..2 {
            d.run(&mut t, &mut items(16), Duration::from_secs(1)).unwrap();
        }
        let before = t.sent_per_worker.get(&1).copied().unwrap_or(0);
        assert!(before > 0);
        let results = d.run(&mut t, &mut items(16), Duration::from_secs(1)).unwrap();
        assert!(results.iter().enumerate().all(|(i, r)| r.errors_m[0] == i as f64 * 2.0));
        assert_eq!(t.sent_per_worker.get(&1).copied().unwrap_or(0), before, "{:?}", d.stats);
    }

    #[test]
    fn a_worker_behind_a_slow_link_gets_larger_batches() {
        let mut d = Dispatcher::new(false);
        for id in [1, 2] {
            d.observe(&TransportEvent::Joined {
                worker: id,
                pid: 1,
                cores: 1,
                queue: None,
            });
        }
        d.item_seconds = Some(1e-4);
        let (near, far) = (
            d.batch_size(10_000, Some(1e-4), None),
            d.batch_size(10_000, Some(0.05), None),
        );
        // 5 ms of work for the near one, twice the 50 ms transit for the far one.
        assert_eq!((near, far), (50, 1000));
        // Never more than an even share of the call.
        assert_eq!(d.batch_size(100, Some(0.05), None), 50);
        // Behind queues of 64 messages, a batch takes at most 16 of them.
        assert_eq!(d.batch_size(10_000, Some(0.05), Some(64)), 16 * MAX_BATCH_ITEMS);
        // The transit estimate follows a drop at once and a rise slowly.
        let mut slot = WorkerSlot::new(1, None);
        slot.observe_transit(0.01);
        slot.observe_transit(0.001);
        assert_eq!(slot.transit_s, Some(0.001));
        slot.observe_transit(0.011);
        assert!((slot.transit_s.unwrap() - 0.002).abs() < 1e-12);
    }

    #[test]
    fn only_a_batch_sent_to_an_idle_worker_measures_the_transit() {
        let mut d = Dispatcher::new(false);
        d.workers.insert(7, WorkerSlot::new(1, None));
        let mut t = transport(&[]);
        let mut all = items(4);
        for (i, item) in all.iter_mut().enumerate() {
            item.item_id = i as u64;
        }
        let slot = d.workers.get_mut(&7).unwrap();
        slot.send(&mut t, 7, &all, &[0, 1]).unwrap();
        slot.send(&mut t, 7, &all, &[2, 3]).unwrap();
        std::thread::sleep(Duration::from_millis(30));
        // The second batch waited in the worker's queue behind the first:
        // its 30 ms are not transit.
        d.observe_round_trip(7, 0, &[answer(&all[2])], 1e-4);
        assert_eq!(d.workers[&7].transit_s, None);
        // The first one's round trip less its costing is.
        d.observe_round_trip(7, 0, &[answer(&all[0])], 0.025);
        let transit = d.workers[&7].transit_s.unwrap();
        assert!((0.0..0.02).contains(&transit), "{transit}");
        // Measured once per idle start.
        d.observe_round_trip(7, 0, &[answer(&all[0])], 0.0);
        assert_eq!(d.workers[&7].transit_s, Some(transit));
    }

    #[test]
    fn when_every_worker_is_silent_the_dispatch_gives_up_after_the_idle_limit() {
        let mut t = transport(&[1, 2]);
        t.silent = vec![1, 2];
        let e = Dispatcher::new(false)
            .run(&mut t, &mut items(4), Duration::from_millis(100))
            .unwrap_err();
        assert!(matches!(e, DispatchError::NoWorkers { remaining: 4 }), "{e}");
    }

    #[test]
    fn with_no_worker_the_run_fails_after_the_idle_limit() {
        let mut t = transport(&[]);
        let e = Dispatcher::new(false)
            .run(&mut t, &mut items(2), Duration::from_millis(10))
            .unwrap_err();
        assert!(e.to_string().contains("no worker"), "{e}");
    }

    #[test]
    fn stray_and_non_finite_results_are_not_trusted() {
        let mut d = Dispatcher::new(false);
        let mut done = vec![None; 2];
        let mut remaining = 2;
        let mut bad = ResultItem {
            item_id: 10,
            run_mask: 1,
            ..ResultItem::EMPTY
        };
        d.accept(1, 1, bad, &mut done, &mut remaining).unwrap();
        // An item of an earlier call is a late duplicate, not a stray.
        bad.item_id = 3;
        d.accept(1, 5, bad, &mut done, &mut remaining).unwrap();
        assert_eq!((d.stats.late_duplicates, d.stats.stray_results), (1, 1));
        bad.item_id = 1;
        bad.errors_m[0] = f64::NAN;
        d.accept(1, 1, bad, &mut done, &mut remaining).unwrap();
        assert_eq!((remaining, d.stats.stray_results), (2, 2));
    }
}
