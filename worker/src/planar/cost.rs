//! The cost of one design of the planar 2R arm (docs/model.md §2 "Robust
//! cost", §8): by default the mean final error over the 8 L8 tolerance
//! corners, each with its own torque-disturbance realisation; in the
//! deterministic case, the error of one simulation of the nominal arm
//! without disturbance; or what the problem's `[robust]` section, its
//! controller and its error measure ask for ([`crate::estimator`]).
//!
//! A planar arm is built from eight parameters, l1, l2, m1, m2 and the PD
//! gains kp1, kp2, kd1, kd2 (0 without a PD loop). Its design vector is
//! l1, l2, m1, m2 and then the gains that are design variables; its noise
//! factors are l1, l2, m1, m2 (always, as in the study) and then the gains
//! with a tolerance, on the array their count picks (L8 for the four).

use robopt_protocol::control::ErrorMeasure;
use robopt_protocol::dh::Param;
use robopt_protocol::{Design, PlanarProblem, Redraw};

use crate::chain::OrthogonalArray;
use crate::disturbance::fill_ar1_joints;
use crate::estimator::{DrawCache, Simulations, MAX_CACHED_BYTES};
use crate::feasibility::Feasibility;
use crate::planar::constraints;
use crate::planar::dynamics::Arm;
use crate::planar::kinematics::distance;
use crate::planar::lanes::{simulate_lanes, LaneArms, LaneNoise, LaneOutcome};
use crate::planar::simulation::{CommandPlan, Unreachable};

/// Lanes of the planar kernel.
const LANES: usize = 8;

/// The parameters of a built planar arm: l1, l2, m1, m2 (m, kg), kp1, kp2
/// (N·m/rad), kd1, kd2 (N·m·s/rad).
pub type Build = [f64; 8];

/// The names of a [`Build`]'s entries.
pub const BUILD_NAMES: [&str; 8] = ["l1", "l2", "m1", "m2", "kp1", "kp2", "kd1", "kd2"];

/// The problem's gains as parameters of a build, kp1, kp2, kd1, kd2 (open
/// loop: none, every gain 0).
fn gains(problem: &PlanarProblem) -> [Option<Param>; 4] {
    let control = &problem.control;
    let at = |list: &[Param], j: usize| list.get(j).copied();
    [
        at(&control.kp, 0),
        at(&control.kp, 1),
        at(&control.kd, 0),
        at(&control.kd, 1),
    ]
}

/// The build of a design vector: l1, l2, m1, m2 from its first four
/// values, each gain its next value where it is a design variable, else its
/// fixed value (0 without a PD loop). None when the vector is not the
/// problem's length.
pub fn nominal_build(problem: &PlanarProblem, design: &[f64]) -> Option<Build> {
    let gains = gains(problem);
    let variables = 4 + gains.iter().flatten().filter(|g| g.is_design()).count();
    if design.len() != variables {
        return None;
    }
    let mut build = [0.0; 8];
    build[..4].copy_from_slice(&design[..4]);
    let mut next = 4;
    for (slot, gain) in build[4..].iter_mut().zip(gains) {
        *slot = match gain {
            Some(Param::Design { .. }) => {
                next += 1;
                design[next - 1]
            }
            Some(Param::Fixed { value, .. }) => value,
            None => 0.0,
        };
    }
    Some(build)
}

/// The noise factors: (the build's entry, its ±3σ tolerance) for l1, l2,
/// m1, m2 and each gain with a tolerance.
pub(crate) fn factors(problem: &PlanarProblem) -> Vec<(usize, f64)> {
    let mut out: Vec<(usize, f64)> = problem.tolerance.as_array().into_iter().enumerate().collect();
    for (i, gain) in gains(problem).into_iter().enumerate() {
        if let Some(gain) = gain.filter(|g| g.tolerance() > 0.0) {
            out.push((4 + i, gain.tolerance()));
        }
    }
    out
}

/// The arm of a build.
pub fn arm_of(build: &Build, problem: &PlanarProblem) -> Arm {
    Arm::new(Design::new(build[0], build[1], build[2], build[3]), &problem.simulation)
        .with_gains([build[4], build[5]], [build[6], build[7]])
}

