//! Agreement with the independently computed reference values of
//! `tests/data/reference_cases.json` (Pinocchio, docs/model.md §6): dynamics to
//! 1e-12 relative, whole simulations and L8 costs to 1e-9 m.

use std::path::PathBuf;

use nalgebra::Vector2;
use robopt_protocol::{Design, PlanarProblem, Problem, Task, Tolerance, Trajectory};
use robopt_worker::{simulate, Arm, CommandPlan, CostModel};
use serde_json::Value;

/// `worker/tests/data/reference_cases.json`, a copy of the oracle's file
/// (see the README's "Reference values").
fn reference_cases() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/reference_cases.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("reference cases are JSON")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

fn vec2(v: &Value) -> Vector2<f64> {
    let n = numbers(v);
    assert_eq!(n.len(), 2);
    Vector2::new(n[0], n[1])
}

fn design(v: &Value) -> Design {
    let n = numbers(v);
    Design::new(n[0], n[1], n[2], n[3])
}

fn task(v: &Value) -> Task {
    let point = |key: &str| {
        let n = numbers(&v[key]);
        [n[0], n[1]]
    };
    Task {
        trajectory: match v["trajectory"].as_str() {
            Some("cubic") => Trajectory::Cubic,
            Some("quintic") => Trajectory::Quintic,
            other => panic!("unknown trajectory {other:?}"),
        },
        start: point("start"),
        destination: point("destination"),
        duration: v["duration"].as_f64().unwrap(),
        elbow_sign: v["elbow_sign"].as_i64().unwrap() as i32,
        ..Task::default()
    }
}

fn assert_close(what: &str, got: f64, want: f64, tolerance: f64) {
    assert!(
        (got - want).abs() <= tolerance,
        "{what}: got {got:e}, reference {want:e}, |diff| {:e} > {tolerance:e}",
        (got - want).abs()
    );
}

#[test]
fn dynamics_agree_with_the_reference_to_1e12_relative() {
    let cases = reference_cases();
    let cases = cases["dynamics"].as_array().unwrap();
    assert!(cases.len() >= 100);
    let settings = robopt_protocol::SimulationSettings::default();
    for (i, case) in cases.iter().enumerate() {
        let arm = Arm::new(design(&case["design"]), &settings);
        let (q, qd) = (vec2(&case["q"]), vec2(&case["qd"]));
        let tau = arm.inverse_dynamics(q, qd, vec2(&case["qdd"]));
        let want = vec2(&case["tau"]);
        let qdd = arm.forward_dynamics(q, qd, vec2(&case["tau_applied"]));
        let want_qdd = vec2(&case["qdd_from_tau_applied"]);
        for j in 0..2 {
            assert_close(&format!("case {i} tau[{j}]"), tau[j], want[j], 1e-12 * want.amax());
            assert_close(
                &format!("case {i} qdd[{j}]"),
                qdd[j],
                want_qdd[j],
                1e-12 * want_qdd.amax(),
            );
        }
    }
}

#[test]
fn whole_simulations_agree_with_the_reference_to_1e9_m() {
    let cases = reference_cases();
    let cases = cases["simulate"].as_array().unwrap();
    assert!(cases.len() >= 12);
    let mut with_noise = 0;
    for (i, case) in cases.iter().enumerate() {
        let problem = PlanarProblem {
            task: task(&case["task"]),
            ..PlanarProblem::default()
        };
        let plan = CommandPlan::new(&problem, design(&case["nominal"])).unwrap();
        let arm = Arm::new(design(&case["actual"]), &problem.simulation);
        let noise: Option<Vec<[f64; 2]>> = case.get("torque_noise").map(|rows| {
            rows.as_array()
                .unwrap()
                .iter()
                .map(|r| {
                    let n = numbers(r);
                    [n[0], n[1]]
                })
                .collect()
        });
        if let Some(noise) = &noise {
            assert_eq!(noise.len(), problem.steps(), "case {i}: one disturbance row per step");
            with_noise += 1;
        }
        let outcome = simulate(&plan, &arm, noise.as_deref());
        let q_want = vec2(&case["final_q"]);
        let qd_want = vec2(&case["final_qd"]);
        let p_want = vec2(&case["final_position"]);
        for j in 0..2 {
            assert_close(&format!("case {i} final_q[{j}]"), outcome.final_q[j], q_want[j], 1e-9);
            assert_close(
                &format!("case {i} final_qd[{j}]"),
                outcome.final_qd[j],
                qd_want[j],
                1e-9,
            );
            assert_close(
                &format!("case {i} final_position[{j}]"),
                outcome.final_position[j],
                p_want[j],
                1e-9,
            );
        }
        assert_close(
            &format!("case {i} final_error_m"),
            outcome.final_error_m,
            case["final_error_m"].as_f64().unwrap(),
            1e-9,
        );
    }
    assert!(
        with_noise > 0,
        "the reference holds cases with a given torque disturbance"
    );
}

#[test]
fn l8_robust_costs_agree_with_the_reference_to_1e9_m() {
    let cases = reference_cases();
    let cases = cases["robust_cost_without_torque_noise"].as_array().unwrap();
    assert!(cases.len() >= 6);
    for (i, case) in cases.iter().enumerate() {
        assert_eq!(numbers(&case["l8_columns"]), vec![1.0, 2.0, 4.0, 7.0]);
        let tol = numbers(&case["tolerance"]);
        let mut problem = PlanarProblem {
            task: task(&case["task"]),
            tolerance: Tolerance {
                l1: tol[0],
                l2: tol[1],
                m1: tol[2],
                m2: tol[3],
            },
            ..PlanarProblem::default()
        };
        problem.disturbance.torque_sigma = [0.0, 0.0];
        let evaluation = CostModel::new(&Problem::Planar(problem), 0).evaluate(&design(&case["design"]).to_array(), 0);
        let want_designs = case["corner_designs"].as_array().unwrap();
        let want_errors = numbers(&case["corner_errors_m"]);
        assert_eq!((evaluation.array.as_str(), evaluation.run_parameters.len()), ("L8", 8));
        for (r, (got, want)) in evaluation.run_parameters.iter().zip(want_designs).enumerate() {
            for (p, (g, w)) in got.iter().zip(numbers(want)).enumerate() {
                assert_close(&format!("case {i} corner {r} parameter {p}"), *g, w, 1e-15);
            }
            assert_close(
                &format!("case {i} corner {r} error"),
                evaluation.run_errors_m[r],
                want_errors[r],
                1e-9,
            );
        }
        assert_close(
            &format!("case {i} mean"),
            evaluation.mean_error_m.unwrap(),
            case["mean_error_m"].as_f64().unwrap(),
            1e-9,
        );
    }
}
