//! The fixed-layout messages of the worker pool: `#[repr(C)]`, plain fields
//! only, sent through iceoryx2 shared memory without serialisation.
//!
//! [`WorkerHello`] and [`PoolControl`] keep their layout across protocol
//! versions (the version is their first field), so that a worker of another
//! version can always be told why it is refused. The work and result
//! messages may change with the version; their services carry it in their
//! names, so no process ever opens a service of another layout.

mod control;
mod hello;
mod result;
mod work;

pub use control::{ControlKind, PoolControl};
pub use hello::{HelloKind, WorkerHello};
pub use result::{ItemStatus, ResultItem, ResultMessage};
pub use work::{problem_digest, ProblemMessage, WorkItem, WorkMessage, MAX_DESIGN, MAX_PROBLEM_BYTES, RUNS_PER_ITEM};

/// Work items (or results) one message carries at most.
pub const MAX_BATCH_ITEMS: usize = 32;
