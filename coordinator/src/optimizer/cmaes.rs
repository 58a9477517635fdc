//! CMA-ES with IPOP restarts: the covariance matrix adaptation evolution
//! strategy (Hansen & Ostermeier 2001; the update as in Hansen, "The CMA
//! evolution strategy: a tutorial", 2016, positive weights, rank-one and
//! rank-μ updates, cumulative step-size adaptation), restarted with a
//! population twice as large each time it stops (Auger & Hansen 2005,
//! "A restart CMA evolution strategy with increasing population size").
//!
//! It works in the box scaled to the unit cube, so σ0 = 0.3 is 30 % of
//! every variable's range. The first mean is the best member of the initial
//! population the run drew; each restart starts from a point drawn
//! uniformly in the box, σ0 and λ doubled.
//!
//! **Bounds**: a sample outside the box is drawn again (up to 100 times,
//! no evaluation spent), then projected onto the box; the update uses the
//! point that was costed, so the distribution learns from what it saw.
//! **Infeasible samples** are ranked under Deb's rules like every other
//! optimizer's: feasible by cost, before infeasible by violation.
//!
//! A run stops (and restarts) when the recent best and current costs span
//! less than `tol_fun`, when σ times every axis is below `tol_x`, when C's
//! condition number passes 1e14, or when a step of 0.1σ along an axis or
//! 0.2σ along a coordinate no longer moves the mean.

use nalgebra::{DMatrix, SymmetricEigen};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{standard_normal, Algorithm, Fitness, Generations, Member, Optimizer, Point, SearchBox, Start};

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CmaesSettings {
    /// Initial step size as a fraction of each variable's range; default 0.3.
    pub sigma0: f64,
    /// Offspring λ of the first run; 0 (the default) for 4 + ⌊3 ln n⌋.
    pub lambda: usize,
    /// Factor by which λ grows at each restart; default 2 (IPOP).
    pub increase: f64,
    /// Restarts at most; default 9.
    pub max_restarts: usize,
    /// Stop a run when its costs span less than this, m; default 1e-12.
    pub tol_fun: f64,
    /// Stop a run when its steps are below this fraction of the ranges; default 1e-12.
    pub tol_x: f64,
}

impl Default for CmaesSettings {
    fn default() -> Self {
        CmaesSettings {
            sigma0: 0.3,
            lambda: 0,
            increase: 2.0,
            max_restarts: 9,
            tol_fun: 1e-12,
            tol_x: 1e-12,
        }
    }
}

/// One run of CMA-ES between restarts.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Strategy {
    pub lambda: usize,
    pub mean: Vec<f64>,
    pub sigma: f64,
    /// C, row-major n × n.
    pub c: Vec<f64>,
    pc: Vec<f64>,
    ps: Vec<f64>,
    /// C = B diag(d²) Bᵀ, B row-major.
    b: Vec<f64>,
    d: Vec<f64>,
    pub generation: usize,
    /// Best feasible cost of each generation of this run.
    best_costs: Vec<f64>,
}

/// The constants of the update for n variables and λ offspring.
struct Constants {
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
}

impl Constants {
    fn new(n: usize, lambda: usize) -> Constants {
        let nf = n as f64;
        let mu = lambda / 2;
        let raw: Vec<f64> = (1..=mu)
            .map(|i| ((lambda as f64 + 1.0) / 2.0).ln() - (i as f64).ln())
            .collect();
        let sum: f64 = raw.iter().sum();
        let weights: Vec<f64> = raw.iter().map(|w| w / sum).collect();
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let c_sigma = (mu_eff + 2.0) / (nf + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (nf + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / nf) / (nf + 4.0 + 2.0 * mu_eff / nf);
        let c_1 = 2.0 / ((nf + 1.3).powi(2) + mu_eff);
        let c_mu = (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((nf + 2.0).powi(2) + mu_eff));
        let chi_n = nf.sqrt() * (1.0 - 1.0 / (4.0 * nf) + 1.0 / (21.0 * nf * nf));
        Constants {
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n,
        }
    }
}

impl Strategy {
    fn new(n: usize, lambda: usize, mean: Vec<f64>, sigma: f64) -> Strategy {
        let identity: Vec<f64> = (0..n * n).map(|k| if k / n == k % n { 1.0 } else { 0.0 }).collect();
        Strategy {
            lambda,
            mean,
            sigma,
            c: identity.clone(),
            pc: vec![0.0; n],
            ps: vec![0.0; n],
            b: identity,
            d: vec![1.0; n],
            generation: 0,
            best_costs: Vec::new(),
        }
    }

