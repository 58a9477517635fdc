//! Costing the work a worker is sent, with the same [`CostModel`]
//! `--workers 0` uses: the problem of each run arrives once (a
//! [`ProblemMessage`], validated as if read from a file) and work messages
//! name it by digest. Nothing here knows how the messages arrived.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use robopt_protocol::messages::{
    ItemStatus, ProblemMessage, ResultItem, ResultMessage, WorkItem, WorkMessage, MAX_BATCH_ITEMS, RUNS_PER_ITEM,
};
use robopt_protocol::Problem;

use crate::CostModel;

/// Problems a worker keeps (a study sends one per case and seed; only the
/// newest few can still have work in flight).
const KEPT_PROBLEMS: usize = 4;

/// The problems a worker was sent and the cost model of the run it serves.
#[derive(Default)]
pub struct Costing {
    /// (digest, the problem or why it did not validate), newest last.
    problems: Vec<(u64, Result<Problem, String>)>,
    /// (run, seed, digest) and its model, rebuilt when any changes.
    model: Option<((u64, u64, u64), CostModel)>,
}

/// The result of an item that could not be used (corrupt or inconsistent).
fn result_of(item: &WorkItem, status: ItemStatus) -> ResultItem {
    ResultItem {
        item_id: item.item_id,
        status: status as u32,
        run_mask: item.run_mask,
        first_run: item.first_run,
        _reserved: 0,
        errors_m: [0.0; RUNS_PER_ITEM],
    }
}

impl Costing {
    pub fn new() -> Costing {
        Costing::default()
    }

    /// A problem arrived: validated now, kept by its digest. One that does
    /// not validate is said on stderr (once) and its items are answered
    /// [`ItemStatus::BadProblem`].
    pub fn learn(&mut self, message: &ProblemMessage) {
        if self.knows(message.digest) {
            return;
        }
        let problem = message.problem().map_err(|e| e.to_string());
        if let Err(why) = &problem {
            eprintln!(
                "robopt-worker: cannot cost the problem of run {:x}: {why}",
                message.run_id
            );
        }
        self.problems.push((message.digest, problem));
        if self.problems.len() > KEPT_PROBLEMS {
            let _ = self.problems.remove(0);
        }
    }

    /// Whether the problem of this digest arrived.
    pub fn knows(&self, digest: u64) -> bool {
        self.problems.iter().any(|(d, _)| *d == digest)
    }

    /// The reply of worker `worker_id` to `message`: every item costed, and
    /// the time that took. The caller has waited for its problem
    /// ([`Self::knows`]); without it every item is rejected.
    pub fn cost(&mut self, message: &WorkMessage, worker_id: u64) -> ResultMessage {
        let started = Instant::now();
        let mut reply = ResultMessage {
            run_id: message.run_id,
            worker_id,
            count: 0,
            _reserved: 0,
            compute_ns: 0,
            items: [ResultItem::EMPTY; MAX_BATCH_ITEMS],
        };
        let key = (message.run_id, message.seed, message.problem_digest);
        let status = match self.problems.iter().find(|(d, _)| *d == message.problem_digest) {
            None => Some(ItemStatus::Rejected),
            Some((_, Err(_))) => Some(ItemStatus::BadProblem),
            Some((_, Ok(problem))) => {
                if self.model.as_ref().is_none_or(|(k, _)| *k != key) {
                    self.model = Some((key, CostModel::new(problem, message.seed)));
                }
                None
            }
        };
        for (slot, item) in reply.items.iter_mut().zip(message.items()) {
            *slot = match (status, self.model.as_mut()) {
                (None, Some((_, model))) => cost_item(model, item),
                (Some(status), _) => result_of(item, status),
                (None, None) => result_of(item, ItemStatus::Rejected),
            };
            reply.count += 1;
        }
        reply.compute_ns = u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX);
        reply
    }
}

/// Costs one item; never panics on what a peer sent.
fn cost_item(model: &mut CostModel, item: &WorkItem) -> ResultItem {
    let mut result = result_of(item, ItemStatus::Rejected);
    let runs = model.runs();
    let first = item.first_run as usize;
    // The runs asked for, in order, without allocating per item.
    let mut asked = [0usize; RUNS_PER_ITEM];
    let mut n = 0;
    for r in (0..RUNS_PER_ITEM).filter(|r| item.run_mask & (1 << r) != 0) {
        asked[n] = first.saturating_add(r);
        n += 1;
    }
    let asked = &asked[..n];
    let beyond = item.run_mask >> RUNS_PER_ITEM != 0 || asked.iter().any(|&r| r >= runs);
    let design = item.design();
    if asked.is_empty() || beyond || design.len() != model.variables() || design.iter().any(|v| !v.is_finite()) {
        return result;
    }
    let mut errors = [0.0; RUNS_PER_ITEM];
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        model.corner_errors(design, item.replicate, asked, &mut errors[..asked.len()])
    }));
    match outcome {
        Ok(Ok(())) => {
            for (slot, &run) in asked.iter().enumerate() {
                result.errors_m[run - first] = errors[slot];
            }
            let diverged = errors[..asked.len()].iter().any(|e| !e.is_finite());
            result.status = if diverged { ItemStatus::Diverged } else { ItemStatus::Ok } as u32;
        }
        Ok(Err(_)) => result.status = ItemStatus::Unreachable as u32,
        Err(_) => {}
    }
    result
}
