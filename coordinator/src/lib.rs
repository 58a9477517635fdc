//! Which designs to cost: the optimizers, the run loop, results and plots.
//! Knows nothing about physics beyond the worker library's interface.

pub mod bench;
pub mod checkpoint;
pub mod cli;
pub mod commands;
pub mod error;
pub mod evaluator;
pub mod import;
pub mod input;
pub mod interrupt;
pub mod optimizer;
pub mod plot;
pub mod pool;
pub mod prework;
pub mod progress;
pub mod report;
pub mod run;
pub mod stats;
pub mod study;

pub use error::RunError;
