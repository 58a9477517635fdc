//! The problems of the reference values of docs/model.md §8
//! (`worker/tests/data/control_cases.json`): every case's "problem" is the
//! JSON form of a problem file and loads through the problem reader with
//! its validation, reads as it is written, and reads back from its own JSON;
//! the chain and planar costs' design variables and noise factors are the
//! file's "design_names" and "factors".

use robopt_protocol::dh::Param;
use robopt_protocol::Problem;
use serde_json::Value;

fn cases() -> Value {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../worker/tests/data/control_cases.json");
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{path}: {e}"))
}

fn names(value: &Value) -> Vec<String> {
    value
        .as_array()
        .expect("a list of names")
        .iter()
        .map(|name| name.as_str().expect("a name").to_string())
        .collect()
}

/// A gain as the JSON gives it.
fn gain(value: &Value) -> Param {
    if let Some(x) = value.as_f64() {
        return Param::Fixed {
            value: x,
            tolerance: 0.0,
        };
    }
    let tolerance = value.get("tolerance").and_then(Value::as_f64).unwrap_or(0.0);
    match (value.get("value"), value.get("bounds")) {
        (Some(x), None) => Param::Fixed {
            value: x.as_f64().unwrap(),
            tolerance,
        },
        (None, Some(bounds)) => Param::Design {
            bounds: [bounds[0].as_f64().unwrap(), bounds[1].as_f64().unwrap()],
            tolerance,
        },
        _ => panic!("a gain {value}"),
    }
}

/// The §8 keys of `problem` are those of its JSON `json`.
fn reads_as_written(label: &str, problem: &Problem, json: &Value) {
    let simulation = &json["simulation"];
    assert_eq!(problem.integrator().name(), simulation["integrator"], "{label}");
    assert_eq!(
        u64::from(problem.substeps()),
        simulation["substeps"].as_u64().unwrap(),
        "{label}"
    );
    assert_eq!(problem.dt(), simulation["dt"].as_f64().unwrap(), "{label}");
    let task = &json["task"];
    assert_eq!(problem.settle(), task["settle"].as_f64().unwrap(), "{label}");
    assert_eq!(problem.error_measure().name(), task["error"], "{label}");
    assert_eq!(
        problem.hold_steps(),
        (problem.settle() / problem.dt()).round() as usize,
        "{label}"
    );
    let control = &json["control"];
    let given = problem.control();
    assert_eq!(given.kind.name(), control["kind"], "{label}");
    for (key, read) in [("kp", &given.kp), ("kd", &given.kd)] {
        let expected: Vec<Param> = control
            .get(key)
            .map(|list| list.as_array().unwrap().iter().map(gain).collect())
            .unwrap_or_default();
        assert_eq!(read, &expected, "{label}: {key}");
    }
    let limits = control.get("torque_limit").map(|list| {
        list.as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect::<Vec<_>>()
    });
    assert_eq!(given.torque_limit, limits, "{label}");
}

#[test]
fn every_reference_problem_loads_and_reads_as_written() {
    let cases = cases();
    let mut seen = 0;
    for group in ["simulate", "costs", "planar"] {
        let list = cases[group].as_array().unwrap_or_else(|| panic!("no {group:?} cases"));
        assert!(!list.is_empty(), "{group}");
        for case in list {
            let label = format!("{group}: {}", case["label"]);
            let json = &case["problem"];
            let problem = Problem::from_json(json).unwrap_or_else(|e| panic!("{label}: {e}"));
            problem.validate().unwrap();
            assert_eq!(
                problem.kind(),
                if group == "planar" { "planar-2r" } else { "dh" },
                "{label}"
            );
            reads_as_written(&label, &problem, json);
            assert_eq!(Problem::from_json(&problem.to_json()).unwrap(), problem, "{label}");
            assert_eq!(Problem::from_toml(&problem.to_toml()).unwrap(), problem, "{label}");
            seen += 1;
        }
    }
    assert_eq!(seen, 21 + 6 + 4);
}

#[test]
fn the_costs_design_variables_and_noise_factors_are_the_references() {
    let cases = cases();
    for group in ["costs", "planar"] {
        for case in cases[group].as_array().unwrap() {
            let label = format!("{group}: {}", case["label"]);
            let problem = Problem::from_json(&case["problem"]).unwrap_or_else(|e| panic!("{label}: {e}"));
            assert_eq!(problem.variable_names(), names(&case["design_names"]), "{label}");
            assert_eq!(problem.noise_factor_names(), names(&case["factors"]), "{label}");
            assert_eq!(problem.noise_factor_count(), names(&case["factors"]).len(), "{label}");
        }
    }
}
