//! SHADE: success-history based parameter adaptation for DE (Tanabe &
//! Fukunaga 2013, "Success-history based parameter adaptation for
//! differential evolution", IEEE CEC 2013).
//!
//! Per generation, member i draws r uniformly in 1..H and
//! `CR_i = N(M_CR[r], 0.1)` clipped to [0, 1], `F_i = Cauchy(M_F[r], 0.1)`
//! (redrawn while ≤ 0, cut to 1 above 1), and `p_i = U[2/N, 0.2]`; its trial
//! is current-to-pbest/1/bin: `v = x_i + F_i (x_pbest − x_i) + F_i (x_r1 −
//! x̃_r2)` with x_pbest one of the best ⌈p_i N⌉ members, x_r1 a member and x̃_r2
//! a member or an archived parent (all distinct from i and each other), the
//! bound rule of JADE (midway to the violated bound from x_i), binomial
//! crossover. A trial not worse than its target replaces it; a strictly
//! better one also sends the target to the archive (size N, a random entry
//! dropped when full) and records (CR_i, F_i, Δf). After each generation
//! with successes, memory slot k (cycling) takes the Δf-weighted arithmetic
//! mean of the CRs and the weighted Lehmer mean of the Fs.
//!
//! Under Deb's rules, "better" is Deb's order and Δf is the drop in cost
//! when both are feasible, else the drop in violation (a feasible trial's
//! violation is 0).
//!
//! L-SHADE (`lshade.rs`) is this engine with its own variant and a
//! shrinking population.

use std::cmp::Ordering;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::de::into_box;
use super::{standard_normal, Algorithm, Fitness, Generations, Member, Optimizer, Point, Start};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ShadeSettings {
    /// Memory size H; default 100 (the paper's H = N).
    pub memory_size: usize,
    /// Archive size as a multiple of the population; default 1.
    pub archive_rate: f64,
    /// Largest greediness p; each p_i is drawn from [2/N, p_max]; default 0.2.
    pub p_max: f64,
}

impl Default for ShadeSettings {
    fn default() -> Self {
        ShadeSettings {
            memory_size: 100,
            archive_rate: 1.0,
            p_max: 0.2,
        }
    }
}

/// Where SHADE and L-SHADE differ in the engine.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(super) struct Variant {
    pub memory_size: usize,
    pub archive_rate: f64,
    /// `Some(p)`: every p_i is p (L-SHADE); `None`: U[2/N, p_max].
    pub fixed_p: Option<f64>,
    pub p_max: f64,
    /// L-SHADE: M_CR may take the terminal value ⊥ (CR = 0 from then on)
    /// and is updated by the weighted Lehmer mean, like M_F.
    pub lshade: bool,
}

/// The memory's terminal CR value (⊥): once a slot's successful CRs were
/// all 0, it stays so and gives CR = 0.
const TERMINAL: f64 = -1.0;

/// The SHADE engine: population, archive, memories, and what each asked
/// trial was made with.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(super) struct Engine {
    pub variant: Variant,
    pub g: Generations,
    pub archive: Vec<Point>,
    pub memory_cr: Vec<f64>,
    pub memory_f: Vec<f64>,
    next_slot: usize,
    /// (CR_i, F_i) of each asked trial.
    trial_parameters: Vec<(f64, f64)>,
}

/// A Cauchy value of location `x0` and scale `gamma`.
fn cauchy(rng: &mut ChaCha8Rng, x0: f64, gamma: f64) -> f64 {
    x0 + gamma * (std::f64::consts::PI * (rng.random::<f64>() - 0.5)).tan()
}

impl Engine {
    pub fn new(variant: Variant, start: Start, minimum: usize) -> Engine {
        Engine {
            variant,
            g: Generations::new(start, minimum),
            archive: Vec::new(),
            memory_cr: vec![0.5; variant.memory_size],
            memory_f: vec![0.5; variant.memory_size],
            next_slot: 0,
            trial_parameters: Vec::new(),
        }
    }

    fn draw_parameters(&mut self) -> (f64, f64) {
        let r = self.g.rng.random_range(0..self.memory_cr.len());
        let m_cr = self.memory_cr[r];
        let cr = if m_cr == TERMINAL {
            0.0
        } else {
            (m_cr + 0.1 * standard_normal(&mut self.g.rng)).clamp(0.0, 1.0)
        };
        let f = loop {
            let f = cauchy(&mut self.g.rng, self.memory_f[r], 0.1);
            if f > 0.0 {
                break f.min(1.0);
            }
        };
        (cr, f)
    }

    /// The initial population until it is told, then each generation's trials.
    pub fn ask(&mut self) -> Vec<Point> {
        if self.g.initialised() {
            let trials = self.trials();
            self.g.set_trials(trials);
        }
        self.g.asked()
    }

