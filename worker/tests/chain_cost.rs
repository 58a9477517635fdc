//! The cost of DH problems as a user's problem file gives them: the
//! reference problems of `data/serial_cases.json` through the problem reader
//! and the cost model; the planar 2R written as a chain against the planar
//! model, disturbance included; the n-joint disturbance against the 2-joint
//! one; runs costed in any grouping; feasibility; Monte Carlo.

use robopt_protocol::{paper, Problem};
use robopt_worker::disturbance::fill_ar1_joints;
use robopt_worker::montecarlo::monte_carlo;
use robopt_worker::{disturbance, CostModel};
use serde_json::Value;

fn cases() -> Value {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/serial_cases.json"))
        .expect("the serial reference cases");
    serde_json::from_str(&text).expect("JSON")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// A problem of the reference file, read as if from a problem file.
fn problem_of(json: &Value) -> Problem {
    let table: toml::Table = toml::Table::try_from(json.clone()).expect("TOML-shaped JSON");
    Problem::from_table(table).expect("a valid problem")
}

#[test]
fn the_reference_problems_cost_as_the_reference_says() {
    let cases = cases();
    for case in cases["problems"].as_array().unwrap() {
        let label = case["label"].as_str().unwrap();
        let problem = problem_of(&case["problem"]);
        let names: Vec<String> = problem.variable_names();
        let want: Vec<String> = case["design_names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|n| n.as_str().unwrap().to_string())
            .collect();
        assert_eq!(names, want, "{label}");
        for design in case["designs"].as_array().unwrap() {
            let x = numbers(&design["design"]);
            let evaluation = CostModel::new(&problem, 1).evaluate(&x, 0);
            assert_eq!(
                evaluation.feasibility.is_feasible(),
                design["feasible"].as_bool().unwrap(),
                "{label} {x:?}: {:?}",
                evaluation.feasibility.reasons
            );
            if design["feasible"] == false {
                continue;
            }
            assert_eq!(evaluation.array, case["array"].as_str().unwrap(), "{label}");
            let columns: Vec<usize> = numbers(&case["columns"]).iter().map(|&c| c as usize).collect();
            assert_eq!(evaluation.columns, columns, "{label}");
            let want_runs = numbers(&design["run_errors_m"]);
            assert_eq!(evaluation.run_errors_m.len(), want_runs.len(), "{label}");
            let joint_space = case["problem"]["task"].get("start_q").is_some();
            for (r, (got, want)) in evaluation.run_errors_m.iter().zip(&want_runs).enumerate() {
                // docs/model.md §7 "Agreement to expect": 1e-13 m (or 1e-11 relative)
                // for joint-space tasks, about 1e-9 relative through the IK.
                let tolerance = if joint_space {
                    1e-13f64.max(1e-11 * want)
                } else {
                    1e-9 * want
                };
                assert!((got - want).abs() <= tolerance, "{label} run {r}: {got} vs {want}");
            }
            for (r, (got, want)) in evaluation
                .run_parameters
                .iter()
                .zip(design["run_parameters"].as_array().unwrap())
                .enumerate()
            {
                let want = numbers(want);
                for (g, w) in got.iter().zip(&want) {
                    assert!(
                        (g - w).abs() <= 1e-15 * w.abs().max(1.0),
                        "{label} run {r}: {got:?} vs {want:?}"
                    );
                }
            }
            let mean = design["mean_error_m"].as_f64().unwrap();
            let got = evaluation.mean_error_m.unwrap();
            assert!((got - mean).abs() <= 1e-9 * mean, "{label}: {got} vs {mean}");
        }
    }
}

#[test]
fn the_joint_disturbance_of_two_joints_is_the_planar_one() {
    let sigma = [0.01, 0.03];
    for (seed, run, replicate) in [(1u64, 0u32, 0u32), (9, 5, 17)] {
        let planar = disturbance::realisation(seed, run, replicate, sigma, 0.8, 400);
        let mut joints = vec![0.0; 800];
        fill_ar1_joints(&mut disturbance::stream(seed, run, replicate), &sigma, 0.8, &mut joints);
        let flat: Vec<f64> = planar.iter().flatten().copied().collect();
        assert_eq!(joints, flat);
    }
}

/// The built-in study case as a DH problem: n = 2, a = (l1, l2), gravity
/// along −y, the same tolerances (key-major a1, a2, m1, m2 = l1, l2, m1, m2,
/// so the same L8 columns) and disturbance, joint-space endpoints from the
/// planar IK.
fn planar_as_chain(case: &str) -> (Problem, Problem, Vec<f64>) {
    let planar = paper::planar_case(case).unwrap();
    let design = [0.43, 0.38, 2.4, 1.6];
    let q = |p: [f64; 2]| {
        robopt_worker::planar::kinematics::inverse_kinematics(design[0], design[1], p, planar.task.elbow_sign).unwrap()
    };
    let (qs, qf) = (q(planar.task.start), q(planar.task.destination));
    let t = planar.tolerance.as_array();
    let s = &planar.simulation;
    let d = &planar.disturbance;
    let link = |i: usize| {
        format!(
            "[[arm.link]]\na = {{ bounds = [0.2, 0.6], tolerance = {} }}\nm = {{ bounds = [1.0, 5.0], tolerance = {} }}\nfriction = {}\n",
            t[i],
            t[i + 2],
            s.friction[i]
        )
    };
    let toml = format!(
        "[arm]\nkind = \"dh\"\ngravity = [0.0, {}, 0.0]\n{}{}[task]\ntrajectory = \"{}\"\nduration = {}\nstart_q = [{}, {}]\n\
         destination_q = [{}, {}]\n[disturbance]\ntorque_sigma = [{}, {}]\nphi = {}\ncommon_random_numbers = {}\n\
         [simulation]\ndt = {}\n",
        -s.gravity,
        link(0),
        link(1),
        planar.task.trajectory,
        planar.task.duration,
        qs[0],
        qs[1],
        qf[0],
        qf[1],
        d.torque_sigma[0],
        d.torque_sigma[1],
        d.phi,
        d.common_random_numbers.to_toml(),
        s.dt
    );
    let chain = Problem::from_toml(&toml).expect("the chain problem");
    (Problem::Planar(planar), chain, design.to_vec())
}

#[test]
fn the_planar_2r_as_a_chain_costs_what_the_planar_model_costs_disturbance_included() {
    for case in ["paper:cubic-i", "paper:quintic-i", "paper:det-cubic"] {
        let (planar, chain, design) = planar_as_chain(case);
        for seed in [1, 4] {
            let a = CostModel::new(&planar, seed).evaluate(&design, 0);
            let b = CostModel::new(&chain, seed).evaluate(&design, 0);
            assert_eq!(a.run_errors_m.len(), b.run_errors_m.len(), "{case}");
            assert_eq!(b.array, if a.array == "nominal" { "nominal" } else { "L8" });
            for (r, (x, y)) in a.run_errors_m.iter().zip(&b.run_errors_m).enumerate() {
                assert!(
                    (x - y).abs() <= 1e-13f64.max(1e-11 * x),
                    "{case} seed {seed} run {r}: {x} vs {y}"
                );
            }
            assert_eq!(a.run_parameters, b.run_parameters, "{case}: the corners");
        }
    }
}

#[test]
fn every_estimator_costs_the_planar_2r_as_a_chain_as_the_planar_model_does() {
    use robopt_protocol::{Estimator, Objective, Robust};
    let (planar, chain, design) = planar_as_chain("paper:cubic-iii");
    for (estimator, samples) in [
        (Estimator::FullFactorial, None),
        (Estimator::Mc, Some(12)),
        (Estimator::Lhs, Some(9)),
        (Estimator::Sobol, Some(16)),
    ] {
        let robust = Robust {
            estimator,
            samples,
            replicates: 2,
            objective: Objective::MeanKs { k: 1.5 },
        };
        let (mut a, mut b) = (planar.clone(), chain.clone());
        a.set_robust(robust);
        b.set_robust(robust);
        let x = CostModel::new(&a, 3).evaluate(&design, 0);
        let y = CostModel::new(&b, 3).evaluate(&design, 0);
        assert_eq!(x.run_errors_m.len(), y.run_errors_m.len(), "{estimator}");
        assert_eq!(x.run_parameters, y.run_parameters, "{estimator}: the same points");
        let (cx, cy) = (x.cost.unwrap(), y.cost.unwrap());
        assert!((cx - cy).abs() <= 1e-11 * cx, "{estimator}: {cx} vs {cy}");
    }
}

#[test]
fn runs_costed_in_any_grouping_give_the_same_bits() {
    let problem = Problem::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/ur5-like-6r.toml").as_ref())
        .expect("the example");
    let design = [-0.425, -0.392, 0.089, 8.0, 2.3];
    let mut model = CostModel::new(&problem, 7);
    assert_eq!(model.runs(), 64);
    let whole = model.evaluate(&design, 0);
    assert_eq!(whole.array, "L64");
    assert_eq!(whole.parameter_names.len(), 18);
    assert!(whole.mean_error_m.is_some(), "{:?}", whole.feasibility);
    // As the pool splits a job: items of up to 8 runs, in any order.
    for chunk in [vec![63, 0, 17], vec![5], (40..48).collect()] {
        let mut out = vec![0.0; chunk.len()];
        CostModel::new(&problem, 7)
            .corner_errors(&design, 0, &chunk, &mut out)
            .unwrap();
        for (&run, got) in chunk.iter().zip(&out) {
            assert_eq!(got.to_bits(), whole.run_errors_m[run].to_bits(), "run {run}");
        }
    }
    // Fresh noise: replicate 0 is the common realisation, others differ.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/ur5-like-6r.toml"))
        .unwrap()
        .replace("phi = 0.8", "phi = 0.8\ncommon_random_numbers = false");
    let fresh = Problem::from_toml(&text).unwrap();
    let mut fresh_model = CostModel::new(&fresh, 7);
    assert_eq!(fresh_model.evaluate(&design, 0).run_errors_m, whole.run_errors_m);
    assert_ne!(fresh_model.evaluate(&design, 3).run_errors_m, whole.run_errors_m);
}

#[test]
fn infeasible_designs_say_why() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/planar-3r.toml");
    let problem = Problem::from_file(path.as_ref()).unwrap();
    let model = CostModel::new(&problem, 1);
    // Too short to reach (0.55, 0.25, 0): unreachable, not simulated.
    let short = model.feasibility(&[0.2, 0.2, 0.2, 2.0, 2.0, 2.0]);
    assert!(!short.is_feasible() && short.unreachable.is_some(), "{short:?}");
    assert!(short.violation > 0.0);
    // Outside the bounds, reachable: infeasible by the bound.
    let wide = model.feasibility(&[0.3, 0.3, 0.25, 2.0, 1.5, 4.5]);
    assert!(wide.reasons.iter().any(|r| r.contains("m3 = 4.5")), "{wide:?}");
    assert!(model.feasibility(&[0.3, 0.3, 0.25, 2.0, 1.5, 1.0]).is_feasible());
    // A mass (out of its bounds) that its tolerance would take below zero
    // at a corner; the file itself may not allow that within the bounds.
    let check = model.feasibility(&[0.3, 0.3, 0.25, 0.0005, 1.5, 1.0]);
    assert!(
        check.reasons.iter().any(|r| r.contains("m1") && r.contains("positive")),
        "{check:?}"
    );
    let text = std::fs::read_to_string(path).unwrap().replacen(
        "m = { bounds = [1.0, 4.0], tolerance = 1e-3 }",
        "m = { value = 0.001, tolerance = 0.002 }",
        1,
    );
    let refused = Problem::from_toml(&text).unwrap_err().to_string();
    assert!(refused.contains("arm.link[1].m"), "{refused}");
    // Joint limits at the configurations the IK finds.
    let text = std::fs::read_to_string(path).unwrap().replacen(
        "friction = 1.0",
        "friction = 1.0\njoint_limits = [-0.1, 0.1]",
        1,
    );
    let limited = Problem::from_toml(&text).unwrap();
    let check = CostModel::new(&limited, 1).feasibility(&[0.3, 0.3, 0.25, 2.0, 1.5, 1.0]);
    assert!(
        check.reasons.iter().any(|r| r.contains("q3") && r.contains("limits")),
        "{check:?}"
    );
}

#[test]
fn the_chain_monte_carlo_is_independent_of_threads_and_matches_the_nominal_run_without_noise() {
    let problem =
        Problem::from_file(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/elbow-3r.toml").as_ref()).unwrap();
    let design = [0.4, 0.35, 2.5, 1.5];
    let one = monte_carlo(&problem, &design, 37, 5, 1).unwrap();
    let two = monte_carlo(&problem, &design, 37, 5, 2).unwrap();
    assert_eq!(one, two);
    assert_eq!((one.samples, one.diverged), (37, 0));
    // The corner estimate and the Monte Carlo mean are of one size.
    let corners = CostModel::new(&problem, 5).evaluate(&design, 0).mean_error_m.unwrap();
    assert!(
        one.mean_m > 0.2 * corners && one.mean_m < 5.0 * corners,
        "{} vs {corners}",
        one.mean_m
    );
    // No tolerance and no disturbance: every sample is the one nominal run.
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/elbow-3r.toml"))
        .unwrap()
        .replace(", tolerance = 1e-4", "")
        .replace(", tolerance = 1e-3", "")
        .replace("torque_sigma = [0.01, 0.01, 0.01]", "torque_sigma = [0.0, 0.0, 0.0]");
    let exact = Problem::from_toml(&text).unwrap();
    assert!(exact.is_deterministic());
    let stats = monte_carlo(&exact, &design, 9, 1, 2).unwrap();
    let single = CostModel::new(&exact, 1).evaluate(&design, 0);
    assert_eq!(single.array, "nominal");
    assert_eq!(stats.max_m, single.mean_error_m.unwrap());
    assert!(stats.std_m < 1e-18, "{}", stats.std_m);
}
