//! `[arm] base`: frame 0 of a DH arm posed in the world. Gravity, the task's
//! points and every reported position are in the world, so an arm and its
//! task turned and moved together cost the same, and report their points
//! turned and moved.

use std::process::{Command, Output};

use serde_json::Value;

fn robopt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robopt"))
        .args(args)
        .output()
        .expect("robopt starts")
}

fn json(output: &Output) -> Value {
    assert!(
        output.status.success(),
        "robopt failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("stdout is JSON")
}

fn problem(base: &str, gravity: [f64; 3], start: [f64; 3], destination: [f64; 3]) -> String {
    format!(
        r#"
[arm]
kind = "dh"
{base}
gravity = [{}, {}, {}]

[[arm.link]]
a = {{ bounds = [0.3, 0.5], tolerance = 1e-4 }}
m = {{ value = 2.0, tolerance = 1e-3 }}
friction = 2.0

[[arm.link]]
a = {{ value = 0.4, tolerance = 1e-4 }}
m = 1.5
friction = 1.0

[task]
start = [{}, {}, {}]
destination = [{}, {}, {}]
ik_seed = [0.2, 0.8]

[disturbance]
torque_sigma = [0.01, 0.01]
"#,
        gravity[0],
        gravity[1],
        gravity[2],
        start[0],
        start[1],
        start[2],
        destination[0],
        destination[1],
        destination[2]
    )
}

#[test]
fn an_arm_and_its_task_turned_and_moved_together_cost_the_same() {
    let dir = tempfile::tempdir().unwrap();
    let (start, destination) = ([0.55, 0.25, 0.0], [0.2, 0.6, 0.0]);
    let plain = dir.path().join("plain.toml");
    std::fs::write(&plain, problem("", [0.0, -9.81, 0.0], start, destination)).unwrap();
    // Yaw 90° about z, then moved by (1, 2, 0.5): x → y, y → −x.
    let turn = |p: [f64; 3]| [-p[1] + 1.0, p[0] + 2.0, p[2] + 0.5];
    let turned = dir.path().join("turned.toml");
    std::fs::write(
        &turned,
        problem(
            "base = { xyz = [1.0, 2.0, 0.5], rpy = [0.0, 0.0, 1.5707963267948966] }",
            [9.81, 0.0, 0.0],
            turn(start),
            turn(destination),
        ),
    )
    .unwrap();
    let (plain, turned) = (plain.to_str().unwrap(), turned.to_str().unwrap());
    let cost = |file: &str| json(&robopt(&["cost", "--problem", file, "--design", "0.45", "--json"]));
    let (a, b) = (cost(plain), cost(turned));
    for (x, y) in a["corner_errors_m"]
        .as_array()
        .unwrap()
        .iter()
        .zip(b["corner_errors_m"].as_array().unwrap())
    {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        assert!((x - y).abs() < 1e-12 + 1e-9 * x, "{x} vs {y}");
    }
    let simulate = |file: &str| json(&robopt(&["simulate", "--problem", file, "--design", "0.45", "--json"]));
    let (a, b) = (simulate(plain), simulate(turned));
    let point = |v: &Value, key: &str| -> [f64; 3] {
        let p: Vec<f64> = v[key].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        [p[0], p[1], p[2]]
    };
    for key in ["final_position", "desired_point"] {
        let (want, got) = (turn(point(&a, key)), point(&b, key));
        for k in 0..3 {
            assert!((want[k] - got[k]).abs() < 1e-12, "{key}: {got:?} vs {want:?}");
        }
    }
    assert!((a["final_error_m"].as_f64().unwrap() - b["final_error_m"].as_f64().unwrap()).abs() < 1e-12);
    // The pose reads back from the problem as run.
    let b_problem = &b["problem"]["arm"]["base"];
    assert_eq!(b_problem["xyz"], serde_json::json!([1.0, 2.0, 0.5]), "{b_problem}");
}

#[test]
fn a_bad_base_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (base, expected) in [
        ("base = [1.0, 2.0]", "arm.base"),
        ("base = { xyz = [1.0, 2.0] }", "arm.base.xyz"),
        (
            "base = { xyz = [0.0, 0.0, 0.0], rpm = [0.0, 0.0, 0.0] }",
            "arm.base.rpm",
        ),
    ] {
        let file = dir.path().join("bad.toml");
        std::fs::write(
            &file,
            problem(base, [0.0, -9.81, 0.0], [0.55, 0.25, 0.0], [0.2, 0.6, 0.0]),
        )
        .unwrap();
        let out = robopt(&["cost", "--problem", file.to_str().unwrap(), "--design", "0.45"]);
        assert_eq!(out.status.code(), Some(2));
        let message = String::from_utf8_lossy(&out.stderr);
        assert!(message.contains(expected), "{message}");
    }
}
