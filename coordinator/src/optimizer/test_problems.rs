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
    let mut snapshot = kind.build(&Default::default(), bounds.clone(), initial, rng).unwrap();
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
