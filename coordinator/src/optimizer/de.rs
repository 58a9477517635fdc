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

use super::{Algorithm, Fitness, Member, Optimizer, Point, SearchBox};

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
    bounds: SearchBox,
    rng: ChaCha8Rng,
    population: Vec<Member>,
    /// The points of the last `ask`: the initial population until it has
    /// been told, then the trials.
    pending: Vec<Point>,
    initialised: bool,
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
        assert!(initial.len() >= 4, "DE/rand/1 needs a population of at least 4");
        DifferentialEvolution {
            settings,
            bounds,
            rng,
            population: Vec::new(),
            pending: initial,
            initialised: false,
        }
    }

    fn settings(&self) -> &DeSettings {
        &self.settings
    }
}

impl DifferentialEvolution {

    fn trial(&mut self, i: usize) -> Point {
        let np = self.population.len();
        let mut pick = |taken: &[usize]| loop {
            let r = self.rng.random_range(0..np);
            if !taken.contains(&r) {
                return r;
            }
        };
        let r1 = pick(&[i]);
        let r2 = pick(&[i, r1]);
        let r3 = pick(&[i, r1, r2]);
        let dimension = self.bounds.dimension();
        let j_rand = self.rng.random_range(0..dimension);
        let target = &self.population[i].point;
        let (a, b, c) = (
            &self.population[r1].point,
            &self.population[r2].point,
            &self.population[r3].point,
        );
        (0..dimension)
            .map(|j| {
                let crossover = self.rng.random::<f64>() < self.settings.cr || j == j_rand;
                if !crossover {
                    return target[j];
                }
                let mutant = a[j] + self.settings.f * (b[j] - c[j]);
                let (lo, hi) = (self.bounds.lower[j], self.bounds.upper[j]);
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
        if self.initialised {
            self.pending = (0..self.population.len()).map(|i| self.trial(i)).collect();
        }
        self.pending.clone()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        assert_eq!(fitness.len(), self.pending.len(), "one fitness per asked point");
        let told = std::mem::take(&mut self.pending)
            .into_iter()
            .zip(fitness.iter().copied());
        if !self.initialised {
            self.population = told.map(|(point, fitness)| Member { point, fitness }).collect();
            self.initialised = true;
            return;
        }
        for (member, (point, fitness)) in self.population.iter_mut().zip(told) {
            if fitness.not_worse_than(&member.fitness) {
                *member = Member { point, fitness };
            }
        }
    }

    fn population(&self) -> &[Member] {
        &self.population
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::{Fitness, OptimizerKind};

    #[test]
    fn de_reaches_the_minimum_of_the_sphere() {
        // NP 40, 200 generations (8 040 evaluations) in [-5, 5]⁴.
        let (best, point) = minimise(OptimizerKind::De, cube(4, -5.0, 5.0), 40, 200, 1, |x| {
            Fitness::feasible(sphere(x))
        });
        assert!(best.cost < 1e-8, "sphere: {} at {point:?}", best.cost);
    }

    #[test]
    fn de_reaches_the_minimum_of_the_4d_rosenbrock() {
        // NP 40, 1500 generations (60 040 evaluations) in [-2, 2]⁴; minimum 0 at (1, 1, 1, 1).
        let (best, point) = minimise(OptimizerKind::De, cube(4, -2.0, 2.0), 40, 1500, 2, |x| {
            Fitness::feasible(rosenbrock(x))
        });
        assert!(best.cost < 1e-6, "rosenbrock: {} at {point:?}", best.cost);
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