    /// This generation's trials.
    fn trials(&mut self) -> Vec<Point> {
        let np = self.g.population.len();
        let mut order: Vec<usize> = (0..np).collect();
        let population = &self.g.population;
        order.sort_by(|&a, &b| population[a].fitness.deb_cmp(&population[b].fitness).then(a.cmp(&b)));
        let dimension = self.g.bounds.dimension();
        self.trial_parameters.clear();
        let mut trials = Vec::with_capacity(np);
        for i in 0..np {
            let (cr, f) = self.draw_parameters();
            self.trial_parameters.push((cr, f));
            let p = match self.variant.fixed_p {
                Some(p) => p,
                None => {
                    let p_min = 2.0 / np as f64;
                    p_min + self.g.rng.random::<f64>() * (self.variant.p_max - p_min).max(0.0)
                }
            };
            let top = ((p * np as f64).round() as usize).clamp(1, np);
            let pbest = order[self.g.rng.random_range(0..top)];
            let r1 = loop {
                let r = self.g.rng.random_range(0..np);
                if r != i {
                    break r;
                }
            };
            let pool = np + self.archive.len();
            let r2 = loop {
                let r = self.g.rng.random_range(0..pool);
                if r != i && r != r1 {
                    break r;
                }
            };
            let j_rand = self.g.rng.random_range(0..dimension);
            let x = &self.g.population[i].point;
            let best = &self.g.population[pbest].point;
            let a = &self.g.population[r1].point;
            let b = if r2 < np {
                &self.g.population[r2].point
            } else {
                &self.archive[r2 - np]
            };
            let trial = (0..dimension)
                .map(|j| {
                    if self.g.rng.random::<f64>() < cr || j == j_rand {
                        let mutant = x[j] + f * (best[j] - x[j]) + f * (a[j] - b[j]);
                        into_box(mutant, x[j], self.g.bounds.lower[j], self.g.bounds.upper[j])
                    } else {
                        x[j]
                    }
                })
                .collect();
            trials.push(trial);
        }
        trials
    }

    /// Selection, archive and memory update; `false` the first time (the
    /// initial population told).
    pub fn tell(&mut self, fitness: &[Fitness]) -> bool {
        let Some(told) = self.g.tell(fitness) else {
            return false;
        };
        let mut successes: Vec<(f64, f64, f64)> = Vec::new();
        for (i, trial) in told.into_iter().enumerate() {
            let target = &self.g.population[i];
            match trial.fitness.deb_cmp(&target.fitness) {
                Ordering::Less => {
                    let drop = if trial.fitness.is_feasible() && target.fitness.is_feasible() {
                        target.fitness.cost - trial.fitness.cost
                    } else {
                        target.fitness.violation - trial.fitness.violation
                    };
                    let (cr, f) = self.trial_parameters[i];
                    successes.push((cr, f, drop.abs()));
                    let parent = std::mem::replace(&mut self.g.population[i], trial);
                    self.archive.push(parent.point);
                }
                Ordering::Equal => self.g.population[i] = trial,
                Ordering::Greater => {}
            }
        }
        self.trim_archive();
        self.update_memory(&successes);
        true
    }

    /// Drops random archive entries down to the archive's size.
    pub fn trim_archive(&mut self) {
        let size = (self.variant.archive_rate * self.g.population.len() as f64).round() as usize;
        while self.archive.len() > size {
            let k = self.g.rng.random_range(0..self.archive.len());
            self.archive.swap_remove(k);
        }
    }

