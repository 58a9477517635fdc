//! Who costs the designs: in this process, or (with the pool) workers. The
//! run loop hands over the feasible candidates of a generation and gets
//! their costs back in the same order; it does not know where they ran.

use robopt_protocol::Problem;
use robopt_worker::CostModel;

use crate::RunError;

/// One candidate to cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Job {
    /// The problem's variables in order.
    pub design: Vec<f64>,
    /// Which disturbance realisation, when each evaluation draws its own.
    pub replicate: u32,
}

pub trait Evaluator {
    /// The costs of `jobs` (the problem's objective over each job's
    /// simulations), in order. Every job is feasible.
    fn evaluate(&mut self, jobs: &[Job]) -> Result<Vec<f64>, RunError>;
    /// Simulations per job: the estimator's runs times the replicates, or 1
    /// in the deterministic case.
    fn runs(&self) -> usize;
}

/// Costs in this process, through the same library the workers use.
pub struct InProcess {
    model: CostModel,
    corners: Vec<usize>,
    errors: Vec<f64>,
}

impl InProcess {
    pub fn new(problem: &Problem, seed: u64) -> InProcess {
        let model = CostModel::new(problem, seed);
        let corners: Vec<usize> = (0..model.runs()).collect();
        let errors = vec![0.0; corners.len()];
        InProcess { model, corners, errors }
    }
}

/// The cost of one feasible job on `model`: its `corners` simulated into
/// `errors`, then the problem's objective over them.
pub fn cost_job(model: &mut CostModel, job: &Job, corners: &[usize], errors: &mut [f64]) -> Result<f64, RunError> {
    model
        .corner_errors(&job.design, job.replicate, corners, errors)
        .map_err(|e| RunError::failed(format!("a design passed as feasible cannot be simulated: {e}")))?;
    Ok(model.cost_of(errors))
}

impl Evaluator for InProcess {
    fn evaluate(&mut self, jobs: &[Job]) -> Result<Vec<f64>, RunError> {
        jobs.iter()
            .map(|job| {
                crate::interrupt::check()?;
                cost_job(&mut self.model, job, &self.corners, &mut self.errors)
            })
            .collect()
    }

    fn runs(&self) -> usize {
        self.corners.len()
    }
}