/// The array the noise factors pick: the smallest two-level array of
/// docs/model.md §7 (for the four of l1, l2, m1, m2, the study's L8 on its
/// columns 1, 2, 4, 7).
pub fn array_of(problem: &PlanarProblem) -> OrthogonalArray {
    // The problem's validation bounds the factors (4 + 4 gains).
    OrthogonalArray::for_factors(factors(problem).len())
        .unwrap_or_else(|e| panic!("a validated problem has an array: {e}"))
}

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
    let array = array_of(problem);
    let count = factors(problem).len();
    // The array's u = ∓1 of each factor in run order.
    let levels = (0..array.runs())
        .flat_map(|run| (0..count).map(move |f| (run, f)))
        .map(|(run, f)| if array.factor_level(run, f) == 1 { -1.0 } else { 1.0 })
        .collect();
    Simulations::new(&problem.robust, seed, count, array.runs(), levels)
}

/// Why a design vector cannot be costed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanarCostError {
    #[error(transparent)]
    Unreachable(#[from] Unreachable),
    #[error("the design has {got} values; the problem has {want} variables")]
    Shape { got: usize, want: usize },
}

/// The error of each lane in `measure` (docs/model.md §8; +∞ where a
/// simulation diverged); `spread` measures from `nominal_end` (+∞ without
/// one: the nominal run diverged).
pub(crate) fn measured_lanes<const N: usize>(
    plan: &CommandPlan,
    outcome: &LaneOutcome<N>,
    measure: ErrorMeasure,
    nominal_end: Option<[f64; 2]>,
) -> [f64; N] {
    let finals = outcome.errors(plan);
    std::array::from_fn(|l| {
        if !finals[l].is_finite() {
            return f64::INFINITY;
        }
        let error = match measure {
            ErrorMeasure::Final => finals[l],
            ErrorMeasure::PathRms => outcome.path_rms_m[l],
            ErrorMeasure::PathMax => outcome.path_max_m[l],
            ErrorMeasure::Spread => match nominal_end {
                Some(end) => distance([outcome.final_position[0][l], outcome.final_position[1][l]], end),
                None => f64::INFINITY,
            },
        };
        if error.is_finite() {
            error
        } else {
            f64::INFINITY
        }
    })
}

/// The nominal run of the last design costed (every factor nominal, no
/// disturbance): the end point that `spread` measures from, and its errors
/// in each measure (+∞ where it diverged).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalRun {
    pub end: [f64; 2],
    pub final_error_m: f64,
    pub path_rms_m: f64,
    pub path_max_m: f64,
}

#[derive(Debug, Clone)]
struct CachedNominal {
    build: [u64; 8],
    run: Result<NominalRun, Unreachable>,
}

/// Costs designs of one problem under one seed. Holds the realisations of
/// the current draw (laid out for the kernel, eight simulations a block)
/// and reusable buffers, so costing allocates nothing per time step, and
/// simulates eight simulations of a candidate at once in the lane kernel.
#[derive(Debug, Clone)]
pub struct PlanarCost {
    problem: PlanarProblem,
    factors: Vec<(usize, f64)>,
    simulations: Simulations,
    /// Block b's realisations (simulations 8b … 8b + 7) of the current draw.
    blocks: DrawCache<LaneNoise>,
    /// Scratch: one simulation's realisation; the lanes of a block asked
    /// for piecemeal.
    one: Vec<f64>,
    lanes: LaneNoise,
    plan: CommandPlan,
    nominal: Option<CachedNominal>,
}

