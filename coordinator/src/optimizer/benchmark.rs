//! The optimizers' benchmark: shifted sphere, ellipsoid, Rosenbrock and
//! Rastrigin in [−5, 5]ⁿ at the CEC competitions' budget of 10 000 · n
//! evaluations, each optimizer from its own default population. The
//! optimizer tests state their targets on it; `robopt bench --optimizers`
//! prints it, and `scripts/optimizers/compare.sh` sets pycma's and pygmo's
//! implementations beside it on the same functions and budgets.

use super::{optimizer_rng, Fitness, OptimizerKind, Point, SearchBox, Start};

/// The box [lo, hi]^d.
pub fn cube(d: usize, lo: f64, hi: f64) -> SearchBox {
    SearchBox {
        lower: vec![lo; d],
        upper: vec![hi; d],
    }
}

/// Rosenbrock's valley, minimum 0 at (1, …, 1).
pub fn rosenbrock(x: &[f64]) -> f64 {
    x.windows(2)
        .map(|w| 100.0 * (w[1] - w[0] * w[0]).powi(2) + (1.0 - w[0]).powi(2))
        .sum()
}

/// Where the test functions have their minimum 0: off the centre of the
/// box, so no method profits from starting there.
fn shifted(x: &[f64]) -> impl Iterator<Item = f64> + '_ {
    x.iter().enumerate().map(|(i, v)| v - (1.0 + 0.1 * i as f64))
}

/// The ellipsoid Σ 10^(6 i/(n−1)) x_i²: condition number 10⁶.
pub fn ellipsoid(x: &[f64]) -> f64 {
    let n = x.len().max(2) as f64 - 1.0;
    shifted(x)
        .enumerate()
        .map(|(i, v)| 10f64.powf(6.0 * i as f64 / n) * v * v)
        .sum()
}

/// Rastrigin's 10 n + Σ (x_i² − 10 cos 2π x_i): 10ⁿ local minima in [−5, 5]ⁿ.
pub fn rastrigin(x: &[f64]) -> f64 {
    shifted(x)
        .map(|v| v * v - 10.0 * (2.0 * std::f64::consts::PI * v).cos() + 10.0)
        .sum()
}

/// The sphere, shifted like the others.
pub fn shifted_sphere(x: &[f64]) -> f64 {
    shifted(x).map(|v| v * v).sum()
}

/// The best fitness and point after spending `budget_nof` evaluations as
/// the run loop does: the first `population` points drawn in the box, each
/// generation costed, the last cut to what is left and not told.
pub fn minimise_nof(
    kind: OptimizerKind,
    bounds: &SearchBox,
    population: usize,
    budget_nof: u64,
    seed: u64,
    objective: impl Fn(&[f64]) -> f64,
) -> (f64, Point) {
    let mut rng = optimizer_rng(seed);
    let initial = (0..population).map(|_| bounds.sample(&mut rng)).collect();
    let start = Start {
        bounds: bounds.clone(),
        initial,
        rng,
        budget_nof,
    };
    let Ok(mut snapshot) = kind.build(&Default::default(), start) else {
        return (f64::NAN, Point::new());
    };
    let optimizer = snapshot.as_optimizer();
    let (mut spent, mut best, mut best_point) = (0u64, f64::INFINITY, Point::new());
    while spent < budget_nof {
        let mut points = optimizer.ask();
        assert!(!points.is_empty(), "{kind} asked for nothing");
        assert!(
            points.iter().all(|p| bounds.contains(p)),
            "{kind}: an asked point left the box"
        );
        let left = (budget_nof - spent) as usize;
        let cut = points.len() > left;
        points.truncate(left);
        let fitness: Vec<Fitness> = points.iter().map(|p| Fitness::feasible(objective(p))).collect();
        for (p, f) in points.iter().zip(&fitness) {
            if f.cost < best {
                (best, best_point) = (f.cost, p.clone());
            }
        }
        spent += points.len() as u64;
        if !cut {
            optimizer.tell(&fitness);
        }
    }
    (best, best_point)
}

/// The benchmark: sphere, ellipsoid, Rosenbrock and Rastrigin in 4 and 10
/// dimensions in [−5, 5]ⁿ, each at the CEC competitions' budget of
/// 10 000 · n evaluations, from the optimizer's own default population.
/// A test function of any dimension.
pub type TestFunction = fn(&[f64]) -> f64;

pub const BENCHMARK: [(&str, TestFunction); 4] = [
    ("sphere", shifted_sphere),
    ("ellipsoid", ellipsoid),
    ("rosenbrock", rosenbrock),
    ("rastrigin", rastrigin),
];

/// The median best value of `kind` on `function` in `n` dimensions over
/// seeds 1..=`seeds`.
pub fn benchmark_median(kind: OptimizerKind, function: TestFunction, n: usize, seeds: u64) -> f64 {
    let mut best = benchmark_runs(kind, function, n, seeds);
    best.sort_by(f64::total_cmp);
    best[best.len() / 2]
}

/// The best value of each seed 1..=`seeds` of `kind` on `function` in `n`
/// dimensions (NaN for a run that failed).
pub fn benchmark_runs(kind: OptimizerKind, function: TestFunction, n: usize, seeds: u64) -> Vec<f64> {
    let bounds = cube(n, -5.0, 5.0);
    (1..=seeds)
        .map(|seed| {
            minimise_nof(
                kind,
                &bounds,
                kind.default_population(n),
                10_000 * n as u64,
                seed,
                function,
            )
            .0
        })
        .collect()
}