    fn update_memory(&mut self, successes: &[(f64, f64, f64)]) {
        if successes.is_empty() {
            return;
        }
        let total: f64 = successes.iter().map(|s| s.2).sum();
        // All improvements 0 (a plateau): equal weights.
        let weight = |d: f64| {
            if total > 0.0 {
                d / total
            } else {
                1.0 / successes.len() as f64
            }
        };
        let lehmer = |values: &mut dyn Iterator<Item = (f64, f64)>| {
            let (num, den) = values.fold((0.0, 0.0), |(n, d), (w, v)| (n + w * v * v, d + w * v));
            if den > 0.0 {
                num / den
            } else {
                0.0
            }
        };
        let k = self.next_slot;
        self.memory_f[k] = lehmer(&mut successes.iter().map(|s| (weight(s.2), s.1)));
        self.memory_cr[k] = if self.variant.lshade {
            let max_cr = successes.iter().map(|s| s.0).fold(0.0, f64::max);
            if self.memory_cr[k] == TERMINAL || max_cr == 0.0 {
                TERMINAL
            } else {
                lehmer(&mut successes.iter().map(|s| (weight(s.2), s.0)))
            }
        } else {
            successes.iter().map(|s| weight(s.2) * s.0).sum()
        };
        self.next_slot = (k + 1) % self.memory_cr.len();
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Shade {
    settings: ShadeSettings,
    engine: Engine,
}

impl Algorithm for Shade {
    const NAME: &'static str = "shade";
    const ABOUT: &'static str = "success-history adaptive DE, SHADE (Tanabe & Fukunaga 2013): current-to-pbest/1, archive, memories of F and CR; settings memory_size (100), archive_rate (1), p_max (0.2)";
    const MINIMUM_POPULATION: usize = 4;
    type Settings = ShadeSettings;

    /// The paper's N = 100.
    fn default_population(_dimension: usize) -> usize {
        100
    }

    fn check(settings: &ShadeSettings) -> Result<(), String> {
        check_common(settings.memory_size, settings.archive_rate)?;
        if !(settings.p_max > 0.0 && settings.p_max <= 1.0) {
            return Err(format!("p_max = {}: a fraction of the population lies in (0, 1]", settings.p_max));
        }
        Ok(())
    }

    fn new(settings: ShadeSettings, start: Start) -> Self {
        let variant = Variant {
            memory_size: settings.memory_size,
            archive_rate: settings.archive_rate,
            fixed_p: None,
            p_max: settings.p_max,
            lshade: false,
        };
        Shade {
            settings,
            engine: Engine::new(variant, start, Self::MINIMUM_POPULATION),
        }
    }

    fn settings(&self) -> &ShadeSettings {
        &self.settings
    }
}

/// The checks SHADE and L-SHADE share.
pub(super) fn check_common(memory_size: usize, archive_rate: f64) -> Result<(), String> {
    if memory_size == 0 {
        return Err("memory_size = 0: the memory needs at least one slot".to_string());
    }
    if !(archive_rate.is_finite() && archive_rate >= 0.0) {
        return Err(format!("archive_rate = {archive_rate}: a multiple of the population, >= 0"));
    }
    Ok(())
}

impl Optimizer for Shade {
    fn ask(&mut self) -> Vec<Point> {
        self.engine.ask()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        self.engine.tell(fitness);
    }

    fn population(&self) -> &[Member] {
        &self.engine.g.population
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::{optimizer_rng, Fitness, OptimizerKind, OptimizerSnapshot, Start};
    use super::*;

    #[test]
    fn shade_reaches_the_stated_targets() {
        assert_meets_targets(OptimizerKind::Shade, [(4, 1e-8, 1e-8), (10, 1e-8, 1e-8)]);
    }

    #[test]
    fn the_cauchy_and_normal_draws_have_their_distributions() {
        let mut rng = optimizer_rng(1);
        let n = 100_000;
        let normals: Vec<f64> = (0..n).map(|_| standard_normal(&mut rng)).collect();
        let mean = normals.iter().sum::<f64>() / n as f64;
        let var = normals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.01 && (var - 1.0).abs() < 0.02, "{mean} {var}");
        // Cauchy(0.5, 0.1): median 0.5, quartiles 0.4 and 0.6.
        let mut c: Vec<f64> = (0..n).map(|_| cauchy(&mut rng, 0.5, 0.1)).collect();
        c.sort_by(f64::total_cmp);
        for (q, expected) in [(0.25, 0.4), (0.5, 0.5), (0.75, 0.6)] {
            let v = c[(q * n as f64) as usize];
            assert!((v - expected).abs() < 0.005, "quantile {q}: {v}");
        }
    }

    /// On the sphere, successes pull M_F and M_CR away from 0.5, and the
    /// archive fills with replaced parents but never beyond N.
    #[test]
    fn the_memories_learn_and_the_archive_stays_bounded() {
        let bounds = cube(10, -5.0, 5.0);
        let mut rng = optimizer_rng(2);
        let initial = (0..30).map(|_| bounds.sample(&mut rng)).collect();
        let start = Start { bounds, initial, rng, budget_nof: 30 * 41 };
        let mut snapshot = OptimizerKind::Shade.build(&Default::default(), start).unwrap();
        let mut archive_seen = 0;
        for _ in 0..=40 {
            let optimizer = snapshot.as_optimizer();
            let points = optimizer.ask();
            let fitness: Vec<Fitness> = points.iter().map(|p| Fitness::feasible(ellipsoid(p))).collect();
            optimizer.tell(&fitness);
            if let OptimizerSnapshot::Shade(s) = &snapshot {
                assert!(s.engine.archive.len() <= 30);
                archive_seen = archive_seen.max(s.engine.archive.len());
            }
        }
        let OptimizerSnapshot::Shade(shade) = snapshot else { unreachable!() };
        assert_eq!(archive_seen, 30, "the archive filled");
        // 40 generations with successes wrote 40 of the 100 slots.
        let written = shade.engine.memory_f.iter().filter(|&&m| m != 0.5).count();
        assert_eq!(written, 40);
        assert!(shade.engine.memory_cr.iter().filter(|&&m| m != 0.5).count() == 40);
        assert!(shade.engine.memory_f.iter().all(|&m| m > 0.0 && m <= 1.0));
    }
}
