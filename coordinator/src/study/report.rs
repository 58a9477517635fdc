//! What a study found: per case and optimizer, every seed's run, the
//! statistics over seeds and the Monte Carlo check (study.json).

use robopt_protocol::Design;
use robopt_worker::montecarlo::McStats;
use serde::Serialize;

use crate::run::GenerationRecord;

/// One seed's run.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    pub seed: u64,
    pub best_design: Design,
    pub best_cost_m: f64,
    pub wall_s: f64,
    pub cpu_s: f64,
    #[serde(skip)]
    pub history: Vec<GenerationRecord>,
}

/// One case × optimizer of study.json.
#[derive(Debug, Clone, Serialize)]
pub struct StudyEntry {
    pub case: String,
    pub optimizer: String,
    /// The seed whose run found the best cost.
    pub seed: u64,
    pub best_design: Design,
    pub best_cost_m: f64,
    pub nof: u64,
    pub corner_simulations: u64,
    pub wall_s: f64,
    pub cpu_s: f64,
    pub seed_best_costs_m: Vec<f64>,
    pub median_cost_m: f64,
    pub iqr_cost_m: f64,
    /// Monte Carlo check of the optimum (robust cases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc: Option<McStats>,
    /// The same for the centre of the bounds, for contrast (robust cases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc_centre: Option<McStats>,
    pub history_monotone: bool,
    #[serde(skip)]
    pub best_history: Vec<GenerationRecord>,
}

#[derive(Debug, Clone, Serialize)]
pub struct StudyReport {
    pub version: &'static str,
    pub note: &'static str,
    pub seeds: usize,
    pub mc_samples: usize,
    pub workers: usize,
    pub wall_s: f64,
    pub entries: Vec<StudyEntry>,
}

pub(crate) fn entry<'a>(study: &'a StudyReport, case: &str, optimizer: &str) -> Option<&'a StudyEntry> {
    study
        .entries
        .iter()
        .find(|e| e.case == case && e.optimizer == optimizer)
}
