//! The worker pool end to end: real `robopt` and `robopt-worker` processes
//! over iceoryx2 shared memory. Every process a test starts is stopped (the
//! `Proc` guard kills on drop), and each test checks that no worker and no
//! pool file outlives the run.

use std::path::Path;
use std::time::Duration;

use robopt_tests::{assert_pool_gone, pool_files, processes_mentioning, scratch, unique_pool, wait_until, Proc};
use serde_json::Value;

const RUN_TIMEOUT: Duration = Duration::from_secs(120);

fn short_problem(dir: &Path) -> String {
    let path = dir.join("short.toml");
    std::fs::write(&path, "[task]\nduration = 0.5\n").unwrap();
    path.to_string_lossy().into_owned()
}

/// A run of the short problem with seed 11, NP 16 over 12 generations
/// (put a budget of one's own in `extra` with [`run_budget`]).
fn run(dir: &Path, name: &str, extra: &[&str]) -> Value {
    run_budget(dir, name, &["--population", "16", "--generations", "12"], extra)
}

fn run_budget(dir: &Path, name: &str, budget: &[&str], extra: &[&str]) -> Value {
    let problem = short_problem(dir);
    run_problem(dir, name, &problem, budget, extra)
}

fn run_problem(dir: &Path, name: &str, problem: &str, budget: &[&str], extra: &[&str]) -> Value {
    let out = dir.join(name);
    let problem = problem.to_string();
    let out_str = out.to_string_lossy().into_owned();
    let mut args = vec!["run", "--problem", &problem];
    args.extend_from_slice(budget);
    args.extend_from_slice(&["--seed", "11", "--out", &out_str]);
    args.extend_from_slice(extra);
    let (code, _, stderr) = Proc::start("robopt", &args).finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "robopt {args:?} failed: {stderr}");
    serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap()
}

fn numbers(result: &Value) -> (Value, Value, Value, Value) {
    (
        result["best_design"].clone(),
        result["best_cost_m"].clone(),
        result["history"].clone(),
        result["nof"].clone(),
    )
}

/// A coordinator of `pool` that waits for an external worker and then runs
/// until it is killed (100 000 generations), writing into `out`.
fn endless_coordinator(pool: &str, out: &Path) -> Proc {
    let out = out.to_string_lossy();
    let args = [
        "run",
        "--task",
        "paper:quintic-vi",
        "--generations",
        "100000",
        "--pool",
        pool,
        "--no-spawn",
        "--join-timeout-s",
        "30",
        "--out",
        &out,
    ];
    Proc::start("robopt", &args)
}

#[track_caller]
fn assert_costed_exactly_once(result: &Value) {
    let pool = &result["pool"];
    let costed = result["nof"].as_u64().unwrap() - result["infeasible_candidates"].as_u64().unwrap();
    let hedged = pool["hedged_items"].as_u64().unwrap();
    assert_eq!(pool["results_used"].as_u64(), Some(costed), "{pool}");
    // Sent twice only when hedged: an idle worker took what a slower one
    // held at the end of a generation.
    assert_eq!(pool["items_sent"].as_u64(), Some(costed + hedged), "{pool}");
    assert_eq!(
        pool["items_costed_by_workers"].as_u64(),
        Some(costed + hedged),
        "the workers' own count: {pool}"
    );
    let extra = pool["duplicate_results"].as_u64().unwrap() + pool["stray_results"].as_u64().unwrap();
    assert!(extra <= hedged, "{pool}");
    assert_eq!(pool["redispatched_items"].as_u64(), Some(0));
}

#[test]
fn results_are_bit_identical_for_0_1_2_and_external_workers() {
    let dir = scratch("identical");
    let in_process = run(&dir, "w0", &["--workers", "0"]);
    assert!(in_process.get("pool").is_none());

    for workers in ["1", "2"] {
        let pool = unique_pool(&format!("spawned{workers}"));
        let result = run(&dir, &format!("w{workers}"), &["--workers", workers, "--pool", &pool]);
        assert_eq!(numbers(&result), numbers(&in_process), "--workers {workers}");
        assert_eq!(result["workers"].as_u64(), Some(workers.parse().unwrap()));
        assert_costed_exactly_once(&result);
        for pid in result["pool"]["spawned_pids"].as_array().unwrap() {
            let pid = pid.as_u64().unwrap();
            assert!(
                !Path::new(&format!("/proc/{pid}")).exists() || processes_mentioning(&pool).is_empty(),
                "worker {pid} still runs"
            );
        }
        assert_pool_gone(&pool);
    }

    // Workers started by hand, before the coordinator.
    let pool = unique_pool("external");
    let workers: Vec<Proc> = (0..2)
        .map(|_| Proc::start("robopt-worker", &["--pool", &pool, "--once", "--join-timeout-s", "60"]))
        .collect();
    let result = run(&dir, "external", &["--pool", &pool, "--no-spawn", "--workers", "2"]);
    assert_eq!(numbers(&result), numbers(&in_process), "external pool");
    assert_costed_exactly_once(&result);
    for worker in workers {
        let (code, _, stderr) = worker.finish(Duration::from_secs(10));
        assert_eq!(code, Some(0), "a worker told to stop exits cleanly: {stderr}");
    }
    assert_pool_gone(&pool);
}

