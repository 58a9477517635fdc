//! The simulations of one robust cost (the `[robust]` section): which point
//! of the tolerance space each simulates, which torque-disturbance
//! realisation drives it, and the objective over their final errors.
//!
//! Simulation s of a cost of `runs × R` is run `r = s mod runs` under
//! replicate `j = s div runs`. Run r sets noise factor f to
//! `nominal_f + t_f·u_{r,f}`, where
//! - `oa`: u = −1 / +1 at level 1 / 2 of the array row r (docs/model.md §2, §7);
//! - `full-factorial`: u = +1 where bit f of r is set, else −1;
//! - `mc`: u = z/3, z standard normal from stream
//!   (seed, [`MC_POINTS`] + d, r), factor by factor;
//! - `lhs`: u = Φ⁻¹((π_f(r) + U_{r,f})/N)/3, π_f a uniform permutation and
//!   U uniform, both from stream (seed, [`LHS_POINTS`] + d, f);
//! - `sobol`: u = Φ⁻¹(x_{r,f})/3, x the Owen-scrambled Sobol' point r
//!   (Burley 2020, the `sobol_burley` crate) of dimension f under the
//!   scramble seed drawn from stream (seed, [`SOBOL_POINTS`] + d, 0), moved
//!   to the centre of its 2⁻²³ cell so Φ⁻¹ stays finite.
//!
//! d is the draw: 0 under common random numbers, the generation or the
//! evaluation's place in the run when drawn anew (taken mod 2²⁸ in these
//! stream numbers). Φ⁻¹ is statrs' `erfc_inv`: Φ⁻¹(x) = −√2·erfc⁻¹(2x).
//!
//! The disturbance of simulation s in draw d comes from stream
//! (seed, r, d·R + j) for `oa` — for R = 1 exactly the study's
//! (seed, corner, replicate) — and from stream (seed, 2³¹ + r, d·R + j) for
//! the other estimators, so that no estimator's stream is one of the Monte
//! Carlo check's (streams 1000 and 1001). Every number is a function of
//! (seed, d, s) alone: the same whichever worker simulates it.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use robopt_protocol::{Estimator, Objective, Robust};

use crate::disturbance::stream;

/// Stream numbers ("corners") of the sampling estimators' points.
pub const MC_POINTS: u32 = 0xC000_0000;
pub const LHS_POINTS: u32 = 0xD000_0000;
pub const SOBOL_POINTS: u32 = 0xE000_0000;
/// The disturbance streams of every estimator but `oa` start here.
pub const SAMPLED_NOISE: u32 = 1 << 31;
const DRAW_MASK: u32 = 0x0FFF_FFFF;

/// Φ⁻¹(x) for x in (0, 1).
pub fn normal_quantile(x: f64) -> f64 {
    -std::f64::consts::SQRT_2 * statrs::function::erf::erfc_inv(2.0 * x)
}

/// A uniform index in `0..n` from 64 random bits (Lemire's multiply; the
/// bias, n/2⁶⁴, is far below anything a sample of ≤ 2¹⁶ can show).
fn index_below(rng: &mut ChaCha8Rng, n: usize) -> usize {
    ((u128::from(rng.next_u64()) * n as u128) >> 64) as usize
}

/// A uniform number in (0, 1): 53 random bits, moved to the centre of their
/// cell.
fn open_unit(rng: &mut ChaCha8Rng) -> f64 {
    ((rng.next_u64() >> 11) as f64 + 0.5) * (1.0 / (1u64 << 53) as f64)
}

/// Which simulation is which, and each run's point in the tolerance space.
#[derive(Debug, Clone)]
pub struct Simulations {
    robust: Robust,
    seed: u64,
    runs: usize,
    factors: usize,
    /// `oa`: u of every run and factor (row-major), given by the arm's array.
    array: Vec<f64>,
    /// The draw whose points `points` holds.
    points_draw: Option<u32>,
    points: Vec<f64>,
}

impl Simulations {
    /// The simulations of `robust` for `factors` noise factors; `array` is
    /// the orthogonal array's u (±1, `array_runs × factors`, row-major), used
    /// by `oa` alone. A deterministic problem passes one run of no factors.
    pub fn new(robust: &Robust, seed: u64, factors: usize, array_runs: usize, array: Vec<f64>) -> Simulations {
        let runs = robust.runs(factors, array_runs);
        Simulations {
            robust: *robust,
            seed,
            runs,
            factors,
            array,
            points_draw: None,
            points: Vec::new(),
        }
    }

