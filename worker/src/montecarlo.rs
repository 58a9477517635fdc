//! The Monte Carlo check of a design: does the 8-corner estimate tell the
//! truth? Each sample builds the arm with every noise factor (lengths,
//! masses, toleranced gains) drawn from N(nominal, (tol/3)²) (tol being the
//! ±3σ half-width) and drives it with a fresh torque disturbance; the
//! statistics of its error in the problem's measure (docs/model.md §8)
//! follow.
//!
//! Sample i draws its design from stream (seed, [`DESIGN_STREAM`], i) and its
//! disturbance from stream (seed, [`NOISE_STREAM`], i), so the result does
//! not depend on the number of threads or their order.

use rand_distr::{Distribution, StandardNormal};
use robopt_protocol::dh::DhProblem;
use robopt_protocol::{Design, PlanarProblem, Problem};
use serde::Serialize;

use robopt_protocol::control::ErrorMeasure;

use crate::disturbance;
use crate::planar::cost::{arm_of, factors as planar_factors, measured_lanes, nominal_build, Build};
use crate::planar::lanes::{simulate_lanes, LaneArms, LaneNoise};
use crate::planar::simulation::CommandPlan;
use crate::stats::quantile_of_sorted;

/// The "corner" numbers of the Monte Carlo streams (L8 uses 0–7).
pub const DESIGN_STREAM: u32 = 1000;
pub const NOISE_STREAM: u32 = 1001;

/// Statistics of the final positional error over the samples, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct McStats {
    pub samples: usize,
    pub mean_m: f64,
    /// Sample standard deviation (n − 1).
    pub std_m: f64,
    /// Samples whose simulation diverged (their error counts as +∞, so the
    /// mean and deviation are then +∞ too).
    pub diverged: usize,
    /// Percentiles ([`crate::stats::quantile`], type 7).
    pub p95_m: f64,
    pub p99_m: f64,
    pub max_m: f64,
}

const LANES: usize = 8;

/// The errors of samples `first .. first + LANES` (some lanes may be past the
/// end; their results are dropped by the caller): l1, l2, m1, m2 and then
/// each toleranced gain drawn in that order from the sample's stream.
#[allow(clippy::too_many_arguments)]
fn batch(
    problem: &PlanarProblem,
    plan: &CommandPlan,
    nominal: &Build,
    factors: &[(usize, f64)],
    nominal_end: Option<[f64; 2]>,
    seed: u64,
    first: usize,
    noise: &mut LaneNoise,
    scratch: &mut Vec<[f64; 2]>,
) -> [f64; LANES] {
    let builds: [Build; LANES] = std::array::from_fn(|l| {
        let mut rng = disturbance::stream(seed, DESIGN_STREAM, (first + l) as u32);
        let mut build = *nominal;
        for &(i, t) in factors {
            let z: f64 = StandardNormal.sample(&mut rng);
            build[i] = nominal[i] + t / 3.0 * z;
        }
        build
    });
    let arms = LaneArms::of(&builds.map(|b| arm_of(&b, problem)));
    let d = &problem.disturbance;
    let measure = problem.task.error;
    if d.is_off() {
        return measured_lanes(plan, &simulate_lanes(plan, &arms, None), measure, nominal_end);
    }
    let steps = plan.steps();
    scratch.resize(steps, [0.0; 2]);
    noise.resize(steps, LANES);
    for l in 0..LANES {
        let mut rng = disturbance::stream(seed, NOISE_STREAM, (first + l) as u32);
        disturbance::fill_ar1(&mut rng, d.torque_sigma, d.phi, scratch);
        noise.set_lane(LANES, l, scratch);
    }
    measured_lanes(plan, &simulate_lanes(plan, &arms, Some(noise)), measure, nominal_end)
}

/// Why a Monte Carlo check gave no statistics.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum McError {
    /// The design cannot be simulated (a task point out of its reach).
    #[error("{0}")]
    Unreachable(String),
    /// The caller asked it to stop.
    #[error("the Monte Carlo check was stopped")]
    Stopped,
}

/// `samples` Monte Carlo experiments of `design` (the problem's variables
/// in order) on `threads` threads.
pub fn monte_carlo(
    problem: &Problem,
    design: &[f64],
    samples: usize,
    seed: u64,
    threads: usize,
) -> Result<McStats, McError> {
    monte_carlo_until(problem, design, samples, seed, threads, &|| false)
}

