//! Differential evolution, DE/rand/1/bin (Storn & Price 1997).
//!
//! For each target x_i: pick r1, r2, r3 distinct and ≠ i uniformly; mutant
//! `v = x_r1 + F (x_r2 − x_r3)`; binomial crossover takes `v_j` where
//! `U(0,1) < CR` or `j = j_rand`, else `x_i,j`; greedy one-to-one
//! selection keeps the trial when it is not worse than its target (Deb's
//! rules). Bound rule: a mutant component below its lower bound is put
//! midway between the target's component and that bound (likewise above),
//! so every trial lies in the box and keeps the target's side of it.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Algorithm, Fitness, Generations, Member, Optimizer, Point, SearchBox};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeSettings {
    /// Differential weight F; default 0.8.
    pub f: f64,
    /// Crossover rate CR; default 0.5.
    pub cr: f64,
}

impl Default for DeSettings {
    fn default() -> Self {
        DeSettings { f: 0.8, cr: 0.5 }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct DifferentialEvolution {
    settings: DeSettings,
    g: Generations,
}

impl Algorithm for DifferentialEvolution {
    const NAME: &'static str = "de";
    const ABOUT: &'static str = "differential evolution, DE/rand/1/bin (Storn & Price 1997); settings f (0.8), cr (0.5)";
    // r1, r2, r3 and the target must be four different members.
    const MINIMUM_POPULATION: usize = 4;
    type Settings = DeSettings;

    fn check(settings: &DeSettings) -> Result<(), String> {
        if !(settings.f.is_finite() && settings.f > 0.0 && settings.f <= 2.0) {
            return Err(format!("f = {}: the differential weight must lie in (0, 2]", settings.f));
        }
        if !(0.0..=1.0).contains(&settings.cr) {
            return Err(format!("cr = {}: a crossover rate lies in [0, 1]", settings.cr));
        }
        Ok(())
    }

    /// `initial` needs at least 4 points, all inside `bounds`.
    fn new(settings: DeSettings, bounds: SearchBox, initial: Vec<Point>, rng: ChaCha8Rng) -> Self {
        DifferentialEvolution {
            settings,
            g: Generations::new(bounds, initial, rng, Self::MINIMUM_POPULATION),
        }
    }

    fn settings(&self) -> &DeSettings {
        &self.settings
    }
}

impl DifferentialEvolution {

    fn trial(&mut self, i: usize) -> Point {
        let np = self.g.population.len();
        let mut pick = |taken: &[usize]| loop {
            let r = self.g.rng.random_range(0..np);
            if !taken.contains(&r) {
                return r;
            }
        };
        let r1 = pick(&[i]);
        let r2 = pick(&[i, r1]);
        let r3 = pick(&[i, r1, r2]);
        let dimension = self.g.bounds.dimension();
        let j_rand = self.g.rng.random_range(0..dimension);
        let target = &self.g.population[i].point;
        let (a, b, c) = (
            &self.g.population[r1].point,
            &self.g.population[r2].point,
            &self.g.population[r3].point,
        );
        (0..dimension)
            .map(|j| {
                let crossover = self.g.rng.random::<f64>() < self.settings.cr || j == j_rand;
                if !crossover {
                    return target[j];
                }
                let mutant = a[j] + self.settings.f * (b[j] - c[j]);
                let (lo, hi) = (self.g.bounds.lower[j], self.g.bounds.upper[j]);
                if mutant < lo {
                    0.5 * (target[j] + lo)
                } else if mutant > hi {
                    0.5 * (target[j] + hi)
                } else {
                    mutant
                }
            })
            .collect()
    }
}

impl Optimizer for DifferentialEvolution {
    fn ask(&mut self) -> Vec<Point> {
        if self.g.initialised() {
            let trials = (0..self.g.population.len()).map(|i| self.trial(i)).collect();
            self.g.set_trials(trials);
        }
        self.g.asked()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        let Some(told) = self.g.tell(fitness) else {
            return;
        };
        for (member, trial) in self.g.population.iter_mut().zip(told) {
            if trial.fitness.not_worse_than(&member.fitness) {
                *member = trial;
            }
        }
    }

    fn population(&self) -> &[Member] {
        &self.g.population
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::{Fitness, OptimizerKind};

    #[test]
    fn de_reaches_the_minimum_of_the_sphere() {
        // NP 40, 200 generations (8 040 evaluations) in [-5, 5]⁴.
        assert_reaches(OptimizerKind::De, "sphere", sphere, (4, -5.0, 5.0), 40, 200, 1, 1e-8);
    }

    #[test]
    fn de_reaches_the_minimum_of_the_4d_rosenbrock() {
        // NP 40, 1500 generations (60 040 evaluations) in [-2, 2]⁴; minimum 0 at (1, 1, 1, 1).
        let point = assert_reaches(OptimizerKind::De, "rosenbrock", rosenbrock, (4, -2.0, 2.0), 40, 1500, 2, 1e-6);
        assert!(point.iter().all(|x| (x - 1.0).abs() < 1e-2), "{point:?}");
    }

    #[test]
    fn de_finds_a_constrained_minimum_on_the_constraint() {
        // Minimise the sphere subject to x0 >= 1: the optimum is (1, 0, 0, 0).
        let objective = |x: &[f64]| {
            if x[0] >= 1.0 {
                Fitness::feasible(sphere(x))
            } else {
                Fitness::infeasible(1.0 - x[0])
            }
        };
        let (best, point) = minimise(OptimizerKind::De, cube(4, -5.0, 5.0), 40, 300, 3, objective);
        assert!(
            best.is_feasible() && (best.cost - 1.0).abs() < 1e-6,
            "{best:?} at {point:?}"
        );
    }

    #[test]
    fn the_bound_rule_keeps_trials_in_a_tight_box() {
        // Large F throws mutants far outside; `minimise` asserts every asked
        // point is inside the box.
        // The minimum of −x0 sits on the upper bound, which the midpoint rule
        // approaches but never crosses.
        let bounds = cube(3, 0.0, 1e-3);
        let (best, point) = minimise(OptimizerKind::De, bounds, 10, 50, 4, |x| Fitness::feasible(-x[0]));
        assert!(best.cost < -0.999e-3, "{} at {point:?}", best.cost);
    }
}
