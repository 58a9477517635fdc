//! The run loop: generation-synchronous ask → check → cost → tell. It knows
//! no algorithm (that is the [`Optimizer`]'s) and no transport (that is the
//! [`Evaluator`]'s); progress and history hook in through [`RunObserver`].

use robopt_protocol::{Problem, Redraw};
use robopt_worker::cost::feasibility;
use serde::{Deserialize, Serialize};

use crate::evaluator::{Evaluator, Job};
use crate::optimizer::{
    optimizer_rng, Fitness, OptimizerKind, OptimizerSnapshot, Point, SearchBox, SettingsTable, Start,
};
use crate::RunError;

/// Most uniform draws spent looking for one feasible initial member.
pub const INITIAL_DRAWS_PER_MEMBER: usize = 100_000;

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    pub optimizer: OptimizerKind,
    /// The initial population (for the generational methods NP); default
    /// the optimizer's own, 40 for DE and GA.
    pub population: usize,
    /// The budget: candidates asked for, the initial population included
    /// (NOF); default 2 040, the study's NP 40 × 51. The run stops when it
    /// is spent; a last generation that would overspend it is cut short
    /// (its first candidates costed, the optimizer not told).
    pub budget_nof: u64,
    pub seed: u64,
}

/// The study's budget: NP 40, the initial population and 50 generations.
pub const DEFAULT_BUDGET_NOF: u64 = 40 * 51;

impl RunSettings {
    /// The budget of `generations` generations after an initial population
    /// of `population`, for a method whose generations are its population.
    pub fn by_generations(optimizer: OptimizerKind, population: usize, generations: usize, seed: u64) -> RunSettings {
        RunSettings {
            optimizer,
            population,
            budget_nof: (population as u64).saturating_mul(generations as u64 + 1),
            seed,
        }
    }
}

/// One line of the history: the population after a generation's selection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GenerationRecord {
    /// 0 is the initial population.
    pub generation: usize,
    /// Best cost found so far, m.
    pub best_cost_m: f64,
    /// Mean cost of the feasible members, m.
    pub mean_cost_m: f64,
    /// Worst cost of the feasible members, m.
    pub worst_cost_m: f64,
    /// Feasible members of the population.
    pub feasible: usize,
    /// Function evaluations so far (every candidate asked for, costed or
    /// rejected as infeasible).
    pub nof: u64,
}

/// What a finished optimisation found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunOutcome {
    /// The problem's variables in order (result.json names them: the report
    /// writes it).
    #[serde(skip)]
    pub best_design: Vec<f64>,
    pub best_cost_m: f64,
    /// The realisation the best cost was measured with (0 under common
    /// random numbers).
    pub best_replicate: u32,
    pub nof: u64,
    /// Generations after the initial population.
    pub generations: usize,
    pub corner_simulations: u64,
    /// Candidates rejected as infeasible without simulation.
    pub infeasible_candidates: u64,
    /// Candidates whose simulation diverged (counted infeasible).
    pub diverged_candidates: u64,
    pub history: Vec<GenerationRecord>,
}

/// The violation a design whose simulation diverged is ranked by under
/// Deb's rules: larger than any measured violation (bound excess as a
/// fraction of the width, reach in m, joint limits in rad), so it loses to
/// every design whose constraints can be measured, and two diverged designs
/// tie. It is never a cost.
pub const DIVERGED_VIOLATION: f64 = 1.0e3;

/// Hooks into the loop after each generation: progress, checkpoints.
pub trait RunObserver {
    fn generation_done(&mut self, _record: &GenerationRecord, _state: &RunState) -> Result<(), RunError> {
        Ok(())
    }
}

/// Observes nothing.
pub struct Silent;
impl RunObserver for Silent {}

/// The search box of a problem, in design-vector order.
pub fn search_box(problem: &Problem) -> SearchBox {
    let variables = problem.variables();
    SearchBox {
        lower: variables.iter().map(|(_, _, b)| b[0]).collect(),
        upper: variables.iter().map(|(_, _, b)| b[1]).collect(),
    }
}

