//! The worker pool: `robopt-worker` processes that cost designs for this
//! coordinator over iceoryx2 shared memory. [`PoolEvaluator`] is an
//! [`Evaluator`](crate::evaluator::Evaluator) like the in-process one; the run loop cannot tell them
//! apart, and the numbers are the same bit for bit.

pub mod dispatcher;
mod evaluator;
mod poll;
pub mod remote;
pub mod shm;
pub mod spawn;
mod startup;
mod supervise;

pub use evaluator::{Listen, PoolEvaluator, PoolOptions, PoolReport, RemoteReport, FALLBACK_AFTER, LATE_JOIN_GRACE};

use robopt_protocol::messages::WorkerHello;
use robopt_protocol::PROTOCOL_VERSION;

/// What a hello's sender may be told before a transport admits it: the
/// same rules on shared memory and over zenoh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Screened {
    /// Our protocol, a usable id.
    Admissible,
    /// Another protocol version: refused (said here, on stderr).
    Refuse,
    /// An id no worker chooses (0, or with the remote transport's bit).
    Malformed,
}

/// Screens the hello of `sender` ("a worker", "a remote worker").
fn screen(hello: &WorkerHello, sender: &str) -> Screened {
    if hello.protocol_version != PROTOCOL_VERSION {
        eprintln!(
            "robopt: refused {sender} (pid {}): it speaks protocol version {}, this coordinator {PROTOCOL_VERSION}; rebuild it from the same source",
            hello.pid, hello.protocol_version
        );
        Screened::Refuse
    } else if hello.worker_id == 0 || hello.worker_id & remote::REMOTE_ID_BIT != 0 {
        Screened::Malformed
    } else {
        Screened::Admissible
    }
}
