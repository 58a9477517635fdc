//! The cost of one design of the planar 2R arm (SPEC §2 "Robust cost"): the
//! mean final error over the 8 L8 tolerance corners, each with its own
//! torque-disturbance realisation; or, in the deterministic case, the error
//! of one simulation of the nominal arm without disturbance.

use robopt_protocol::{Design, PlanarProblem};

use crate::constraints::{self, Feasibility};
use crate::corners::{corner_designs, CORNERS};
use crate::disturbance;
use crate::kernel::{simulate_lanes, LaneArms, LaneNoise};
use crate::simulation::{CommandPlan, Unreachable};

/// The simulations one cost of `problem` takes: its 8 corners, or 1 in the
/// deterministic case.
pub fn corner_count(problem: &PlanarProblem) -> usize {
    if problem.is_deterministic() {
        1
    } else {
        CORNERS
    }
}

/// Costs designs of one problem under one seed. Holds the common random
/// numbers and reusable buffers, so costing allocates nothing per time step,
/// and simulates all corners of a candidate at once in the lane kernel.
#[derive(Debug, Clone)]
pub struct PlanarCost {
    problem: PlanarProblem,
    seed: u64,
    /// The common realisations of all corners, laid out for the kernel;
    /// None when the disturbance is off or each evaluation draws its own.
    common_noise: Option<LaneNoise>,
    /// Scratch for a fresh realisation: one corner's, then all lanes'.
    fresh_corner: Vec<[f64; 2]>,
    fresh_noise: LaneNoise,
    plan: CommandPlan,
}

impl PlanarCost {
    /// `problem` must have passed `PlanarProblem::validate`.
    pub fn new(problem: &PlanarProblem, seed: u64) -> PlanarCost {
        let mut model = PlanarCost {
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
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::dynamics::Arm;
    use crate::simulation::simulate;
    use crate::CostModel;
    use robopt_protocol::Problem;

    /// The generic model of a planar problem.
    fn model(problem: &PlanarProblem, seed: u64) -> CostModel {
        CostModel::new(&Problem::Planar(problem.clone()), seed)
    }

    #[test]
    fn the_robust_cost_is_the_mean_of_the_scalar_corner_simulations() {
        let problem = PlanarProblem::default();
        let design = Design::new(0.44, 0.39, 2.5, 1.5);
        let evaluation = model(&problem, 12).evaluate(&design.to_array(), 0);
        let plan = CommandPlan::new(&problem, design).unwrap();
        let d = &problem.disturbance;
        for (corner, corner_design) in evaluation.run_parameters.iter().enumerate() {
            let noise = disturbance::realisation(12, corner as u32, 0, d.torque_sigma, d.phi, problem.steps());
            let corner_design = Design::from_array(corner_design.as_slice().try_into().unwrap());
            let single = simulate(&plan, &Arm::new(corner_design, &problem.simulation), Some(&noise));
            assert_eq!(evaluation.run_errors_m[corner], single.final_error_m, "corner {corner}");
        }
    }

    #[test]
    fn the_deterministic_cost_is_one_noise_free_nominal_simulation() {
        let problem = robopt_protocol::paper::planar_case("paper:det-cubic").unwrap();
        let design = Design::new(0.4, 0.4, 2.0, 2.0);
        let mut model = model(&problem, 1);
        let evaluation = model.evaluate(&design.to_array(), 0);
        assert_eq!(evaluation.run_parameters, vec![design.to_array().to_vec()]);
        let plan = CommandPlan::new(&problem, design).unwrap();
        let single = simulate(&plan, &Arm::new(design, &problem.simulation), None).final_error_m;
        assert_eq!(evaluation.mean_error_m, Some(single));
    }

    #[test]
    fn corners_computed_in_any_order_or_split_give_the_same_errors() {
        let problem = PlanarProblem::default();
        let design = Design::new(0.42, 0.37, 2.5, 1.5);
        let mut nine = model(&problem, 9);
        let whole = nine.evaluate(&design.to_array(), 0).run_errors_m;
        let reversed: Vec<usize> = (0..8).rev().collect();
        let mut out = vec![0.0; 8];
        model(&problem, 9)
            .corner_errors(&design.to_array(), 0, &reversed, &mut out)
            .unwrap();
        out.reverse();
        assert_eq!(out, whole);
        let mut single = [0.0];
        nine.corner_errors(&design.to_array(), 0, &[5], &mut single).unwrap();
        assert_eq!(single[0], whole[5]);
    }

    #[test]
    fn common_random_numbers_make_the_cost_a_function_of_design_and_seed() {
        let problem = PlanarProblem::default();
        let design = Design::new(0.42, 0.37, 2.5, 1.5);
        let a = model(&problem, 3).evaluate(&design.to_array(), 0).mean_error_m;
        let b = model(&problem, 3).evaluate(&design.to_array(), 17).mean_error_m;
        let c = model(&problem, 4).evaluate(&design.to_array(), 0).mean_error_m;
        assert_eq!(a, b);
        assert_ne!(a, c);
        let mut fresh = problem.clone();
        fresh.disturbance.common_random_numbers = false;
        let mut fresh_model = model(&fresh, 3);
        assert_eq!(
            fresh_model.evaluate(&design.to_array(), 0).mean_error_m,
            a,
            "replicate 0 is the common realisation"
        );
        assert_ne!(fresh_model.evaluate(&design.to_array(), 1).mean_error_m, a);
    }

    #[test]
    fn an_unreachable_design_is_infeasible_and_not_simulated() {
        let evaluation = model(&PlanarProblem::default(), 1).evaluate(&[0.2, 0.2, 2.0, 2.0], 0);
        assert!(!evaluation.feasibility.is_feasible());
        assert!(evaluation.run_errors_m.is_empty() && evaluation.mean_error_m.is_none());
    }
}