/// Uniform in the box, each member re-drawn until feasible; refused if a
/// member finds no feasible design in [`INITIAL_DRAWS_PER_MEMBER`] draws.
pub fn initial_population(
    problem: &Problem,
    bounds: &SearchBox,
    population: usize,
    rng: &mut rand_chacha::ChaCha8Rng,
) -> Result<Vec<Point>, RunError> {
    (0..population)
        .map(|_| {
            crate::interrupt::check()?;
            (0..INITIAL_DRAWS_PER_MEMBER)
                .map(|_| bounds.sample(rng))
                .find(|p| feasibility(problem, p).is_feasible())
                .ok_or_else(|| {
                    RunError::bad_input(format!(
                        "no design within the bounds can reach the task: {INITIAL_DRAWS_PER_MEMBER} uniform draws in \
                         {} found none that reaches both task points within the joint limits",
                        problem
                            .variables()
                            .iter()
                            .map(|(name, unit, b)| format!("{name} [{}, {}] {unit}", b[0], b[1]))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                })
        })
        .collect()
}

/// What a run will hold in memory, bytes: in this process and in each
/// spawned worker. Fitted to peak resident sizes measured on this machine
/// (1 000 000 members, 50-step task: 450 MB with --workers 0, 546 MB here and
/// 148 MB per worker with 2 workers), rounded up: about 600 B per member
/// here and 200 B per member in a worker, 200 B per simulation step in
/// each (plan and common random numbers), and 16 MB of code and buffers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MemoryEstimate {
    pub coordinator_bytes: f64,
    pub worker_bytes: f64,
}

impl MemoryEstimate {
    pub fn of(population: usize, steps: usize) -> MemoryEstimate {
        let (p, n) = (population as f64, steps as f64);
        MemoryEstimate {
            coordinator_bytes: 16e6 + 600.0 * p + 200.0 * n,
            worker_bytes: 16e6 + 200.0 * p + 200.0 * n,
        }
    }

    /// With `workers` spawned workers on this machine.
    pub fn total_bytes(&self, workers: usize) -> f64 {
        self.coordinator_bytes + workers as f64 * self.worker_bytes
    }
}

/// Memory this machine can still give, bytes (`MemAvailable`), if known.
pub fn available_memory_bytes() -> Option<f64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Refuses a population whose run would not fit in the memory this machine
/// has, before anything is allocated for it; says what it will take when
/// that is a large share.
pub fn check_memory(population: usize, steps: usize, workers: usize) -> Result<(), RunError> {
    let estimate = MemoryEstimate::of(population, steps);
    let needed = estimate.total_bytes(workers);
    let Some(available) = available_memory_bytes() else {
        return Ok(());
    };
    let gb = |bytes: f64| bytes / 1e9;
    if needed > available {
        return Err(RunError::bad_input(format!(
            "--population {population}: the run would need about {:.1} GB ({:.1} GB here, {:.1} GB in each of {workers} workers), \
             more than the {:.1} GB this machine has available; choose a smaller population",
            gb(needed),
            gb(estimate.coordinator_bytes),
            gb(estimate.worker_bytes),
            gb(available)
        )));
    }
    if needed > 0.25 * available {
        eprintln!(
            "robopt: warning: population {population} will take about {:.1} GB of the {:.1} GB available",
            gb(needed),
            gb(available)
        );
    }
    Ok(())
}

/// Checks the settings before any work: the population, the budget, and
/// the optimizer's own settings `given` (`--setting KEY=VALUE`).
pub fn check_settings(settings: &RunSettings, given: &SettingsTable) -> Result<(), RunError> {
    let minimum = settings.optimizer.minimum_population();
    if settings.population < minimum {
        return Err(RunError::bad_input(format!(
            "--population {}: {} needs a population of at least {minimum}",
            settings.population,
            settings.optimizer.name()
        )));
    }
    if settings.budget_nof <= settings.population as u64 {
        return Err(RunError::bad_input(format!(
            "--nof {}: the budget must exceed the initial population ({}) so that the optimizer asks for something",
            settings.budget_nof, settings.population
        )));
    }
    settings.optimizer.check_settings(given).map_err(RunError::bad_input)
}

/// A draw per evaluation numbers the realisations up to NOF · R and the
/// sampling estimators' points up to NOF (2²⁸ stream numbers): a budget
/// past either would reuse draws, so it is refused.
fn check_draws(problem: &Problem, settings: &RunSettings) -> Result<(), RunError> {
    if problem.redraw() != Redraw::PerEvaluation {
        return Ok(());
    }
    let robust = problem.robust();
    let keys = (settings.budget_nof + 1).saturating_mul(u64::from(robust.replicates));
    let points = robust.estimator.is_sampling() && settings.budget_nof >= 1 << 28;
    if keys > u64::from(u32::MAX) || points {
        return Err(RunError::bad_input(format!(
            "--nof {}: with common_random_numbers = false every evaluation draws its own realisations, and {} evaluations × {} replicates would run out of the 2³² disturbance streams (or the 2²⁸ point streams); use a smaller budget or common_random_numbers = \"per-generation\"",
            settings.budget_nof, settings.budget_nof, robust.replicates
        )));
    }
    Ok(())
}

/// The best design costed so far.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BestSoFar {
    pub design: Vec<f64>,
    pub cost_m: f64,
    pub replicate: u32,
}

