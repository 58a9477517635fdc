//! docs/model.md §8 at the command line: the settings of the controller,
//! the integrator and the error measure refused by name (exit 2, nothing
//! written), an unstable loop refused with a stable setting that works,
//! the nominal error beside every cost with its one warning, and
//! `simulate` reporting every measure.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn robopt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robopt"))
        .args(args)
        .output()
        .expect("robopt starts")
}

fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("robopt-control-{name}-"))
        .tempdir()
        .expect("a scratch folder")
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path.to_string_lossy().into_owned()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

fn json(output: &Output) -> Value {
    assert!(output.status.success(), "robopt failed: {}", stderr(output));
    serde_json::from_slice(&output.stdout).expect("stdout is JSON")
}

#[track_caller]
fn assert_refused(output: &Output, expected: &[&str]) {
    assert_eq!(output.status.code(), Some(2), "exit code; stderr: {}", stderr(output));
    assert!(output.stdout.is_empty(), "no output on refusal");
    let message = stderr(output);
    for part in expected {
        assert!(message.contains(part), "stderr {message:?} should contain {part:?}");
    }
    assert!(!message.contains("panicked"), "{message}");
}

const PD: &str = "[control]\nkind = \"pd\"\nkp = [2600.0, 630.0]\nkd = [80.0, 16.6]\n";

#[test]
fn bad_control_integrator_and_measure_settings_are_refused_by_name_and_leave_nothing() {
    let dir = scratch("refused");
    let dir = dir.path();
    let cases: [(&str, &[&str]); 11] = [
        (
            "[control]\nkind = \"pd\"\nkp = [-1.0, 630.0]\nkd = [80.0, 16.6]\n",
            &["control.kp[0]", "-1"],
        ),
        ("[control]\nkind = \"pd\"\nkp = [2600.0]\nkd = [80.0, 16.6]\n", &["control.kp", "2"]),
        ("[control]\nkind = \"pid\"\n", &["control.kind", "pid"]),
        ("[simulation]\nintegrator = \"leapfrog\"\n", &["simulation.integrator", "leapfrog"]),
        ("[task]\nerror = \"average\"\n", &["task.error", "average"]),
        ("[simulation]\nsubsteps = 0\n", &["simulation.substeps", "0"]),
        ("[simulation]\nsubsteps = 100000\n", &["simulation.substeps", "100000"]),
        ("[task]\nsettle = -0.1\n", &["task.settle", "-0.1"]),
        (
            "[control]\nkind = \"pd\"\nkp = [2600.0, 630.0]\nkd = [80.0, 16.6]\ntorque_limit = [10.0, 0.0]\n",
            &["control.torque_limit[1]", "0"],
        ),
        ("[control]\nkp = [2600.0, 630.0]\n", &["control.kp", "pd"]),
        (
            "[arm]\nkind = \"dh\"\n[[arm.link]]\na = 0.4\nm = 1.0\n[task]\nstart_q = [0.0]\ndestination_q = [1.0]\n[control]\nkind = \"pd\"\nkp = [10.0]\nkd = [{ bounds = [2.0, 1.0] }]\n",
            &["control.kd[0]", "bounds"],
        ),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let file = write(dir, &format!("p{i}.toml"), text);
        let out = dir.join(format!("run{i}"));
        let design = if text.contains("dh") { "" } else { "0.4,0.4,3,3" };
        if !design.is_empty() {
            assert_refused(&robopt(&["cost", "--problem", &file, "--design", design]), expected);
        }
        assert_refused(
            &robopt(&[
                "run",
                "--problem",
                &file,
                "--out",
                out.to_str().unwrap(),
                "--workers",
                "0",
            ]),
            expected,
        );
        assert!(!out.exists(), "nothing written for {text:?}");
    }
}

#[test]
fn an_unstable_loop_is_refused_with_a_stable_period_that_works() {
    let dir = scratch("unstable");
    let dir = dir.path();
    let unstable = "[control]\nkind = \"pd\"\nkp = [20000.0, 5000.0]\nkd = [80.0, 16.6]\n[simulation]\ndt = 0.01\n";
    let file = write(dir, "unstable.toml", unstable);
    let out = dir.join("run");
    let refused = robopt(&[
        "run",
        "--problem",
        &file,
        "--out",
        out.to_str().unwrap(),
        "--workers",
        "0",
    ]);
    assert_refused(
        &refused,
        &[
            "the PD loop is unstable",
            "joint 2",
            "Stable would be [simulation] dt = ",
        ],
    );
    assert!(!out.exists());
    for command in [&["cost"][..], &["simulate"], &["verify", "--mc", "8"]] {
        let mut args = command.to_vec();
        args.extend(["--problem", &file, "--design", "0.4,0.4,3,3"]);
        assert_refused(&robopt(&args), &["the PD loop is unstable"]);
    }
    // The period it names is stable: the same problem at it is costed.
    let message = stderr(&refused);
    let dt = message
        .split("dt = ")
        .nth(2)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|x| x.parse::<f64>().ok())
        .unwrap_or_else(|| panic!("a stable dt in {message:?}"));
    assert!(dt < 0.01, "{dt}");
    let duration = (50.0 * dt).max(1.0);
    let stable = write(
        dir,
        "stable.toml",
        &format!(
            "{}\n[task]\nduration = {duration}\n",
            unstable.replace("dt = 0.01", &format!("dt = {dt}"))
        ),
    );
    let cost = json(&robopt(&[
        "cost",
        "--problem",
        &stable,
        "--design",
        "0.4,0.4,3,3",
        "--json",
    ]));
    assert!(cost["mean_error_m"].as_f64().is_some_and(f64::is_finite), "{cost}");
    // So is RK4 at the first period.
    let rk4 = write(
        dir,
        "rk4.toml",
        &format!("{unstable}integrator = \"rk4\"\nsubsteps = 4\n"),
    );
    assert!(robopt(&["cost", "--problem", &rk4, "--design", "0.4,0.4,3,3"])
        .status
        .success());
}

