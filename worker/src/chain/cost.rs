//! The cost of one design of a DH chain (docs/model.md §7): the runs of the
//! orthogonal array its noise factors pick, each with its own AR(1) torque
//! disturbance over all n joints, simulated eight at a time in the chain's
//! lane kernel; the cost is the mean of the runs' final errors.

use robopt_kernel::Scheme;
use robopt_protocol::control::ErrorMeasure;
use robopt_protocol::dh::{DhProblem, Key, LinkBody, Param, TaskPoints};
use robopt_protocol::{Estimator, Redraw};

use crate::chain::{
    self, Body, Chain, ChainError, ChainTask, Endpoints, Link, OrthogonalArray, Outcome, Parameter, ParameterKey, Plan,
    PlanError, RunNoise,
};
use crate::cost::CannotSimulate;
use crate::disturbance::fill_ar1_joints;
use crate::estimator::{DrawCache, Simulations, MAX_CACHED_BYTES};
use crate::feasibility::Feasibility;
use robopt_kernel::diverged;

/// The chain's parameter of a problem's key.
pub fn parameter_key(key: Key) -> ParameterKey {
    match key {
        Key::A => ParameterKey::A,
        Key::D => ParameterKey::D,
        Key::Alpha => ParameterKey::Alpha,
        Key::Theta => ParameterKey::Theta,
        Key::M => ParameterKey::M,
        Key::Kp => ParameterKey::Kp,
        Key::Kd => ParameterKey::Kd,
    }
}

/// The chain of `design` (the problem's variables in order): fixed
/// parameters at their values, variables at the design's.
///
/// # Panics
/// If `design` does not have one value per variable (a caller's bug:
/// [`ChainCost`] checks the length first).
pub fn nominal_chain(problem: &DhProblem, design: &[f64]) -> Chain {
    match try_nominal_chain(problem, design) {
        Ok(chain) => chain,
        Err(e) => panic!("a validated problem and a checked design give a chain: {e}"),
    }
}

/// [`nominal_chain`] of a design nobody checked (a peer's): a value the
/// chain refuses (a mass of 0, a NaN) is an error, not a panic.
pub fn try_nominal_chain(problem: &DhProblem, design: &[f64]) -> Result<Chain, ChainError> {
    let mut links = Vec::with_capacity(problem.joints());
    for link in &problem.arm.links {
        let value = |p: &Param| match *p {
            Param::Fixed { value, .. } => value,
            Param::Design { bounds, .. } => bounds[0],
        };
        let body = match link.body {
            LinkBody::Cylinder { radius } => Body::Cylinder { radius },
            LinkBody::Explicit {
                com,
                inertia,
                inertia_mass,
            } => Body::Explicit {
                com,
                inertia,
                inertia_mass,
            },
        };
        links.push(
            Link::new(
                value(&link.a),
                value(&link.d),
                value(&link.alpha),
                value(&link.theta),
                value(&link.m),
            )
            .with_body(body)
            .with_friction(link.friction)
            .with_joint_limits(link.joint_limits),
        );
    }
    // The controller's fixed gains and limits (its variables come below).
    let control = &problem.control;
    let fixed = |list: &[Param], j: usize| match list.get(j) {
        Some(Param::Fixed { value, .. }) => *value,
        Some(Param::Design { bounds, .. }) => bounds[0],
        None => 0.0,
    };
    for (j, link) in links.iter_mut().enumerate() {
        link.kp = fixed(&control.kp, j);
        link.kd = fixed(&control.kd, j);
        if let Some(limits) = &control.torque_limit {
            link.torque_limit = limits[j];
        }
    }
    for (variable, &x) in problem.variables().iter().zip(design) {
        let link = &mut links[variable.link];
        match variable.key {
            Key::A => link.a = x,
            Key::D => link.d = x,
            Key::Alpha => link.alpha = x,
            Key::Theta => link.theta = x,
            Key::M => link.m = x,
            Key::Kp => link.kp = x,
            Key::Kd => link.kd = x,
        }
    }
    // The problem's validation bounded the link count to 1 … 7; the values
    // are checked by `Chain::validate`.
    Ok(Chain::new(&links)?
        .with_gravity(gravity_in_frame_0(problem))
        .with_tool(problem.arm.tool))
}

/// The problem's gravity (in the world) in frame 0, where the chain's
/// dynamics see it: `Rᵀ g` under the base pose (g itself without one, bit
/// for bit).
pub fn gravity_in_frame_0(problem: &DhProblem) -> [f64; 3] {
    let base = &problem.arm.base;
    if base.is_identity() {
        problem.arm.gravity
    } else {
        base.vector_in(problem.arm.gravity)
    }
}