    /// `m + σ B (d ∘ z)` for a standard normal z.
    fn sample(&self, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let n = self.mean.len();
        let z: Vec<f64> = (0..n).map(|_| standard_normal(rng)).collect();
        (0..n)
            .map(|i| self.mean[i] + self.sigma * (0..n).map(|k| self.b[i * n + k] * self.d[k] * z[k]).sum::<f64>())
            .collect()
    }

    /// One update from the costed samples `ys` (unit cube), best first.
    fn update(&mut self, ranked: &[&Vec<f64>]) {
        let n = self.mean.len();
        let k = Constants::new(n, self.lambda);
        let old = self.mean.clone();
        let mut mean = vec![0.0; n];
        for (w, y) in k.weights.iter().zip(ranked) {
            for j in 0..n {
                mean[j] += w * y[j];
            }
        }
        let step: Vec<f64> = (0..n).map(|j| (mean[j] - old[j]) / self.sigma).collect();
        // C^(-1/2) step = B diag(1/d) Bᵀ step.
        let bt_step: Vec<f64> = (0..n).map(|k2| (0..n).map(|i| self.b[i * n + k2] * step[i]).sum()).collect();
        let whitened: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|k2| self.b[i * n + k2] * bt_step[k2] / self.d[k2]).sum())
            .collect();
        let cs = (k.c_sigma * (2.0 - k.c_sigma) * k.mu_eff).sqrt();
        for (p, w) in self.ps.iter_mut().zip(&whitened) {
            *p = (1.0 - k.c_sigma) * *p + cs * w;
        }
        let ps_norm = self.ps.iter().map(|v| v * v).sum::<f64>().sqrt();
        let damping = (1.0 - (1.0 - k.c_sigma).powi(2 * (self.generation as i32 + 1))).sqrt();
        let h_sigma = ps_norm / damping < (1.4 + 2.0 / (n as f64 + 1.0)) * k.chi_n;
        let cc = (k.c_c * (2.0 - k.c_c) * k.mu_eff).sqrt();
        for (p, s) in self.pc.iter_mut().zip(&step) {
            *p = (1.0 - k.c_c) * *p + if h_sigma { cc * s } else { 0.0 };
        }
        let lost = if h_sigma { 0.0 } else { k.c_1 * k.c_c * (2.0 - k.c_c) };
        let keep = 1.0 - k.c_1 - k.c_mu + lost;
        let steps: Vec<Vec<f64>> = ranked[..k.mu]
            .iter()
            .map(|y| (0..n).map(|j| (y[j] - old[j]) / self.sigma).collect())
            .collect();
        for r in 0..n {
            for c in 0..n {
                let rank_mu: f64 = k.weights.iter().zip(&steps).map(|(w, s)| w * s[r] * s[c]).sum();
                self.c[r * n + c] = keep * self.c[r * n + c] + k.c_1 * self.pc[r] * self.pc[c] + k.c_mu * rank_mu;
            }
        }
        self.sigma *= ((k.c_sigma / k.d_sigma) * (ps_norm / k.chi_n - 1.0)).exp();
        self.mean = mean;
        self.generation += 1;
        self.decompose();
    }

    /// B and d from C (made exactly symmetric first).
    fn decompose(&mut self) {
        let n = self.mean.len();
        let c = DMatrix::from_fn(n, n, |r, col| 0.5 * (self.c[r * n + col] + self.c[col * n + r]));
        let eigen = SymmetricEigen::new(c);
        for r in 0..n {
            for col in 0..n {
                self.b[r * n + col] = eigen.eigenvectors[(r, col)];
            }
            self.d[r] = eigen.eigenvalues[r].max(0.0).sqrt();
        }
    }

    /// Why this run should stop, if it should.
    fn stop_reason(&self, settings: &CmaesSettings, costs: &[f64]) -> Option<&'static str> {
        let n = self.mean.len();
        let window = 10 + (30 * n).div_ceil(self.lambda);
        if self.best_costs.len() >= window && costs.len() == self.lambda {
            let recent = self.best_costs[self.best_costs.len() - window..].iter().chain(costs);
            let (lo, hi) = recent.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
            if hi - lo < settings.tol_fun {
                return Some("tol_fun");
            }
        }
        let largest_axis = (0..n).map(|j| self.c[j * n + j].sqrt()).fold(0.0, f64::max);
        if self.sigma * largest_axis < settings.tol_x && self.pc.iter().all(|p| (self.sigma * p).abs() < settings.tol_x) {
            return Some("tol_x");
        }
        let (d_min, d_max) = self.d.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        if d_min <= 0.0 || (d_max / d_min).powi(2) > 1e14 {
            return Some("condition");
        }
        let axis = self.generation % n;
        let moved = (0..n).any(|j| {
            let shift = 0.1 * self.sigma * self.d[axis] * self.b[j * n + axis];
            self.mean[j] + shift != self.mean[j]
        });
        if !moved {
            return Some("no effect along an axis");
        }
        if (0..n).any(|j| self.mean[j] + 0.2 * self.sigma * self.c[j * n + j].sqrt() == self.mean[j]) {
            return Some("no effect on a coordinate");
        }
        None
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cmaes {
    settings: CmaesSettings,
    /// The initial population, then the members of each told generation.
    g: Generations,
    pub(crate) strategy: Option<Strategy>,
    /// The unit-cube points of the asked generation.
    asked: Vec<Vec<f64>>,
    pub(crate) restarts: usize,
}

