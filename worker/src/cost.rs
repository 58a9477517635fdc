//! The cost of one design (SPEC §2 "Robust cost"): the mean final error over
//! the 8 L8 tolerance corners, each with its own torque-disturbance
//! realisation; or, in the deterministic case, the error of one simulation
//! of the nominal arm without disturbance.

use robopt_protocol::{Design, Problem};

use crate::constraints::{self, Feasibility};
use crate::corners::{corner_designs, CORNERS};
use crate::disturbance;
use crate::kernel::{simulate_lanes, LaneArms, LaneNoise};
use crate::simulation::{CommandPlan, Unreachable};

/// The costed design, as `robopt cost` reports it.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub feasibility: Feasibility,
    /// The designs simulated, in L8 row order (one in the deterministic case).
    pub corner_designs: Vec<Design>,
    /// Their final errors, m (+∞ for a corner whose simulation diverged);
    /// empty when a task point is out of reach.
    pub corner_errors_m: Vec<f64>,
    /// Mean of `corner_errors_m`, m; None when nothing could be simulated
    /// or a corner diverged.
    pub mean_error_m: Option<f64>,
    /// The corners whose simulation diverged ([`crate::simulation::diverged`]).
    pub diverged_corners: Vec<usize>,
}

/// The simulations one cost of `problem` takes: its 8 corners, or 1 in the
/// deterministic case.
pub fn corner_count(problem: &Problem) -> usize {
    if problem.is_deterministic() {
        1
    } else {
        CORNERS
    }
}

/// The mean of corner errors, summed in corner order: the one reduction used
/// in-process and by the pool, so both give the same bits.
pub fn mean_error(corner_errors_m: &[f64]) -> f64 {
    corner_errors_m.iter().sum::<f64>() / corner_errors_m.len() as f64
}

/// Costs designs of one problem under one seed. Holds the common random
/// numbers and reusable buffers, so costing allocates nothing per time step,
/// and simulates all corners of a candidate at once in the lane kernel.
#[derive(Debug, Clone)]
pub struct CostModel {
    problem: Problem,
    seed: u64,
    /// The common realisations of all corners, laid out for the kernel;
    /// None when the disturbance is off or each evaluation draws its own.
    common_noise: Option<LaneNoise>,
    /// Scratch for a fresh realisation: one corner's, then all lanes'.
    fresh_corner: Vec<[f64; 2]>,
    fresh_noise: LaneNoise,
    plan: CommandPlan,
}

impl CostModel {
    /// `problem` must have passed `Problem::validate`.
    pub fn new(problem: &Problem, seed: u64) -> CostModel {
        let mut model = CostModel {
            problem: problem.clone(),
            seed,
            common_noise: None,
            fresh_corner: Vec::new(),
            fresh_noise: LaneNoise::default(),
            plan: CommandPlan::default(),
        };
        let d = &problem.disturbance;
        if !d.is_off() && d.common_random_numbers {
            let mut noise = LaneNoise::default();
            model.draw_noise(0, &mut noise);
            model.common_noise = Some(noise);
        }
        model
    }

    /// Draws every corner's realisation of `replicate` into `out`.
    fn draw_noise(&mut self, replicate: u32, out: &mut LaneNoise) {
        let d = &self.problem.disturbance;
        let (steps, lanes) = (self.problem.steps(), self.corner_count());
        self.fresh_corner.resize(steps, [0.0; 2]);
        out.resize(steps, lanes);
        for corner in 0..lanes {
            let mut rng = disturbance::stream(self.seed, corner as u32, replicate);
            disturbance::fill_ar1(&mut rng, d.torque_sigma, d.phi, &mut self.fresh_corner);
            out.set_lane(lanes, corner, &self.fresh_corner);
        }
    }

    /// 8 corners, or 1 in the deterministic case.
    pub fn corner_count(&self) -> usize {
        corner_count(&self.problem)
    }

    /// The designs the corners simulate, in L8 row order.
    pub fn corner_designs(&self, nominal: Design) -> Vec<Design> {
        if self.problem.is_deterministic() {
            vec![nominal]
        } else {
            corner_designs(nominal, self.problem.tolerance.as_array()).to_vec()
        }
    }

    pub fn feasibility(&self, design: Design) -> Feasibility {
        constraints::check(&self.problem, design)
    }

    /// Every corner's error, one lane per corner; +∞ where the simulation
    /// diverged.
    fn lane_errors<const N: usize>(&mut self, designs: &[Design; N], replicate: u32) -> [f64; N] {
        let arms = LaneArms::new(designs, &self.problem.simulation);
        let d = &self.problem.disturbance;
        let noise = if d.is_off() {
            None
        } else if d.common_random_numbers {
            self.common_noise.as_ref()
        } else {
            let mut fresh = std::mem::take(&mut self.fresh_noise);
            self.draw_noise(replicate, &mut fresh);
            self.fresh_noise = fresh;
            Some(&self.fresh_noise)
        };
        simulate_lanes(&self.plan, &arms, noise).errors(&self.plan)
    }

