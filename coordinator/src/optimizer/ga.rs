//! A real-coded genetic algorithm after Deb: binary tournament selection
//! under Deb's feasibility rules, simulated binary crossover (SBX, Deb &
//! Agrawal 1995, the bounded form of NSGA-II), polynomial mutation, and
//! elitism: the offspring replace the parents, except that the best parent
//! takes the place of the worst child when no child is as good. (Tried and
//! dropped: (μ+λ) survival of the best NP of parents and children, which on
//! the 4-D Rosenbrock collapsed the population into the local minimum near
//! f = 3.70 for one seed in five.)

use rand::RngExt;
use serde::{Deserialize, Serialize};

use super::{best_index, Algorithm, Fitness, Generations, Member, Optimizer, Point, Start};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GaSettings {
    /// Probability that a pair of parents is crossed; default 0.8.
    pub crossover_probability: f64,
    /// Probability that one variable of an offspring is mutated; default 0.175.
    pub mutation_probability: f64,
    /// SBX distribution index η_c; default 20.
    pub crossover_eta: f64,
    /// Polynomial-mutation distribution index η_m; default 100 (steps of
    /// about 1 % of the bound width: on the 4-D Rosenbrock it finished 10×
    /// closer to the minimum than η_m = 20 over five seeds).
    pub mutation_eta: f64,
}

