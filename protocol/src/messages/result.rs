//! Worker → coordinator: the corner errors of work items.

use iceoryx2::prelude::*;

use super::RUNS_PER_ITEM;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ItemStatus {
    /// `errors_m` holds the error of every corner in the mask.
    Ok = 0,
    /// A task point is out of reach of the design: nothing was simulated.
    Unreachable = 1,
    /// The item or its problem could not be used (corrupt or inconsistent).
    Rejected = 2,
    /// The simulation of a corner diverged: `errors_m` holds +∞ there (and
    /// the other corners' errors); the design is infeasible.
    Diverged = 3,
    /// The run's problem did not validate at the worker (its stderr says
    /// why): the worker cannot cost it.
    BadProblem = 4,
}

#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.ResultItem.v3")]
#[repr(C)]
pub struct ResultItem {
    pub item_id: u64,
    /// An [`ItemStatus`] as u32.
    pub status: u32,
    /// The runs simulated (as in the work item): bit r is run `first_run + r`.
    pub run_mask: u32,
    pub first_run: u32,
    pub _reserved: u32,
    /// Final error of run `first_run + r` at index r, m.
    pub errors_m: [f64; RUNS_PER_ITEM],
}

impl ResultItem {
    pub const EMPTY: ResultItem = ResultItem {
        item_id: 0,
        status: 0,
        run_mask: 0,
        first_run: 0,
        _reserved: 0,
        errors_m: [0.0; RUNS_PER_ITEM],
    };

    pub fn status(&self) -> Option<ItemStatus> {
        match self.status {
            0 => Some(ItemStatus::Ok),
            1 => Some(ItemStatus::Unreachable),
            2 => Some(ItemStatus::Rejected),
            3 => Some(ItemStatus::Diverged),
            4 => Some(ItemStatus::BadProblem),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, bytemuck::Pod, bytemuck::Zeroable)]
#[type_name("robopt.ResultMessage.v3")]
#[repr(C)]
pub struct ResultMessage {
    pub run_id: u64,
    pub worker_id: u64,
    /// Valid entries of `items`.
    pub count: u32,
    pub _reserved: u32,
    /// Time the worker spent costing these items, ns (sizes batches).
    pub compute_ns: u64,
    pub items: [ResultItem; super::MAX_BATCH_ITEMS],
}

impl ResultMessage {
    /// The valid items, bounded by the array whatever `count` claims.
    pub fn items(&self) -> &[ResultItem] {
        &self.items[..(self.count as usize).min(super::MAX_BATCH_ITEMS)]
    }
}