impl PlanarCost {
    /// `problem` must have passed `PlanarProblem::validate`.
    pub fn new(problem: &PlanarProblem, seed: u64) -> PlanarCost {
        let simulations = simulations(problem, seed);
        let count = simulations.count();
        let bytes = count.div_ceil(LANES) * LANES * problem.total_steps() * 2 * 8;
        let keep = bytes <= MAX_CACHED_BYTES;
        PlanarCost {
            problem: problem.clone(),
            factors: factors(problem),
            simulations,
            blocks: DrawCache::new(count.div_ceil(LANES), keep),
            one: Vec::new(),
            lanes: LaneNoise::default(),
            plan: CommandPlan::default(),
            nominal: None,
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

    pub fn problem(&self) -> &PlanarProblem {
        &self.problem
    }

    pub fn is_deterministic(&self) -> bool {
        self.problem.is_deterministic()
    }

    /// The noise factors' names (l1, l2, m1, m2, then the toleranced gains).
    pub fn factor_names(&self) -> Vec<String> {
        self.factors.iter().map(|&(i, _)| BUILD_NAMES[i].to_string()).collect()
    }

    /// The draw of an evaluation's `replicate` under the problem's rule.
    fn draw(&self, replicate: u32) -> u32 {
        match self.problem.disturbance.common_random_numbers {
            Redraw::Never => 0,
            _ => replicate,
        }
    }

    /// The build simulation `s` of draw `draw` simulates: each factor at
    /// nominal + t·u of its run.
    fn build_of(&mut self, nominal: &Build, draw: u32, s: usize) -> Build {
        if self.problem.is_deterministic() {
            return *nominal;
        }
        let (run, _) = self.simulations.run_and_replicate(s);
        let u = self.simulations.point(draw, run);
        let mut build = *nominal;
        for (&(i, t), &u) in self.factors.iter().zip(u) {
            build[i] = nominal[i] + t * u;
        }
        build
    }

    /// The noise factors' values of every simulation of draw 0, in
    /// simulation order (for `robopt cost`); the factors of
    /// [`Self::factor_names`].
    pub fn corner_values(&mut self, design: &[f64]) -> Vec<Vec<f64>> {
        let Ok(nominal) = self.build(design) else {
            return Vec::new();
        };
        let factors = self.factors.clone();
        (0..self.corner_count())
            .map(|s| {
                let build = self.build_of(&nominal, 0, s);
                factors.iter().map(|&(i, _)| build[i]).collect()
            })
            .collect()
    }

    /// The arm designs (l1, l2, m1, m2) of every simulation of draw 0.
    pub fn corner_designs(&mut self, design: &[f64]) -> Vec<Design> {
        let Ok(nominal) = self.build(design) else {
            return Vec::new();
        };
        (0..self.corner_count())
            .map(|s| {
                let b = self.build_of(&nominal, 0, s);
                Design::new(b[0], b[1], b[2], b[3])
            })
            .collect()
    }

    /// The arms (gains included) of every simulation of draw 0.
    pub fn corner_arms(&mut self, design: &[f64]) -> Vec<Arm> {
        let Ok(nominal) = self.build(design) else {
            return Vec::new();
        };
        (0..self.corner_count())
            .map(|s| arm_of(&self.build_of(&nominal, 0, s), &self.problem))
            .collect()
    }

    pub fn feasibility(&self, design: &[f64]) -> Feasibility {
        constraints::check(&self.problem, design)
    }

    /// Simulation `s`'s realisation of draw `draw` into `out` (step-major, 2
    /// joints: the bits of [`crate::disturbance::fill_ar1`]).
    fn realisation(simulations: &Simulations, problem: &PlanarProblem, draw: u32, s: usize, out: &mut Vec<f64>) {
        let d = &problem.disturbance;
        out.resize(problem.total_steps() * 2, 0.0);
        let mut rng = simulations.noise_stream(draw, s);
        fill_ar1_joints(&mut rng, &d.torque_sigma, d.phi, out);
    }

    fn measured<const N: usize>(&self, outcome: &LaneOutcome<N>, nominal_end: Option<[f64; 2]>) -> [f64; N] {
        measured_lanes(&self.plan, outcome, self.problem.task.error, nominal_end)
    }

    /// The errors of simulations `block` (at most 8) of `nominal` in draw
    /// `draw`; +∞ where a simulation diverged.
    fn block_errors(
        &mut self,
        nominal: &Build,
        draw: u32,
        block: &[usize],
        nominal_end: Option<[f64; 2]>,
    ) -> [f64; LANES] {
        let last = block[block.len() - 1];
        let builds: [Build; LANES] =
            std::array::from_fn(|l| self.build_of(nominal, draw, *block.get(l).unwrap_or(&last)));
        let arms = LaneArms::of(&builds.map(|b| arm_of(&b, &self.problem)));
        // A sample beyond 3σ may take a length, a mass or a gain to zero or
        // below: no arm, +∞ like a diverged run (the chain's rule).
        let physical = builds.map(|b| b[..4].iter().all(|&v| v > 0.0) && b[4..].iter().all(|&v| v >= 0.0));
        let unphysical = |mut errors: [f64; LANES]| {
            for (e, ok) in errors.iter_mut().zip(physical) {
                if !ok {
                    *e = f64::INFINITY;
                }
            }
            errors
        };
        if self.problem.disturbance.is_off() {
            let outcome = simulate_lanes(&self.plan, &arms, None);
            return unphysical(self.measured(&outcome, nominal_end));
        }
        let steps = self.problem.total_steps();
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
        let outcome = simulate_lanes(&self.plan, &arms, Some(noise));
        unphysical(self.measured(&outcome, nominal_end))
    }

    /// Simulation `s`'s disturbance for draw `replicate` (one entry per
    /// period; empty without disturbance), as the cost drives it.
    pub fn realisation_of(&self, s: usize, replicate: u32) -> Vec<[f64; 2]> {
        if self.problem.disturbance.is_off() {
            return Vec::new();
        }
        let mut flat = Vec::new();
        Self::realisation(&self.simulations, &self.problem, self.draw(replicate), s, &mut flat);
        flat.chunks_exact(2).map(|n| [n[0], n[1]]).collect()
    }

    /// The build of a design vector, or why it has none.
    fn build(&self, design: &[f64]) -> Result<Build, PlanarCostError> {
        nominal_build(&self.problem, design).ok_or(PlanarCostError::Shape {
            got: design.len(),
            want: 4 + gains(&self.problem).iter().flatten().filter(|g| g.is_design()).count(),
        })
    }

    /// The nominal run of `design` (every factor nominal, no disturbance,
    /// the problem's controller, integrator and hold; the path tracked),
    /// computed once per design.
    pub fn nominal_run(&mut self, design: &[f64]) -> Result<NominalRun, PlanarCostError> {
        let nominal = self.build(design)?;
        let bits = nominal.map(f64::to_bits);
        if self.nominal.as_ref().map(|n| n.build != bits).unwrap_or(true) {
            let design4 = Design::new(nominal[0], nominal[1], nominal[2], nominal[3]);
            let run = CommandPlan::tracking(&self.problem, design4).map(|plan| {
                let outcome = simulate_lanes(&plan, &LaneArms::of(&[arm_of(&nominal, &self.problem)]), None);
                let finite = outcome.errors(&plan)[0].is_finite();
                let or_infinite = |x: f64| if finite { x } else { f64::INFINITY };
                NominalRun {
                    end: [outcome.final_position[0][0], outcome.final_position[1][0]],
                    final_error_m: or_infinite(outcome.final_error_m[0]),
                    path_rms_m: or_infinite(outcome.path_rms_m[0]),
                    path_max_m: or_infinite(outcome.path_max_m[0]),
                }
            });
            self.nominal = Some(CachedNominal { build: bits, run });
        }
        match &self.nominal {
            Some(cached) => cached.run.clone().map_err(PlanarCostError::from),
            None => unreachable!("set above"),
        }
    }

    /// The nominal error of `design` (docs/model.md §8): one simulation of
    /// the design itself, every factor nominal, no disturbance, in the
    /// problem's measure (`final` under `spread`); +∞ where it diverged.
    pub fn nominal_error(&mut self, design: &[f64]) -> Result<f64, PlanarCostError> {
        let run = self.nominal_run(design)?;
        Ok(match self.problem.task.error {
            ErrorMeasure::Final | ErrorMeasure::Spread => run.final_error_m,
            ErrorMeasure::PathRms => run.path_rms_m,
            ErrorMeasure::PathMax => run.path_max_m,
        })
    }

    /// The errors in the problem's measure of simulations `corners` of
    /// `design` (the problem's variables in order), written to `out` in the
    /// same order (+∞ for a simulation that diverged). The command plan is
    /// built once and the simulations run eight at a time in the kernel; a
    /// simulation's error does not depend on which others were asked for.
    /// `replicate` is the draw when realisations are drawn anew; under
    /// common random numbers it is ignored.
    ///
    /// # Panics
    /// If a simulation index is not below [`Self::corner_count`].
    pub fn corner_errors(
        &mut self,
        design: &[f64],
        replicate: u32,
        corners: &[usize],
        out: &mut [f64],
    ) -> Result<(), PlanarCostError> {
        for &s in corners {
            assert!(s < self.corner_count(), "simulation {s} of {}", self.corner_count());
        }
        let nominal = self.build(design)?;
        self.plan.prepare(
            &self.problem,
            Design::new(nominal[0], nominal[1], nominal[2], nominal[3]),
        )?;
        let nominal_end = if self.problem.task.error == ErrorMeasure::Spread {
            let run = self.nominal_run(design)?;
            run.final_error_m.is_finite().then_some(run.end)
        } else {
            None
        };
        let draw = self.draw(replicate);
        for (block, slots) in corners.chunks(LANES).zip(out.chunks_mut(LANES)) {
            let errors = self.block_errors(&nominal, draw, block, nominal_end);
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