/// A point of the world in frame 0 (itself without a base pose).
pub fn point_in_frame_0(problem: &DhProblem, p: [f64; 3]) -> [f64; 3] {
    let base = &problem.arm.base;
    if base.is_identity() {
        p
    } else {
        base.point_in(p)
    }
}

/// A point of frame 0 in the world (itself without a base pose): every
/// position robopt reports.
pub fn point_in_world(problem: &DhProblem, p: [f64; 3]) -> [f64; 3] {
    let base = &problem.arm.base;
    if base.is_identity() {
        p
    } else {
        base.point_out(p)
    }
}

/// The task of a problem as the chain's planner takes it.
pub fn chain_task(problem: &DhProblem) -> ChainTask {
    let endpoints = match &problem.task.points {
        TaskPoints::Cartesian {
            start,
            destination,
            ik_seed,
        } => Endpoints::Cartesian {
            start: point_in_frame_0(problem, *start),
            destination: point_in_frame_0(problem, *destination),
            ik_seed: ik_seed.clone(),
        },
        TaskPoints::Joints { start_q, destination_q } => Endpoints::Joint {
            start_q: start_q.clone(),
            destination_q: destination_q.clone(),
        },
    };
    ChainTask {
        trajectory: crate::planar::trajectory::time_law_of(problem.task.trajectory),
        duration_s: problem.task.duration,
        endpoints,
    }
}

/// The problem's noise factors for the chain (key-major, links 1-based).
pub fn noise_factors(problem: &DhProblem) -> Vec<chain::NoiseFactor> {
    problem
        .noise_factors()
        .iter()
        .map(|f| chain::NoiseFactor {
            parameter: Parameter::new(parameter_key(f.key), f.link + 1),
            tolerance: f.tolerance,
        })
        .collect()
}

/// The array the problem's noise factors pick: the smallest two-level
/// array of docs/model.md §7 (L1, one nominal run, without factors).
fn array_of(problem: &DhProblem) -> OrthogonalArray {
    // Validation caps the factors at 32 (L64), far inside what an array holds.
    OrthogonalArray::for_factors(problem.noise_factors().len())
        .unwrap_or_else(|e| panic!("a validated problem has an array: {e}"))
}

/// Why a design vector does not fit the problem.
pub fn wrong_length(design: &[f64], variables: usize) -> String {
    format!(
        "the design has {} values; the problem has {variables} variables",
        design.len()
    )
}

/// The last plan built, for the design it was built for (a candidate's
/// items all share it).
#[derive(Debug, Clone)]
struct CachedPlan {
    design: Vec<u64>,
    nominal: Chain,
    plan: Result<Plan, PlanError>,
    /// The nominal chain's own run under the plan, once asked for.
    run: Option<NominalRun>,
}

/// The nominal run of a design (every factor nominal, no disturbance, the
/// problem's controller, integrator and hold): the end point `spread`
/// measures from and its error in each measure (+∞ where it diverged; the
/// path measures NaN unless the plan tracks the path).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NominalRun {
    pub end: [f64; 3],
    pub final_error_m: f64,
    pub path_rms_m: f64,
    pub path_max_m: f64,
}

/// The simulations of a cost of `problem` under `seed`: its estimator's
/// runs over the noise factors (the array's for `oa`), times its replicates;
/// one nominal run for a deterministic problem.
fn simulations(problem: &DhProblem, seed: u64) -> Simulations {
    if problem.is_deterministic() {
        return Simulations::nominal(seed);
    }
    let array = array_of(problem);
    let factors = problem.noise_factors().len();
    let levels = (0..array.runs())
        .flat_map(|run| (0..factors).map(move |f| (run, f)))
        .map(|(run, f)| if array.factor_level(run, f) == 1 { -1.0 } else { 1.0 })
        .collect();
    Simulations::new(&problem.robust, seed, factors, array.runs(), levels)
}

/// The simulations one cost takes: the estimator's runs (2^p of the array,
/// or 1 without noise factors, for `oa`) times the replicates.
pub fn run_count(problem: &DhProblem) -> usize {
    simulations(problem, 0).count()
}

