//! Costing one work message into its results, with the same [`CostModel`]
//! `--workers 0` uses; nothing here knows how the message arrived.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::time::Instant;

use robopt_protocol::messages::{
    ItemStatus, ResultItem, ResultMessage, WireProblem, WorkItem, WorkMessage, MAX_CORNERS,
};
use robopt_protocol::Design;

use crate::CostModel;

/// The cost model of the run being served, rebuilt when the run, its seed or
/// its problem changes.
pub struct RunCache {
    run_id: u64,
    seed: u64,
    problem: WireProblem,
    model: CostModel,
}

/// The result of an item that could not be used (corrupt or inconsistent).
fn rejected(item: &WorkItem) -> ResultItem {
    ResultItem {
        item_id: item.item_id,
        status: ItemStatus::Rejected as u32,
        corner_mask: item.corner_mask,
        errors_m: [0.0; MAX_CORNERS],
    }
}

/// Costs one item; never panics on what a peer sent.
fn cost_item(cache: &mut RunCache, item: &WorkItem) -> ResultItem {
    let mut result = rejected(item);
    let corner_count = cache.model.corner_count();
    // The corners asked for, in order, without allocating per item.
    let mut asked = [0usize; MAX_CORNERS];
    let mut n = 0;
    for corner in (0..corner_count).filter(|r| item.corner_mask & (1 << r) != 0) {
        asked[n] = corner;
        n += 1;
    }
    let corners = &asked[..n];
    let unknown_corners = item.corner_mask >> corner_count != 0;
    let [l1, l2, m1, m2] = item.design;
    let design = Design::new(l1, l2, m1, m2);
    if corners.is_empty() || unknown_corners || design.check_physical("work item").is_err() {
        return result;
    }
    let mut errors = [0.0; MAX_CORNERS];
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        cache
            .model
            .corner_errors(design, item.replicate, corners, &mut errors[..corners.len()])
    }));
    match outcome {
        Ok(Ok(())) => {
            for (slot, &corner) in corners.iter().enumerate() {
                result.errors_m[corner] = errors[slot];
            }
            let diverged = errors[..corners.len()].iter().any(|e| !e.is_finite());
            result.status = if diverged { ItemStatus::Diverged } else { ItemStatus::Ok } as u32;
        }
        Ok(Err(_)) => result.status = ItemStatus::Unreachable as u32,
        Err(_) => {}
    }
    result
}

/// The reply of worker `worker_id` to `message`: every item costed, and the
/// time that took. The cost model is rebuilt when the message is for another
/// run, seed or problem; a problem that does not validate has every item
/// rejected.
pub fn cost_batch(cache: &mut Option<RunCache>, message: &WorkMessage, worker_id: u64) -> ResultMessage {
    let started = Instant::now();
    let mut reply = ResultMessage {
        run_id: message.run_id,
        worker_id,
        count: 0,
        _reserved: 0,
        compute_ns: 0,
        items: [ResultItem::EMPTY; robopt_protocol::messages::MAX_BATCH_ITEMS],
    };
    let fresh = cache
        .as_ref()
        .is_none_or(|c| c.run_id != message.run_id || c.seed != message.seed || c.problem != message.problem);
    if fresh {
        *cache = message.problem.to_problem().ok().map(|problem| RunCache {
            run_id: message.run_id,
            seed: message.seed,
            problem: message.problem,
            model: CostModel::new(&problem, message.seed),
        });
    }
    for (slot, item) in reply.items.iter_mut().zip(message.items()) {
        *slot = match cache.as_mut() {
            Some(cache) => cost_item(cache, item),
            None => rejected(item),
        };
        reply.count += 1;
    }
    reply.compute_ns = u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX);
    reply
}