/// [`monte_carlo`], giving up with [`McError::Stopped`] as soon as `stop`
/// says so (it is asked before every batch of 8 samples).
pub fn monte_carlo_until(
    problem: &Problem,
    design: &[f64],
    samples: usize,
    seed: u64,
    threads: usize,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<McStats, McError> {
    let mut errors = monte_carlo_errors_until(problem, design, samples, seed, threads, stop)?;
    Ok(statistics(&mut errors))
}

/// Each sample's final error (m; +∞ where it diverged), in sample order.
pub fn monte_carlo_errors_until(
    problem: &Problem,
    design: &[f64],
    samples: usize,
    seed: u64,
    threads: usize,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Vec<f64>, McError> {
    match problem {
        Problem::Planar(p) => planar(p, design, samples, seed, threads, stop),
        Problem::Dh(p) => chain(p, design, samples, seed, threads, stop),
    }
}

/// Runs `samples` batches of 8 on `threads` threads, `batch(first, out)`
/// writing samples `first … first + 7`; the same numbers whatever the
/// thread count.
fn in_batches<S: Default>(
    samples: usize,
    threads: usize,
    stop: &(dyn Fn() -> bool + Sync),
    batch: &(dyn Fn(usize, &mut [f64], &mut S) + Sync),
) -> Result<Vec<f64>, McError> {
    let batches = samples.div_ceil(LANES);
    let threads = threads.clamp(1, batches.max(1));
    let mut errors = vec![0.0; batches * LANES];
    std::thread::scope(|scope| {
        let per_thread = batches.div_ceil(threads);
        for (t, chunk) in errors.chunks_mut(per_thread * LANES).enumerate() {
            scope.spawn(move || {
                let mut scratch = S::default();
                for (b, out) in chunk.chunks_mut(LANES).enumerate() {
                    if stop() {
                        return;
                    }
                    batch((t * per_thread + b) * LANES, out, &mut scratch);
                }
            });
        }
    });
    if stop() {
        return Err(McError::Stopped);
    }
    errors.truncate(samples);
    Ok(errors)
}

/// Scratch of one thread of the chain's Monte Carlo check.
#[derive(Default)]
struct ChainScratch {
    chains: Vec<crate::chain::Chain>,
    noise: crate::chain::RunNoise,
    realisation: Vec<f64>,
    outcomes: Vec<crate::chain::Outcome>,
}

/// The Monte Carlo check of a DH chain: every noise factor drawn from
/// N(nominal, (t/3)²) in factor order from stream (seed, DESIGN_STREAM, i),
/// the disturbance of all joints from stream (seed, NOISE_STREAM, i). A
/// sample whose draw is not a physical arm (a mass at or below zero) counts
/// as diverged.
fn chain(
    problem: &DhProblem,
    design: &[f64],
    samples: usize,
    seed: u64,
    threads: usize,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Vec<f64>, McError> {
    use crate::chain::cost::{chain_task, noise_factors, nominal_chain};
    use crate::chain::{simulate_runs, Outcome, Plan};
    use crate::disturbance::fill_ar1_joints;
    if design.len() != problem.variables().len() {
        return Err(McError::Unreachable(crate::chain::cost::wrong_length(
            design,
            problem.variables().len(),
        )));
    }
    let nominal = nominal_chain(problem, design);
    let scheme = crate::scheme::scheme_of(&Problem::Dh(problem.clone()), false);
    let plan = Plan::with_scheme(&nominal, &chain_task(problem), problem.dt, scheme)
        .map_err(|e| McError::Unreachable(e.to_string()))?;
    let factors = noise_factors(problem);
    let measure = problem.task.error;
    let nominal_end = if measure == ErrorMeasure::Spread {
        let mut end = [Outcome::default()];
        simulate_runs(&plan, std::slice::from_ref(&nominal), None, &mut end)
            .map_err(|e| McError::Unreachable(e.to_string()))?;
        let finite = crate::chain::cost::measured(&plan, &end[0], ErrorMeasure::Final, None).is_finite();
        finite.then_some(end[0].final_position)
    } else {
        None
    };
    let disturbed = problem.torque_sigma.iter().any(|&s| s != 0.0);
    let (steps, joints) = (plan.steps(), plan.joints());
    let batch = |first: usize, out: &mut [f64], s: &mut ChainScratch| {
        s.chains.clear();
        let mut physical = [true; LANES];
        for (l, ok) in physical.iter_mut().enumerate() {
            let mut rng = disturbance::stream(seed, DESIGN_STREAM, (first + l) as u32);
            let mut sample = nominal;
            for f in &factors {
                let z: f64 = StandardNormal.sample(&mut rng);
                let centre = nominal.get(f.parameter).unwrap_or(f64::NAN);
                *ok &= sample.set(f.parameter, centre + f.tolerance / 3.0 * z).is_ok();
            }
            *ok &= sample.validate().is_ok();
            s.chains.push(if *ok { sample } else { nominal });
        }
        if disturbed {
            s.noise.reshape(LANES, steps, joints);
            s.realisation.resize(steps * joints, 0.0);
            for l in 0..LANES {
                let mut rng = disturbance::stream(seed, NOISE_STREAM, (first + l) as u32);
                fill_ar1_joints(&mut rng, &problem.torque_sigma, problem.phi, &mut s.realisation);
                // The shape matches by construction.
                let _ = s.noise.set_run(l, &s.realisation);
            }
        }
        s.outcomes.clear();
        s.outcomes.resize(LANES, Outcome::default());
        let noise = disturbed.then_some(&s.noise);
        let simulated = simulate_runs(&plan, &s.chains, noise, &mut s.outcomes).is_ok();
        for (l, slot) in out.iter_mut().enumerate() {
            *slot = if !simulated || !physical[l] {
                f64::INFINITY
            } else {
                crate::chain::cost::measured(&plan, &s.outcomes[l], measure, nominal_end)
            };
        }
    };
    in_batches::<ChainScratch>(samples, threads, stop, &batch)
}

/// The Monte Carlo check of the planar arm.
fn planar(
    problem: &PlanarProblem,
    design: &[f64],
    samples: usize,
    seed: u64,
    threads: usize,
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<Vec<f64>, McError> {
    let nominal = nominal_build(problem, design).ok_or_else(|| {
        McError::Unreachable(crate::chain::cost::wrong_length(
            design,
            4 + problem.control.variables().len(),
        ))
    })?;
    let arm = Design::new(nominal[0], nominal[1], nominal[2], nominal[3]);
    let plan = CommandPlan::new(problem, arm).map_err(|e| McError::Unreachable(e.to_string()))?;
    let factors = planar_factors(problem);
    let nominal_end = if problem.task.error == ErrorMeasure::Spread {
        let mut cost = crate::planar::cost::PlanarCost::new(problem, seed);
        let run = cost
            .nominal_run(design)
            .map_err(|e| McError::Unreachable(e.to_string()))?;
        run.final_error_m.is_finite().then_some(run.end)
    } else {
        None
    };
    let batch = |first: usize, out: &mut [f64], (noise, scratch): &mut (LaneNoise, Vec<[f64; 2]>)| {
        out.copy_from_slice(&batch(
            problem,
            &plan,
            &nominal,
            &factors,
            nominal_end,
            seed,
            first,
            noise,
            scratch,
        ));
    };
    in_batches(samples, threads, stop, &batch)
}

/// The Monte Carlo estimate of an objective's population value and its 95 %
/// confidence interval (normal approximations; order statistics for a
/// quantile). The sample maximum has no population value: no interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Truth {
    pub value: f64,
    pub low: Option<f64>,
    pub high: Option<f64>,
}

/// z of a two-sided 95 % interval.
const Z95: f64 = 1.959963984540054;

/// The truth of `objective` from Monte Carlo errors `e` (sample order):
/// - mean: ē ± z·s/√n;
/// - mean+ks: ē + k·s ± z·√(σ² + k²(μ₄ − σ⁴)/(4σ²) + k·μ₃/σ)/√n (delta
///   method, central moments μ);
/// - quantile q: the type-7 quantile, between order statistics
///   ⌊nq − z√(nq(1−q))⌋ and ⌈nq + z√(nq(1−q))⌉;
/// - sn: mean e² ± z·sd(e²)/√n (m²);
/// - max: the largest error, no interval.
pub fn objective_truth(objective: &robopt_protocol::Objective, e: &[f64]) -> Truth {
    use robopt_protocol::Objective;
    let n = e.len() as f64;
    let infinite = Truth {
        value: f64::INFINITY,
        low: None,
        high: None,
    };
    if e.len() < 2 || e.iter().any(|x| !x.is_finite()) {
        return infinite;
    }
    let mean = e.iter().sum::<f64>() / n;
    let moment = |p: i32| e.iter().map(|x| (x - mean).powi(p)).sum::<f64>() / n;
    let var = e.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
    let around = |value: f64, se: f64| Truth {
        value,
        low: Some(value - Z95 * se),
        high: Some(value + Z95 * se),
    };
    match *objective {
        Objective::Mean => around(mean, (var / n).sqrt()),
        Objective::MeanKs { k } => {
            let (m2, m3, m4) = (moment(2), moment(3), moment(4));
            let sigma = m2.sqrt();
            let v = if sigma > 0.0 {
                m2 + k * k * (m4 - m2 * m2) / (4.0 * m2) + k * m3 / sigma
            } else {
                0.0
            };
            around(mean + k * var.sqrt(), (v.max(0.0) / n).sqrt())
        }
        Objective::Quantile { q } => {
            let mut sorted = e.to_vec();
            sorted.sort_by(f64::total_cmp);
            let half = Z95 * (n * q * (1.0 - q)).sqrt();
            let rank = |r: f64| sorted[(r.clamp(1.0, n) as usize) - 1];
            Truth {
                value: quantile_of_sorted(&sorted, q),
                low: Some(rank((n * q - half).floor())),
                high: Some(rank((n * q + half).ceil())),
            }
        }
        Objective::Sn => {
            let squares: Vec<f64> = e.iter().map(|x| x * x).collect();
            let ms = squares.iter().sum::<f64>() / n;
            let v = squares.iter().map(|x| (x - ms) * (x - ms)).sum::<f64>() / (n - 1.0);
            around(ms, (v / n).sqrt())
        }
        Objective::Max => Truth {
            value: e.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            low: None,
            high: None,
        },
    }
}

impl McStats {
    /// The statistics of Monte Carlo errors (sorted in place).
    pub fn of(errors: &mut [f64]) -> McStats {
        statistics(errors)
    }
}

fn statistics(errors: &mut [f64]) -> McStats {
    let n = errors.len();
    let diverged = errors.iter().filter(|e| !e.is_finite()).count();
    let mean = errors.iter().sum::<f64>() / n as f64;
    let var = if diverged > 0 {
        f64::INFINITY
    } else {
        errors.iter().map(|e| (e - mean) * (e - mean)).sum::<f64>() / (n.max(2) - 1) as f64
    };
    errors.sort_by(f64::total_cmp);
    McStats {
        samples: n,
        diverged,
        mean_m: mean,
        std_m: var.sqrt(),
        p95_m: quantile_of_sorted(errors, 0.95),
        p99_m: quantile_of_sorted(errors, 0.99),
        max_m: errors[n - 1],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_result_does_not_depend_on_the_thread_count() {
        let problem = Problem::default();
        let design = [0.45, 0.4, 2.0, 1.5];
        let one = monte_carlo(&problem, &design, 203, 5, 1).unwrap();
        let three = monte_carlo(&problem, &design, 203, 5, 3).unwrap();
        assert_eq!(one, three);
        assert_eq!(one.samples, 203);
        // The samples are drawn from the seed: another seed, other numbers.
        let other = monte_carlo(&problem, &design, 203, 6, 3).unwrap();
        assert_ne!(one.mean_m, other.mean_m);
    }

    #[test]
    fn without_tolerance_or_noise_every_sample_is_the_nominal_simulation() {
        let problem = robopt_protocol::paper::case("paper:det-cubic").unwrap();
        let design = [0.45, 0.4, 2.0, 1.5];
        let stats = monte_carlo(&problem, &design, 16, 1, 2).unwrap();
        let single = crate::CostModel::new(&problem, 1)
            .evaluate(&design, 0)
            .mean_error_m
            .unwrap();
        assert!(stats.std_m < 1e-18, "{}", stats.std_m);
        assert_eq!(stats.max_m, single);
    }

    #[test]
    fn the_truth_intervals_cover_what_they_estimate() {
        use robopt_protocol::Objective;
        // Errors 1 … 100: mean 50.5, s = 29.0115, se 2.90115.
        let e: Vec<f64> = (1..=100).map(f64::from).collect();
        let t = objective_truth(&Objective::Mean, &e);
        assert_eq!(t.value, 50.5);
        assert!((t.high.unwrap() - t.value - 1.959963984540054 * 2.9011491975882016).abs() < 1e-9);
        // The 0.9 quantile 90.1 between order statistics 84 and 96
        // (90 ∓ 1.96·3 = 84.1, 95.9).
        let t = objective_truth(&Objective::Quantile { q: 0.9 }, &e);
        assert!((t.value - 90.1).abs() < 1e-12);
        assert_eq!((t.low, t.high), (Some(84.0), Some(96.0)));
        // A symmetric sample: μ₃ = 0, so mean+ks's interval is the mean's
        // widened by the spread of s.
        let t = objective_truth(&Objective::MeanKs { k: 1.0 }, &e);
        assert!(t.low.unwrap() < 50.5 + 29.0115 && t.high.unwrap() > 50.5 + 29.0114);
        assert!(objective_truth(&Objective::Max, &e).low.is_none());
        assert_eq!(
            objective_truth(&Objective::Mean, &[1.0, f64::INFINITY]).value,
            f64::INFINITY
        );
    }

    #[test]
    fn statistics_are_the_mean_sample_deviation_and_type_7_percentiles() {
        let mut errors: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        let s = statistics(&mut errors);
        assert_eq!((s.max_m, s.mean_m), (100.0, 50.5));
        // NumPy: np.percentile(np.arange(1, 101), [95, 99]), np.std(…, ddof=1).
        assert!((s.p95_m - 95.05).abs() < 1e-12 && (s.p99_m - 99.01).abs() < 1e-12);
        assert!((s.std_m - 29.011491975882016).abs() < 1e-12, "{}", s.std_m);
    }
}
