//! A run that survives: a worker killed or frozen mid-run, the coordinator
//! killed and the run resumed, two runs at once. Each must end with the
//! numbers of an undisturbed run, and leave no worker and no pool file.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::Duration;

use robopt_tests::{
    assert_pool_gone, heavy_problem, pool_file_modes, read_result, result_numbers, run_args, scratch, unique_pool,
    wait_until, worker_pids, Proc,
};
use serde_json::Value;

const RUN_TIMEOUT: Duration = Duration::from_secs(60);
const GENERATIONS: &str = "500";

/// The undisturbed in-process run every fault test compares with.
fn reference() -> &'static Value {
    static REFERENCE: OnceLock<Value> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = scratch("reference");
        let problem = heavy_problem(&dir);
        let out = dir.join("out");
        let mut args = run_args(&problem, GENERATIONS, "3", out.to_str().unwrap());
        args.extend(["--workers", "0"]);
        let (code, _, stderr) = Proc::start("robopt", &args).finish(RUN_TIMEOUT);
        assert_eq!(code, Some(0), "{stderr}");
        read_result(&out)
    })
}

/// Starts a two-worker run on a named pool and waits until both workers
/// are up and costing.
fn start_two_worker_run(dir: &Path, pool: &str) -> (Proc, PathBuf) {
    let problem = heavy_problem(dir);
    let out = dir.join("out");
    let mut args = run_args(&problem, GENERATIONS, "3", out.to_str().unwrap());
    args.extend(["--workers", "2", "--pool", pool]);
    let robopt = Proc::start("robopt", &args);
    assert!(
        wait_until(Duration::from_secs(20), || worker_pids(pool).len() == 2),
        "two workers started"
    );
    assert!(
        wait_until(Duration::from_secs(20), || std::fs::metadata(
            out.join("checkpoint.a.bin")
        )
        .is_ok_and(|m| m.len() > 0)),
        "the run is under way"
    );
    (robopt, out)
}

#[test]
fn sigkill_of_one_of_two_workers_changes_no_number() {
    let dir = scratch("kill-worker");
    let pool = unique_pool("killworker");
    let (robopt, out) = start_two_worker_run(&dir, &pool);
    // The pool's shared memory is its owner's alone, and small: a
    // container's /dev/shm is 64 MB by default (each worker's results
    // segment alone was once a 352 MB sparse file).
    let mut bytes = 0;
    for (path, mode) in pool_file_modes(&pool) {
        assert_eq!(mode & 0o077, 0, "{path} has mode {mode:o}");
        bytes += std::fs::metadata(&path).map_or(0, |m| m.len());
    }
    assert!(bytes < 32 << 20, "the pool's files take {bytes} bytes");
    let victim = worker_pids(&pool)[0];
    // SAFETY: kill(2) on a worker this test's run started.
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    let (code, _, stderr) = robopt.finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let result = read_result(&out);
    assert_eq!(result_numbers(&result), result_numbers(reference()));
    assert!(
        result["pool"]["worker_failures"].as_u64() >= Some(1),
        "{}",
        result["pool"]
    );
    assert!(
        result["pool"]["replacement_workers"].as_u64() >= Some(1),
        "{}",
        result["pool"]
    );
    assert_pool_gone(&pool);
}

#[test]
fn sigstop_of_one_of_two_workers_changes_no_number() {
    let dir = scratch("stop-worker");
    let pool = unique_pool("stopworker");
    let (robopt, out) = start_two_worker_run(&dir, &pool);
    let victim = worker_pids(&pool)[0];
    // SAFETY: kill(2) on a worker this test's run started.
    unsafe { libc::kill(victim as i32, libc::SIGSTOP) };
    let (code, _, stderr) = robopt.finish(RUN_TIMEOUT);
    // Whatever happened, never leave a stopped process behind.
    unsafe { libc::kill(victim as i32, libc::SIGKILL) };
    assert_eq!(code, Some(0), "{stderr}");
    let result = read_result(&out);
    assert_eq!(result_numbers(&result), result_numbers(reference()));
    let pool_report = &result["pool"];
    let (resent, hedged) = (
        pool_report["redispatched_items"].as_u64().unwrap(),
        pool_report["hedged_items"].as_u64().unwrap(),
    );
    assert!(resent + hedged >= 1, "{pool_report}");
    // The stopped worker is suspect after its first silent generation and
    // gets no more work: not half of every generation, hedged each time.
    let used = pool_report["results_used"].as_u64().unwrap();
    assert!(resent + hedged < used / 10, "{pool_report}");
    assert_pool_gone(&pool);
}

