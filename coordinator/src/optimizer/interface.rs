//! What the run loop and every optimizer share: points, fitness under Deb's
//! rules, the search box, the population, the ask/tell interface and the
//! facts each algorithm states about itself.

use std::cmp::Ordering;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::de::DeserializeOwned;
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

/// A standard normal value from two uniforms of `rng` (Box–Muller, first
/// value): the optimizers' normal draws are this file's, so they stay the
/// same whatever the version of the distribution crates.
pub fn standard_normal(rng: &mut ChaCha8Rng) -> f64 {
    use rand::RngExt;
    let u1: f64 = 1.0 - rng.random::<f64>(); // (0, 1]
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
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

/// What a run hands an optimizer to start from: the box, the initial
/// population (drawn and checked feasible by the run loop, at least the
/// optimizer's minimum, all inside the box), the optimizer's random stream,
/// and the run's budget in NOF (every candidate asked for, the initial
/// population included), which schedules such as L-SHADE's need.
#[derive(Debug, Clone)]
pub struct Start {
    pub bounds: SearchBox,
    pub initial: Vec<Point>,
    pub rng: ChaCha8Rng,
    pub budget_nof: u64,
}

/// The bookkeeping every generational optimizer shares: the box, its random
/// stream, the population, and the points of the last `ask` — the initial
/// population until it has been told, then each generation's trials.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Generations {
    pub bounds: SearchBox,
    pub rng: ChaCha8Rng,
    /// After the first `tell`: the members and their fitness.
    pub population: Vec<Member>,
    pending: Vec<Point>,
    initialised: bool,
}

impl Generations {
    /// `start.initial` needs at least `minimum` points (the run loop checks
    /// the population against the optimizer's minimum).
    pub fn new(start: Start, minimum: usize) -> Generations {
        assert!(
            start.initial.len() >= minimum,
            "a population of at least {minimum} is needed"
        );
        Generations {
            bounds: start.bounds,
            rng: start.rng,
            population: Vec::new(),
            pending: start.initial,
            initialised: false,
        }
    }

    /// Whether the initial population has been told, so trials are due.
    pub fn initialised(&self) -> bool {
        self.initialised
    }

    /// This generation's trials are `trials`.
    pub fn set_trials(&mut self, trials: Vec<Point>) {
        self.pending = trials;
    }

    /// The points to cost now.
    pub fn asked(&self) -> Vec<Point> {
        self.pending.clone()
    }

    /// The asked points with their `fitness`; `None` the first time, when
    /// they become the population.
    pub fn tell(&mut self, fitness: &[Fitness]) -> Option<Vec<Member>> {
        assert_eq!(fitness.len(), self.pending.len(), "one fitness per asked point");
        let told: Vec<Member> = std::mem::take(&mut self.pending)
            .into_iter()
            .zip(fitness.iter().copied())
            .map(|(point, fitness)| Member { point, fitness })
            .collect();
        if self.initialised {
            Some(told)
        } else {
            self.population = told;
            self.initialised = true;
            None
        }
    }
}

/// An optimizer's facts, beside ask/tell: its name, what it is (with its
/// reference), the smallest population it works with, and its settings.
/// The registry in `mod.rs` builds every command-line and checkpoint
/// detail from these, so adding an optimizer is its file and one line.
pub trait Algorithm: Optimizer + Clone + std::fmt::Debug + Serialize + DeserializeOwned + Sized {
    /// On the command line and in results, e.g. "de".
    const NAME: &'static str;
    /// One line for `--help`, with the reference.
    const ABOUT: &'static str;
    /// The smallest population the method works with.
    const MINIMUM_POPULATION: usize;
    /// The initial population when the user names none, for a box of
    /// `dimension` variables: 40 (the study's NP) unless the method's
    /// authors give their own.
    fn default_population(_dimension: usize) -> usize {
        40
    }
    /// Its settings: every field has a default, unknown keys are refused.
    type Settings: Clone + std::fmt::Debug + Default + Serialize + DeserializeOwned;
    /// Why `settings` cannot work, naming the key and the value.
    fn check(settings: &Self::Settings) -> Result<(), String>;
    /// A fresh run from `start` (an initial population of at least
    /// [`Self::MINIMUM_POPULATION`] points).
    fn new(settings: Self::Settings, start: Start) -> Self;
    fn settings(&self) -> &Self::Settings;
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
