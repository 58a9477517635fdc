//! The worker pool: `robopt-worker` processes that cost designs for this
//! coordinator over iceoryx2 shared memory. [`PoolEvaluator`] is an
//! [`Evaluator`](crate::evaluator::Evaluator) like the in-process one; the run loop cannot tell them
//! apart, and the numbers are the same bit for bit.

pub mod dispatcher;
mod evaluator;
pub mod remote;
pub mod shm;
pub mod spawn;

pub use evaluator::{Listen, PoolEvaluator, PoolOptions, PoolReport, RemoteReport, FALLBACK_AFTER, LATE_JOIN_GRACE};
