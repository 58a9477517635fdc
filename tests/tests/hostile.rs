//! Hostile members of a pool (`robopt-rogue`, a test binary speaking the
//! pool's protocol): a coordinator that sends a real worker hostile designs
//! and malformed items, and a worker that floods a real coordinator with
//! hellos and sends its results twice, for other runs, under other ids and
//! for items never sent. Neither crashes a robopt process or changes a
//! number. Every process is stopped and no pool file is left.

use std::collections::BTreeMap;
use std::time::Duration;

use robopt_tests::{assert_pool_gone, read_result, result_numbers, scratch, unique_pool, PoolGuard, Proc};

const TIMEOUT: Duration = Duration::from_secs(90);

/// The rogue coordinator's lines `item ID NAME status S errors E,…`, by name
/// (items of an overfull message's empty slots are named "?").
fn answers(stdout: &str) -> BTreeMap<String, Vec<(u32, Vec<f64>)>> {
    let mut by_name: BTreeMap<String, Vec<(u32, Vec<f64>)>> = BTreeMap::new();
    for line in stdout.lines().filter(|l| l.starts_with("item ")) {
        let words: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(words.len(), 7, "{line}");
        let status: u32 = words[4].parse().unwrap();
        let errors = words[6].split(',').map(|e| e.parse().unwrap()).collect();
        by_name.entry(words[2].to_string()).or_default().push((status, errors));
    }
    by_name
}

