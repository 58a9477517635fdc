//! The user's commands, one file each. Each checks all its input first,
//! then works, then returns what to print; the binary maps the result to an
//! exit code.

pub(crate) mod common;
pub use common::{apply_robust_flags, Subject};
mod certs;
pub(crate) mod cost;
mod import;
mod init;
mod plot;
mod run;
mod simulate;
mod simulate_chain;
mod verify;

pub use certs::{certs, CertsAction, CertsArgs};
pub use cost::cost;
pub use import::{import, ImportArgs};
pub use init::{init, InitArgs, TEMPLATE};
pub use plot::{plot, PlotArgs};
pub use run::run;
pub use simulate::{simulate, simulate_subject};
pub use verify::{verify, verify_subject};