/// 4 + ⌊3 ln n⌋.
fn default_lambda(n: usize) -> usize {
    4 + (3.0 * (n.max(1) as f64).ln()).floor() as usize
}

impl Algorithm for Cmaes {
    const NAME: &'static str = "cmaes";
    const ABOUT: &'static str = "CMA-ES with IPOP restarts (Hansen & Ostermeier 2001; Auger & Hansen 2005), resampling then projection at the bounds; settings sigma0 (0.3 of the range), lambda (4 + 3 ln n), increase (2), max_restarts (9), tol_fun (1e-12), tol_x (1e-12)";
    // μ = ⌊λ/2⌋ ≥ 1 and a mean to start from.
    const MINIMUM_POPULATION: usize = 2;
    type Settings = CmaesSettings;

    /// The initial sample: λ points, the first mean the best of them.
    fn default_population(dimension: usize) -> usize {
        default_lambda(dimension)
    }

    fn check(settings: &CmaesSettings) -> Result<(), String> {
        if !(settings.sigma0.is_finite() && settings.sigma0 > 0.0 && settings.sigma0 <= 1.0) {
            return Err(format!("sigma0 = {}: a fraction of the range in (0, 1]", settings.sigma0));
        }
        if settings.lambda == 1 {
            return Err("lambda = 1: CMA-ES needs at least 2 offspring (0 for the default)".to_string());
        }
        if !(settings.increase.is_finite() && settings.increase >= 1.0) {
            return Err(format!("increase = {}: λ grows by a factor >= 1", settings.increase));
        }
        for (key, tol) in [("tol_fun", settings.tol_fun), ("tol_x", settings.tol_x)] {
            if !(tol.is_finite() && tol >= 0.0) {
                return Err(format!("{key} = {tol}: a tolerance is a finite number >= 0"));
            }
        }
        Ok(())
    }

