//! What a new user hit, each as they would hit it: a diverging simulation,
//! a run that would not stop, a population too big for the machine, a
//! closed pipe, a one-step "simulation", a run that failed before it began,
//! workers that leave after one run, the format nobody showed, a study only
//! of the built-in cases, a design reported by luck. Every test here failed
//! on the build before the issue that fixed it.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use robopt_tests::{assert_pool_gone, bin, pool_files, read_result, scratch, unique_pool, wait_until, Proc};
use serde_json::Value;

const RUN_TIMEOUT: Duration = Duration::from_secs(180);

fn robopt(args: &[&str]) -> (Option<i32>, String, String) {
    Proc::start("robopt", args).finish(RUN_TIMEOUT)
}

fn write(dir: &std::path::Path, name: &str, text: &str) -> String {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("a problem file");
    path.to_string_lossy().into_owned()
}

/// The numbers of a run that must not depend on who costed it.
fn numbers(result: &Value) -> Vec<Value> {
    [
        "best_design",
        "best_cost_m",
        "history",
        "diverged_candidates",
        "infeasible_candidates",
    ]
    .iter()
    .map(|k| result[*k].clone())
    .collect()
}

#[test]
fn a_diverging_simulation_makes_its_design_infeasible_whatever_the_workers() {
    // dt = 0.01 s on a 0.8 s quintic task: explicit Euler is unstable for
    // the light arms of the box, stable for the heavy ones.
    let dir = scratch("diverge");
    let problem = write(
        &dir,
        "coarse.toml",
        "[task]\ntrajectory = \"quintic\"\nduration = 0.8\nstart = [0.2, 0.4]\ndestination = [0.4, 0.4]\n[simulation]\ndt = 0.01\n",
    );
    let mut results = Vec::new();
    for workers in ["0", "1", "2"] {
        let out = dir.join(format!("w{workers}"));
        let (code, _, stderr) = robopt(&[
            "run",
            "--problem",
            &problem,
            "--workers",
            workers,
            "--generations",
            "10",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(0), "{workers} workers: {stderr}");
        assert!(!stderr.contains("non-finite"), "no dropped result: {stderr}");
        let result = read_result(&out);
        assert!(result["diverged_candidates"].as_u64().unwrap() > 0, "{result}");
        results.push(numbers(&result));
    }
    assert_eq!(results[0], results[1], "0 and 1 worker");
    assert_eq!(results[0], results[2], "0 and 2 workers");
}

#[test]
fn a_problem_whose_every_design_diverges_stops_and_suggests_a_smaller_dt() {
    let dir = scratch("diverge-all");
    // Friction a hundred times the study's: dt·λmax(M⁻¹B) > 2 for every arm.
    let problem = write(
        &dir,
        "stiff.toml",
        "[simulation]\ndt = 0.02\nfriction = [200.0, 350.0]\n",
    );
    for workers in ["0", "2"] {
        let out = dir.join(format!("w{workers}"));
        let (code, _, stderr) = robopt(&[
            "run",
            "--problem",
            &problem,
            "--workers",
            workers,
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(1), "{workers} workers: {stderr}");
        assert!(
            stderr.contains("diverged") && stderr.contains("smaller simulation.dt"),
            "{workers} workers: {stderr}"
        );
        assert!(
            !out.exists(),
            "a run that failed in its initial population leaves nothing"
        );
    }
}

/// Sends `signal` to a run once `ready` holds and returns (exit code,
/// seconds from the signal to the exit, stderr).
fn stop_when(mut proc: Proc, signal: i32, ready: impl FnMut() -> bool) -> (Option<i32>, f64, String) {
    assert!(wait_until(Duration::from_secs(60), ready), "the run got going");
    std::thread::sleep(Duration::from_millis(300));
    let sent = Instant::now();
    assert!(proc.signal(signal));
    let child = proc.child.as_mut().unwrap();
    while matches!(child.try_wait(), Ok(None)) && sent.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let seconds = sent.elapsed().as_secs_f64();
    let (code, _, stderr) = proc.finish(Duration::from_secs(5));
    (code, seconds, stderr)
}

#[test]
fn sigint_and_sigterm_end_a_run_within_a_second_whatever_it_is_doing() {
    let dir = scratch("stop");
    let heavy = write(&dir, "heavy.toml", "[task]\nduration = 2.0\n");
    // Costing in this process.
    let out = dir.join("in-process");
    let run = Proc::start(
        "robopt",
        &[
            "run",
            "--problem",
            &heavy,
            "--workers",
            "0",
            "--generations",
            "100000",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let (code, seconds, stderr) = stop_when(run, libc::SIGINT, || out.join("checkpoint.a.bin").exists());
    assert_eq!(code, Some(130), "{stderr}");
    assert!(seconds < 1.0, "in-process costing stopped after {seconds:.2} s");
    assert!(
        stderr.contains(&format!("robopt run --resume {}", out.display())),
        "{stderr}"
    );

    // Drawing a huge initial population (nothing costed yet).
    let out = dir.join("drawing");
    let started = Instant::now();
    let run = Proc::start(
        "robopt",
        &[
            "run",
            "--problem",
            &heavy,
            "--workers",
            "0",
            "--population",
            "3000000",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let (code, seconds, stderr) = stop_when(run, libc::SIGTERM, || started.elapsed() > Duration::from_millis(200));
    assert_eq!(code, Some(143), "{stderr}");
    assert!(seconds < 1.0, "drawing the population stopped after {seconds:.2} s");
    assert!(!out.exists(), "stopped before its first generation: nothing left");

    // Waiting for workers that never come, on a named pool.
    let pool = unique_pool("stop");
    let out = dir.join("waiting");
    let run = Proc::start(
        "robopt",
        &[
            "run",
            "--task",
            "paper:det-cubic",
            "--pool",
            &pool,
            "--no-spawn",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let (code, seconds, stderr) = stop_when(run, libc::SIGINT, || !pool_files(&pool).is_empty());
    assert_eq!(code, Some(130), "{stderr}");
    assert!(seconds < 1.0, "waiting for workers stopped after {seconds:.2} s");
    assert_pool_gone(&pool);

    // Costing on two spawned workers: they are reaped, their pool removed.
    let pool = unique_pool("stop2");
    let out = dir.join("pooled");
    let run = Proc::start(
        "robopt",
        &[
            "run",
            "--problem",
            &heavy,
            "--workers",
            "2",
            "--pool",
            &pool,
            "--generations",
            "100000",
            "--out",
            out.to_str().unwrap(),
        ],
    );
    let (code, seconds, stderr) = stop_when(run, libc::SIGTERM, || out.join("checkpoint.a.bin").exists());
    assert_eq!(code, Some(143), "{stderr}");
    assert!(seconds < 1.0, "a pooled run stopped after {seconds:.2} s");
    assert_pool_gone(&pool);
}

#[test]
fn a_population_too_big_for_the_machine_is_refused_with_the_estimate() {
    let dir = scratch("huge");
    let out = dir.join("out");
    let started = Instant::now();
    let (code, _, stderr) = robopt(&["run", "--population", "200000000", "--out", out.to_str().unwrap()]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("--population 200000000") && stderr.contains(" GB"),
        "{stderr}"
    );
    assert!(started.elapsed() < Duration::from_secs(5), "refused before any work");
    assert!(!out.exists(), "nothing written");
}

#[test]
fn a_closed_stdout_ends_quietly_with_exit_0() {
    for args in [
        vec![
            "verify",
            "--task",
            "paper:cubic-i",
            "--design",
            "0.4,0.4,2,2",
            "--mc",
            "4000",
            "--json",
        ],
        vec!["cost", "--task", "paper:cubic-i", "--design", "0.4,0.4,2,2", "--json"],
        vec!["init"],
    ] {
        for _ in 0..3 {
            let mut child = Command::new(bin("robopt"))
                .args(&args)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .expect("robopt starts");
            // Read one line, like `| head -1`, and close the pipe.
            let mut first = String::new();
            BufReader::new(child.stdout.take().unwrap())
                .read_line(&mut first)
                .unwrap();
            let output = child.wait_with_output().unwrap();
            let stderr = String::from_utf8_lossy(&output.stderr);
            assert_eq!(output.status.code(), Some(0), "{args:?}: {stderr}");
            assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        }
    }
}

#[test]
fn a_task_of_a_few_steps_is_refused_with_the_count() {
    let dir = scratch("steps");
    let problem = write(&dir, "coarse.toml", "[simulation]\ndt = 1.0\n");
    let (code, _, stderr) = robopt(&["cost", "--problem", &problem, "--design", "0.4,0.4,2,2"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("simulation.dt = 1") && stderr.contains("1 step") && stderr.contains("50"),
        "{stderr}"
    );
}

#[test]
fn a_run_that_fails_before_its_first_generation_leaves_no_checkpoint() {
    let dir = scratch("early");
    let pool = unique_pool("early");
    let out = dir.join("out");
    let (code, _, stderr) = robopt(&[
        "run",
        "--task",
        "paper:det-cubic",
        "--pool",
        &pool,
        "--no-spawn",
        "--join-timeout-s",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("workers joined"), "{stderr}");
    assert!(!out.exists(), "no folder, no checkpoint");
    let (code, _, stderr) = robopt(&["run", "--resume", out.to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(
        stderr.contains("no checkpoint") && !stderr.contains("damaged"),
        "{stderr}"
    );
    assert_pool_gone(&pool);
}

#[test]
fn hedged_duplicates_are_counted_and_said_only_with_verbose() {
    let dir = scratch("dups");
    for run in 0..2 {
        let out = dir.join(format!("r{run}"));
        // More workers than cores: the dispatcher hedges the slow ones.
        let (code, _, stderr) = robopt(&[
            "run",
            "--task",
            "paper:cubic-i",
            "--workers",
            "4",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, Some(0), "{stderr}");
        assert!(
            !stderr.contains("unknown item") && !stderr.contains("late duplicate"),
            "{stderr}"
        );
        let result = read_result(&out);
        assert!(result["pool"]["late_duplicates"].is_u64(), "{}", result["pool"]);
    }
}

#[test]
fn a_template_problem_file_starts_a_user_off() {
    let dir = scratch("init");
    let file = dir.join("mine.toml");
    let (code, printed, _) = robopt(&["init"]);
    assert_eq!(code, Some(0));
    assert!(printed.contains("[task]") && printed.contains("# "), "a commented file");
    let (code, _, stderr) = robopt(&["init", file.to_str().unwrap()]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(std::fs::read_to_string(&file).unwrap().trim_end(), printed.trim_end());
    let (code, _, stderr) = robopt(&["init", file.to_str().unwrap()]);
    assert_eq!(code, Some(2), "an existing file is not overwritten: {stderr}");
    let out = dir.join("run");
    let (code, _, stderr) = robopt(&[
        "run",
        "--problem",
        file.to_str().unwrap(),
        "--generations",
        "3",
        "--workers",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    // The template is the defaults: the same run as with no problem at all.
    let plain = dir.join("plain");
    let (code, _, stderr) = robopt(&[
        "run",
        "--generations",
        "3",
        "--workers",
        "0",
        "--out",
        plain.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(read_result(&out)["best_cost_m"], read_result(&plain)["best_cost_m"]);
}

#[test]
fn cost_verify_and_simulate_take_a_finished_run_and_its_seed() {
    let dir = scratch("from");
    let out = dir.join("run");
    let (code, _, stderr) = robopt(&[
        "run",
        "--task",
        "paper:quintic-iii",
        "--seed",
        "7",
        "--generations",
        "5",
        "--workers",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let result = read_result(&out);
    for from in [out.clone(), out.join("result.json")] {
        let (code, stdout, stderr) = robopt(&["cost", "--design-from", from.to_str().unwrap(), "--json"]);
        assert_eq!(code, Some(0), "{stderr}");
        let cost: Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(
            cost["mean_error_m"], result["best_cost_m"],
            "the run's problem and seed 7"
        );
        assert_eq!(cost["seed"], 7);
    }
    let (code, stdout, stderr) = robopt(&["cost", "--design-from", out.to_str().unwrap(), "--seed", "8", "--json"]);
    assert_eq!(code, Some(0), "{stderr}");
    let other: Value = serde_json::from_str(&stdout).unwrap();
    assert_ne!(
        other["mean_error_m"], result["best_cost_m"],
        "--seed overrides the run's"
    );
    let from = out.to_str().unwrap();
    for args in [
        vec!["verify", "--design-from", from, "--mc", "64", "--json"],
        vec!["simulate", "--design-from", from, "--json"],
    ] {
        let (code, stdout, stderr) = robopt(&args);
        assert_eq!(code, Some(0), "{args:?}: {stderr}");
        let v: Value = serde_json::from_str(&stdout).unwrap();
        assert_eq!(v["seed"], 7, "{args:?}");
        assert!(v["problem_source"].as_str().unwrap().starts_with("the run"), "{args:?}");
    }
    let (code, _, stderr) = robopt(&["cost", "--design-from", dir.join("nothing").to_str().unwrap()]);
    assert_eq!(code, Some(2));
    assert!(
        stderr.contains("--design-from") && stderr.contains("nothing"),
        "{stderr}"
    );
}

#[test]
fn a_study_of_ones_own_problem_reports_the_truly_best_design_and_flags_bounds() {
    let dir = scratch("own-study");
    let problem = write(&dir, "mine.toml", "[task]\nduration = 0.5\ntrajectory = \"quintic\"\n");
    let out = dir.join("study");
    let (code, stdout, stderr) = robopt(&[
        "study",
        "--problem",
        &problem,
        "--seeds",
        "3",
        "--optimizers",
        "ga,de",
        "--generations",
        "8",
        "--mc",
        "256",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("ga, de"), "{stdout}");
    let study: Value = serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    let entries = study["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 2);
    for e in entries {
        // The reported seed is the one whose optimum is best in Monte Carlo truth.
        let means: Vec<(u64, f64)> = e["seed_runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| (r["seed"].as_u64().unwrap(), r["mc"]["mean_m"].as_f64().unwrap()))
            .collect();
        assert_eq!(means.len(), 3);
        let best = means.iter().min_by(|a, b| a.1.total_cmp(&b.1)).unwrap();
        assert_eq!(e["seed"].as_u64(), Some(best.0), "{e}");
        assert!(e["chosen_by"].as_str().unwrap().contains("Monte Carlo"));
        assert!(e["at_bounds"].is_array());
    }
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(
        tables.contains("DE below GA") || tables.contains("DE vs GA"),
        "compared with the first named"
    );
    for figure in ["compare.svg", "arm-de.svg", "arm-ga.svg"] {
        assert!(out.join(figure).is_file(), "{figure}");
    }
}

#[test]
fn a_design_at_a_bound_is_flagged_in_the_summary_and_the_result() {
    let dir = scratch("bounds");
    let out = dir.join("run");
    let (code, stdout, stderr) = robopt(&[
        "run",
        "--task",
        "paper:cubic-ii",
        "--workers",
        "0",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let result = read_result(&out);
    let flags: Vec<&str> = result["at_bounds"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|f| f.as_str())
        .collect();
    // cubic-ii pulls l2 and m1 to their upper bounds and m2 to its lower.
    let d = &result["best_design"];
    let near = |v: &Value, bound: f64, range: f64| (v.as_f64().unwrap() - bound).abs() <= 0.01 * range;
    for (name, bound, range) in [("l2", 0.6, 0.4), ("m1", 5.0, 4.0), ("m2", 1.0, 4.0)] {
        assert_eq!(
            near(&d[name], bound, range),
            flags.iter().any(|f| f.starts_with(&format!("{name} ="))),
            "{name}: {flags:?} for {d}"
        );
    }
    assert!(!flags.is_empty(), "{d}");
    assert!(stdout.contains("at a bound"), "{stdout}");
}

#[test]
fn the_readme_leads_a_newcomer_in_order() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md")).unwrap();
    let headings: Vec<&str> = readme.lines().filter(|l| l.starts_with("## ")).collect();
    let order = [
        "## Quick start",
        "## Reproduce the study",
        "## Your own problem",
        "## Check a design",
        "## Outputs",
        "## The method",
        "## The worker pool",
        "## Workers on other machines",
        "## Speed",
    ];
    let mut at = 0;
    for wanted in order {
        let found = headings[at..].iter().position(|h| h.starts_with(wanted));
        assert!(found.is_some(), "{wanted:?} missing or out of order in {headings:?}");
        at += found.unwrap() + 1;
    }
}
