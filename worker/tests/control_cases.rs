//! docs/model.md §8 against `data/control_cases.json`: values computed by an
//! independent implementation of the controller (zero-order hold, PD, torque
//! limits), the integrators with substeps, the hold at the destination and
//! the four error measures, over a chain whose dynamics agree with
//! Pinocchio. Every problem goes through the problem-file reader; the
//! simulations, the costs and the nominal errors through the cost model the
//! commands use.

use robopt_protocol::Problem;
use robopt_worker::chain::cost::{chain_task, nominal_chain};
use robopt_worker::chain::{self, Parameter, Plan};
use robopt_worker::scheme::scheme_of;
use robopt_worker::CostModel;
use serde_json::Value;

fn cases() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/control_cases.json");
    serde_json::from_str(&std::fs::read_to_string(path).expect("the reference file")).expect("JSON")
}

fn numbers(v: &Value) -> Vec<f64> {
    v.as_array()
        .expect("an array")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect()
}

/// Simulations agree to 1e-9 m + 1e-7 relative.
fn assert_close(what: &str, got: f64, want: f64) {
    assert!(
        (got - want).abs() <= 1e-9 + 1e-7 * want.abs(),
        "{what}: {got:e} against the reference {want:e} (difference {:e})",
        got - want
    );
}

#[test]
fn every_controlled_simulation_agrees_in_every_measure() {
    let cases = cases();
    let simulations = cases["simulate"].as_array().unwrap();
    assert_eq!(simulations.len(), 21);
    for case in simulations {
        let label = case["label"].as_str().unwrap();
        let problem = Problem::from_json(&case["problem"]).unwrap_or_else(|e| panic!("{label}: {e}"));
        let Problem::Dh(dh) = &problem else {
            panic!("{label}: a DH problem")
        };
        let nominal = nominal_chain(dh, &[]);
        let plan = Plan::with_scheme(&nominal, &chain_task(dh), dh.dt, scheme_of(&problem, true)).unwrap();
        assert_eq!(plan.steps(), case["steps"].as_u64().unwrap() as usize, "{label}: N + M");
        let mut actual = nominal;
        for (name, value) in case["actual"].as_object().unwrap() {
            actual = actual
                .with(Parameter::parse(name).unwrap(), value.as_f64().unwrap())
                .unwrap();
        }
        // Some cases drive the arm with n_k[j] = A_j sin(ω_j k dt + φ_j), the
        // others without a disturbance (null).
        let formula = &case["torque_noise_formula"];
        let n = dh.joints();
        let noise: Option<Vec<f64>> = (!formula.is_null()).then(|| {
            let (a, omega, phase) = (
                numbers(&formula["A"]),
                numbers(&formula["omega"]),
                numbers(&formula["phi"]),
            );
            (0..plan.steps() * n)
                .map(|i| {
                    let (k, j) = (i / n, i % n);
                    a[j] * (omega[j] * k as f64 * dh.dt + phase[j]).sin()
                })
                .collect()
        });
        let run = chain::simulate(&plan, &actual, noise.as_deref()).unwrap();
        let nominal_end = chain::simulate(&plan, &nominal, None).unwrap().final_position;
        assert_close(
            &format!("{label}: final_error_m"),
            run.final_error_m,
            case["final_error_m"].as_f64().unwrap(),
        );
        assert_close(
            &format!("{label}: path_rms_m"),
            run.path_rms_m.unwrap(),
            case["path_rms_m"].as_f64().unwrap(),
        );
        assert_close(
            &format!("{label}: path_max_m"),
            run.path_max_m.unwrap(),
            case["path_max_m"].as_f64().unwrap(),
        );
        assert_close(
            &format!("{label}: spread_m"),
            chain::distance(run.final_position, nominal_end),
            case["spread_m"].as_f64().unwrap(),
        );
        for (j, want) in numbers(&case["final_q"]).into_iter().enumerate() {
            assert_close(&format!("{label}: final_q[{j}]"), run.final_q()[j], want);
        }
    }
}

/// One cost case: its design's run errors, mean and nominal error.
fn check_cost(label: &str, problem: &Problem, design: &[f64], case: &Value) {
    let evaluation = CostModel::new(problem, 1).evaluate(design, 0);
    let want = numbers(&case["run_errors_m"]);
    assert_eq!(evaluation.run_errors_m.len(), want.len(), "{label}: runs");
    for (r, (got, want)) in evaluation.run_errors_m.iter().zip(&want).enumerate() {
        assert_close(&format!("{label}: run {r}"), *got, *want);
    }
    assert_close(
        &format!("{label}: mean"),
        evaluation.mean_error_m.unwrap(),
        case["mean_error_m"].as_f64().unwrap(),
    );
    assert_close(
        &format!("{label}: nominal error"),
        evaluation.nominal_error_m.unwrap(),
        case["nominal_error_m"].as_f64().unwrap(),
    );
}

#[test]
fn every_chain_cost_and_nominal_error_agrees() {
    let cases = cases();
    for case in cases["costs"].as_array().unwrap() {
        let label = case["label"].as_str().unwrap();
        let problem = Problem::from_json(&case["problem"]).unwrap_or_else(|e| panic!("{label}: {e}"));
        let array = CostModel::new(&problem, 1)
            .evaluate(&numbers(&case["designs"][0]["design"]), 0)
            .array;
        assert_eq!(array, case["array"].as_str().unwrap(), "{label}: the array");
        for design in case["designs"].as_array().unwrap() {
            check_cost(label, &problem, &numbers(&design["design"]), design);
        }
    }
}

#[test]
fn every_planar_cost_and_nominal_error_agrees() {
    let cases = cases();
    for case in cases["planar"].as_array().unwrap() {
        let label = case["label"].as_str().unwrap();
        let problem = Problem::from_json(&case["problem"]).unwrap_or_else(|e| panic!("{label}: {e}"));
        let design = numbers(&case["design"]);
        let evaluation = CostModel::new(&problem, 1).evaluate(&design, 0);
        assert_eq!(evaluation.array, case["array"].as_str().unwrap(), "{label}: the array");
        let factors: Vec<String> = case["factors"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f.as_str().unwrap().to_string())
            .collect();
        assert_eq!(evaluation.parameter_names, factors, "{label}: the factors");
        check_cost(label, &problem, &design, case);
    }
}
