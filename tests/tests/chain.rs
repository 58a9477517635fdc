//! Any serial arm end to end (docs/model.md §7): DH problem files through every
//! command, the same numbers whatever the workers (a 6-joint problem of 64
//! runs, split into items of 8), a worker killed mid-run on it, `--resume`,
//! and bad DH input refused naming the field.

use std::path::{Path, PathBuf};
use std::time::Duration;

use robopt_tests::{
    assert_pool_gone, read_result, result_numbers, scratch, unique_pool, wait_until, worker_pids, Proc,
};
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(180);

fn example(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../examples")
        .join(name)
        .to_string_lossy()
        .into_owned()
}

fn robopt(args: &[&str]) -> (Option<i32>, String, String) {
    Proc::start("robopt", args).finish(TIMEOUT)
}

fn json(stdout: &str) -> Value {
    serde_json::from_str(stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"))
}

const UR5_DESIGN: &str = "d1=0.089,a2=-0.425,a3=-0.392,m2=8.0,m3=2.3";

#[test]
fn cost_reports_the_array_its_columns_and_every_run_by_name() {
    let ur5 = example("ur5-like-6r.toml");
    let (code, stdout, stderr) = robopt(&["cost", "--problem", &ur5, "--design", UR5_DESIGN, "--json"]);
    assert_eq!(code, Some(0), "{stderr}");
    let cost = json(&stdout);
    assert_eq!(cost["array"], "L64");
    assert_eq!(cost["columns"].as_array().unwrap().len(), 18);
    let names: Vec<&str> = cost["corner_parameters"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert_eq!(&names[..4], ["a1", "a2", "a3", "a4"]);
    assert_eq!(names.last(), Some(&"m6"));
    let errors: Vec<f64> = cost["corner_errors_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_f64().unwrap())
        .collect();
    assert_eq!(errors.len(), 64);
    assert_eq!(cost["corner_designs"].as_array().unwrap().len(), 64);
    let mean = errors.iter().sum::<f64>() / 64.0;
    assert_eq!(cost["mean_error_m"].as_f64(), Some(mean));
    assert_eq!(cost["design"]["a2"].as_f64(), Some(-0.425));
    assert_eq!(cost["feasible"], true);
    // Positional values, in the problem's variable order (key-major: a2,
    // a3, then d1, then m2, m3), are the same design.
    let (_, positional, _) = robopt(&[
        "cost",
        "--problem",
        &ur5,
        "--design",
        "-0.425,-0.392,0.089,8.0,2.3",
        "--json",
    ]);
    assert_eq!(json(&positional)["mean_error_m"], cost["mean_error_m"]);
    // The text names the array and the runs.
    let (code, text, _) = robopt(&["cost", "--problem", &ur5, "--design", UR5_DESIGN]);
    assert_eq!(code, Some(0));
    assert!(text.contains("L64") && text.contains("6-joint DH arm"), "{text}");
}

#[test]
fn simulate_takes_any_parameter_of_the_arm_as_built_and_one_noise_column_per_joint() {
    let dir = scratch("chain-simulate");
    let ur5 = example("ur5-like-6r.toml");
    let base = ["simulate", "--problem", &ur5, "--design", UR5_DESIGN, "--json"];
    let (code, stdout, stderr) = robopt(&base);
    assert_eq!(code, Some(0), "{stderr}");
    let nominal = json(&stdout);
    assert_eq!(nominal["final_q"].as_array().unwrap().len(), 6);
    let mut built: Vec<&str> = base.to_vec();
    built.extend(["--actual", "d4=0.10925,a2=-0.4251"]);
    let (code, stdout, stderr) = robopt(&built);
    assert_eq!(code, Some(0), "{stderr}");
    let perturbed = json(&stdout);
    assert_eq!(perturbed["actual_fixed"]["d4"].as_f64(), Some(0.10925));
    assert_eq!(perturbed["actual"]["a2"].as_f64(), Some(-0.4251));
    assert_ne!(perturbed["final_error_m"], nominal["final_error_m"]);
    // A trajectory: t, 6 angles, 6 rates, 6 torques, x, y, z.
    let csv = dir.join("trajectory.csv");
    let mut traced: Vec<&str> = base.to_vec();
    let csv_arg = csv.to_string_lossy().into_owned();
    traced.extend(["--trajectory-csv", &csv_arg]);
    let (code, stdout, _) = robopt(&traced);
    assert_eq!(code, Some(0));
    assert_eq!(json(&stdout)["final_error_m"], nominal["final_error_m"]);
    let text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1 + 300 + 1, "header, 300 steps and the final state");
    // t, q, q̇, τ, the tool point, and the desired q (docs/model.md §8).
    assert_eq!(lines[0].split(',').count(), 28, "{}", lines[0]);
    assert!(lines[0].starts_with("t_s,q1_rad") && lines[0].contains(",x_m,y_m,z_m,q1_desired_rad,"));
    assert!(lines[0].ends_with("q6_desired_rad"));
    // A noise file of 6 columns drives the joints; 5 columns are refused.
    let noise = dir.join("noise.csv");
    let rows: String = (0..300)
        .map(|k| format!("{},0,0,0,0,0.001\n", 0.01 * (k as f64 * 0.1).sin()))
        .collect();
    std::fs::write(&noise, format!("tau1,tau2,tau3,tau4,tau5,tau6\n{rows}")).unwrap();
    let noise_arg = noise.to_string_lossy().into_owned();
    let mut noisy: Vec<&str> = base.to_vec();
    noisy.extend(["--torque-noise-file", &noise_arg]);
    let (code, stdout, stderr) = robopt(&noisy);
    assert_eq!(code, Some(0), "{stderr}");
    assert_ne!(json(&stdout)["final_error_m"], nominal["final_error_m"]);
    let five: String = (0..300).map(|_| "0,0,0,0,0\n").collect();
    std::fs::write(&noise, five).unwrap();
    let (code, stdout, stderr) = robopt(&noisy);
    assert_ne!(code, Some(0));
    assert!(stdout.is_empty() && stderr.contains("line 1"), "{stderr}");
    // A parameter the arm does not have, or a bad value.
    for (actual, says) in [
        ("d8=0.1", "d8"),
        ("q1=0.2", "q1"),
        ("m2=abc", "m2"),
        ("m4=-1", "link 4: m = -1"),
    ] {
        let mut bad: Vec<&str> = base.to_vec();
        bad.extend(["--actual", actual]);
        let (code, stdout, stderr) = robopt(&bad);
        assert_ne!(code, Some(0), "{actual}");
        assert!(stdout.is_empty() && stderr.contains(says), "{actual}: {stderr}");
    }
}

fn run(problem: &str, out: &Path, extra: &[&str]) -> Value {
    run_for(problem, "6", out, extra)
}

fn run_for(problem: &str, generations: &str, out: &Path, extra: &[&str]) -> Value {
    run_with_env(problem, generations, out, extra, &[])
}

/// [`run_for`] with environment variables `env` set for robopt (and the
/// workers it starts).
fn run_with_env(problem: &str, generations: &str, out: &Path, extra: &[&str], env: &[(&str, &str)]) -> Value {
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
        "5",
        "--out",
        &out_arg,
    ];
    args.extend_from_slice(extra);
    let (code, _, stderr) = Proc::start_with_env("robopt", &args, env).finish(TIMEOUT);
    assert_eq!(code, Some(0), "{args:?}: {stderr}");
    read_result(out)
}

#[test]
fn a_six_joint_run_has_the_same_numbers_with_0_1_or_2_workers_and_with_ga() {
    let dir = scratch("chain-workers");
    let ur5 = example("ur5-like-6r.toml");
    let alone = run(&ur5, &dir.join("w0"), &["--workers", "0"]);
    let design = alone["best_design"].as_object().unwrap();
    let keys: Vec<&String> = design.keys().collect();
    assert_eq!(keys.len(), 5);
    for name in ["d1", "a2", "a3", "m2", "m3"] {
        assert!(design.contains_key(name), "{keys:?}");
    }
    // 13 evaluations of 64 runs each per generation at most.
    assert!(
        alone["corner_simulations"].as_u64().unwrap().is_multiple_of(64),
        "{}",
        alone["corner_simulations"]
    );
    for workers in ["1", "2"] {
        let pool = unique_pool(&format!("chain{workers}"));
        let other = run(
            &ur5,
            &dir.join(format!("w{workers}")),
            &["--workers", workers, "--pool", &pool],
        );
        assert_eq!(result_numbers(&other), result_numbers(&alone), "{workers} workers");
        assert_pool_gone(&pool);
    }
    let ga = run(&ur5, &dir.join("ga0"), &["--workers", "0", "--optimizer", "ga"]);
    let pool = unique_pool("chainga");
    let ga2 = run(
        &ur5,
        &dir.join("ga2"),
        &["--workers", "2", "--optimizer", "ga", "--pool", &pool],
    );
    assert_eq!(result_numbers(&ga2), result_numbers(&ga));
    assert_pool_gone(&pool);
    // The design of the run is one `cost` takes back.
    let (code, stdout, stderr) = robopt(&["cost", "--design-from", dir.join("w0").to_str().unwrap(), "--json"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(json(&stdout)["mean_error_m"], alone["best_cost_m"]);
}

/// `ROBOPT_ISA=baseline` runs every run alone through the scalar path (the
/// 1-lane instance of the kernel), in the worker that inherits it: the same
/// numbers as the 8-lane kernel, bit for bit. A value that names no
/// instruction set, or one this processor lacks, is refused before any work.
#[test]
fn the_scalar_path_gives_a_six_joint_run_the_same_numbers_as_the_kernel() {
    let dir = scratch("chain-isa");
    let ur5 = example("ur5-like-6r.toml");
    let kernel = run_for(&ur5, "2", &dir.join("kernel"), &["--workers", "0"]);
    let pool = unique_pool("chainisa");
    let scalar = run_with_env(
        &ur5,
        "2",
        &dir.join("scalar"),
        &["--workers", "1", "--pool", &pool],
        &[("ROBOPT_ISA", "baseline")],
    );
    assert_eq!(result_numbers(&scalar), result_numbers(&kernel));
    assert_pool_gone(&pool);
    let no_such = dir.join("none");
    for value in ["sse9", "avx512"] {
        if value == "avx512" && std::arch::is_x86_feature_detected!("avx512f") {
            continue;
        }
        let args = [
            "run",
            "--problem",
            &ur5,
            "--workers",
            "0",
            "--out",
            no_such.to_str().unwrap(),
        ];
        let (code, stdout, stderr) = Proc::start_with_env("robopt", &args, &[("ROBOPT_ISA", value)]).finish(TIMEOUT);
        assert_eq!(code, Some(2), "{value}: {stderr}");
        assert!(stderr.contains("ROBOPT_ISA") && stderr.contains(value), "{stderr}");
        assert!(stdout.is_empty() && !no_such.exists(), "{value}");
    }
}

#[test]
fn a_worker_killed_mid_run_on_a_six_joint_arm_changes_no_number() {
    let dir = scratch("chain-kill");
    let ur5 = example("ur5-like-6r.toml");
    let reference = run_for(&ur5, "40", &dir.join("ref"), &["--workers", "0"]);
    let pool = unique_pool("chainkill");
    let out = dir.join("killed");
    let out_arg = out.to_string_lossy().into_owned();
    let args = [
        "run",
        "--problem",
        &ur5,
        "--population",
        "12",
        "--generations",
        "40",
        "--seed",
        "5",
        "--out",
        &out_arg,
        "--workers",
        "2",
        "--pool",
        &pool,
    ];
    let robopt = Proc::start("robopt", &args);
    assert!(
        wait_until(Duration::from_secs(30), || worker_pids(&pool).len() == 2),
        "two workers"
    );
    assert!(
        wait_until(Duration::from_secs(30), || std::fs::metadata(
            out.join("checkpoint.a.bin")
        )
        .is_ok_and(|m| m.len() > 0)),
        "the run is under way"
    );
    if let Some(&victim) = worker_pids(&pool).first() {
        // SAFETY: kill(2) on a worker this test's run started.
        unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    }
    let (code, _, stderr) = robopt.finish(TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let result = read_result(&out);
    assert_eq!(result_numbers(&result), result_numbers(&reference));
    assert_pool_gone(&pool);
}

#[test]
fn a_killed_six_joint_run_resumes_to_the_same_result() {
    let dir = scratch("chain-resume");
    let ur5 = example("ur5-like-6r.toml");
    let reference = run_for(&ur5, "30", &dir.join("ref"), &["--workers", "0"]);
    let out = dir.join("resumed");
    let out_arg = out.to_string_lossy().into_owned();
    let args = [
        "run",
        "--problem",
        &ur5,
        "--population",
        "12",
        "--generations",
        "30",
        "--seed",
        "5",
        "--out",
        &out_arg,
        "--workers",
        "0",
    ];
    let robopt = Proc::start("robopt", &args);
    let started = wait_until(Duration::from_secs(60), || {
        std::fs::metadata(out.join("checkpoint.a.bin")).is_ok_and(|m| m.len() > 0)
    });
    assert!(started, "a checkpoint");
    robopt.signal(libc::SIGKILL);
    let (_, _, _) = robopt.finish(TIMEOUT);
    if out.join("result.json").exists() {
        // It finished before the kill: nothing to resume, the numbers stand.
        assert_eq!(result_numbers(&read_result(&out)), result_numbers(&reference));
        return;
    }
    let (code, _, stderr) = robopt_resume(&out_arg);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(result_numbers(&read_result(&out)), result_numbers(&reference));
}

fn robopt_resume(out: &str) -> (Option<i32>, String, String) {
    robopt(&["run", "--resume", out, "--workers", "0"])
}

#[test]
fn verify_and_plot_take_a_chain() {
    let dir = scratch("chain-verify");
    let elbow = example("elbow-3r.toml");
    let design = "a2=0.4,a3=0.35,m2=2.5,m3=1.5";
    let (code, stdout, stderr) = robopt(&[
        "verify",
        "--problem",
        &elbow,
        "--design",
        design,
        "--mc",
        "64",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let v = json(&stdout);
    assert_eq!(v["mc"]["samples"], 64);
    assert!(v["mc"]["mean_m"].as_f64().unwrap() > 0.0 && v["corner_cost_m"].as_f64().unwrap() > 0.0);
    let out = dir.join("run");
    run(&elbow, &out, &["--workers", "0"]);
    let (code, _, stderr) = robopt(&["plot", out.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stderr}");
    let svg = std::fs::read_to_string(out.join("arm.svg")).unwrap_or_default();
    assert!(
        svg.contains("top view") && svg.contains("16 runs"),
        "arm.svg of the chain"
    );
}

/// A DH problem file with one thing wrong, and what the error must name.
const BAD: &[(&str, &str, &str)] = &[
    ("no mass", "[[arm.link]]\na = 0.3\n", "m"),
    (
        "tolerance on a of a point link",
        "[[arm.link]]\na = { value = 0.0, tolerance = 1e-4 }\nm = 1.0\n",
        "a",
    ),
    (
        "planar section mixed in",
        "[[arm.link]]\na = 0.3\nm = 1.0\n[bounds]\nl1 = [0.1, 0.5]\n",
        "[bounds]",
    ),
    (
        "bounds reversed",
        "[[arm.link]]\na = { bounds = [0.5, 0.2] }\nm = 1.0\n",
        "bounds",
    ),
    (
        "an unknown key",
        "[[arm.link]]\na = 0.3\nm = 1.0\nlength = 2\n",
        "length",
    ),
    (
        "negative friction",
        "[[arm.link]]\na = 0.3\nm = 1.0\nfriction = -1\n",
        "friction",
    ),
    (
        "radius with an explicit body",
        "[[arm.link]]\na = 0.3\nm = 1.0\nradius = 0.1\ncom = [0, 0, 0]\ninertia = [1, 1, 1, 0, 0, 0]\n",
        "radius",
    ),
];

#[test]
fn bad_dh_input_is_refused_naming_the_field_and_leaves_no_output() {
    let dir = scratch("chain-bad");
    for (what, links, says) in BAD {
        let file = dir.join("bad.toml");
        let text = format!("[arm]\nkind = \"dh\"\n{links}\n[task]\nstart_q = [0.1]\ndestination_q = [0.5]\n");
        // Sections after the links belong to the last table: keep [task] apart.
        std::fs::write(&file, text).unwrap();
        let out = dir.join("out");
        let (code, stdout, stderr) = robopt(&[
            "run",
            "--problem",
            file.to_str().unwrap(),
            "--workers",
            "0",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_ne!(code, Some(0), "{what} was accepted");
        assert!(stdout.is_empty(), "{what}: {stdout}");
        assert!(stderr.contains(says), "{what}: the error names {says}: {stderr}");
        assert!(!out.exists(), "{what}: an output folder was made");
    }
    // A noise list that does not match the joints, a joint-space task of the
    // wrong length, eight links.
    let two = "[[arm.link]]\na = 0.3\nm = 1.0\n[[arm.link]]\na = 0.3\nm = 1.0\n";
    for (what, text, says) in [
        ("torque_sigma", format!("[arm]\nkind = \"dh\"\n{two}[task]\nstart_q = [0, 0]\ndestination_q = [1, 1]\n[disturbance]\ntorque_sigma = [0.01]\n"), "torque_sigma"),
        ("start_q", format!("[arm]\nkind = \"dh\"\n{two}[task]\nstart_q = [0]\ndestination_q = [1, 1]\n"), "start_q"),
        ("eight links", format!("[arm]\nkind = \"dh\"\n{}[task]\nstart_q = [0, 0, 0, 0, 0, 0, 0, 0]\ndestination_q = [1, 1, 1, 1, 1, 1, 1, 1]\n", "[[arm.link]]\na = 0.1\nm = 1.0\n".repeat(8)), "link"),
    ] {
        let file = dir.join("bad2.toml");
        std::fs::write(&file, text).unwrap();
        let (code, stdout, stderr) = robopt(&["cost", "--problem", file.to_str().unwrap(), "--design", ""]);
        assert_ne!(code, Some(0), "{what}");
        assert!(stdout.is_empty() && stderr.contains(says), "{what}: {stderr}");
    }
    // A thin rod turning about its own axis, with nothing beyond it: no
    // inertia about the joint, refused before any work, naming the link.
    let rod = dir.join("rod.toml");
    std::fs::write(
        &rod,
        "[arm]\nkind = \"dh\"\n[[arm.link]]\na = 0.0\nd = 0.3\nm = { bounds = [1.0, 2.0] }\n\
         [task]\nstart_q = [0.0]\ndestination_q = [1.0]\n",
    )
    .unwrap();
    let out = dir.join("rod-out");
    let (code, _, stderr) = robopt(&[
        "run",
        "--problem",
        rod.to_str().unwrap(),
        "--workers",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_ne!(code, Some(0));
    assert!(stderr.contains("link 1") && stderr.contains("radius"), "{stderr}");
    assert!(!out.exists());
}