/// Everything a run carries from one generation to the next: enough to
/// continue it, bit for bit, after the process that ran it is gone.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RunState {
    pub settings: RunSettings,
    pub optimizer: OptimizerSnapshot,
    /// The next generation to run (0 before the initial population).
    pub next_generation: usize,
    pub best: Option<BestSoFar>,
    pub nof: u64,
    pub infeasible_candidates: u64,
    pub diverged_candidates: u64,
    pub history: Vec<GenerationRecord>,
}

impl RunState {
    /// Draws the initial population of an optimizer with its default
    /// settings; refused when no design is feasible.
    pub fn new(problem: &Problem, settings: &RunSettings) -> Result<RunState, RunError> {
        RunState::with_settings(problem, settings, &SettingsTable::new())
    }

    /// [`RunState::new`] with the optimizer's settings `given` (defaults for
    /// the rest).
    pub fn with_settings(
        problem: &Problem,
        settings: &RunSettings,
        given: &SettingsTable,
    ) -> Result<RunState, RunError> {
        check_settings(settings, given)?;
        check_draws(problem, settings)?;
        let bounds = search_box(problem);
        let mut rng = optimizer_rng(settings.seed);
        let initial = initial_population(problem, &bounds, settings.population, &mut rng)?;
        let start = Start {
            bounds,
            initial,
            rng,
            budget_nof: settings.budget_nof,
        };
        Ok(RunState {
            settings: *settings,
            optimizer: settings.optimizer.build(given, start).map_err(RunError::bad_input)?,
            next_generation: 0,
            best: None,
            nof: 0,
            infeasible_candidates: 0,
            diverged_candidates: 0,
            history: Vec::new(),
        })
    }

    pub fn is_finished(&self) -> bool {
        self.nof >= self.settings.budget_nof
    }