#[test]
fn a_killed_coordinator_resumes_to_the_same_result() {
    let dir = scratch("kill-coordinator");
    let pool = unique_pool("killcoord");
    let (robopt, out) = start_two_worker_run(&dir, &pool);
    std::thread::sleep(Duration::from_millis(300));
    robopt.signal(libc::SIGKILL);
    let _ = robopt.finish(Duration::from_secs(5));
    assert!(!out.join("result.json").exists());
    assert!(
        wait_until(Duration::from_secs(10), || worker_pids(&pool).is_empty()),
        "the orphaned workers leave within 10 s"
    );

    let (code, _, stderr) =
        Proc::start("robopt", &["run", "--resume", out.to_str().unwrap(), "--workers", "2"]).finish(RUN_TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let result = read_result(&out);
    assert_eq!(result["resumed"], Value::Bool(true));
    assert_eq!(result_numbers(&result), result_numbers(reference()));
    assert!(
        !out.join("checkpoint.a.bin").exists() && !out.join("checkpoint.b.bin").exists(),
        "the result supersedes the checkpoint"
    );
    assert_pool_gone(&pool);

    let (code, _, stderr) = Proc::start("robopt", &["run", "--resume", out.to_str().unwrap()]).finish(RUN_TIMEOUT);
    assert_eq!(code, Some(2), "a finished run cannot be resumed: {stderr}");
    assert!(stderr.contains("already finished"), "{stderr}");
    let empty = scratch("no-checkpoint");
    let (code, _, stderr) = Proc::start("robopt", &["run", "--resume", empty.to_str().unwrap()]).finish(RUN_TIMEOUT);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("no checkpoint"), "{stderr}");
}

#[test]
fn two_runs_at_once_each_equal_their_solo_run() {
    let dir = scratch("concurrent");
    let problem = dir.join("short.toml");
    std::fs::write(&problem, "[task]\nduration = 0.8\n").unwrap();
    let p = problem.to_string_lossy().into_owned();
    let args = |seed: &'static str, out: &Path, workers: &'static str| -> Vec<String> {
        [
            "run",
            "--problem",
            &p,
            "--generations",
            "30",
            "--seed",
            seed,
            "--workers",
            workers,
            "--out",
            out.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let start = |a: Vec<String>| Proc::start("robopt", &a.iter().map(String::as_str).collect::<Vec<_>>());
    let a = start(args("21", &dir.join("a"), "2"));
    let b = start(args("22", &dir.join("b"), "2"));
    for (name, run) in [("a", a), ("b", b)] {
        let (code, _, stderr) = run.finish(RUN_TIMEOUT);
        assert_eq!(code, Some(0), "run {name}: {stderr}");
    }
    for (name, seed) in [("a", "21"), ("b", "22")] {
        let solo = dir.join(format!("{name}-solo"));
        let (code, _, stderr) = start(args(seed, &solo, "0")).finish(RUN_TIMEOUT);
        assert_eq!(code, Some(0), "{stderr}");
        assert_eq!(
            result_numbers(&read_result(&dir.join(name))),
            result_numbers(&read_result(&solo)),
            "run {name}"
        );
        let pool = read_result(&dir.join(name))["pool"]["pool"]
            .as_str()
            .unwrap()
            .to_string();
        assert_pool_gone(&pool);
    }
}