#[test]
fn sigint_of_robopt_stops_its_workers_and_leaves_nothing() {
    let dir = scratch("sigint");
    let pool = unique_pool("sigint");
    let problem = dir.join("long.toml");
    std::fs::write(&problem, "[task]\nduration = 2.0\n").unwrap();
    let out = dir.join("out");
    let robopt = Proc::start(
        "robopt",
        &[
            "run",
            "--problem",
            problem.to_str().unwrap(),
            "--generations",
            "100000",
            "--workers",
            "2",
            "--pool",
            &pool,
            "--out",
            out.to_str().unwrap(),
        ],
    );
    assert!(
        wait_until(Duration::from_secs(20), || processes_mentioning(&pool).len() >= 3),
        "the workers started"
    );
    std::thread::sleep(Duration::from_millis(300));
    robopt.signal(libc::SIGINT);
    let (code, _, stderr) = robopt.finish(Duration::from_secs(15));
    assert_eq!(
        code,
        Some(130),
        "an interrupted run ends as SIGINT says (128 + 2): {stderr}"
    );
    assert!(
        stderr.contains("interrupted by SIGINT") && stderr.contains(&format!("robopt run --resume {}", out.display())),
        "the message names the command that continues the run: {stderr}"
    );
    assert!(!out.join("result.json").exists(), "no result from an interrupted run");
    assert_pool_gone(&pool);
}

#[test]
fn a_second_coordinator_on_a_pool_is_refused() {
    let dir = scratch("second");
    let pool = unique_pool("second");
    let first = Proc::start(
        "robopt",
        &[
            "run",
            "--task",
            "paper:det-cubic",
            "--pool",
            &pool,
            "--no-spawn",
            "--join-timeout-s",
            "30",
            "--out",
            dir.join("a").to_str().unwrap(),
        ],
    );
    assert!(
        wait_until(Duration::from_secs(10), || !pool_files(&pool).is_empty()),
        "the first coordinator is up"
    );
    let (code, _, stderr) = Proc::start(
        "robopt",
        &[
            "run",
            "--task",
            "paper:det-cubic",
            "--pool",
            &pool,
            "--no-spawn",
            "--out",
            dir.join("b").to_str().unwrap(),
        ],
    )
    .finish(Duration::from_secs(20));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("already has a coordinator"), "{stderr}");
    first.signal(libc::SIGTERM);
    let (code, _, _) = first.finish(Duration::from_secs(10));
    assert_eq!(code, Some(143), "128 + SIGTERM");
    assert_pool_gone(&pool);
}

/// A worker that announces `flag value` is refused: it exits with code 2
/// saying `why`, the coordinator names `value` and runs on with a proper
/// worker.
fn an_alien_worker_is_refused_on_both_sides(tag: &str, flag: &str, value: &str, why: &str) {
    let dir = scratch(tag);
    let pool = unique_pool(tag);
    let coordinator = Proc::start(
        "robopt",
        &[
            "run",
            "--task",
            "paper:det-cubic",
            "--population",
            "8",
            "--generations",
            "3",
            "--pool",
            &pool,
            "--no-spawn",
            "--join-timeout-s",
            "30",
            "--out",
            dir.join("out").to_str().unwrap(),
        ],
    );
    let alien = Proc::start(
        "robopt-worker",
        &["--pool", &pool, "--once", flag, value, "--join-timeout-s", "20"],
    );
    let (code, _, alien_stderr) = alien.finish(Duration::from_secs(20));
    assert_eq!(code, Some(2), "{alien_stderr}");
    assert!(
        alien_stderr.contains("refused") && alien_stderr.contains(why) && alien_stderr.contains(value),
        "{alien_stderr}"
    );
    let worker = Proc::start("robopt-worker", &["--pool", &pool, "--once", "--join-timeout-s", "20"]);
    let (code, _, stderr) = coordinator.finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "the run goes on with a proper worker: {stderr}");
    assert!(
        stderr.contains("refused a worker") && stderr.contains(value),
        "{stderr}"
    );
    let result: Value = serde_json::from_str(&std::fs::read_to_string(dir.join("out/result.json")).unwrap()).unwrap();
    assert_eq!(result["pool"]["refused_workers"].as_u64(), Some(1));
    let _ = worker.finish(Duration::from_secs(10));
    assert_pool_gone(&pool);
}