    /// One generation: ask, reject the infeasible, cost the rest, tell. A
    /// generation that would overspend the budget is cut to what is left
    /// and not told: the run ends with it.
    pub fn step(&mut self, problem: &Problem, evaluator: &mut dyn Evaluator) -> Result<GenerationRecord, RunError> {
        let optimizer = self.optimizer.as_optimizer();
        let mut points = optimizer.ask();
        let left = usize::try_from(self.settings.budget_nof.saturating_sub(self.nof)).unwrap_or(usize::MAX);
        let cut_short = points.len() > left;
        points.truncate(left);
        let redraw = problem.redraw();
        let mut fitness: Vec<Fitness> = Vec::with_capacity(points.len());
        let mut jobs = Vec::new();
        let mut job_slots = Vec::new();
        for (i, point) in points.iter().enumerate() {
            if i % 1024 == 0 {
                crate::interrupt::check()?;
            }
            let design = point.clone();
            let check = feasibility(problem, &design);
            if check.is_feasible() {
                // An evaluation's draw is numbered by its place in the run
                // (1, 2, …) or its generation, never by where or when it ran.
                let replicate = match redraw {
                    Redraw::Never => 0,
                    Redraw::PerGeneration => u32::try_from(self.next_generation).unwrap_or(u32::MAX),
                    Redraw::PerEvaluation => u32::try_from(self.nof + i as u64 + 1).unwrap_or(u32::MAX),
                };
                jobs.push(Job { design, replicate });
                job_slots.push(i);
                fitness.push(Fitness::infeasible(f64::NAN)); // filled below
            } else {
                self.infeasible_candidates += 1;
                fitness.push(Fitness::infeasible(check.violation));
            }
        }
        let costs = evaluator.evaluate(&jobs)?;
        if costs.len() != jobs.len() {
            return Err(RunError::failed(format!(
                "{} costs came back for {} jobs",
                costs.len(),
                jobs.len()
            )));
        }
        for ((&slot, job), &cost) in job_slots.iter().zip(&jobs).zip(&costs) {
            if !cost.is_finite() {
                // A corner diverged: infeasible, whoever costed it.
                self.diverged_candidates += 1;
                fitness[slot] = Fitness::infeasible(DIVERGED_VIOLATION);
                continue;
            }
            fitness[slot] = Fitness::feasible(cost);
            if self.best.as_ref().is_none_or(|b| cost < b.cost_m) {
                self.best = Some(BestSoFar {
                    design: job.design.clone(),
                    cost_m: cost,
                    replicate: job.replicate,
                });
            }
        }
        self.nof += points.len() as u64;
        let optimizer = self.optimizer.as_optimizer();
        if !cut_short {
            optimizer.tell(&fitness);
        }

        let feasible: Vec<f64> = optimizer
            .population()
            .iter()
            .filter(|m| m.fitness.is_feasible())
            .map(|m| m.fitness.cost)
            .collect();
        let record = GenerationRecord {
            generation: self.next_generation,
            best_cost_m: self.best.as_ref().map_or(f64::NAN, |b| b.cost_m),
            mean_cost_m: feasible.iter().sum::<f64>() / feasible.len() as f64,
            worst_cost_m: feasible.iter().copied().fold(f64::NAN, f64::max),
            feasible: feasible.len(),
            nof: self.nof,
        };
        if record.generation == 0 && record.feasible == 0 && self.diverged_candidates > 0 {
            return Err(RunError::failed(format!(
                "the simulation diverged for every feasible design of the initial population ({} of {}): \
                 explicit Euler is unstable at dt = {} s for these arms; try a smaller simulation.dt (e.g. {})",
                self.diverged_candidates,
                points.len(),
                problem.dt(),
                problem.dt() / 10.0
            )));
        }
        self.history.push(record);
        self.next_generation += 1;
        Ok(record)
    }

    /// The result of a finished run.
    pub fn outcome(&self, corners_per_job: u64) -> Result<RunOutcome, RunError> {
        let best = self
            .best
            .clone()
            .ok_or_else(|| RunError::failed("no feasible design was costed"))?;
        let costed = self.nof - self.infeasible_candidates;
        Ok(RunOutcome {
            best_design: best.design,
            best_cost_m: best.cost_m,
            best_replicate: best.replicate,
            nof: self.nof,
            generations: self.history.len().saturating_sub(1),
            corner_simulations: costed * corners_per_job,
            infeasible_candidates: self.infeasible_candidates,
            diverged_candidates: self.diverged_candidates,
            history: self.history.clone(),
        })
    }
}

/// Runs (or continues) an optimisation to the end, telling `observer` after
/// every generation.
pub fn run_to_end(
    problem: &Problem,
    state: &mut RunState,
    evaluator: &mut dyn Evaluator,
    observer: &mut dyn RunObserver,
) -> Result<RunOutcome, RunError> {
    while !state.is_finished() {
        let record = state.step(problem, evaluator)?;
        observer.generation_done(&record, state)?;
    }
    state.outcome(evaluator.runs() as u64)
}

