//! The optimizers, behind one ask/tell interface. The run loop asks for the
//! points to cost, costs them (or rejects them as infeasible) and tells the
//! optimizer what came back; it never learns which algorithm runs. Adding an
//! optimizer is one file here and one line in [`OptimizerKind::build`].

mod de;
mod ga;

pub use de::{DeSettings, DifferentialEvolution};
pub use ga::{GaSettings, GeneticAlgorithm};

use std::cmp::Ordering;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// A point of the search box (for robopt: l1, l2, m1, m2).
pub type Point = Vec<f64>;

/// What costing one point gave.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fitness {
    /// Mean positional error, m; meaningful only when `violation` is 0.
    pub cost: f64,
    /// Total constraint violation; 0 for a feasible point.
    pub violation: f64,
}

impl Fitness {
    pub fn feasible(cost: f64) -> Fitness {
        Fitness { cost, violation: 0.0 }
    }

    /// An infeasible point: it has no cost, only a violation.
    pub fn infeasible(violation: f64) -> Fitness {
        Fitness {
            cost: f64::INFINITY,
            violation,
        }
    }

    pub fn is_feasible(&self) -> bool {
        self.violation == 0.0
    }

    /// Deb's feasibility rules: a feasible point beats an infeasible one; two
    /// feasible points compare by cost; two infeasible ones by violation.
    /// `Less` means `self` is better.
    pub fn deb_cmp(&self, other: &Fitness) -> Ordering {
        match (self.is_feasible(), other.is_feasible()) {
            (true, true) => self.cost.total_cmp(&other.cost),
            (true, false) => Ordering::Less,
            (false, true) => Ordering::Greater,
            (false, false) => self.violation.total_cmp(&other.violation),
        }
    }

    /// `self` is at least as good as `other` under Deb's rules.
    pub fn not_worse_than(&self, other: &Fitness) -> bool {
        self.deb_cmp(other) != Ordering::Greater
    }
}

/// The box every asked point lies in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SearchBox {
    pub lower: Vec<f64>,
    pub upper: Vec<f64>,
}

impl SearchBox {
    pub fn dimension(&self) -> usize {
        self.lower.len()
    }

    pub fn contains(&self, point: &[f64]) -> bool {
        point
            .iter()
            .zip(self.lower.iter().zip(&self.upper))
            .all(|(x, (lo, hi))| lo <= x && x <= hi)
    }

    /// A point drawn uniformly from the box.
    pub fn sample(&self, rng: &mut ChaCha8Rng) -> Point {
        use rand::RngExt;
        self.lower
            .iter()
            .zip(&self.upper)
            .map(|(&lo, &hi)| if lo == hi { lo } else { rng.random_range(lo..=hi) })
            .collect()
    }
}

/// One member of a population and its fitness.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Member {
    pub point: Point,
    pub fitness: Fitness,
}

/// The ask/tell interface. A generation is one `ask` and one `tell`; the
/// first `ask` returns the initial population.
pub trait Optimizer {
    /// The points to cost this generation.
    fn ask(&mut self) -> Vec<Point>;
    /// Their fitness, in the order `ask` returned them.
    fn tell(&mut self, fitness: &[Fitness]);
    /// The current population (after the last `tell`).
    fn population(&self) -> &[Member];
}

/// The optimizers a user can pick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum OptimizerKind {
    /// Differential evolution, DE/rand/1/bin (Storn & Price).
    De,
    /// Real-coded genetic algorithm after Deb (tournament, SBX, polynomial mutation, elitism).
    Ga,
}

impl OptimizerKind {
    pub fn name(self) -> &'static str {
        match self {
            OptimizerKind::De => "de",
            OptimizerKind::Ga => "ga",
        }
    }

    /// The smallest population the method works with.
    pub fn minimum_population(self) -> usize {
        match self {
            // r1, r2, r3 and the target must be four different members.
            OptimizerKind::De => 4,
            // Two parents per crossover.
            OptimizerKind::Ga => 2,
        }
    }

    pub fn build(self, bounds: SearchBox, initial: Vec<Point>, rng: ChaCha8Rng) -> OptimizerSnapshot {
        match self {
            OptimizerKind::De => {
                OptimizerSnapshot::De(DifferentialEvolution::new(DeSettings::default(), bounds, initial, rng))
            }
            OptimizerKind::Ga => {
                OptimizerSnapshot::Ga(GeneticAlgorithm::new(GaSettings::default(), bounds, initial, rng))
            }
        }
    }
}