    /// One nominal simulation (a deterministic problem).
    pub fn nominal(seed: u64) -> Simulations {
        Simulations::new(&Robust::default(), seed, 0, 1, Vec::new())
    }

    pub fn estimator(&self) -> Estimator {
        self.robust.estimator
    }

    /// Simulations per cost: runs × replicates.
    pub fn count(&self) -> usize {
        self.runs * self.robust.replicates as usize
    }

    /// Points of the tolerance space per cost.
    pub fn runs(&self) -> usize {
        self.runs
    }

    pub fn factors(&self) -> usize {
        self.factors
    }

    /// The run and replicate of simulation `s`.
    pub fn run_and_replicate(&self, s: usize) -> (usize, u32) {
        (s % self.runs, (s / self.runs) as u32)
    }

    /// u of run `run` in draw `draw` (one per factor): the factor is set to
    /// nominal + t·u.
    pub fn point(&mut self, draw: u32, run: usize) -> &[f64] {
        let f = self.factors;
        if self.robust.estimator == Estimator::Oa {
            return &self.array[run * f..(run + 1) * f];
        }
        // Common random numbers draw once; a redraw makes the points anew.
        let draw = if self.robust.estimator == Estimator::FullFactorial {
            0
        } else {
            draw
        };
        if self.points_draw != Some(draw) {
            self.points = self.make_points(draw);
            self.points_draw = Some(draw);
        }
        &self.points[run * f..(run + 1) * f]
    }

    fn make_points(&self, draw: u32) -> Vec<f64> {
        let (n, f) = (self.runs, self.factors);
        let d = draw & DRAW_MASK;
        let mut points = vec![0.0; n * f];
        match self.robust.estimator {
            Estimator::Oa => points.copy_from_slice(&self.array),
            Estimator::FullFactorial => {
                for r in 0..n {
                    for k in 0..f {
                        points[r * f + k] = if (r >> k) & 1 == 1 { 1.0 } else { -1.0 };
                    }
                }
            }
            Estimator::Mc => {
                for r in 0..n {
                    let mut rng = stream(self.seed, MC_POINTS + d, r as u32);
                    for k in 0..f {
                        let z: f64 = StandardNormal.sample(&mut rng);
                        points[r * f + k] = z / 3.0;
                    }
                }
            }
            Estimator::Lhs => {
                let mut order: Vec<usize> = Vec::with_capacity(n);
                for k in 0..f {
                    let mut rng = stream(self.seed, LHS_POINTS + d, k as u32);
                    // Fisher–Yates from the top.
                    order.clear();
                    order.extend(0..n);
                    for i in (1..n).rev() {
                        order.swap(i, index_below(&mut rng, i + 1));
                    }
                    for (r, &stratum) in order.iter().enumerate() {
                        let x = (stratum as f64 + open_unit(&mut rng)) / n as f64;
                        points[r * f + k] = normal_quantile(x) / 3.0;
                    }
                }
            }
            Estimator::Sobol => {
                let scramble = stream(self.seed, SOBOL_POINTS + d, 0).next_u32();
                const HALF_CELL: f64 = 1.0 / (1u32 << 24) as f64;
                for r in 0..n {
                    for k in 0..f {
                        let x = f64::from(sobol_burley::sample(r as u32, k as u32, scramble)) + HALF_CELL;
                        points[r * f + k] = normal_quantile(x) / 3.0;
                    }
                }
            }
        }
        points
    }

    /// The disturbance stream of simulation `s` in draw `draw`.
    pub fn noise_stream(&self, draw: u32, s: usize) -> ChaCha8Rng {
        let (run, replicate) = self.run_and_replicate(s);
        let key = draw.wrapping_mul(self.robust.replicates).wrapping_add(replicate);
        let corner = match self.robust.estimator {
            Estimator::Oa => run as u32,
            _ => SAMPLED_NOISE + run as u32,
        };
        stream(self.seed, corner, key)
    }
}

/// Values of one draw kept per simulation, dropped when another draw is
/// asked for; with `keep` false at most one is held (the caller's memory
/// cap).
#[derive(Debug, Clone)]
pub struct DrawCache<T> {
    draw: Option<u32>,
    slots: Vec<Option<T>>,
    keep: bool,
    /// With `keep` false: the one slot held.
    held: Option<usize>,
}

/// Bytes of disturbance a cost model keeps at most for one draw.
pub const MAX_CACHED_BYTES: usize = 256 << 20;

