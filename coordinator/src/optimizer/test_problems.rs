//! Known minima for testing the optimizers without physics.
pub use super::benchmark::*;
use super::*;

pub fn sphere(x: &[f64]) -> f64 {
    x.iter().map(|v| v * v).sum()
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
    let budget_nof = (np * (generations + 1)) as u64;
    let start = Start {
        bounds: bounds.clone(),
        initial,
        rng,
        budget_nof,
    };
    let mut snapshot = kind.build(&Default::default(), start).unwrap();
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

/// Minimises `objective` over [lo, hi]^d with `np` members for `generations`
/// under `seed`, asserts that the best cost ends below `target`, and returns
/// the best point.
#[allow(clippy::too_many_arguments)]
pub fn assert_reaches(
    kind: OptimizerKind,
    name: &str,
    objective: fn(&[f64]) -> f64,
    (d, lo, hi): (usize, f64, f64),
    np: usize,
    generations: usize,
    seed: u64,
    target: f64,
) -> Point {
    let (best, point) = minimise(kind, cube(d, lo, hi), np, generations, seed, |x| {
        Fitness::feasible(objective(x))
    });
    assert!(best.cost < target, "{kind} on {name}: {} at {point:?}", best.cost);
    point
}

/// Asserts `kind`'s median over 5 seeds on each benchmark function is below
/// its target: 1e-8 (the CEC convention for "solved") on sphere and
/// ellipsoid, `rosenbrock` and `rastrigin` as given per dimension.
pub fn assert_meets_targets(kind: OptimizerKind, targets: [(usize, f64, f64); 2]) {
    for (n, rosenbrock_target, rastrigin_target) in targets {
        for (name, function) in BENCHMARK {
            let target = match name {
                "rosenbrock" => rosenbrock_target,
                "rastrigin" => rastrigin_target,
                _ => 1e-8,
            };
            let mut runs = benchmark_runs(kind, function, n, 5);
            assert!(
                runs.iter().all(|v| v.is_finite()),
                "{kind} on {name} in {n} D: a run failed: {runs:?}"
            );
            runs.sort_by(f64::total_cmp);
            let median = runs[2];
            assert!(
                median <= target,
                "{kind} on {name} in {n} D: median {median:e} > target {target:e}"
            );
        }
    }
}

/// Prints the medians (`cargo test --release -p robopt-coordinator
/// benchmark_table -- --ignored --nocapture`), from which the targets of
/// the tests were set.
#[test]
#[ignore]
fn benchmark_table() {
    // The same as `robopt bench --optimizers`.
    for &kind in OptimizerKind::ALL {
        for n in [4, 10] {
            let medians: Vec<String> = BENCHMARK
                .iter()
                .map(|&(name, f)| format!("{name} {:.3e}", benchmark_median(kind, f, n, 5)))
                .collect();
            println!("{kind} {n}D: {}", medians.join("  "));
        }
    }
}
