//! docs/model.md §8 through real processes: a problem with a PD loop whose
//! gains are design variables and noise factors, RK4 with substeps, a hold
//! and the spread measure (and a chain with semi-implicit Euler and the path
//! measure) gives the same numbers bit for bit in-process and on 1 and 2
//! spawned workers, and a run killed mid-way resumes to them; no worker and
//! no pool file outlives a run.

use std::time::Duration;

use robopt_tests::{assert_pool_gone, read_result, result_numbers, scratch, unique_pool, wait_until, Proc};

const TIMEOUT: Duration = Duration::from_secs(240);

/// The planar arm under a PD loop: kp1 a design variable with a tolerance,
/// kd2 a noise factor (6 factors: L16), RK4 with 2 substeps, a hold of
/// 50 ms, the spread from the design's own end point.
const PLANAR: &str = r#"
[task]
duration = 0.4
settle = 0.05
error = "spread"

[control]
kind = "pd"
kp = [{ bounds = [1500.0, 3500.0], tolerance = 30.0 }, 630.0]
kd = [80.0, { value = 16.6, tolerance = 0.5 }]

[simulation]
integrator = "rk4"
substeps = 2
"#;

/// A 3R chain under PD with semi-implicit Euler and the path measure.
const CHAIN: &str = r#"
[arm]
kind = "dh"
gravity = [0.0, -9.81, 0.0]

[[arm.link]]
a = { bounds = [0.3, 0.5], tolerance = 1e-4 }
m = { bounds = [1.0, 3.0], tolerance = 1e-3 }
friction = 1.0

[[arm.link]]
a = 0.3
m = { value = 1.5, tolerance = 1e-3 }
friction = 0.5

[[arm.link]]
a = 0.2
m = 0.8
radius = 0.02
friction = 0.2

[task]
trajectory = "quintic"
duration = 0.3
start_q = [0.1, 0.6, -0.4]
destination_q = [0.7, 0.2, 0.3]
error = "path-rms"

[control]
kind = "pd"
kp = [{ bounds = [300.0, 900.0] }, 200.0, 40.0]
kd = [20.0, 10.0, 1.0]
torque_limit = [60.0, 30.0, 8.0]

[simulation]
integrator = "semi-implicit"
substeps = 2

[disturbance]
torque_sigma = [0.05, 0.05, 0.02]
"#;

fn run(problem: &str, generations: &str, out: &std::path::Path, extra: &[&str]) -> serde_json::Value {
    let out_arg = out.to_string_lossy().into_owned();
    let mut args = vec![
        "run",
        "--problem",
        problem,
        "--population",
        "12",
        "--generations",
        generations,
        "--seed",
        "3",
        "--out",
        &out_arg,
    ];
    args.extend_from_slice(extra);
    let (code, _, stderr) = Proc::start("robopt", &args).finish(TIMEOUT);
    assert_eq!(code, Some(0), "robopt {args:?}: {stderr}");
    read_result(out)
}

#[test]
fn a_controlled_problem_gives_the_same_bits_on_0_1_and_2_workers() {
    let dir = scratch("control-workers");
    for (name, text) in [("planar", PLANAR), ("chain", CHAIN)] {
        let problem = dir.join(format!("{name}.toml"));
        std::fs::write(&problem, text).unwrap();
        let problem = problem.to_string_lossy().into_owned();
        let in_process = run(&problem, "6", &dir.join(format!("{name}-w0")), &["--workers", "0"]);
        assert!(in_process["nominal_error_m"].as_f64().is_some(), "{name}: {in_process}");
        for workers in ["1", "2"] {
            let pool = unique_pool(&format!("c{name}{workers}"));
            let result = run(
                &problem,
                "6",
                &dir.join(format!("{name}-w{workers}")),
                &["--workers", workers, "--pool", &pool],
            );
            assert_eq!(
                result_numbers(&result),
                result_numbers(&in_process),
                "{name}, --workers {workers}"
            );
            assert_eq!(result["nominal_error_m"], in_process["nominal_error_m"], "{name}");
            assert_pool_gone(&pool);
        }
    }
}

#[test]
fn a_killed_controlled_run_resumes_to_the_same_result() {
    let dir = scratch("control-resume");
    let problem = dir.join("planar.toml");
    std::fs::write(&problem, PLANAR).unwrap();
    let problem = problem.to_string_lossy().into_owned();
    let reference = run(&problem, "600", &dir.join("reference"), &["--workers", "0"]);
    let out = dir.join("resumed");
    let out_arg = out.to_string_lossy().into_owned();
    let pool = unique_pool("cresume");
    let args = [
        "run",
        "--problem",
        &problem,
        "--population",
        "12",
        "--generations",
        "600",
        "--seed",
        "3",
        "--out",
        &out_arg,
        "--workers",
        "2",
        "--pool",
        &pool,
    ];
    let robopt = Proc::start("robopt", &args);
    let started = wait_until(Duration::from_secs(60), || {
        std::fs::metadata(out.join("checkpoint.a.bin")).is_ok_and(|m| m.len() > 0)
    });
    assert!(started, "a checkpoint");
    robopt.signal(libc::SIGKILL);
    let _ = robopt.finish(TIMEOUT);
    // The killed coordinator's workers see it gone and stop.
    assert!(
        wait_until(Duration::from_secs(30), || robopt_tests::processes_mentioning(&pool)
            .is_empty()),
        "the workers of a killed run stop"
    );
    // (A run that finished before the kill has nothing to resume.)
    if !out.join("result.json").exists() {
        let (code, _, stderr) = Proc::start("robopt", &["run", "--resume", &out_arg, "--workers", "1"]).finish(TIMEOUT);
        assert_eq!(code, Some(0), "{stderr}");
        assert_eq!(read_result(&out)["resumed"], true);
    }
    assert_eq!(result_numbers(&read_result(&out)), result_numbers(&reference));
}