/// Costs designs of one DH problem under one seed.
#[derive(Debug, Clone)]
pub struct ChainCost {
    problem: DhProblem,
    variables: usize,
    factors: Vec<chain::NoiseFactor>,
    /// The array the factors pick (L1: the one nominal run).
    array: OrthogonalArray,
    simulations: Simulations,
    /// Each simulation's realisation (step-major) of the current draw.
    realisations: DrawCache<Vec<f64>>,
    /// Scratch: the asked-for simulations' chains, disturbance and outcomes.
    chains: Vec<Chain>,
    noise: RunNoise,
    outcomes: Vec<Outcome>,
    plan: Option<CachedPlan>,
    /// How the runs are simulated (docs/model.md §8).
    scheme: Scheme,
}

impl ChainCost {
    /// `problem` must have passed its validation.
    pub fn new(problem: &DhProblem, seed: u64) -> ChainCost {
        let simulations = simulations(problem, seed);
        let bytes = simulations.count() * problem.total_steps() * problem.joints() * 8;
        ChainCost {
            problem: problem.clone(),
            variables: problem.variables().len(),
            factors: noise_factors(problem),
            array: array_of(problem),
            realisations: DrawCache::new(simulations.count(), bytes <= MAX_CACHED_BYTES),
            simulations,
            chains: Vec::new(),
            noise: RunNoise::default(),
            outcomes: Vec::new(),
            plan: None,
            scheme: crate::scheme::scheme(
                problem.control.kind,
                problem.integrator,
                problem.substeps,
                problem.task.settle,
                problem.task.error,
                false,
            ),
        }
    }

    fn disturbed(&self) -> bool {
        self.problem.torque_sigma.iter().any(|&s| s != 0.0)
    }

    /// The draw of an evaluation's `replicate` under the problem's rule.
    fn draw(&self, replicate: u32) -> u32 {
        match self.problem.common_random_numbers {
            Redraw::Never => 0,
            _ => replicate,
        }
    }

    /// Simulation `s`'s realisation of draw `draw` (stream
    /// [`Simulations::noise_stream`]).
    fn realisation(simulations: &Simulations, problem: &DhProblem, draw: u32, s: usize) -> Vec<f64> {
        let mut out = vec![0.0; problem.total_steps() * problem.joints()];
        let mut rng = simulations.noise_stream(draw, s);
        fill_ar1_joints(&mut rng, &problem.torque_sigma, problem.phi, &mut out);
        out
    }

    /// Simulations of one cost.
    pub fn runs(&self) -> usize {
        self.simulations.count()
    }

    pub fn variables(&self) -> usize {
        self.variables
    }

    pub fn problem(&self) -> &DhProblem {
        &self.problem
    }

    /// The chain simulation `s` of draw `draw` simulates: each noise factor
    /// at nominal + t·u of its run.
    fn simulated_chain(&mut self, nominal: &Chain, draw: u32, s: usize) -> Result<Chain, CannotSimulate> {
        let (run, _) = self.simulations.run_and_replicate(s);
        let u = self.simulations.point(draw, run);
        let mut chain = *nominal;
        for (factor, &u) in self.factors.iter().zip(u) {
            let value = nominal
                .get(factor.parameter)
                .map_err(|e| CannotSimulate(e.to_string()))?;
            chain
                .set(factor.parameter, value + factor.tolerance * u)
                .map_err(|e| CannotSimulate(e.to_string()))?;
        }
        Ok(chain)
    }

    /// The nominal chain and plan of `design`, built once per design.
    fn prepare(&mut self, design: &[f64]) -> Result<(&Chain, &Plan), CannotSimulate> {
        if design.len() != self.variables {
            return Err(CannotSimulate(wrong_length(design, self.variables)));
        }
        let bits: Vec<u64> = design.iter().map(|x| x.to_bits()).collect();
        if self.plan.as_ref().map(|c| c.design != bits).unwrap_or(true) {
            let nominal = try_nominal_chain(&self.problem, design).map_err(|e| CannotSimulate(e.to_string()))?;
            let plan = Plan::with_scheme(&nominal, &chain_task(&self.problem), self.problem.dt, self.scheme);
            self.plan = Some(CachedPlan {
                design: bits,
                nominal,
                plan,
                run: None,
            });
        }
        match &self.plan {
            Some(CachedPlan {
                nominal,
                plan: Ok(plan),
                ..
            }) => Ok((nominal, plan)),
            Some(CachedPlan { plan: Err(e), .. }) => Err(CannotSimulate(e.to_string())),
            None => Err(CannotSimulate("no plan".into())),
        }
    }

