//! The cost of one design of either kind of arm, as the optimizers, the
//! pool and `robopt cost` see it: a design vector (the problem's variables
//! in order), the runs of the orthogonal array its tolerances pick, each
//! with its own torque-disturbance realisation, and the mean of their final
//! errors. The planar arm's closed-form model is [`PlanarCost`]; a DH chain
//! is costed by the general chain's kernel.

use robopt_protocol::Problem;

use crate::chain::cost::ChainCost;
use crate::estimator::objective_value;
use crate::feasibility::Feasibility;
use crate::planar::cost::PlanarCost;

/// The mean of run errors, summed in run order: the one reduction used
/// in-process and by the pool, so both give the same bits.
pub fn mean_error(run_errors_m: &[f64]) -> f64 {
    run_errors_m.iter().sum::<f64>() / run_errors_m.len() as f64
}

/// Why a design could not be simulated at all (a task point out of its
/// reach): it is infeasible, never given a cost.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct CannotSimulate(pub String);

/// The costed design, as `robopt cost` reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub feasibility: Feasibility,
    /// What picked the runs: the orthogonal array ("L8", "L16" …), the
    /// estimator ("full-factorial", "mc", "lhs", "sobol"), or "nominal" for
    /// the one run of a deterministic case.
    pub array: String,
    /// The problem's `[robust]` estimator, objective (as a label: "mean",
    /// "mean+3s" …) and replicates.
    pub estimator: String,
    pub objective: String,
    pub replicates: u32,
    /// The array's columns the noise factors take (1-based).
    pub columns: Vec<usize>,
    /// The parameters set per simulation, and per simulation their values
    /// (the planar arm: l1, l2, m1, m2 of every corner).
    pub parameter_names: Vec<String>,
    pub run_parameters: Vec<Vec<f64>>,
    /// Each run's final error, m (+∞ where its simulation diverged); empty
    /// when the design cannot be simulated.
    pub run_errors_m: Vec<f64>,
    /// Mean of `run_errors_m`, m; None when nothing could be simulated or a
    /// run diverged.
    pub mean_error_m: Option<f64>,
    /// The objective of `run_errors_m` (in the objective's unit: m, or m²
    /// for `sn`); None when nothing could be simulated or a run diverged.
    pub cost: Option<f64>,
    /// The runs whose simulation diverged ([`robopt_kernel::diverged`]).
    pub diverged_runs: Vec<usize>,
    /// The error of the design itself (every noise factor nominal, no
    /// disturbance; docs/model.md §8), m; +∞ where it diverged, None when
    /// it cannot be simulated.
    pub nominal_error_m: Option<f64>,
}

/// Whether `design` (the problem's variables in order) may be simulated:
/// its bounds, the reach of both task points, the joint limits at them.
pub fn feasibility(problem: &Problem, design: &[f64]) -> Feasibility {
    match problem {
        Problem::Planar(p) => crate::planar::constraints::check(p, design),
        Problem::Dh(p) => crate::chain::cost::feasibility(p, design),
    }
}

/// The runs one cost of `problem` takes.
pub fn runs(problem: &Problem) -> usize {
    match problem {
        Problem::Planar(p) => crate::planar::cost::corner_count(p),
        Problem::Dh(p) => crate::chain::cost::run_count(p),
    }
}

/// Costs designs of one problem under one seed, reusing its buffers and its
/// common random numbers.
#[derive(Debug, Clone)]
#[allow(clippy::large_enum_variant)] // one per worker, never in a collection
pub enum CostModel {
    Planar(PlanarCost),
    Chain(Box<ChainCost>),
}

impl CostModel {
    /// `problem` must have passed its validation.
    pub fn new(problem: &Problem, seed: u64) -> CostModel {
        match problem {
            Problem::Planar(p) => CostModel::Planar(PlanarCost::new(p, seed)),
            Problem::Dh(p) => CostModel::Chain(Box::new(ChainCost::new(p, seed))),
        }
    }

    /// The `[robust]` section the cost follows.
    pub fn robust(&self) -> &robopt_protocol::Robust {
        match self {
            CostModel::Planar(m) => m.robust(),
            CostModel::Chain(m) => &m.problem().robust,
        }
    }

