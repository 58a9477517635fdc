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
use serde::{Deserialize, Serialize};

use super::{Algorithm, Fitness, Generations, Member, Optimizer, Point, Start};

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

    fn new(settings: DeSettings, start: Start) -> Self {
        DifferentialEvolution {
            settings,
            g: Generations::new(start, Self::MINIMUM_POPULATION),
        }
    }

    fn settings(&self) -> &DeSettings {
        &self.settings
    }
}

/// DE/rand/1/bin's trial for target `i` of `g`'s population, with weight
/// `f` and crossover rate `cr` (jDE gives each target its own).
pub(super) fn rand_1_bin(g: &mut Generations, i: usize, f: f64, cr: f64) -> Point {
    let np = g.population.len();
    let mut pick = |taken: &[usize]| loop {
        let r = g.rng.random_range(0..np);
        if !taken.contains(&r) {
            return r;
        }
    };
    let r1 = pick(&[i]);
    let r2 = pick(&[i, r1]);
    let r3 = pick(&[i, r1, r2]);
    let dimension = g.bounds.dimension();
    let j_rand = g.rng.random_range(0..dimension);
    let target = &g.population[i].point;
    let (a, b, c) = (&g.population[r1].point, &g.population[r2].point, &g.population[r3].point);
    (0..dimension)
        .map(|j| {
            let crossover = g.rng.random::<f64>() < cr || j == j_rand;
            if !crossover {
                return target[j];
            }
            into_box(a[j] + f * (b[j] - c[j]), target[j], g.bounds.lower[j], g.bounds.upper[j])
        })
        .collect()
}

/// The bound rule of DE, JADE and SHADE: a mutant component below its lower
/// bound goes midway between the target's component and that bound
/// (likewise above), so the trial lies in the box on the target's side.
pub(super) fn into_box(mutant: f64, target: f64, lo: f64, hi: f64) -> f64 {
    if mutant < lo {
        0.5 * (target + lo)
    } else if mutant > hi {
        0.5 * (target + hi)
    } else {
        mutant
    }
}

impl Optimizer for DifferentialEvolution {
    fn ask(&mut self) -> Vec<Point> {
        if self.g.initialised() {
            let (f, cr) = (self.settings.f, self.settings.cr);
            let trials = (0..self.g.population.len())
                .map(|i| rand_1_bin(&mut self.g, i, f, cr))
                .collect();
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
