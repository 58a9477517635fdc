//! `robopt study paper`: every case of the study with DE and GA, K seeds
//! each, the Monte Carlo check of every robust optimum, tables in the
//! study's form and past it, and its figures.

mod claims;
pub mod estimators;
mod figures;
mod optimizers;
mod report;
mod runs;
mod tables;

pub use report::{SeedRun, StudyEntry, StudyReport};
pub use runs::study;