impl std::fmt::Display for OptimizerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// An optimizer with its whole state (population, random generator), so a
/// run can be checkpointed between generations and continued bit for bit.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum OptimizerSnapshot {
    De(DifferentialEvolution),
    Ga(GeneticAlgorithm),
}

impl OptimizerSnapshot {
    pub fn as_optimizer(&mut self) -> &mut dyn Optimizer {
        match self {
            OptimizerSnapshot::De(de) => de,
            OptimizerSnapshot::Ga(ga) => ga,
        }
    }
}

/// The optimizer's own random stream: ChaCha8 keyed by the run seed like the
/// disturbance streams, on a stream number (2⁶⁴−1) no disturbance stream
/// uses, so the search and the disturbance never share random numbers.
pub fn optimizer_rng(seed: u64) -> ChaCha8Rng {
    let mut key = [0u8; 32];
    key[..8].copy_from_slice(&seed.to_le_bytes());
    let mut rng = ChaCha8Rng::from_seed(key);
    rng.set_stream(u64::MAX);
    rng
}

/// The index of the best member under Deb's rules (the first among equals).
pub fn best_index(population: &[Member]) -> Option<usize> {
    (0..population.len()).reduce(|best, i| {
        if population[i].fitness.deb_cmp(&population[best].fitness) == Ordering::Less {
            i
        } else {
            best
        }
    })
}

#[cfg(test)]
pub(crate) mod test_problems {
    //! Known minima for testing the optimizers without physics.
    use super::*;

    pub fn sphere(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum()
    }

    pub fn rosenbrock(x: &[f64]) -> f64 {
        x.windows(2)
            .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
            .sum()
    }

    /// Runs `generations` generations and returns the best fitness and point.
    pub fn minimise(
        kind: OptimizerKind,
        bounds: SearchBox,
        np: usize,
        generations: usize,
        seed: u64,
        objective: impl Fn(&[f64]) -> Fitness,
    ) -> (Fitness, Point) {
        let mut rng = optimizer_rng(seed);
        let initial = (0..np).map(|_| bounds.sample(&mut rng)).collect();
        let mut snapshot = kind.build(bounds.clone(), initial, rng);
        let optimizer = snapshot.as_optimizer();
        for _ in 0..=generations {
            let points = optimizer.ask();
            assert!(points.iter().all(|p| bounds.contains(p)), "an asked point left the box");
            let fitness: Vec<Fitness> = points.iter().map(|p| objective(p)).collect();
            optimizer.tell(&fitness);
        }
        let population = optimizer.population();
        let best = &population[best_index(population).unwrap()];
        (best.fitness, best.point.clone())
    }

    pub fn cube(d: usize, lo: f64, hi: f64) -> SearchBox {
        SearchBox {
            lower: vec![lo; d],
            upper: vec![hi; d],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn feasibility_rules_order_designs_as_stated() {
        let good = Fitness::feasible(1.0);
        let better = Fitness::feasible(0.5);
        let slightly_off = Fitness::infeasible(0.1);
        let far_off = Fitness::infeasible(2.0);
        assert_eq!(better.deb_cmp(&good), Ordering::Less);
        // Feasible beats infeasible, however large its cost.
        assert_eq!(Fitness::feasible(1e9).deb_cmp(&slightly_off), Ordering::Less);
        assert_eq!(slightly_off.deb_cmp(&good), Ordering::Greater);
        // Two infeasible: smaller total violation wins.
        assert_eq!(slightly_off.deb_cmp(&far_off), Ordering::Less);
        assert!(good.not_worse_than(&Fitness::feasible(1.0)));
        let mut members: Vec<Member> = [far_off, good, slightly_off, better]
            .into_iter()
            .map(|fitness| Member { point: vec![], fitness })
            .collect();
        assert_eq!(best_index(&members), Some(3));
        members.sort_by(|a, b| a.fitness.deb_cmp(&b.fitness));
        let order: Vec<Fitness> = members.into_iter().map(|m| m.fitness).collect();
        assert_eq!(order, vec![better, good, slightly_off, far_off]);
    }

    #[test]
    fn the_optimizer_stream_is_reproducible_and_seed_dependent() {
        use rand::RngExt;
        let draw = |seed| -> Vec<u64> {
            let mut rng = optimizer_rng(seed);
            (0..4).map(|_| rng.random()).collect()
        };
        assert_eq!(draw(1), draw(1));
        assert_ne!(draw(1), draw(2));
    }
}