#[test]
fn a_worker_of_another_protocol_version_is_refused_on_both_sides() {
    an_alien_worker_is_refused_on_both_sides("version", "--announce-protocol-version", "999", "protocol version");
}

#[test]
fn a_worker_built_from_other_model_code_is_refused_on_both_sides() {
    an_alien_worker_is_refused_on_both_sides("build", "--announce-model-build", "00000000deadbeef", "model build");
}

#[test]
fn a_worker_whose_coordinator_died_exits_and_cleans_up() {
    let dir = scratch("orphan");
    let pool = unique_pool("orphan");
    let coordinator = endless_coordinator(&pool, &dir.join("out"));
    let worker = Proc::start(
        "robopt-worker",
        &["--pool", &pool, "--once", "--join-timeout-s", "30", "--verbose"],
    );
    // Wait until the worker is busy (its results make the coordinator's
    // progress), then kill the coordinator without a chance to clean up.
    std::thread::sleep(Duration::from_millis(1500));
    coordinator.signal(libc::SIGKILL);
    let _ = coordinator.finish(Duration::from_secs(5));
    let (code, _, stderr) = worker.finish(Duration::from_secs(10));
    assert_eq!(code, Some(0), "the worker leaves by itself within 10 s: {stderr}");
    assert!(
        stderr.contains("CoordinatorGone") && !stderr.contains(" 0 items costed"),
        "it was working: {stderr}"
    );
    assert_pool_gone(&pool);
}

#[test]
fn a_worker_leaves_on_sigterm_and_sigint_within_a_second() {
    for (tag, signal) in [("term", libc::SIGTERM), ("int", libc::SIGINT)] {
        let pool = unique_pool(&format!("sig{tag}"));
        let worker = Proc::start("robopt-worker", &["--pool", &pool, "--once", "--join-timeout-s", "60"]);
        assert!(
            wait_until(Duration::from_secs(10), || !pool_files(&pool).is_empty()),
            "the worker is up"
        );
        // iceoryx2 installs its signal handler while the node is created,
        // after its first files appear; a signal before that ends the
        // process the default way.
        std::thread::sleep(Duration::from_millis(300));
        worker.signal(signal);
        let started = std::time::Instant::now();
        let (code, _, stderr) = worker.finish(Duration::from_secs(5));
        assert_eq!(code, Some(0), "{tag}: {stderr}");
        assert!(
            started.elapsed() < Duration::from_secs(1),
            "{tag}: left after {:?}",
            started.elapsed()
        );
        assert_pool_gone(&pool);
    }
}

#[test]
fn the_next_coordinator_clears_what_killed_processes_left() {
    let dir = scratch("leftovers");
    let pool = unique_pool("leftovers");
    // A worker and a coordinator, both killed without a chance to clean up.
    let worker = Proc::start("robopt-worker", &["--pool", &pool, "--once", "--join-timeout-s", "60"]);
    let coordinator = endless_coordinator(&pool, &dir.join("a"));
    assert!(
        wait_until(Duration::from_secs(10), || dir
            .join("a/checkpoint.a.bin")
            .metadata()
            .is_ok_and(|m| m.len() > 0)),
        "the run is under way"
    );
    worker.signal(libc::SIGKILL);
    coordinator.signal(libc::SIGKILL);
    let _ = worker.finish(Duration::from_secs(5));
    let _ = coordinator.finish(Duration::from_secs(5));
    assert!(!pool_files(&pool).is_empty(), "a SIGKILL leaves files behind");
    // The next run on that pool clears them and leaves nothing itself.
    let result = run(&dir, "b", &["--pool", &pool, "--workers", "1"]);
    assert!(result["best_cost_m"].is_number());
    assert_pool_gone(&pool);
}

