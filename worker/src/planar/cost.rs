//! The cost of one design of the planar 2R arm (docs/model.md §2 "Robust cost"): by
//! default the mean final error over the 8 L8 tolerance corners, each with
//! its own torque-disturbance realisation; in the deterministic case, the
//! error of one simulation of the nominal arm without disturbance; or what
//! the problem's `[robust]` section asks for ([`crate::estimator`]).

use robopt_protocol::{Design, PlanarProblem, Redraw};

use crate::disturbance::fill_ar1_joints;
use crate::estimator::{DrawCache, Simulations, MAX_CACHED_BYTES};
use crate::feasibility::Feasibility;
use crate::planar::constraints;
use crate::planar::corners::{FACTOR_COLUMNS, L8};
use crate::planar::lanes::{simulate_lanes, LaneArms, LaneNoise};
use crate::planar::simulation::{CommandPlan, Unreachable};

/// Lanes of the planar kernel.
const LANES: usize = 8;

/// The simulations one cost of `problem` takes: its estimator's runs times
/// its replicates (8 for the study's L8), or 1 in the deterministic case.
pub fn corner_count(problem: &PlanarProblem) -> usize {
    simulations(problem, 0).count()
}

/// The simulations of a cost of `problem` under `seed`.
fn simulations(problem: &PlanarProblem, seed: u64) -> Simulations {
    if problem.is_deterministic() {
        return Simulations::nominal(seed);
    }
    // The L8's u = ∓1 of l1, l2, m1, m2 in row order.
    let array = L8
        .iter()
        .flat_map(|row| FACTOR_COLUMNS.map(|c| if row[c - 1] == 1 { -1.0 } else { 1.0 }))
        .collect();
    Simulations::new(&problem.robust, seed, 4, L8.len(), array)
}

/// Costs designs of one problem under one seed. Holds the realisations of
/// the current draw (laid out for the kernel, eight simulations a block)
/// and reusable buffers, so costing allocates nothing per time step, and
/// simulates eight simulations of a candidate at once in the lane kernel.
#[derive(Debug, Clone)]
pub struct PlanarCost {
    problem: PlanarProblem,
    simulations: Simulations,
    /// Block b's realisations (simulations 8b … 8b + 7) of the current draw.
    blocks: DrawCache<LaneNoise>,
    /// Scratch: one simulation's realisation; the lanes of a block asked
    /// for piecemeal.
    one: Vec<f64>,
    lanes: LaneNoise,
    plan: CommandPlan,
}

impl PlanarCost {
    /// `problem` must have passed `PlanarProblem::validate`.
    pub fn new(problem: &PlanarProblem, seed: u64) -> PlanarCost {
        let simulations = simulations(problem, seed);
        let count = simulations.count();
        let bytes = count.div_ceil(LANES) * LANES * problem.steps() * 2 * 8;
        let keep = bytes <= MAX_CACHED_BYTES;
        PlanarCost {
            problem: problem.clone(),
            simulations,
            blocks: DrawCache::new(count.div_ceil(LANES), keep),
            one: Vec::new(),
            lanes: LaneNoise::default(),
            plan: CommandPlan::default(),
        }
    }

    /// Simulations of one cost: the estimator's runs times the replicates,
    /// or 1 in the deterministic case.
    pub fn corner_count(&self) -> usize {
        self.simulations.count()
    }

    pub fn robust(&self) -> &robopt_protocol::Robust {
        &self.problem.robust
    }

    pub fn is_deterministic(&self) -> bool {
        self.problem.is_deterministic()
    }

    /// The draw of an evaluation's `replicate` under the problem's rule.
    fn draw(&self, replicate: u32) -> u32 {
        match self.problem.disturbance.common_random_numbers {
            Redraw::Never => 0,
            _ => replicate,
        }
    }

    /// The design simulation `s` of draw `draw` simulates.
    fn design_of(&mut self, nominal: Design, draw: u32, s: usize) -> Design {
        if self.problem.is_deterministic() {
            return nominal;
        }
        let (run, _) = self.simulations.run_and_replicate(s);
        let u = self.simulations.point(draw, run);
        let (centre, t) = (nominal.to_array(), self.problem.tolerance.as_array());
        Design::from_array(std::array::from_fn(|p| centre[p] + t[p] * u[p]))
    }

    /// The designs every simulation of draw 0 simulates, in simulation
    /// order (for `robopt cost`).
    pub fn corner_designs(&mut self, nominal: Design) -> Vec<Design> {
        (0..self.corner_count())
            .map(|s| self.design_of(nominal, 0, s))
            .collect()
    }

