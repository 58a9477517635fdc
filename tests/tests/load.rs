//! The pool under load on this machine's cores: many more workers than
//! cores, several runs at once, and a long series of runs on one external
//! pool. Numbers never change, and nothing outlives the runs.

use std::path::Path;
use std::time::Duration;

use robopt_tests::{assert_pool_gone, read_result, result_numbers, scratch, unique_pool, worker_pids, PoolGuard, Proc};
use serde_json::Value;

const TIMEOUT: Duration = Duration::from_secs(300);

/// `robopt run` of `task` (NP 12 over `generations`) under `seed` into
/// `out`, with `extra` flags; started, not waited for.
fn start_run(task: &str, generations: &str, seed: &str, out: &Path, extra: &[&str]) -> Proc {
    let out = out.to_string_lossy().into_owned();
    let mut args = vec![
        "run",
        "--task",
        task,
        "--population",
        "12",
        "--generations",
        generations,
        "--seed",
        seed,
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    Proc::start("robopt", &args)
}

fn finish_run(run: Proc, out: &Path) -> Value {
    let (code, _, stderr) = run.finish(TIMEOUT);
    assert_eq!(code, Some(0), "{}: {stderr}", out.display());
    read_result(out)
}

/// Resident memory of a process, kB.
fn rss_kb(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .unwrap_or_else(|| panic!("no VmRSS for pid {pid}"))
}

#[test]
fn thirty_two_workers_on_two_cores_give_the_numbers_of_none() {
    let dir = scratch("load32");
    let pool = unique_pool("load32");
    let _files = PoolGuard(pool.clone());
    let solo = finish_run(
        start_run("paper:cubic-i", "8", "7", &dir.join("w0"), &["--workers", "0"]),
        &dir.join("w0"),
    );
    let crowded = finish_run(
        start_run(
            "paper:cubic-i",
            "8",
            "7",
            &dir.join("w32"),
            &["--workers", "32", "--pool", &pool],
        ),
        &dir.join("w32"),
    );
    assert_eq!(result_numbers(&crowded), result_numbers(&solo));
    let stats = &crowded["pool"];
    assert_eq!(stats["spawned_workers"].as_u64(), Some(32), "{stats}");
    assert!(stats["workers_joined"].as_u64().unwrap() >= 1, "{stats}");
    assert_eq!(stats["worker_failures"].as_u64(), Some(0), "{stats}");
    eprintln!(
        "32 workers: {} joined, {} items sent, {} hedged",
        stats["workers_joined"], stats["items_sent"], stats["hedged_items"]
    );
    assert_pool_gone(&pool);
}

#[test]
fn eight_runs_at_once_each_equal_their_solo_run() {
    let dir = scratch("load8");
    let seeds: Vec<String> = (1..=8).map(|s| s.to_string()).collect();
    let pools: Vec<String> = (1..=8).map(|s| unique_pool(&format!("load8-{s}"))).collect();
    let _files: Vec<PoolGuard> = pools.iter().cloned().map(PoolGuard).collect();
    let flags = |pool: &str| {
        vec![
            "--workers".to_string(),
            "2".to_string(),
            "--pool".to_string(),
            pool.to_string(),
        ]
    };
    let mut solo = Vec::new();
    for (seed, pool) in seeds.iter().zip(&pools) {
        let out = dir.join(format!("solo{seed}"));
        let f = flags(pool);
        let f: Vec<&str> = f.iter().map(String::as_str).collect();
        solo.push(finish_run(start_run("paper:cubic-ii", "6", seed, &out, &f), &out));
        assert_pool_gone(pool);
    }
    let together: Vec<(Proc, std::path::PathBuf)> = seeds
        .iter()
        .zip(&pools)
        .map(|(seed, pool)| {
            let out = dir.join(format!("together{seed}"));
            let f = flags(pool);
            let f: Vec<&str> = f.iter().map(String::as_str).collect();
            (start_run("paper:cubic-ii", "6", seed, &out, &f), out)
        })
        .collect();
    let together: Vec<Value> = together.into_iter().map(|(run, out)| finish_run(run, &out)).collect();
    for ((alone, crowded), seed) in solo.iter().zip(&together).zip(&seeds) {
        assert_eq!(result_numbers(crowded), result_numbers(alone), "seed {seed}");
    }
    // Different seeds, different runs: the comparison could fail.
    assert_ne!(result_numbers(&solo[0]), result_numbers(&solo[1]));
    for pool in &pools {
        assert_pool_gone(pool);
    }
}

#[test]
fn two_hundred_runs_on_one_external_pool_leave_nothing_and_memory_stays_flat() {
    const RUNS: usize = 200;
    let dir = scratch("load200");
    let pool = unique_pool("load200");
    let _files = PoolGuard(pool.clone());
    let workers: Vec<Proc> = (0..2)
        .map(|_| Proc::start("robopt-worker", &["--pool", &pool, "--join-timeout-s", "60"]))
        .collect();
    let mut pids: Vec<u32> = workers.iter().map(Proc::pid).collect();
    pids.sort_unstable();
    let mut first_of_seed: Vec<Option<Value>> = vec![None; 4];
    let mut rss_after_first = Vec::new();
    for run in 0..RUNS {
        let out = dir.join(format!("r{run}"));
        let seed = (run % 4).to_string();
        let result = finish_run(
            start_run(
                "paper:det-cubic",
                "3",
                &seed,
                &out,
                &[
                    "--pool",
                    &pool,
                    "--no-spawn",
                    "--workers",
                    "2",
                    "--join-timeout-s",
                    "30",
                ],
            ),
            &out,
        );
        assert_eq!(result["pool"]["workers_joined"].as_u64(), Some(2), "run {run}");
        let numbers = result_numbers(&result);
        match &first_of_seed[run % 4] {
            None => first_of_seed[run % 4] = Some(serde_json::to_value(&numbers).unwrap()),
            Some(first) => assert_eq!(&serde_json::to_value(&numbers).unwrap(), first, "run {run}"),
        }
        // Only the workers are left between runs.
        let mut alive = worker_pids(&pool);
        alive.sort_unstable();
        assert_eq!(alive, pids, "run {run}: the pool's processes are its two workers");
        std::fs::remove_dir_all(&out).unwrap();
        if run == 0 {
            rss_after_first = pids.iter().map(|&p| rss_kb(p)).collect();
        }
    }
    let rss_after_last: Vec<u64> = pids.iter().map(|&p| rss_kb(p)).collect();
    eprintln!("worker RSS after run 1: {rss_after_first:?} kB; after run {RUNS}: {rss_after_last:?} kB");
    for (first, last) in rss_after_first.iter().zip(&rss_after_last) {
        // Flat: a leak of even 10 kB a run would show as 2 MB.
        assert!(
            *last <= first + 1024,
            "worker RSS grew from {first} kB after run 1 to {last} kB after run {RUNS}"
        );
    }
    for worker in workers {
        worker.signal(libc::SIGTERM);
        let (code, _, stderr) = worker.finish(Duration::from_secs(10));
        assert_eq!(code, Some(0), "{stderr}");
    }
    assert_pool_gone(&pool);
}
