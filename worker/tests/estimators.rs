//! The robust-cost estimators against the Monte Carlo truth they estimate,
//! and against each other.

use robopt_protocol::{Estimator, Objective, Problem, Robust};
use robopt_worker::montecarlo::{monte_carlo, monte_carlo_errors_until, objective_truth};
use robopt_worker::CostModel;

fn with(problem: &Problem, robust: Robust) -> Problem {
    let mut p = problem.clone();
    p.set_robust(robust);
    p
}

fn sampling(estimator: Estimator, samples: u32) -> Robust {
    Robust {
        estimator,
        samples: Some(samples),
        ..Robust::default()
    }
}

/// The sampling estimators draw from the distribution the Monte Carlo check
/// draws from (other streams): their mean error agrees with its truth
/// within the two samples' combined uncertainty. The L8's ±3σ corners do
/// not: they cost a design well above its truth.
#[test]
fn sampling_estimators_estimate_the_monte_carlo_truth_and_the_l8_does_not() {
    let problem = robopt_protocol::paper::case("paper:cubic-i").unwrap();
    let design = [0.45, 0.4, 2.0, 1.5];
    let truth = monte_carlo(&problem, &design, 20_000, 1, 2).unwrap();
    let se_truth = truth.std_m / (truth.samples as f64).sqrt();
    for estimator in [Estimator::Mc, Estimator::Lhs, Estimator::Sobol] {
        let evaluation = CostModel::new(&with(&problem, sampling(estimator, 4096)), 1).evaluate(&design, 0);
        let e = &evaluation.run_errors_m;
        assert_eq!(e.len(), 4096);
        let mean = evaluation.cost.unwrap();
        let sd = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (e.len() - 1) as f64).sqrt();
        let se = (sd * sd / e.len() as f64 + se_truth * se_truth).sqrt();
        assert!(
            (mean - truth.mean_m).abs() < 4.0 * se,
            "{estimator}: {mean} against the truth {} (se {se})",
            truth.mean_m
        );
    }
    let l8 = CostModel::new(&problem, 1).evaluate(&design, 0).cost.unwrap();
    assert!(
        l8 > truth.mean_m + 10.0 * se_truth,
        "L8 {l8} against the truth {}",
        truth.mean_m
    );
}

/// The quantile objective of a large Monte Carlo estimator lands inside the
/// truth's order-statistic interval's neighbourhood; the truth interval
/// holds its own point.
#[test]
fn the_truth_of_a_quantile_brackets_a_large_estimate() {
    let problem = robopt_protocol::paper::case("paper:quintic-i").unwrap();
    let design = [0.42, 0.38, 2.5, 1.5];
    let errors = monte_carlo_errors_until(&problem, &design, 20_000, 3, 2, &|| false).unwrap();
    let q = Objective::Quantile { q: 0.9 };
    let truth = objective_truth(&q, &errors);
    let (low, high) = (truth.low.unwrap(), truth.high.unwrap());
    assert!(low <= truth.value && truth.value <= high);
    let robust = Robust {
        objective: q,
        ..sampling(Estimator::Sobol, 8192)
    };
    let estimate = CostModel::new(&with(&problem, robust), 3)
        .evaluate(&design, 0)
        .cost
        .unwrap();
    let width = high - low;
    assert!(
        (estimate - truth.value).abs() < 3.0 * width,
        "{estimate} against {} [{low}, {high}]",
        truth.value
    );
}

/// R replicates simulate each run R times: replicate 0 is the study's
/// realisation, bit for bit; the others are new draws.
#[test]
fn replicate_zero_of_the_l8_is_the_study_cost() {
    let problem = robopt_protocol::paper::case("paper:cubic-v").unwrap();
    let design = [0.4, 0.45, 2.0, 3.0];
    let study = CostModel::new(&problem, 5).evaluate(&design, 0);
    let twice = CostModel::new(
        &with(
            &problem,
            Robust {
                replicates: 2,
                ..Robust::default()
            },
        ),
        5,
    )
    .evaluate(&design, 0);
    assert_eq!(twice.run_errors_m.len(), 16);
    assert_eq!(&twice.run_errors_m[..8], &study.run_errors_m[..]);
    assert_eq!(
        &twice.run_parameters[8..],
        &study.run_parameters[..],
        "the same corners"
    );
    assert_ne!(&twice.run_errors_m[8..], &study.run_errors_m[..]);
}

/// The section's simulation limit counts the array the kernel builds.
#[test]
fn the_protocol_counts_the_arrays_runs_as_the_kernel_builds_them() {
    for k in 0..=32 {
        let kernel = robopt_worker::chain::OrthogonalArray::for_factors(k).unwrap().runs();
        assert_eq!(robopt_protocol::robust::array_runs(k), kernel, "{k} factors");
    }
}