impl<T> DrawCache<T> {
    pub fn new(slots: usize, keep: bool) -> DrawCache<T> {
        DrawCache {
            draw: None,
            slots: (0..slots).map(|_| None).collect(),
            keep,
            held: None,
        }
    }

    /// Slot `slot` of `draw`, made by `make` if not held.
    pub fn get(&mut self, draw: u32, slot: usize, make: impl FnOnce() -> T) -> &T {
        if self.draw != Some(draw) {
            match (self.keep, self.held) {
                (true, _) => self.slots.iter_mut().for_each(|s| *s = None),
                (false, Some(h)) => self.slots[h] = None,
                (false, None) => {}
            }
            self.draw = Some(draw);
        }
        if !self.keep && self.held != Some(slot) {
            if let Some(h) = self.held {
                self.slots[h] = None;
            }
            self.held = Some(slot);
        }
        self.slots[slot].get_or_insert_with(make)
    }
}

/// The cost of simulations' final errors `e` (m) under `objective`, summed
/// in simulation order so that the pool and `--workers 0` give the same
/// bits; +∞ when a simulation diverged (an error is not finite).
pub fn objective_value(objective: &Objective, e: &[f64]) -> f64 {
    if e.is_empty() || e.iter().any(|x| !x.is_finite()) {
        return f64::INFINITY;
    }
    let n = e.len() as f64;
    let mean = e.iter().sum::<f64>() / n;
    match *objective {
        Objective::Mean => mean,
        Objective::MeanKs { k } => {
            let var = e.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0).max(1.0);
            mean + k * var.sqrt()
        }
        Objective::Max => e.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        Objective::Quantile { q } => {
            let mut sorted = e.to_vec();
            sorted.sort_by(f64::total_cmp);
            crate::stats::quantile_of_sorted(&sorted, q)
        }
        Objective::Sn => e.iter().map(|x| x * x).sum::<f64>() / n,
    }
}

