//! L-SHADE: SHADE with linear population size reduction (Tanabe &
//! Fukunaga 2014, "Improving the search performance of SHADE using linear
//! population size reduction", IEEE CEC 2014).
//!
//! SHADE's engine (`shade.rs`) with the paper's variant: H = 6, archive
//! 2.6 N, p = 0.11 for every member, M_CR updated by the weighted Lehmer
//! mean and able to take the terminal value ⊥ (CR = 0). After generation G
//! the population is cut, worst first under Deb's rules, to
//! `N_{G+1} = round(N_init + (N_min − N_init) · NFE / MAX_NFE)` with N_init
//! the initial population (default 18 per variable), N_min 4, NFE the
//! evaluations spent and MAX_NFE the run's budget; the archive shrinks
//! with it.

use serde::{Deserialize, Serialize};

use super::shade::{check_common, Engine, Variant};
use super::{Algorithm, Fitness, Member, Optimizer, Point, Start};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LshadeSettings {
    /// Memory size H; default 6.
    pub memory_size: usize,
    /// Archive size as a multiple of the population; default 2.6.
    pub archive_rate: f64,
    /// Greediness p of current-to-pbest; default 0.11.
    pub p: f64,
    /// The population at the end of the budget, N_min; default 4.
    pub final_population: usize,
}

impl Default for LshadeSettings {
    fn default() -> Self {
        LshadeSettings {
            memory_size: 6,
            archive_rate: 2.6,
            p: 0.11,
            final_population: 4,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Lshade {
    settings: LshadeSettings,
    engine: Engine,
    initial_population: usize,
    budget_nof: u64,
    spent_nof: u64,
}

impl Algorithm for Lshade {
    const NAME: &'static str = "lshade";
    const ABOUT: &'static str = "SHADE with linear population size reduction, L-SHADE (Tanabe & Fukunaga 2014); settings memory_size (6), archive_rate (2.6), p (0.11), final_population (4)";
    const MINIMUM_POPULATION: usize = 4;
    type Settings = LshadeSettings;

    /// The paper's N_init = 18 D.
    fn default_population(dimension: usize) -> usize {
        (18 * dimension).max(Self::MINIMUM_POPULATION)
    }

    fn check(settings: &LshadeSettings) -> Result<(), String> {
        check_common(settings.memory_size, settings.archive_rate)?;
        if !(settings.p > 0.0 && settings.p <= 1.0) {
            return Err(format!("p = {}: a fraction of the population lies in (0, 1]", settings.p));
        }
        if settings.final_population < Self::MINIMUM_POPULATION {
            return Err(format!(
                "final_population = {}: current-to-pbest/1 needs at least {} members",
                settings.final_population,
                Self::MINIMUM_POPULATION
            ));
        }
        Ok(())
    }

    fn new(settings: LshadeSettings, start: Start) -> Self {
        let variant = Variant {
            memory_size: settings.memory_size,
            archive_rate: settings.archive_rate,
            fixed_p: Some(settings.p),
            p_max: settings.p,
            lshade: true,
        };
        let (initial_population, budget_nof) = (start.initial.len(), start.budget_nof);
        Lshade {
            settings,
            engine: Engine::new(variant, start, Self::MINIMUM_POPULATION),
            initial_population,
            budget_nof,
            spent_nof: 0,
        }
    }

    fn settings(&self) -> &LshadeSettings {
        &self.settings
    }
}

impl Lshade {
    /// N_{G+1} after `spent` of the budget.
    pub(crate) fn scheduled_population(&self, spent: u64) -> usize {
        let (start, end) = (self.initial_population as f64, self.settings.final_population.min(self.initial_population) as f64);
        let fraction = (spent as f64 / self.budget_nof.max(1) as f64).min(1.0);
        (start + (end - start) * fraction).round() as usize
    }
}

impl Optimizer for Lshade {
    fn ask(&mut self) -> Vec<Point> {
        self.engine.ask()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        self.spent_nof += fitness.len() as u64;
        self.engine.tell(fitness);
        let target = self.scheduled_population(self.spent_nof).max(Self::MINIMUM_POPULATION);
        let population = &mut self.engine.g.population;
        if population.len() > target {
            // Stable: among equals the earlier member stays.
            population.sort_by(|a, b| a.fitness.deb_cmp(&b.fitness));
            population.truncate(target);
            self.engine.trim_archive();
        }
    }

    fn population(&self) -> &[Member] {
        &self.engine.g.population
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::{optimizer_rng, Fitness, OptimizerKind, OptimizerSnapshot, Start};

    #[test]
    fn lshade_reaches_the_stated_targets() {
        assert_meets_targets(OptimizerKind::Lshade, [(4, 1e-8, 1e-8), (10, 1e-8, 1e-8)]);
    }

    /// After every generation the population is the paper's schedule:
    /// round(N_init + (N_min − N_init) NFE / MAX_NFE), from 72 to 4 here.
    #[test]
    fn the_population_follows_the_linear_schedule() {
        let bounds = cube(4, -5.0, 5.0);
        let budget = 4000u64;
        let mut rng = optimizer_rng(4);
        let initial = (0..72).map(|_| bounds.sample(&mut rng)).collect();
        let start = Start { bounds, initial, rng, budget_nof: budget };
        let mut snapshot = OptimizerKind::Lshade.build(&Default::default(), start).unwrap();
        let mut spent = 0u64;
        let mut sizes = Vec::new();
        while spent < budget {
            let optimizer = snapshot.as_optimizer();
            let points = optimizer.ask();
            if spent + points.len() as u64 > budget {
                break;
            }
            spent += points.len() as u64;
            let fitness: Vec<Fitness> = points.iter().map(|p| Fitness::feasible(rosenbrock(p))).collect();
            optimizer.tell(&fitness);
            let n = optimizer.population().len();
            let expected = (72.0 + (4.0 - 72.0) * spent as f64 / budget as f64).round() as usize;
            assert_eq!(n, expected.max(4), "after {spent} evaluations");
            sizes.push(n);
        }
        // The initial population is cut too: 72 − 68 · 72/4000 = 70.8.
        assert_eq!(sizes.first(), Some(&71));
        assert!(*sizes.last().unwrap() <= 5, "{sizes:?}");
        assert!(sizes.windows(2).all(|w| w[1] <= w[0]));
        let OptimizerSnapshot::Lshade(l) = snapshot else { unreachable!() };
        assert!(l.engine.archive.len() <= (2.6 * l.engine.g.population.len() as f64).round() as usize);
    }
}