    fn new(settings: CmaesSettings, start: Start) -> Self {
        Cmaes {
            settings,
            g: Generations::new(start, Self::MINIMUM_POPULATION),
            strategy: None,
            asked: Vec::new(),
            restarts: 0,
        }
    }

    fn settings(&self) -> &CmaesSettings {
        &self.settings
    }
}

/// The unit cube and the box, both ways; a variable of zero range stays at
/// its bound.
fn to_unit(bounds: &SearchBox, x: &[f64]) -> Vec<f64> {
    x.iter()
        .enumerate()
        .map(|(j, v)| {
            let width = bounds.upper[j] - bounds.lower[j];
            if width > 0.0 {
                (v - bounds.lower[j]) / width
            } else {
                0.0
            }
        })
        .collect()
}

fn from_unit(bounds: &SearchBox, y: &[f64]) -> Point {
    y.iter()
        .enumerate()
        .map(|(j, v)| (bounds.lower[j] + v * (bounds.upper[j] - bounds.lower[j])).clamp(bounds.lower[j], bounds.upper[j]))
        .collect()
}

impl Cmaes {
    fn fresh_strategy(&mut self, mean: Vec<f64>) -> Strategy {
        let n = self.g.bounds.dimension();
        let first = if self.settings.lambda == 0 { default_lambda(n) } else { self.settings.lambda };
        let lambda = (first as f64 * self.settings.increase.powi(self.restarts as i32)).round() as usize;
        Strategy::new(n, lambda.max(2), mean, self.settings.sigma0)
    }
}

impl Optimizer for Cmaes {
    fn ask(&mut self) -> Vec<Point> {
        let Some(strategy) = &self.strategy else {
            return self.g.asked();
        };
        let mut asked = Vec::with_capacity(strategy.lambda);
        for _ in 0..strategy.lambda {
            let mut y = strategy.sample(&mut self.g.rng);
            for _ in 0..100 {
                if y.iter().all(|v| (0.0..=1.0).contains(v)) {
                    break;
                }
                y = strategy.sample(&mut self.g.rng);
            }
            asked.push(y.iter().map(|v| v.clamp(0.0, 1.0)).collect::<Vec<f64>>());
        }
        let points: Vec<Point> = asked.iter().map(|y| from_unit(&self.g.bounds, y)).collect();
        self.asked = asked;
        self.g.set_trials(points);
        self.g.asked()
    }

    fn tell(&mut self, fitness: &[Fitness]) {
        let Some(told) = self.g.tell(fitness) else {
            // The initial population: the first mean is its best member.
            let best = super::best_index(&self.g.population).unwrap_or(0);
            let mean = to_unit(&self.g.bounds, &self.g.population[best].point);
            self.strategy = Some(self.fresh_strategy(mean));
            return;
        };
        let mut order: Vec<usize> = (0..told.len()).collect();
        order.sort_by(|&a, &b| told[a].fitness.deb_cmp(&told[b].fitness).then(a.cmp(&b)));
        let ranked: Vec<&Vec<f64>> = order.iter().map(|&i| &self.asked[i]).collect();
        let costs: Vec<f64> = told.iter().filter(|m| m.fitness.is_feasible()).map(|m| m.fitness.cost).collect();
        let Some(strategy) = self.strategy.as_mut() else {
            return;
        };
        strategy.update(&ranked);
        let stop = strategy.stop_reason(&self.settings, &costs);
        if let Some(&best) = costs.iter().min_by(|a, b| a.total_cmp(b)) {
            strategy.best_costs.push(best);
        }
        self.g.population = told;
        if stop.is_some() && self.restarts < self.settings.max_restarts {
            self.restarts += 1;
            let n = self.g.bounds.dimension();
            let mean: Vec<f64> = (0..n).map(|_| self.g.rng.random::<f64>()).collect();
            self.strategy = Some(self.fresh_strategy(mean));
        }
    }