#[test]
fn a_worker_answers_hostile_designs_and_malformed_items_and_stays_up() {
    let pool = unique_pool("hostile-c");
    let _files = PoolGuard(pool.clone());
    let worker = Proc::start("robopt-worker", &["--pool", &pool, "--once", "--join-timeout-s", "60"]);
    let (code, stdout, stderr) = Proc::start("robopt-rogue", &["coordinator", &pool]).finish(TIMEOUT);
    assert_eq!(code, Some(0), "the rogue coordinator: {stderr}");
    let (code, _, worker_stderr) = worker.finish(Duration::from_secs(10));
    assert_eq!(code, Some(0), "the worker ends as it should: {worker_stderr}");
    assert!(!worker_stderr.contains("panicked"), "{worker_stderr}");
    assert!(
        worker_stderr.contains("cannot cost the problem of run 7e57") && worker_stderr.contains("digest"),
        "the corrupt problem is refused, saying why: {worker_stderr}"
    );
    assert_pool_gone(&pool);

    let answers = answers(&stdout);
    let one = |name: &str| -> &(u32, Vec<f64>) {
        let a = answers
            .get(name)
            .unwrap_or_else(|| panic!("no answer for {name}: {stdout}"));
        assert_eq!(a.len(), 1, "{name}: {a:?}");
        &a[0]
    };
    const OK: u32 = 0;
    const UNREACHABLE: u32 = 1;
    const REJECTED: u32 = 2;
    const DIVERGED: u32 = 3;
    const BAD_PROBLEM: u32 = 4;
    // What is not a finite design of the right length, or asks for runs
    // that do not exist, is rejected: nothing is simulated.
    for name in [
        "nan",
        "one-nan",
        "inf",
        "-inf",
        "short",
        "no-runs",
        "runs-beyond",
        "first-run-max",
        "design-len-max",
        "design-full",
    ] {
        assert_eq!(one(name).0, REJECTED, "{name}");
    }
    assert_eq!(one("bad-problem").0, BAD_PROBLEM);
    // Finite but absurd designs are simulated or found out of reach: never
    // an Ok with an error that is not finite, never a crash.
    for name in ["subnormal", "huge", "max", "negative", "zero"] {
        let (status, errors) = one(name);
        assert!([UNREACHABLE, DIVERGED, OK].contains(status), "{name}: {status}");
        if *status == OK {
            assert!(errors.iter().all(|e| e.is_finite()), "{name}: {errors:?}");
        }
        if *status == DIVERGED {
            assert!(errors.iter().any(|e| e.is_infinite()), "{name}: {errors:?}");
        }
    }
    // The empty slots of a message claiming u32::MAX items: bounded by the
    // array, each rejected.
    let empty = &answers["?"];
    assert!(
        !empty.is_empty() && empty.iter().all(|(s, _)| *s == REJECTED),
        "{empty:?}"
    );

    // Between all that, the honest items got the numbers robopt computes.
    let nominal = stdout
        .lines()
        .find_map(|l| l.strip_prefix("nominal "))
        .expect("the rogue says its nominal design");
    let (code, cost, stderr) = Proc::start(
        "robopt",
        &[
            "cost",
            "--task",
            "paper:cubic-i",
            "--seed",
            "3",
            "--json",
            "--design",
            nominal,
        ],
    )
    .finish(TIMEOUT);
    assert_eq!(code, Some(0), "{stderr}");
    let cost: serde_json::Value = serde_json::from_str(&cost).unwrap();
    let expected: Vec<f64> = cost["corner_errors_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_f64().unwrap())
        .take(8)
        .collect();
    for name in ["nominal", "nominal-again", "replicate-max", "overfull"] {
        let (status, errors) = one(name);
        assert_eq!(*status, OK, "{name}");
        assert_eq!(
            errors[..expected.len()],
            expected[..],
            "{name}: the same bits as robopt cost"
        );
    }
}

#[test]
fn a_flooding_duplicating_worker_changes_no_number() {
    let dir = scratch("hostile-w");
    let pool = unique_pool("hostile-w");
    let _files = PoolGuard(pool.clone());
    let solo_out = dir.join("solo");
    let pooled_out = dir.join("pooled");
    let run = |out: &std::path::Path, extra: &[&str]| {
        let out = out.to_string_lossy().into_owned();
        let mut args = vec![
            "run",
            "--task",
            "paper:cubic-i",
            "--population",
            "12",
            "--generations",
            "8",
            "--seed",
            "5",
            "--out",
            &out,
        ];
        args.extend_from_slice(extra);
        let (code, _, stderr) = Proc::start("robopt", &args).finish(TIMEOUT);
        assert_eq!(code, Some(0), "{stderr}");
        stderr
    };
    run(&solo_out, &["--workers", "0"]);

    let rogue = Proc::start("robopt-rogue", &["worker", &pool]);
    let stderr = run(
        &pooled_out,
        &[
            "--pool",
            &pool,
            "--no-spawn",
            "--workers",
            "1",
            "--join-timeout-s",
            "30",
        ],
    );
    let (code, _, rogue_stderr) = rogue.finish(TIMEOUT);
    assert_eq!(code, Some(0), "the rogue was stopped like any worker: {rogue_stderr}");
    assert_pool_gone(&pool);

    let (solo, pooled) = (read_result(&solo_out), read_result(&pooled_out));
    assert_eq!(
        result_numbers(&pooled),
        result_numbers(&solo),
        "the flood changed the numbers"
    );
    let stats = &pooled["pool"];
    let count = |key: &str| stats[key].as_u64().unwrap_or_else(|| panic!("{key}: {stats}"));
    // The rogue alone costs the run (so every result comes twice), and no
    // stranger's hello (an id without a node, id 0, another protocol) was
    // admitted.
    assert_eq!(count("workers_joined"), 1, "{stats}");
    assert!(count("duplicate_results") > 0, "every rogue result came twice: {stats}");
    assert!(count("stray_results") > 0, "results for items never sent: {stats}");
    // The rogue's 16 ids of another protocol, each counted once however
    // often it repeats them (bursts sent before the coordinator was up are
    // lost), and said on stderr for the first five only.
    let refused = count("refused_workers");
    assert!((1..=16).contains(&refused), "hellos of another protocol: {stats}");
    let said = stderr.matches("robopt: refused a worker").count() as u64;
    assert_eq!(said, refused.min(5), "refusals said at most five times: {stderr}");
    assert_eq!(stderr.contains("robopt: refused more workers"), refused > 5, "{stderr}");
    assert!(
        count("dropped_messages") > 16,
        "unknown kinds, id 0, strangers, other runs: {stats}"
    );
    // Each item's result was used once, whatever came again.
    let costed = pooled["nof"].as_u64().unwrap() - pooled["infeasible_candidates"].as_u64().unwrap();
    assert_eq!(count("results_used"), costed, "{stats}");
    assert!(stderr.contains("robopt: dropped"), "what is dropped is said: {stderr}");
}