    /// The chains of every simulation of `design` in draw 0, in simulation
    /// order.
    pub fn run_chains(&mut self, design: &[f64]) -> Result<Vec<Chain>, CannotSimulate> {
        if design.len() != self.variables {
            return Err(CannotSimulate(wrong_length(design, self.variables)));
        }
        let nominal = try_nominal_chain(&self.problem, design).map_err(|e| CannotSimulate(e.to_string()))?;
        (0..self.runs()).map(|s| self.simulated_chain(&nominal, 0, s)).collect()
    }

    /// The disturbance simulation `s` of draw `replicate` sees (step-major;
    /// empty without disturbance).
    pub fn realisation_of(&self, s: usize, replicate: u32) -> Vec<f64> {
        if !self.disturbed() {
            return Vec::new();
        }
        Self::realisation(&self.simulations, &self.problem, self.draw(replicate), s)
    }

    /// What picked the runs ("L16", an estimator's name, or "nominal" for
    /// one run without noise factors), the array's columns the factors take,
    /// the parameters each simulation sets (the noise factors; the variables
    /// for the one nominal run) and their values per simulation, as `robopt
    /// cost` reports them.
    pub fn describe_runs(&mut self, design: &[f64]) -> (String, Vec<usize>, Vec<String>, Vec<Vec<f64>>) {
        let factor_names: Vec<String> = self.factors.iter().map(|f| f.parameter.to_string()).collect();
        if self.problem.is_deterministic() || design.len() != self.variables {
            let names = self.problem.variables().into_iter().map(|v| v.name).collect();
            return ("nominal".into(), Vec::new(), names, vec![design.to_vec()]);
        }
        let (name, columns) = match self.simulations.estimator() {
            Estimator::Oa if self.factors.is_empty() => ("nominal".to_string(), Vec::new()),
            Estimator::Oa => (self.array.name(), self.array.factor_columns().to_vec()),
            other => (other.name().to_string(), Vec::new()),
        };
        match self.run_chains(design) {
            Ok(chains) => {
                let values = chains
                    .iter()
                    .map(|c| {
                        self.factors
                            .iter()
                            .map(|f| c.get(f.parameter).unwrap_or(f64::NAN))
                            .collect()
                    })
                    .collect();
                (name, columns, factor_names, values)
            }
            Err(_) => (name, columns, factor_names, Vec::new()),
        }
    }

    /// The final errors of simulations `runs` of `design`, written to `out`
    /// in the same order (+∞ where a simulation diverged or its chain cannot
    /// be built, e.g. a mass at or below zero). A simulation's error does not
    /// depend on which others were asked for: each lane of the kernel equals
    /// the scalar simulation bit for bit. `replicate` is the draw when
    /// realisations are drawn anew; under common random numbers it is
    /// ignored.
    ///
    /// # Panics
    /// If a simulation index is not below [`Self::runs`] (a caller's bug).
    pub fn corner_errors(
        &mut self,
        design: &[f64],
        replicate: u32,
        runs: &[usize],
        out: &mut [f64],
    ) -> Result<(), CannotSimulate> {
        for &run in runs {
            assert!(run < self.runs(), "simulation {run} of {}", self.runs());
        }
        if self.problem.task.error == ErrorMeasure::Spread {
            self.nominal_run(design)?;
        }
        let (nominal, _) = self.prepare(design)?;
        let nominal = *nominal;
        let draw = self.draw(replicate);
        // Only the simulations asked for are built. Those whose chain is not
        // physical (a mass pushed to 0 by its tolerance) are not simulated:
        // +∞, like a diverged run.
        let mut simulated = Vec::with_capacity(runs.len());
        let mut chains = std::mem::take(&mut self.chains);
        chains.clear();
        for (i, &s) in runs.iter().enumerate() {
            let chain = self.simulated_chain(&nominal, draw, s)?;
            if chain.validate().is_ok() {
                simulated.push(i);
                chains.push(chain);
            } else {
                out[i] = f64::INFINITY;
            }
        }
        self.chains = chains;
        if self.chains.is_empty() {
            return Ok(());
        }
        let (steps, joints) = (self.problem.total_steps(), self.problem.joints());
        let noise = if self.disturbed() {
            // Every run of the batch is set below.
            self.noise.reshape(self.chains.len(), steps, joints);
            let (simulations, problem) = (&self.simulations, &self.problem);
            for (lane, &i) in simulated.iter().enumerate() {
                let s = runs[i];
                let realisation = self
                    .realisations
                    .get(draw, s, || Self::realisation(simulations, problem, draw, s));
                self.noise
                    .set_run(lane, realisation)
                    .map_err(|e| CannotSimulate(e.to_string()))?;
            }
            Some(&self.noise)
        } else {
            None
        };
        self.outcomes.clear();
        self.outcomes.resize(self.chains.len(), Outcome::default());
        let plan = match &self.plan {
            Some(CachedPlan { plan: Ok(plan), .. }) => plan,
            _ => return Err(CannotSimulate("no plan".into())),
        };
        chain::simulate_runs(plan, &self.chains, noise, &mut self.outcomes)
            .map_err(|e| CannotSimulate(e.to_string()))?;
        let measure = self.problem.task.error;
        let nominal_end = match (measure, self.plan.as_ref().and_then(|c| c.run)) {
            (ErrorMeasure::Spread, Some(run)) => run.final_error_m.is_finite().then_some(run.end),
            _ => None,
        };
        let plan = match &self.plan {
            Some(CachedPlan { plan: Ok(plan), .. }) => plan,
            _ => return Err(CannotSimulate("no plan".into())),
        };
        for (outcome, &i) in self.outcomes.iter().zip(&simulated) {
            out[i] = measured(plan, outcome, measure, nominal_end);
        }
        Ok(())
    }

