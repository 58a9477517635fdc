//! What a study found: per case and optimizer, every seed's run with the
//! Monte Carlo check of its optimum, the statistics over seeds, and the
//! design the study reports — chosen by Monte Carlo truth among the seeds'
//! optima, not by the luck of one seed's noise draw (study.json).

use robopt_worker::montecarlo::McStats;
use serde::Serialize;

use crate::report::NamedDesign;
use crate::run::GenerationRecord;

/// One seed's run.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    pub seed: u64,
    pub best_design: NamedDesign,
    /// Its robust (or deterministic) cost under its seed, m.
    pub best_cost_m: f64,
    /// Monte Carlo check of its optimum (robust cases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc: Option<McStats>,
    pub wall_s: f64,
    pub cpu_s: f64,
    #[serde(skip)]
    pub history: Vec<GenerationRecord>,
}

impl SeedRun {
    /// The truth of its optimum: the Monte Carlo mean (robust cases), else
    /// its cost, which is exact (deterministic cases).
    pub fn truth_m(&self) -> f64 {
        self.mc.map_or(self.best_cost_m, |m| m.mean_m)
    }
}

/// How a study picked the design it reports.
pub const CHOSEN_BY_MONTE_CARLO: &str = "the lowest Monte Carlo mean error among the seeds' optima";
pub const CHOSEN_BY_COST: &str = "the lowest cost among the seeds' optima (a deterministic case: the cost is exact)";

/// One case × optimizer of study.json.
#[derive(Debug, Clone, Serialize)]
pub struct StudyEntry {
    pub case: String,
    pub optimizer: String,
    /// The seed whose optimum is reported, and how it was chosen.
    pub seed: u64,
    pub chosen_by: &'static str,
    /// The seed whose cost is the median over seeds (the lower middle one
    /// for an even count).
    pub median_seed: u64,
    pub best_design: NamedDesign,
    /// The reported design's cost under its seed, m.
    pub best_cost_m: f64,
    /// Its nominal error (docs/model.md §8: every noise factor nominal, no
    /// disturbance), m; None where it diverged.
    pub nominal_error_m: Option<f64>,
    /// Variables of the reported design at (within 1 % of the range of) a
    /// bound: the optimum may lie beyond the box.
    pub at_bounds: Vec<String>,
    /// Evaluations and corner simulations of one run.
    pub nof: u64,
    pub corner_simulations: u64,
    /// Time of all seeds' runs.
    pub wall_s: f64,
    pub cpu_s: f64,
    pub seed_best_costs_m: Vec<f64>,
    pub median_cost_m: f64,
    pub iqr_cost_m: f64,
    /// Monte Carlo check of the reported design (robust cases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc: Option<McStats>,
    /// The same for the centre of the bounds, for contrast (robust cases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc_centre: Option<McStats>,
    pub seed_runs: Vec<SeedRun>,
    /// Whether the best cost never rose, in every seed's run.
    pub history_monotone: bool,
}

impl StudyEntry {
    /// The (NOF, best cost) history of every seed.
    pub fn seed_histories(&self) -> Vec<Vec<(f64, f64)>> {
        self.seed_runs
            .iter()
            .map(|r| r.history.iter().map(|g| (g.nof as f64, g.best_cost_m)).collect())
            .collect()
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct StudyReport {
    pub version: &'static str,
    /// "paper" for the study's own cases, else the problem's source.
    pub study: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub note: Option<&'static str>,
    pub seeds: usize,
    pub optimizers: Vec<String>,
    /// Each optimizer's initial population, in the order of `optimizers`.
    pub populations: Vec<usize>,
    /// Every run's budget, function evaluations.
    pub budget_nof: u64,
    pub mc_samples: usize,
    pub workers: usize,
    pub wall_s: f64,
    pub entries: Vec<StudyEntry>,
}

impl StudyReport {
    pub fn is_paper(&self) -> bool {
        self.study == "paper"
    }

    /// The cases, in the order they ran.
    pub fn cases(&self) -> Vec<&str> {
        let mut cases: Vec<&str> = Vec::new();
        for e in &self.entries {
            if !cases.contains(&e.case.as_str()) {
                cases.push(&e.case);
            }
        }
        cases
    }
}

pub(crate) fn entry<'a>(study: &'a StudyReport, case: &str, optimizer: &str) -> Option<&'a StudyEntry> {
    study
        .entries
        .iter()
        .find(|e| e.case == case && e.optimizer == optimizer)
}