    fn population(&self) -> &[Member] {
        &self.g.population
    }
}

#[cfg(test)]
mod tests {
    use super::super::test_problems::*;
    use super::super::{optimizer_rng, Fitness, OptimizerKind, OptimizerSnapshot, Start};

    #[test]
    fn cmaes_reaches_the_stated_targets() {
        assert_meets_targets(OptimizerKind::Cmaes, [(4, 1e-8, 1e-8), (10, 1e-8, 1e-8)]);
    }

    /// σ (as a fraction of the range) and the restarts after each
    /// generation, from σ0 = `sigma0` in [−100, 100]¹⁰.
    fn run(objective: fn(&[f64]) -> f64, sigma0: f64, generations: usize, seed: u64) -> Vec<(f64, usize)> {
        let bounds = cube(10, -100.0, 100.0);
        let mut rng = optimizer_rng(seed);
        let initial = (0..10).map(|_| bounds.sample(&mut rng)).collect();
        let start = Start { bounds, initial, rng, budget_nof: 1_000_000 };
        let given = super::super::parse_settings(&[format!("sigma0={sigma0}")]).unwrap();
        let mut snapshot = OptimizerKind::Cmaes.build(&given, start).unwrap();
        let mut trace = Vec::new();
        for _ in 0..=generations {
            let optimizer = snapshot.as_optimizer();
            let points = optimizer.ask();
            let fitness: Vec<Fitness> = points.iter().map(|p| Fitness::feasible(objective(p))).collect();
            optimizer.tell(&fitness);
            if let OptimizerSnapshot::Cmaes(c) = &snapshot {
                let s = c.strategy.as_ref().unwrap();
                trace.push((s.sigma, c.restarts));
            }
        }
        trace
    }

    /// On a linear slope (far from the bounds: σ0 is 1e-5 of the range)
    /// the best steps all point one way, the evolution path grows and σ
    /// with it; near the sphere's optimum σ shrinks by orders of magnitude.
    #[test]
    fn the_step_size_grows_on_a_slope_and_shrinks_near_an_optimum() {
        let slope = run(|x| x[0], 1e-5, 15, 1);
        assert!(slope[15].0 > 3.0 * slope[0].0, "{slope:?}");
        let sphere_trace = run(shifted_sphere, 0.3, 300, 1);
        // Before the run converged and restarted:
        let &(sigma, _) = sphere_trace.iter().take_while(|t| t.1 == 0).last().unwrap();
        assert!(sigma < 1e-6 * sphere_trace[0].0, "{sigma}");
        assert!(sphere_trace.iter().any(|t| t.1 == 1), "it converged within 300 generations and restarted");
    }

    /// A run that has converged restarts with twice the offspring.
    #[test]
    fn a_converged_run_restarts_with_a_doubled_population() {
        let bounds = cube(2, -1.0, 1.0);
        let mut rng = optimizer_rng(3);
        let initial = (0..6).map(|_| bounds.sample(&mut rng)).collect();
        let start = Start { bounds, initial, rng, budget_nof: 1_000_000 };
        let mut snapshot = OptimizerKind::Cmaes.build(&Default::default(), start).unwrap();
        let mut lambdas = Vec::new();
        for _ in 0..2000 {
            let optimizer = snapshot.as_optimizer();
            let points = optimizer.ask();
            let fitness: Vec<Fitness> = points.iter().map(|p| Fitness::feasible(p[0] * p[0] + p[1] * p[1])).collect();
            optimizer.tell(&fitness);
            let OptimizerSnapshot::Cmaes(c) = &snapshot else { unreachable!() };
            let lambda = c.strategy.as_ref().unwrap().lambda;
            if lambdas.last() != Some(&lambda) {
                lambdas.push(lambda);
            }
        }
        assert!(lambdas.len() >= 3, "{lambdas:?}");
        assert_eq!(&lambdas[..3], &[6, 12, 24]);
    }
}