impl Default for GaSettings {
    fn default() -> Self {
        GaSettings {
            crossover_probability: 0.8,
            mutation_probability: 0.175,
            crossover_eta: 20.0,
            mutation_eta: 100.0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct GeneticAlgorithm {
    settings: GaSettings,
    g: Generations,
}

impl Algorithm for GeneticAlgorithm {
    const NAME: &'static str = "ga";
    const ABOUT: &'static str = "real-coded genetic algorithm after Deb (2000): tournament, SBX, polynomial mutation, elitism; settings crossover_probability (0.8), mutation_probability (0.175), crossover_eta (20), mutation_eta (100)";
    // Two parents per crossover.
    const MINIMUM_POPULATION: usize = 2;
    type Settings = GaSettings;

    fn check(settings: &GaSettings) -> Result<(), String> {
        for (key, p) in [
            ("crossover_probability", settings.crossover_probability),
            ("mutation_probability", settings.mutation_probability),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(format!("{key} = {p}: a probability lies in [0, 1]"));
            }
        }
        for (key, eta) in [("crossover_eta", settings.crossover_eta), ("mutation_eta", settings.mutation_eta)] {
            if !(eta.is_finite() && eta >= 0.0) {
                return Err(format!("{key} = {eta}: a distribution index is a finite number >= 0"));
            }
        }
        Ok(())
    }

    fn new(settings: GaSettings, start: Start) -> Self {
        GeneticAlgorithm {
            settings,
            g: Generations::new(start, Self::MINIMUM_POPULATION),
        }
    }

    fn settings(&self) -> &GaSettings {
        &self.settings
    }
}

impl GeneticAlgorithm {

    /// Binary tournament: the better of two members drawn at random.
    fn tournament(&mut self) -> usize {
        let np = self.g.population.len();
        let a = self.g.rng.random_range(0..np);
        let b = self.g.rng.random_range(0..np);
        if self.g.population[b].fitness.deb_cmp(&self.g.population[a].fitness).is_lt() {
            b
        } else {
            a
        }
    }

    /// Bounded SBX on each variable with probability ½:
    /// with `β = 1 + 2(y1 − lo)/(y2 − y1)` (resp. `(hi − y2)`), `α = 2 − β^−(η+1)`,
    /// `β_q = (uα)^{1/(η+1)}` if `u ≤ 1/α` else `(1/(2 − uα))^{1/(η+1)}`;
    /// children `½[(y1 + y2) ∓ β_q (y2 − y1)]`, swapped with probability ½.
    fn sbx(&mut self, p1: &[f64], p2: &[f64]) -> (Point, Point) {
        let eta = self.settings.crossover_eta;
        let mut c1 = p1.to_vec();
        let mut c2 = p2.to_vec();
        for j in 0..p1.len() {
            if self.g.rng.random::<f64>() > 0.5 || (p1[j] - p2[j]).abs() <= 1e-14 {
                continue;
            }
            let (lo, hi) = (self.g.bounds.lower[j], self.g.bounds.upper[j]);
            let (y1, y2) = (p1[j].min(p2[j]), p1[j].max(p2[j]));
            let u: f64 = self.g.rng.random();
            let spread = |beta: f64| {
                let alpha = 2.0 - beta.powf(-(eta + 1.0));
                if u <= 1.0 / alpha {
                    (u * alpha).powf(1.0 / (eta + 1.0))
                } else {
                    (1.0 / (2.0 - u * alpha)).powf(1.0 / (eta + 1.0))
                }
            };
            let beta_low = spread(1.0 + 2.0 * (y1 - lo) / (y2 - y1));
            let beta_high = spread(1.0 + 2.0 * (hi - y2) / (y2 - y1));
            let low = (0.5 * ((y1 + y2) - beta_low * (y2 - y1))).clamp(lo, hi);
            let high = (0.5 * ((y1 + y2) + beta_high * (y2 - y1))).clamp(lo, hi);
            if self.g.rng.random::<f64>() < 0.5 {
                (c1[j], c2[j]) = (high, low);
            } else {
                (c1[j], c2[j]) = (low, high);
            }
        }
        (c1, c2)
    }

    /// Bounded polynomial mutation of each variable with the mutation
    /// probability: with `δ1 = (y − lo)/(hi − lo)`, `δ2 = (hi − y)/(hi − lo)`,
    /// `δ_q = [2u + (1 − 2u)(1 − δ1)^{η+1}]^{1/(η+1)} − 1` for `u < ½`, else
    /// `1 − [2(1 − u) + 2(u − ½)(1 − δ2)^{η+1}]^{1/(η+1)}`; `y += δ_q (hi − lo)`.
    fn mutate(&mut self, point: &mut [f64]) {
        let eta = self.settings.mutation_eta;
        let power = 1.0 / (eta + 1.0);
        for (j, y) in point.iter_mut().enumerate() {
            if self.g.rng.random::<f64>() >= self.settings.mutation_probability {
                continue;
            }
            let (lo, hi) = (self.g.bounds.lower[j], self.g.bounds.upper[j]);
            if hi <= lo {
                continue;
            }
            let (d1, d2) = ((*y - lo) / (hi - lo), (hi - *y) / (hi - lo));
            let u: f64 = self.g.rng.random();
            let delta = if u < 0.5 {
                (2.0 * u + (1.0 - 2.0 * u) * (1.0 - d1).powf(eta + 1.0)).powf(power) - 1.0
            } else {
                1.0 - (2.0 * (1.0 - u) + 2.0 * (u - 0.5) * (1.0 - d2).powf(eta + 1.0)).powf(power)
            };
            *y = (*y + delta * (hi - lo)).clamp(lo, hi);
        }
    }

    fn offspring(&mut self) -> Vec<Point> {
        let np = self.g.population.len();
        let mut children = Vec::with_capacity(np + 1);
        while children.len() < np {
            let (first, second) = (self.tournament(), self.tournament());
            let a = self.g.population[first].point.clone();
            let b = self.g.population[second].point.clone();
            let (mut c1, mut c2) = if self.g.rng.random::<f64>() < self.settings.crossover_probability {
                self.sbx(&a, &b)
            } else {
                (a, b)
            };
            self.mutate(&mut c1);
            self.mutate(&mut c2);
            children.push(c1);
            children.push(c2);
        }
        children.truncate(np);
        children
    }
}

impl Optimizer for GeneticAlgorithm {
    fn ask(&mut self) -> Vec<Point> {
        if self.g.initialised() {
            let children = self.offspring();
            self.g.set_trials(children);
        }
        self.g.asked()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        let Some(mut next) = self.g.tell(fitness) else {
            return;
        };
        // Elitism: when no child is as good as the best parent, that parent
        // takes the place of the worst child.
        let population = &self.g.population;
        if let (Some(elite), Some(best_child)) = (best_index(population), best_index(&next)) {
            if population[elite].fitness.deb_cmp(&next[best_child].fitness).is_lt() {
                let worst = (0..next.len())
                    .reduce(|w, i| {
                        if next[i].fitness.deb_cmp(&next[w].fitness).is_ge() {
                            i
                        } else {
                            w
                        }
                    })
                    .unwrap_or(0);
                next[worst] = population[elite].clone();
            }
        }
        self.g.population = next;
    }

    fn population(&self) -> &[Member] {
        &self.g.population
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::{best_index, optimizer_rng, Fitness, OptimizerKind, Start};

    #[test]
    fn ga_reaches_the_minimum_of_the_sphere() {
        // NP 40, 300 generations (12 040 evaluations) in [-5, 5]⁴.
        assert_reaches(OptimizerKind::Ga, "sphere", sphere, (4, -5.0, 5.0), 40, 300, 1, 1e-4);
    }

    #[test]
    fn ga_reaches_the_minimum_of_the_4d_rosenbrock() {
        // NP 40, 3000 generations (120 040 evaluations) in [-2, 2]⁴: a GA is
        // a slower finisher than DE in this curved valley (seeds 1–5 ended
        // between 0.002 and 0.012), so the stated tolerance is looser.
        let point = assert_reaches(OptimizerKind::Ga, "rosenbrock", rosenbrock, (4, -2.0, 2.0), 40, 3000, 2, 0.05);
        assert!(point.iter().all(|x| (x - 1.0).abs() < 0.25), "{point:?}");
    }

    #[test]
    fn elitism_never_lets_the_best_get_worse() {
        let bounds = cube(4, -5.0, 5.0);
        let mut rng = optimizer_rng(5);
        let initial = (0..20).map(|_| bounds.sample(&mut rng)).collect();
        let start = Start { bounds: bounds.clone(), initial, rng, budget_nof: 20 * 101 };
        let mut snapshot = OptimizerKind::Ga.build(&Default::default(), start).unwrap();
        let ga = snapshot.as_optimizer();
        let mut previous = f64::INFINITY;
        for _ in 0..100 {
            let points = ga.ask();
            assert!(points.iter().all(|p| bounds.contains(p)));
            let fitness: Vec<Fitness> = points.iter().map(|p| Fitness::feasible(rosenbrock(p))).collect();
            ga.tell(&fitness);
            let best = ga.population()[best_index(ga.population()).unwrap()].fitness.cost;
            assert!(best <= previous, "{best} > {previous}");
            previous = best;
        }
    }
}
