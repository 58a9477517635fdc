//! The worker pool: worker processes that cost designs for this coordinator,
//! on this host over iceoryx2 shared memory ([`shm`]) and, with `--listen`,
//! on other hosts over zenoh ([`remote`]). [`PoolEvaluator`] is an
//! [`Evaluator`](crate::evaluator::Evaluator) like the in-process one; the
//! run loop cannot tell them apart, and the numbers are the same bit for
//! bit.

mod admission;
pub mod dispatcher;
mod evaluator;
mod poll;
pub mod remote;
pub mod shm;
pub mod spawn;
mod startup;
mod supervise;

pub use evaluator::{Listen, PoolEvaluator, PoolOptions, PoolReport, RemoteReport, FALLBACK_AFTER, LATE_JOIN_GRACE};
