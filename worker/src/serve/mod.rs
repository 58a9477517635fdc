//! The worker process: costs the work items a coordinator sends, over
//! iceoryx2 shared memory on this host ([`shm`]) or zenoh from another
//! ([`zenoh`]). Both speak the same exchange ([`session`]) and cost with the
//! same transport-free code ([`batch`]); [`cli`] is the command line of
//! `robopt-worker` and `robopt worker`.

pub mod batch;
pub mod cli;
pub mod error;
pub mod session;
pub mod shm;
pub mod zenoh;

pub use cli::{run_cli, WorkerArgs};
pub use error::ServeError;
pub use session::ServeEnd;
pub use shm::remove_pool_files_if_last;