    /// The final errors of corners `corners` of `nominal`, written to `out`
    /// in the same order (+∞ for a corner whose simulation diverged). The command plan is built once and all corners
    /// run together in the kernel; a corner's error does not depend on which
    /// others were asked for. `replicate` picks the disturbance realisation
    /// when each evaluation draws its own; with common random numbers it is
    /// ignored.
    ///
    /// # Panics
    /// If a corner index is not below [`Self::corner_count`].
    pub fn corner_errors(
        &mut self,
        nominal: Design,
        replicate: u32,
        corners: &[usize],
        out: &mut [f64],
    ) -> Result<(), Unreachable> {
        self.plan.prepare(&self.problem, nominal)?;
        let all: [f64; CORNERS] = if self.problem.is_deterministic() {
            let [error] = self.lane_errors(&[nominal], replicate);
            [error; CORNERS]
        } else {
            let designs = corner_designs(nominal, self.problem.tolerance.as_array());
            self.lane_errors(&designs, replicate)
        };
        for (&corner, slot) in corners.iter().zip(out.iter_mut()) {
            assert!(
                corner < self.corner_count(),
                "corner {corner} of {}",
                self.corner_count()
            );
            *slot = all[corner];
        }
        Ok(())
    }

    /// Checks feasibility, then simulates every corner that can be
    /// simulated. An out-of-bounds design whose task is reachable is still
    /// simulated here (so a user can see its cost) but reported infeasible.
    pub fn evaluate(&mut self, nominal: Design, replicate: u32) -> Evaluation {
        let feasibility = self.feasibility(nominal);
        let corner_designs = self.corner_designs(nominal);
        let corners: Vec<usize> = (0..corner_designs.len()).collect();
        let mut errors = vec![0.0; corners.len()];
        match self.corner_errors(nominal, replicate, &corners, &mut errors) {
            Ok(()) => {
                let diverged_corners: Vec<usize> = (0..errors.len()).filter(|&r| !errors[r].is_finite()).collect();
                Evaluation {
                    feasibility,
                    corner_designs,
                    mean_error_m: diverged_corners.is_empty().then(|| mean_error(&errors)),
                    corner_errors_m: errors,
                    diverged_corners,
                }
            }
            Err(_) => Evaluation {
                feasibility,
                corner_designs,
                corner_errors_m: Vec::new(),
                mean_error_m: None,
                diverged_corners: Vec::new(),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::dynamics::Arm;
    use crate::simulation::simulate;

    #[test]
    fn the_robust_cost_is_the_mean_of_the_scalar_corner_simulations() {
        let problem = Problem::default();
        let design = Design::new(0.44, 0.39, 2.5, 1.5);
        let evaluation = CostModel::new(&problem, 12).evaluate(design, 0);
        let plan = CommandPlan::new(&problem, design).unwrap();
        let d = &problem.disturbance;
        for (corner, corner_design) in evaluation.corner_designs.iter().enumerate() {
            let noise = disturbance::realisation(12, corner as u32, 0, d.torque_sigma, d.phi, problem.steps());
            let single = simulate(&plan, &Arm::new(*corner_design, &problem.simulation), Some(&noise));
            assert_eq!(
                evaluation.corner_errors_m[corner], single.final_error_m,
                "corner {corner}"
            );
        }
    }

    #[test]
    fn the_deterministic_cost_is_one_noise_free_nominal_simulation() {
        let problem = robopt_protocol::paper::case("paper:det-cubic").unwrap();
        let design = Design::new(0.4, 0.4, 2.0, 2.0);
        let mut model = CostModel::new(&problem, 1);
        let evaluation = model.evaluate(design, 0);
        assert_eq!(evaluation.corner_designs, vec![design]);
        let plan = CommandPlan::new(&problem, design).unwrap();
        let single = simulate(&plan, &Arm::new(design, &problem.simulation), None).final_error_m;
        assert_eq!(evaluation.mean_error_m, Some(single));
    }

    #[test]
    fn corners_computed_in_any_order_or_split_give_the_same_errors() {
        let problem = Problem::default();
        let design = Design::new(0.42, 0.37, 2.5, 1.5);
        let mut model = CostModel::new(&problem, 9);
        let whole = model.evaluate(design, 0).corner_errors_m;
        let reversed: Vec<usize> = (0..8).rev().collect();
        let mut out = vec![0.0; 8];
        CostModel::new(&problem, 9)
            .corner_errors(design, 0, &reversed, &mut out)
            .unwrap();
        out.reverse();
        assert_eq!(out, whole);
        let mut single = [0.0];
        model.corner_errors(design, 0, &[5], &mut single).unwrap();
        assert_eq!(single[0], whole[5]);
    }

    #[test]
    fn common_random_numbers_make_the_cost_a_function_of_design_and_seed() {
        let problem = Problem::default();
        let design = Design::new(0.42, 0.37, 2.5, 1.5);
        let a = CostModel::new(&problem, 3).evaluate(design, 0).mean_error_m;
        let b = CostModel::new(&problem, 3).evaluate(design, 17).mean_error_m;
        let c = CostModel::new(&problem, 4).evaluate(design, 0).mean_error_m;
        assert_eq!(a, b);
        assert_ne!(a, c);
        let mut fresh = problem.clone();
        fresh.disturbance.common_random_numbers = false;
        let mut model = CostModel::new(&fresh, 3);
        assert_eq!(
            model.evaluate(design, 0).mean_error_m,
            a,
            "replicate 0 is the common realisation"
        );
        assert_ne!(model.evaluate(design, 1).mean_error_m, a);
    }

    #[test]
    fn an_unreachable_design_is_infeasible_and_not_simulated() {
        let mut model = CostModel::new(&Problem::default(), 1);
        let evaluation = model.evaluate(Design::new(0.2, 0.2, 2.0, 2.0), 0);
        assert!(!evaluation.feasibility.is_feasible());
        assert!(evaluation.corner_errors_m.is_empty() && evaluation.mean_error_m.is_none());
    }
}