    pub fn feasibility(&self, design: Design) -> Feasibility {
        constraints::check(&self.problem, design)
    }

    /// Simulation `s`'s realisation of draw `draw` into `out` (step-major, 2
    /// joints: the bits of [`crate::disturbance::fill_ar1`]).
    fn realisation(simulations: &Simulations, problem: &PlanarProblem, draw: u32, s: usize, out: &mut Vec<f64>) {
        let d = &problem.disturbance;
        out.resize(problem.steps() * 2, 0.0);
        let mut rng = simulations.noise_stream(draw, s);
        fill_ar1_joints(&mut rng, &d.torque_sigma, d.phi, out);
    }

    /// The errors of simulations `block` (at most 8) of `nominal` in draw
    /// `draw`; +∞ where a simulation diverged.
    fn block_errors(&mut self, nominal: Design, draw: u32, block: &[usize]) -> [f64; LANES] {
        let last = block[block.len() - 1];
        let designs: [Design; LANES] =
            std::array::from_fn(|l| self.design_of(nominal, draw, *block.get(l).unwrap_or(&last)));
        let arms = LaneArms::new(&designs, &self.problem.simulation);
        // A sample beyond 3σ may take a length or a mass to zero: no arm,
        // +∞ like a diverged run (the chain's rule).
        let physical = designs.map(|d| d.to_array().iter().all(|&v| v > 0.0));
        let unphysical = |mut errors: [f64; LANES]| {
            for (e, ok) in errors.iter_mut().zip(physical) {
                if !ok {
                    *e = f64::INFINITY;
                }
            }
            errors
        };
        if self.problem.disturbance.is_off() {
            return unphysical(simulate_lanes(&self.plan, &arms, None).errors(&self.plan));
        }
        let steps = self.problem.steps();
        let whole = block[0].is_multiple_of(LANES)
            && block.len() == LANES.min(self.corner_count() - block[0])
            && block.windows(2).all(|w| w[1] == w[0] + 1);
        let (simulations, problem, one) = (&self.simulations, &self.problem, &mut self.one);
        let fill = |noise: &mut LaneNoise, one: &mut Vec<f64>, members: &[usize]| {
            noise.resize(steps, LANES);
            for l in 0..LANES {
                let s = *members.get(l).unwrap_or(&members[members.len() - 1]);
                Self::realisation(simulations, problem, draw, s, one);
                noise.set_lane_flat(LANES, l, one);
            }
        };
        let noise = if whole {
            // A block the pool asks for whole: its lanes are kept for the draw.
            self.blocks.get(draw, block[0] / LANES, || {
                let mut noise = LaneNoise::default();
                fill(&mut noise, one, block);
                noise
            })
        } else {
            fill(&mut self.lanes, one, block);
            &self.lanes
        };
        unphysical(simulate_lanes(&self.plan, &arms, Some(noise)).errors(&self.plan))
    }

    /// Simulation `s`'s disturbance for draw `replicate` (one entry per
    /// step; empty without disturbance), as the cost drives it.
    pub fn realisation_of(&self, s: usize, replicate: u32) -> Vec<[f64; 2]> {
        if self.problem.disturbance.is_off() {
            return Vec::new();
        }
        let mut flat = Vec::new();
        Self::realisation(&self.simulations, &self.problem, self.draw(replicate), s, &mut flat);
        flat.chunks_exact(2).map(|n| [n[0], n[1]]).collect()
    }

    /// The final errors of simulations `corners` of `nominal`, written to
    /// `out` in the same order (+∞ for a simulation that diverged). The
    /// command plan is built once and the simulations run eight at a time in
    /// the kernel; a simulation's error does not depend on which others were
    /// asked for. `replicate` is the draw when realisations are drawn anew;
    /// under common random numbers it is ignored.
    ///
    /// # Panics
    /// If a simulation index is not below [`Self::corner_count`].
    pub fn corner_errors(
        &mut self,
        nominal: Design,
        replicate: u32,
        corners: &[usize],
        out: &mut [f64],
    ) -> Result<(), Unreachable> {
        for &s in corners {
            assert!(s < self.corner_count(), "simulation {s} of {}", self.corner_count());
        }
        self.plan.prepare(&self.problem, nominal)?;
        let draw = self.draw(replicate);
        for (block, slots) in corners.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let errors = self.block_errors(nominal, draw, block);
            slots.copy_from_slice(&errors[..block.len()]);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::disturbance;
    use crate::planar::dynamics::Arm;
    use crate::planar::simulation::simulate;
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
        fresh.disturbance.common_random_numbers = robopt_protocol::Redraw::PerEvaluation;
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