/// A worker started by hand serves run after run on its pool (and says
/// goodbye after each), and leaves only when stopped; then nothing of the
/// pool is left.
#[test]
fn a_worker_started_by_hand_serves_one_run_after_another_until_stopped() {
    let dir = scratch("many");
    let pool = unique_pool("many");
    let worker = Proc::start(
        "robopt-worker",
        &["--pool", &pool, "--join-timeout-s", "60", "--verbose"],
    );
    let mut results = Vec::new();
    for run in ["a", "b", "c"] {
        let out = dir.join(run);
        let (code, _, stderr) = Proc::start(
            "robopt",
            &[
                "run",
                "--task",
                "paper:det-cubic",
                "--population",
                "8",
                "--generations",
                "3",
                "--pool",
                &pool,
                "--no-spawn",
                "--join-timeout-s",
                "20",
                "--out",
                out.to_str().unwrap(),
            ],
        )
        .finish(RUN_TIMEOUT);
        assert_eq!(code, Some(0), "run {run} on the same worker: {stderr}");
        let result: Value = serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
        assert_eq!(result["pool"]["workers_joined"].as_u64(), Some(1), "{run}");
        assert_eq!(
            result["pool"]["items_costed_by_workers"], result["pool"]["results_used"],
            "run {run}: the worker's goodbye counts what it costed for this run"
        );
        results.push(result["best_cost_m"].clone());
    }
    assert!(
        results.windows(2).all(|w| w[0] == w[1]),
        "the same run three times: {results:?}"
    );
    assert!(!pool_files(&pool).is_empty(), "the pool stays while its worker waits");
    assert!(worker.signal(libc::SIGTERM));
    let (code, _, stderr) = worker.finish(Duration::from_secs(10));
    assert_eq!(code, Some(0), "{stderr}");
    assert_eq!(stderr.matches("joined the coordinator").count(), 3, "{stderr}");
    assert_pool_gone(&pool);
}

/// Every optimizer gives the same numbers in this process and on 1 or 3
/// workers of a fresh pool (a NOF budget that no population divides, so
/// the cut-short last generation is covered too).
#[test]
fn every_optimizer_gives_the_same_numbers_whatever_the_workers() {
    let scratch = scratch("every-optimizer");
    let dir: &Path = scratch.as_ref();
    for optimizer in ["de", "ga", "jde", "shade", "lshade", "cmaes"] {
        let results: Vec<Value> = ["0", "1", "3"]
            .iter()
            .map(|workers| {
                let pool = unique_pool(&format!("opt-{optimizer}-{workers}"));
                let mut extra = vec!["--optimizer", optimizer, "--workers", workers];
                if *workers != "0" {
                    extra.extend(["--pool", &pool]);
                }
                let result = run_budget(dir, &format!("{optimizer}-{workers}"), &["--nof", "301"], &extra);
                if *workers != "0" {
                    assert_pool_gone(&pool);
                }
                result
            })
            .collect();
        assert_eq!(results[0]["nof"], 301, "{optimizer}");
        assert_eq!(results[0]["optimizer"], optimizer);
        for other in &results[1..] {
            assert_eq!(
                numbers(&results[0]),
                numbers(other),
                "{optimizer}: in-process vs {} workers",
                other["workers"]
            );
        }
    }
}

#[test]
fn every_estimator_and_redraw_gives_the_same_numbers_whatever_the_workers() {
    let scratch = scratch("every-estimator");
    let dir: &Path = scratch.as_ref();
    // Items of 8 split a candidate's simulations; 12 samples leave a part
    // block; replicates, redraws and every objective go through the pool.
    let cases = [
        (
            "sobol",
            "common_random_numbers = \"per-generation\"",
            "estimator = \"sobol\"\nsamples = 16\nreplicates = 2\nobjective = \"mean+ks\"\nk = 2.0",
        ),
        (
            "lhs",
            "common_random_numbers = false",
            "estimator = \"lhs\"\nsamples = 12\nobjective = \"quantile\"\nq = 0.8",
        ),
        (
            "ff",
            "common_random_numbers = true",
            "estimator = \"full-factorial\"\nobjective = \"sn\"",
        ),
        (
            "oa",
            "common_random_numbers = \"per-generation\"",
            "replicates = 3\nobjective = \"max\"",
        ),
    ];
    for (name, redraw, robust) in cases {
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(
            &path,
            format!("[task]\nduration = 0.5\n[disturbance]\n{redraw}\n[robust]\n{robust}\n"),
        )
        .unwrap();
        let problem = path.to_string_lossy().into_owned();
        let results: Vec<Value> = ["0", "1", "3"]
            .iter()
            .map(|workers| {
                let pool = unique_pool(&format!("est-{name}-{workers}"));
                let mut extra = vec!["--workers", workers];
                if *workers != "0" {
                    extra.extend(["--pool", &pool]);
                }
                let result = run_problem(dir, &format!("{name}-{workers}"), &problem, &["--nof", "161"], &extra);
                if *workers != "0" {
                    assert_pool_gone(&pool);
                }
                result
            })
            .collect();
        let sims = results[0]["robust"]["simulations_per_candidate"].as_u64().unwrap();
        assert_eq!(
            sims,
            [32, 12, 16, 24][cases.iter().position(|c| c.0 == name).unwrap()],
            "{name}"
        );
        assert_eq!(results[0]["corner_simulations"].as_u64().unwrap() % sims, 0, "{name}");
        for other in &results[1..] {
            assert_eq!(
                numbers(&results[0]),
                numbers(other),
                "{name}: in-process vs {} workers",
                other["workers"]
            );
        }
    }
}