    /// The cost of one candidate's simulation errors (in simulation order).
    pub fn cost_of(&self, errors_m: &[f64]) -> f64 {
        objective_value(&self.robust().objective, errors_m)
    }

    /// Values a design vector has.
    pub fn variables(&self) -> usize {
        match self {
            CostModel::Planar(m) => 4 + m.problem().control.variables().len(),
            CostModel::Chain(m) => m.variables(),
        }
    }

    /// The runs of one cost.
    pub fn runs(&self) -> usize {
        match self {
            CostModel::Planar(m) => m.corner_count(),
            CostModel::Chain(m) => m.runs(),
        }
    }

    /// Bounds, reach and joint limits of `design` (the problem's variables
    /// in order).
    pub fn feasibility(&self, design: &[f64]) -> Feasibility {
        match self {
            CostModel::Planar(m) => m.feasibility(design),
            CostModel::Chain(m) => crate::chain::cost::feasibility(m.problem(), design),
        }
    }

    /// The final errors of runs `runs` of `design`, written to `out` in the
    /// same order (+∞ where a simulation diverged). `replicate` picks the
    /// disturbance realisation when each evaluation draws its own.
    ///
    /// # Panics
    /// If a run index is not below [`Self::runs`] (a caller's bug).
    pub fn corner_errors(
        &mut self,
        design: &[f64],
        replicate: u32,
        runs: &[usize],
        out: &mut [f64],
    ) -> Result<(), CannotSimulate> {
        match self {
            CostModel::Planar(m) => m
                .corner_errors(design, replicate, runs, out)
                .map_err(|e| CannotSimulate(e.to_string())),
            CostModel::Chain(m) => m.corner_errors(design, replicate, runs, out),
        }
    }

    /// The nominal error of `design` (docs/model.md §8): one simulation of
    /// the design itself, every noise factor nominal, no disturbance, the
    /// problem's controller, integrator and error measure (`final` under
    /// `spread`); +∞ where it diverged.
    pub fn nominal_error(&mut self, design: &[f64]) -> Result<f64, CannotSimulate> {
        match self {
            CostModel::Planar(m) => m.nominal_error(design).map_err(|e| CannotSimulate(e.to_string())),
            CostModel::Chain(m) => m.nominal_error(design),
        }
    }

    /// Checks feasibility, then simulates every run that can be simulated.
    /// An out-of-bounds design whose task is reachable is still simulated
    /// here (so a user can see its cost) but reported infeasible.
    pub fn evaluate(&mut self, design: &[f64], replicate: u32) -> Evaluation {
        let feasibility = self.feasibility(design);
        let robust = *self.robust();
        let (array, columns, parameter_names, run_parameters) = match self {
            CostModel::Planar(m) => {
                let values = m.corner_values(design);
                let (array, columns) = if m.is_deterministic() {
                    ("nominal".to_string(), Vec::new())
                } else if robust.estimator == robopt_protocol::Estimator::Oa {
                    let array = crate::planar::cost::array_of(m.problem());
                    (array.name(), array.factor_columns().to_vec())
                } else {
                    (robust.estimator.name().to_string(), Vec::new())
                };
                (array, columns, m.factor_names(), values)
            }
            CostModel::Chain(m) => m.describe_runs(design),
        };
        let all: Vec<usize> = (0..self.runs()).collect();
        let mut errors = vec![0.0; all.len()];
        let (run_errors_m, mean_error_m, cost, diverged_runs) =
            match self.corner_errors(design, replicate, &all, &mut errors) {
                Ok(()) => {
                    let diverged: Vec<usize> = (0..errors.len()).filter(|&r| !errors[r].is_finite()).collect();
                    let mean = diverged.is_empty().then(|| mean_error(&errors));
                    let cost = diverged.is_empty().then(|| objective_value(&robust.objective, &errors));
                    (errors, mean, cost, diverged)
                }
                Err(_) => (Vec::new(), None, None, Vec::new()),
            };
        let nominal_error_m = self.nominal_error(design).ok();
        Evaluation {
            feasibility,
            nominal_error_m,
            array,
            estimator: robust.estimator.name().to_string(),
            objective: robust.objective.label(),
            replicates: robust.replicates,
            cost,
            columns,
            parameter_names,
            run_parameters,
            run_errors_m,
            mean_error_m,
            diverged_runs,
        }
    }
}