/// Taguchi's smaller-the-better S/N of a mean square error (m²), dB.
pub fn sn_db(mean_square_m2: f64) -> f64 {
    -10.0 * mean_square_m2.log10()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robust(text: &str) -> Robust {
        let table: toml::Table = toml::from_str(&format!("[robust]\n{text}")).unwrap();
        Robust::from_toml(table.get("robust"), 4).unwrap()
    }

    fn all_points(s: &mut Simulations, draw: u32) -> Vec<Vec<f64>> {
        (0..s.runs()).map(|r| s.point(draw, r).to_vec()).collect()
    }

    #[test]
    fn the_quantile_inverts_the_normal_cdf() {
        // scipy.stats.norm.ppf
        for (x, z) in [
            (0.5, 0.0),
            (0.975, 1.959963984540054),
            (0.001, -3.090232306167813),
            (1e-10, -6.361340902404056),
        ] {
            assert!(
                (normal_quantile(x) - z).abs() < 1e-12 * z.abs().max(1.0),
                "{x}: {}",
                normal_quantile(x)
            );
        }
    }

    #[test]
    fn the_full_factorial_visits_every_corner_once() {
        let mut s = Simulations::new(&robust("estimator = \"full-factorial\""), 1, 4, 8, Vec::new());
        let mut corners = all_points(&mut s, 0);
        assert_eq!(corners.len(), 16);
        assert!(corners.iter().flatten().all(|u| u.abs() == 1.0));
        corners.sort_by(|a, b| a.partial_cmp(b).unwrap());
        corners.dedup();
        assert_eq!(corners.len(), 16);
    }

    #[test]
    fn a_latin_hypercube_puts_one_point_in_each_stratum_of_every_factor() {
        let n = 50;
        let mut s = Simulations::new(
            &robust(&format!("estimator = \"lhs\"\nsamples = {n}")),
            7,
            4,
            8,
            Vec::new(),
        );
        let points = all_points(&mut s, 0);
        for k in 0..4 {
            // Back to the unit interval: x = Φ(3u), stratum floor(x·N).
            let mut strata: Vec<usize> = points
                .iter()
                .map(|p| {
                    let z = 3.0 * p[k];
                    let x = 0.5 * statrs::function::erf::erfc(-z / std::f64::consts::SQRT_2);
                    (x * n as f64).floor() as usize
                })
                .collect();
            strata.sort_unstable();
            assert_eq!(strata, (0..n).collect::<Vec<_>>(), "factor {k}");
        }
    }

    #[test]
    fn a_sobol_sample_is_stratified_in_every_pair_of_factors() {
        // A (0, m, 2)-net in base 2: 64 points, each of the 8 × 8 cells of
        // every pair of the first dimensions holds exactly one.
        let mut s = Simulations::new(&robust("estimator = \"sobol\"\nsamples = 64"), 3, 2, 8, Vec::new());
        let points = all_points(&mut s, 0);
        let cell = |u: f64| {
            let x = 0.5 * statrs::function::erf::erfc(-3.0 * u / std::f64::consts::SQRT_2);
            ((x * 8.0).floor() as usize).min(7)
        };
        let mut seen = [[0; 8]; 8];
        for p in &points {
            seen[cell(p[0])][cell(p[1])] += 1;
        }
        assert!(seen.iter().flatten().all(|&c| c == 1), "{seen:?}");
    }

    #[test]
    fn sampled_points_have_the_tolerance_distribution() {
        // u = z/3: mean 0 and standard deviation 1/3 over many draws.
        for estimator in ["mc", "lhs", "sobol"] {
            let mut s = Simulations::new(
                &robust(&format!("estimator = \"{estimator}\"\nsamples = 1024")),
                11,
                4,
                8,
                Vec::new(),
            );
            let u: Vec<f64> = all_points(&mut s, 0).into_iter().flatten().collect();
            let mean = u.iter().sum::<f64>() / u.len() as f64;
            let sd = (u.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (u.len() - 1) as f64).sqrt();
            assert!(mean.abs() < 0.02, "{estimator}: mean {mean}");
            assert!((sd - 1.0 / 3.0).abs() < 0.02, "{estimator}: sd {sd}");
        }
    }

    #[test]
    fn points_depend_on_seed_and_draw_and_nothing_else() {
        for estimator in ["mc", "lhs", "sobol"] {
            let r = robust(&format!("estimator = \"{estimator}\"\nsamples = 16"));
            let mut a = Simulations::new(&r, 5, 4, 8, Vec::new());
            let mut b = Simulations::new(&r, 5, 4, 8, Vec::new());
            let first = all_points(&mut a, 0);
            // Asked in another order, after another draw: the same numbers.
            let _ = all_points(&mut b, 9);
            let again: Vec<Vec<f64>> = (0..16).rev().map(|run| b.point(0, run).to_vec()).rev().collect();
            assert_eq!(first, again, "{estimator}");
            assert_ne!(first, all_points(&mut a, 1), "{estimator}: a redraw gives new points");
            let mut c = Simulations::new(&r, 6, 4, 8, Vec::new());
            assert_ne!(first, all_points(&mut c, 0), "{estimator}: another seed, other points");
        }
    }

    #[test]
    fn replicates_follow_the_runs_and_get_streams_of_their_own() {
        let r = Robust {
            replicates: 3,
            ..Robust::default()
        };
        let s = Simulations::new(&r, 2, 4, 8, vec![0.0; 32]);
        assert_eq!(s.count(), 24);
        assert_eq!(s.run_and_replicate(19), (3, 2));
        // oa, R = 1, draw d: the study's stream (seed, corner, d).
        let study = Simulations::new(&Robust::default(), 2, 4, 8, vec![0.0; 32]);
        let mut x = study.noise_stream(5, 3);
        let mut y = stream(2, 3, 5);
        assert_eq!(x.next_u64(), y.next_u64());
        let mut x = s.noise_stream(1, 19);
        let mut y = stream(2, 3, 3 + 2);
        assert_eq!(x.next_u64(), y.next_u64());
    }

    #[test]
    fn objectives_reduce_as_defined() {
        let e = [1.0, 2.0, 3.0, 4.0, 10.0];
        assert_eq!(objective_value(&Objective::Mean, &e), 4.0);
        assert_eq!(objective_value(&Objective::Max, &e), 10.0);
        // numpy: np.std(e, ddof=1) = 3.5355339059327378
        let ks = objective_value(&Objective::MeanKs { k: 2.0 }, &e);
        assert!((ks - (4.0 + 2.0 * 3.5355339059327378)).abs() < 1e-12, "{ks}");
        // np.quantile(e, 0.9) = 7.6
        assert!((objective_value(&Objective::Quantile { q: 0.9 }, &e) - 7.6).abs() < 1e-12);
        assert_eq!(objective_value(&Objective::Sn, &e), 26.0);
        assert!((sn_db(26.0) + 14.149733479708178).abs() < 1e-12);
        assert_eq!(objective_value(&Objective::Mean, &[1.0, f64::INFINITY]), f64::INFINITY);
        assert_eq!(objective_value(&Objective::Max, &[1.0, f64::NAN]), f64::INFINITY);
    }
}