/// Runs one optimisation from its initial population to the end.
pub fn optimise(
    problem: &Problem,
    settings: &RunSettings,
    evaluator: &mut dyn Evaluator,
    observer: &mut dyn RunObserver,
) -> Result<RunOutcome, RunError> {
    let mut state = RunState::new(problem, settings)?;
    run_to_end(problem, &mut state, evaluator, observer)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evaluator::InProcess;

    fn run_settings(optimizer: OptimizerKind, population: usize, generations: usize, seed: u64) -> RunSettings {
        RunSettings::by_generations(optimizer, population, generations, seed)
    }

    fn quick(problem: &Problem, optimizer: OptimizerKind, seed: u64) -> RunOutcome {
        let settings = run_settings(optimizer, 12, 8, seed);
        optimise(problem, &settings, &mut InProcess::new(problem, seed), &mut Silent).unwrap()
    }

    fn short_task() -> Problem {
        let mut problem = robopt_protocol::PlanarProblem::default();
        problem.task.duration = 0.3;
        Problem::Planar(problem)
    }

    /// A built-in case with a shorter task.
    fn shortened(name: &str, duration: f64) -> Problem {
        let mut problem = robopt_protocol::paper::planar_case(name).unwrap();
        problem.task.duration = duration;
        Problem::Planar(problem)
    }

    #[test]
    fn the_same_seed_gives_the_same_run_bit_for_bit() {
        let problem = short_task();
        for &kind in OptimizerKind::ALL {
            let a = quick(&problem, kind, 3);
            let b = quick(&problem, kind, 3);
            assert_eq!(a, b);
            assert_ne!(a.best_cost_m, quick(&problem, kind, 4).best_cost_m);
        }
    }

    #[test]
    fn the_best_cost_never_rises_and_nof_counts_every_candidate() {
        let problem = short_task();
        for &kind in OptimizerKind::ALL {
            let outcome = quick(&problem, kind, 1);
            if matches!(kind, OptimizerKind::De | OptimizerKind::Ga) {
                assert_eq!(outcome.history.len(), 9, "{kind}: a generation is the population");
            }
            let nofs: Vec<u64> = outcome.history.iter().map(|r| r.nof).collect();
            assert_eq!(nofs[0], 12, "{kind}: the initial population");
            assert!(nofs.windows(2).all(|w| w[1] > w[0]), "{kind}: {nofs:?}");
            assert_eq!(outcome.nof, 12 * 9, "{kind}: the budget is spent exactly");
            assert_eq!(
                outcome.corner_simulations,
                (outcome.nof - outcome.infeasible_candidates) * 8
            );
            for pair in outcome.history.windows(2) {
                assert!(pair[1].best_cost_m <= pair[0].best_cost_m);
            }
            assert_eq!(outcome.history.last().unwrap().best_cost_m, outcome.best_cost_m);
        }
    }

    #[test]
    fn de_with_np_40_over_50_generations_reports_2040_evaluations() {
        let problem = shortened("det-cubic", 0.05); // the count, not the physics, is under test
        let settings = run_settings(OptimizerKind::De, 40, 50, 1);
        let outcome = optimise(&problem, &settings, &mut InProcess::new(&problem, 1), &mut Silent).unwrap();
        assert_eq!(outcome.nof, 2040);
        assert_eq!(outcome.corner_simulations, 2040 - outcome.infeasible_candidates);
    }

    #[test]
    fn a_budget_that_is_no_multiple_of_the_population_is_spent_exactly() {
        // 12 + 7 × 12 = 96, then 4 of the 12 trials of the last generation.
        let problem = short_task();
        for optimizer in [OptimizerKind::De, OptimizerKind::Ga] {
            let settings = RunSettings {
                optimizer,
                population: 12,
                budget_nof: 100,
                seed: 1,
            };
            let outcome = optimise(&problem, &settings, &mut InProcess::new(&problem, 1), &mut Silent).unwrap();
            assert_eq!(outcome.nof, 100, "{optimizer}");
            assert_eq!(outcome.generations, 8, "{optimizer}");
            let nofs: Vec<u64> = outcome.history.iter().map(|r| r.nof).collect();
            assert_eq!(nofs, [12, 24, 36, 48, 60, 72, 84, 96, 100], "{optimizer}");
            // The same seed over the whole 9th generation agrees up to the
            // 8th, where the two runs are the same run.
            let longer = optimise(
                &problem,
                &RunSettings {
                    budget_nof: 108,
                    ..settings
                },
                &mut InProcess::new(&problem, 1),
                &mut Silent,
            )
            .unwrap();
            assert_eq!(longer.history[..8], outcome.history[..8], "{optimizer}");
            assert!(longer.best_cost_m <= outcome.best_cost_m);
        }
    }

    #[test]
    fn the_best_cost_is_what_costing_the_best_design_gives() {
        let problem = short_task();
        let outcome = quick(&problem, OptimizerKind::De, 2);
        let again = robopt_worker::CostModel::new(&problem, 2).evaluate(&outcome.best_design, 0);
        assert_eq!(again.mean_error_m, Some(outcome.best_cost_m));
    }

    /// On a problem without disturbance, DE and GA each end below the best
    /// of as many uniformly random feasible designs.
    #[test]
    fn de_and_ga_beat_random_search_at_the_same_budget() {
        let problem = shortened("det-cubic", 0.5);
        let settings = |optimizer| run_settings(optimizer, 20, 20, 5);
        let budget = 20 * 21;
        let bounds = search_box(&problem);
        let mut rng = optimizer_rng(99);
        let mut model = robopt_worker::CostModel::new(&problem, 5);
        let random_best = initial_population(&problem, &bounds, budget, &mut rng)
            .unwrap()
            .iter()
            .map(|p| model.evaluate(p, 0).mean_error_m.unwrap())
            .fold(f64::INFINITY, f64::min);
        for kind in [OptimizerKind::De, OptimizerKind::Ga] {
            let outcome = optimise(&problem, &settings(kind), &mut InProcess::new(&problem, 5), &mut Silent).unwrap();
            assert!(
                outcome.best_cost_m < random_best,
                "{kind}: {} vs random {random_best}",
                outcome.best_cost_m
            );
        }
    }

    #[test]
    fn a_run_continued_from_a_snapshot_ends_where_an_uninterrupted_one_does() {
        let problem = short_task();
        for &optimizer in OptimizerKind::ALL {
            let settings = run_settings(optimizer, 12, 8, 6);
            let whole = optimise(&problem, &settings, &mut InProcess::new(&problem, 6), &mut Silent).unwrap();
            let mut state = RunState::new(&problem, &settings).unwrap();
            let mut evaluator = InProcess::new(&problem, 6);
            for _ in 0..4 {
                state.step(&problem, &mut evaluator).unwrap();
            }
            let bytes = bincode::serde::encode_to_vec(&state, bincode::config::standard()).unwrap();
            drop(state);
            let (mut resumed, _): (RunState, usize) =
                bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).unwrap();
            let outcome = run_to_end(&problem, &mut resumed, &mut InProcess::new(&problem, 6), &mut Silent).unwrap();
            assert_eq!(outcome, whole, "{optimizer}");
        }
    }

    #[test]
    fn too_small_a_population_or_no_generations_is_refused() {
        let problem = short_task();
        let bad = [
            run_settings(OptimizerKind::De, 3, 5, 1),
            run_settings(OptimizerKind::Ga, 1, 5, 1),
            run_settings(OptimizerKind::De, 10, 0, 1),
        ];
        for settings in bad {
            let e = optimise(&problem, &settings, &mut InProcess::new(&problem, 1), &mut Silent).unwrap_err();
            assert!(matches!(e, RunError::BadInput(_)), "{e}");
        }
    }

    #[test]
    fn a_box_with_no_feasible_design_is_refused() {
        let mut planar = robopt_protocol::PlanarProblem::default();
        planar.task.duration = 0.3;
        planar.bounds.joint_limits[1] = [3.0, 3.1]; // no elbow angle reaches the task
        let problem = Problem::Planar(planar);
        let settings = run_settings(OptimizerKind::De, 4, 1, 1);
        let e = optimise(&problem, &settings, &mut InProcess::new(&problem, 1), &mut Silent).unwrap_err();
        assert!(
            e.to_string().contains("no design within the bounds can reach the task"),
            "{e}"
        );
    }
}