#[test]
fn the_nominal_error_stands_beside_every_cost_and_its_warning_is_said_once() {
    let dir = scratch("nominal");
    let dir = dir.path();
    let ur5 = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/ur5-like-6r.toml");
    let design = "a2=-0.425,a3=-0.39,d1=0.09,m2=8,m3=2.5";
    let open = robopt(&["cost", "--problem", ur5, "--design", design, "--json"]);
    let value = json(&open);
    let (nominal, mean) = (
        value["nominal_error_m"].as_f64().unwrap(),
        value["mean_error_m"].as_f64().unwrap(),
    );
    assert!(
        nominal > 0.5 * mean,
        "the open-loop UR5-like arm's cost is mostly its own drift: {value}"
    );
    assert_eq!(value["nominal_share_of_mean_error"].as_f64(), Some(nominal / mean));
    let warnings = stderr(&open).matches("warning: the nominal error").count();
    assert_eq!(warnings, 1, "{}", stderr(&open));
    assert!(
        stderr(&open).contains("kind = \"pd\""),
        "it says what separates the parts"
    );

    // The same arm under PD with RK4: the nominal error is a small share,
    // and nothing is said.
    let text = std::fs::read_to_string(ur5).unwrap()
        + "\n[control]\nkind = \"pd\"\nkp = [4900.0, 10000.0, 2300.0, 29.0, 5.8, 0.45]\n\
           kd = [150.0, 320.0, 72.0, 0.6, 0.0, 0.0]\n\n[simulation]\nintegrator = \"rk4\"\n";
    let pd = write(dir, "pd.toml", &text);
    let controlled = robopt(&["cost", "--problem", &pd, "--design", design, "--json"]);
    let value = json(&controlled);
    assert!(value["nominal_share_of_mean_error"].as_f64().unwrap() < 0.5, "{value}");
    assert!(!stderr(&controlled).contains("warning: the nominal error"));

    // A run's result holds its best design's, and verify its own.
    let out = dir.join("run");
    let run = robopt(&[
        "run",
        "--task",
        "paper:det-cubic",
        "--generations",
        "2",
        "--population",
        "8",
        "--workers",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let result: Value = serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    // The deterministic case's cost is its nominal error.
    assert_eq!(result["nominal_error_m"], result["best_cost_m"], "{result}");
    let verified = json(&robopt(&[
        "verify",
        "--design-from",
        out.to_str().unwrap(),
        "--mc",
        "8",
        "--json",
    ]));
    assert_eq!(verified["nominal_error_m"], result["nominal_error_m"]);
}

#[test]
fn simulate_reports_every_measure_and_the_desired_path() {
    let dir = scratch("simulate");
    let dir = dir.path();
    let file = write(
        dir,
        "pd.toml",
        &format!("{PD}\n[task]\nsettle = 0.1\nerror = \"path-max\"\n"),
    );
    let csv = dir.join("trajectory.csv");
    let value = json(&robopt(&[
        "simulate",
        "--problem",
        &file,
        "--design",
        "0.4,0.4,3,3",
        "--actual",
        "0.4001,0.4,3,3",
        "--json",
        "--trajectory-csv",
        csv.to_str().unwrap(),
    ]));
    for key in ["final_error_m", "path_rms_m", "path_max_m", "spread_m"] {
        assert!(value[key].as_f64().is_some_and(|x| x > 0.0), "{key}: {value}");
    }
    assert_eq!(value["error_measure"], "path-max");
    assert_eq!(value["error_m"], value["path_max_m"]);
    let max = value["path_max_m"].as_f64().unwrap();
    assert!(max >= value["path_rms_m"].as_f64().unwrap() && max >= value["final_error_m"].as_f64().unwrap());
    // 1000 motion periods and 100 hold periods, then the final state.
    assert_eq!(value["steps"], 1100);
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert!(
        lines[0].ends_with("theta1_desired_rad,theta2_desired_rad"),
        "{}",
        lines[0]
    );
    assert_eq!(lines.len(), 1 + 1101);
    // During the hold the desired state is q_f.
    let last: Vec<f64> = lines[1101].split(',').filter_map(|x| x.parse().ok()).collect();
    let held: Vec<f64> = lines[1050].split(',').filter_map(|x| x.parse().ok()).collect();
    assert_eq!(&last[last.len() - 2..], &held[held.len() - 2..]);
}