    /// The nominal run of `design` under its plan, computed once per design
    /// (one 8-lane batch of the one chain).
    pub fn nominal_run(&mut self, design: &[f64]) -> Result<NominalRun, CannotSimulate> {
        self.prepare(design)?;
        let Some(CachedPlan {
            nominal,
            plan: Ok(plan),
            run,
            ..
        }) = &mut self.plan
        else {
            return Err(CannotSimulate("no plan".into()));
        };
        if let Some(run) = run {
            return Ok(*run);
        }
        let mut outcome = [Outcome::default()];
        chain::simulate_runs(plan, std::slice::from_ref(nominal), None, &mut outcome)
            .map_err(|e| CannotSimulate(e.to_string()))?;
        let [outcome] = outcome;
        let finite = measured(plan, &outcome, ErrorMeasure::Final, None).is_finite();
        let or_infinite = |x: f64| if finite { x } else { f64::INFINITY };
        let nominal_run = NominalRun {
            end: outcome.final_position,
            final_error_m: or_infinite(outcome.final_error_m),
            path_rms_m: or_infinite(outcome.path_rms_m.unwrap_or(f64::NAN)),
            path_max_m: or_infinite(outcome.path_max_m.unwrap_or(f64::NAN)),
        };
        *run = Some(nominal_run);
        Ok(nominal_run)
    }

    /// The nominal error of `design` (docs/model.md §8): the error of its
    /// nominal run in the problem's measure (`final` under `spread`).
    pub fn nominal_error(&mut self, design: &[f64]) -> Result<f64, CannotSimulate> {
        let run = self.nominal_run(design)?;
        Ok(match self.problem.task.error {
            ErrorMeasure::Final | ErrorMeasure::Spread => run.final_error_m,
            ErrorMeasure::PathRms => run.path_rms_m,
            ErrorMeasure::PathMax => run.path_max_m,
        })
    }
}

/// A run's error in `measure` (docs/model.md §8): +∞ where it diverged;
/// `spread` measures from the nominal run's end (+∞ without one: the
/// nominal run diverged).
pub(crate) fn measured(plan: &Plan, outcome: &Outcome, measure: ErrorMeasure, nominal_end: Option<[f64; 3]>) -> f64 {
    if diverged(&plan.start_q, outcome.final_q(), outcome.final_qd()) || !outcome.final_error_m.is_finite() {
        return f64::INFINITY;
    }
    let error = match measure {
        ErrorMeasure::Final => outcome.final_error_m,
        ErrorMeasure::PathRms => outcome.path_rms_m.unwrap_or(f64::NAN),
        ErrorMeasure::PathMax => outcome.path_max_m.unwrap_or(f64::NAN),
        ErrorMeasure::Spread => match nominal_end {
            Some(end) => chain::distance(outcome.final_position, end),
            None => f64::INFINITY,
        },
    };
    if error.is_finite() {
        error
    } else {
        f64::INFINITY
    }
}

/// Whether `design` may be simulated: the bounds of the variables,
/// positive masses at every corner (m − t > 0), the reach of Cartesian task
/// points (the inverse kinematics of the nominal arm, as the plan solves
/// it) and the joint limits at the start and destination configurations.
pub fn feasibility(problem: &DhProblem, design: &[f64]) -> Feasibility {
    let mut violation = 0.0;
    let mut reasons = Vec::new();
    let mut unreachable = None;
    let variables = problem.variables();
    if design.len() != variables.len() {
        let why = wrong_length(design, variables.len());
        return Feasibility {
            violation: f64::MAX,
            reasons: vec![why.clone()],
            unreachable: Some(why),
        };
    }
    for (variable, &value) in variables.iter().zip(design) {
        let [low, high] = variable.bounds;
        let excess = (low - value).max(0.0) + (value - high).max(0.0);
        if excess > 0.0 || !value.is_finite() {
            let width = (high - low).max(f64::EPSILON);
            violation += if value.is_finite() { excess / width } else { f64::MAX };
            reasons.push(format!(
                "{} = {} {} is outside its bounds [{low}, {high}]",
                variable.name,
                crate::feasibility::Shown(value),
                variable.key.unit()
            ));
        }
    }
    if violation >= f64::MAX {
        let why = reasons.join("; ");
        return Feasibility {
            violation,
            reasons,
            unreachable: Some(why),
        };
    }
    // Masses stay positive at every corner: m − t > 0.
    for (i, link) in problem.arm.links.iter().enumerate() {
        let m = match link.m {
            Param::Fixed { value, .. } => value,
            Param::Design { .. } => {
                let at = variables
                    .iter()
                    .position(|v| v.key == Key::M && v.link == i)
                    .map(|p| design[p]);
                at.unwrap_or(f64::NAN)
            }
        };
        let lowest = m - link.m.tolerance();
        // NaN (a mass not given) counts as not positive.
        if lowest.is_nan() || lowest <= 0.0 {
            violation += (-lowest).max(f64::MIN_POSITIVE);
            reasons.push(format!(
                "m{} = {m} kg with tolerance {} kg would give a link of {lowest} kg: masses must stay positive",
                i + 1,
                link.m.tolerance()
            ));
        }
    }
    let nominal = match try_nominal_chain(problem, design) {
        Ok(chain) => chain,
        Err(e) => {
            let why = format!("not an arm: {e}");
            reasons.push(why.clone());
            return Feasibility {
                violation: f64::MAX,
                reasons,
                unreachable: Some(why),
            };
        }
    };
    match endpoints(&nominal, &chain_task(problem)) {
        Ok((start_q, destination_q)) => {
            for (label, q) in [("start", &start_q), ("destination", &destination_q)] {
                if let Ok(Some((joint, excess))) = nominal.joint_limit_violation(q) {
                    let [low, high] = nominal.links()[joint - 1].joint_limits;
                    violation += excess;
                    reasons.push(format!(
                        "q{joint} = {:.6} rad at the {label} is outside joint {joint}'s limits [{low}, {high}] by {excess:.6} rad",
                        q[joint - 1]
                    ));
                }
            }
        }
        Err((why, residual_m)) => {
            violation += residual_m.max(f64::MIN_POSITIVE);
            unreachable = Some(why.clone());
            reasons.push(why);
        }
    }
    Feasibility {
        violation,
        reasons,
        unreachable,
    }
}

/// q_s and q_f of the task for the nominal chain: given, or solved by the
/// inverse kinematics exactly as [`Plan::new`] solves them. An unreachable
/// point gives its reason and its residual, m.
pub fn endpoints(nominal: &Chain, task: &ChainTask) -> Result<(Vec<f64>, Vec<f64>), (String, f64)> {
    match &task.endpoints {
        Endpoints::Joint { start_q, destination_q } => Ok((start_q.clone(), destination_q.clone())),
        Endpoints::Cartesian {
            start,
            destination,
            ik_seed,
        } => {
            let seed = if ik_seed.is_empty() {
                vec![0.0; nominal.joints()]
            } else {
                ik_seed.clone()
            };
            let solve = |label: &str, point: [f64; 3], seed: &[f64]| {
                chain::inverse_kinematics(nominal, point, seed).map_err(|e| {
                    let residual = match e {
                        chain::IkError::Unreachable { residual_m } => residual_m,
                        chain::IkError::Chain(_) => 1.0,
                    };
                    (
                        format!("the {label} point {point:?} is out of reach of this design: {e}"),
                        residual,
                    )
                })
            };
            let qs = solve("start", *start, &seed)?;
            let qf = solve("destination", *destination, &qs.q)?;
            Ok((qs.q, qf.q))
        }
    }
}
