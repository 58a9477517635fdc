//! The `robopt` binary as a user meets it: bad input refused with exit code
//! 2, a message naming field and value, and nothing written; runs that
//! reproduce bit for bit; `cost` reproducing a run's best cost; `simulate`
//! agreeing with the reference cases through its file interface.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn robopt(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_robopt"))
        .args(args)
        .output()
        .expect("robopt starts")
}

/// A scratch folder removed when the test ends, however it ends.
fn scratch(name: &str) -> tempfile::TempDir {
    tempfile::Builder::new()
        .prefix(&format!("robopt-cli-{name}-"))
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
fn assert_refused(output: &Output, expected: &str) {
    assert_eq!(output.status.code(), Some(2), "exit code; stderr: {}", stderr(output));
    assert!(
        output.stdout.is_empty(),
        "no output on refusal, got {:?}",
        String::from_utf8_lossy(&output.stdout)
    );
    let message = stderr(output);
    assert!(
        message.contains(expected),
        "stderr {message:?} should contain {expected:?}"
    );
    assert!(!message.contains("panicked"), "{message}");
}

#[test]
fn bad_designs_are_refused_naming_field_value_and_flag() {
    let t = "paper:cubic-i";
    assert_refused(
        &robopt(&["simulate", "--task", t, "--design", "0.4,0.4,-2,2"]),
        "m1 = -2 kg",
    );
    assert_refused(&robopt(&["cost", "--task", t, "--design", "0,0.4,2,2"]), "l1 = 0 m");
    assert_refused(
        &robopt(&[
            "simulate",
            "--task",
            t,
            "--design",
            "0.4,0.4,2,2",
            "--actual",
            "0.4,NaN,2,2",
        ]),
        "l2 = NaN m",
    );
    assert_refused(
        &robopt(&["simulate", "--task", t, "--design", "0.4,0.4,2,inf"]),
        "m2 = inf kg",
    );
    assert_refused(
        &robopt(&["cost", "--task", t, "--design", "0.4,0.4,2"]),
        "four comma-separated numbers",
    );
    assert_refused(
        &robopt(&["cost", "--task", "paper:cubic-ix", "--design", "0.4,0.4,2,2"]),
        "unknown task \"paper:cubic-ix\"",
    );
}

#[test]
fn bad_problem_files_are_refused_before_any_work() {
    let dir = scratch("problems");
    let dir = dir.path();
    let cases = [
        ("[bounds]\nl1 = [0.6, 0.2]\n", "bounds.l1 = [0.6, 0.2]"),
        ("[bounds]\nm1 = [-1.0, 5.0]\n", "bounds.m1 = [-1, 5]"),
        ("[task]\nduration = 0.0\n", "task.duration = 0"),
        ("[simulation]\ndt = -0.001\n", "simulation.dt = -0.001"),
        ("[task]\ntrajectory = \"septic\"\n", "septic"),
        ("[tolerance]\nl1 = 1e-4\nl3 = 1e-4\n", "l3"),
        ("[task\nstart = [", "not a valid problem definition"),
        (
            "[task]\ndestination = [3.0, 0.0]\n",
            "no design within the bounds can reach the task",
        ),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let file = write(dir, &format!("p{i}.toml"), text);
        let out = dir.join(format!("run{i}"));
        let csv = dir.join(format!("trajectory{i}.csv"));
        assert_refused(
            &robopt(&["cost", "--problem", &file, "--design", "0.4,0.4,2,2"]),
            expected,
        );
        assert_refused(
            &robopt(&[
                "simulate",
                "--problem",
                &file,
                "--design",
                "0.4,0.4,2,2",
                "--trajectory-csv",
                csv.to_str().unwrap(),
            ]),
            expected,
        );
        assert_refused(
            &robopt(&["run", "--problem", &file, "--out", out.to_str().unwrap()]),
            expected,
        );
        assert!(!out.exists() && !csv.exists(), "nothing may be written for {text:?}");
    }
    let missing = dir.join("missing.toml");
    assert_refused(
        &robopt(&[
            "cost",
            "--problem",
            missing.to_str().unwrap(),
            "--design",
            "0.4,0.4,2,2",
        ]),
        "cannot read problem file",
    );
    assert_refused(
        &robopt(&["cost", "--problem", dir.to_str().unwrap(), "--design", "0.4,0.4,2,2"]),
        "cannot read problem file",
    );
}

#[test]
fn an_unreachable_design_is_refused_by_simulate_and_infeasible_for_cost() {
    let design = ["--design", "0.2,0.2,2,2"];
    let sim = robopt(&[&["simulate", "--task", "paper:cubic-i"][..], &design[..]].concat());
    assert_refused(&sim, "out of reach");
    let cost = json(&robopt(
        &[&["cost", "--task", "paper:cubic-i", "--json"][..], &design[..]].concat(),
    ));
    assert_eq!(cost["feasible"], Value::Bool(false));
    assert!(cost["mean_error_m"].is_null());
    assert_eq!(cost["corner_designs"].as_array().unwrap().len(), 8);
}

#[test]
fn bad_torque_noise_files_are_refused() {
    let dir = scratch("noise");
    let dir = dir.path();
    let short = write(dir, "short.csv", "tau1,tau2\n0.0,0.0\n");
    let rows: String = (0..1000)
        .map(|k| {
            if k == 500 {
                "0.1,x\n".to_string()
            } else {
                "0.0,0.0\n".to_string()
            }
        })
        .collect();
    let word = write(dir, "word.csv", &rows);
    let base = [
        "simulate",
        "--task",
        "paper:cubic-i",
        "--design",
        "0.4,0.4,2,2",
        "--torque-noise-file",
    ];
    assert_refused(&robopt(&[&base[..], &[short.as_str()]].concat()), "round(Tg/dt) = 1000");
    assert_refused(&robopt(&[&base[..], &[word.as_str()]].concat()), "line 501");
}

#[test]
fn bad_run_settings_are_refused_and_leave_no_result() {
    let dir = scratch("settings");
    let dir = dir.path();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let t = ["run", "--task", "paper:det-cubic", "--out", o];
    assert_refused(&robopt(&[&t[..], &["--optimizer", "pso"]].concat()), "pso");
    assert_refused(&robopt(&[&t[..], &["--population", "3"]].concat()), "--population 3");
    assert_refused(&robopt(&[&t[..], &["--generations", "0"]].concat()), "--generations 0");
    assert!(!out.join("result.json").exists());
    let blocker = write(dir, "file", "");
    let under_file = format!("{blocker}/sub");
    assert_refused(
        &robopt(&["run", "--task", "paper:det-cubic", "--out", &under_file]),
        "--out",
    );
}

/// The problem file's `[optimizer]` section runs what the same flags run;
/// a flag wins over the file; a bad key or value is refused by name.
#[test]
fn the_problem_files_optimizer_section_is_the_flags_in_a_file() {
    let dir = scratch("section");
    let dir = dir.path();
    let task = "[task]\nduration = 0.3\n";
    let with_section = write(
        dir,
        "with.toml",
        &format!("{task}[optimizer]\nname = \"ga\"\npopulation = 10\nnof = 95\nmutation_probability = 0.3\n"),
    );
    let plain = write(dir, "plain.toml", task);
    let run = |name: &str, args: &[&str]| -> Value {
        let out = dir.join(name);
        let o = out.to_str().unwrap();
        let output = robopt(&[&["run", "--workers", "0", "--out", o][..], args].concat());
        assert!(output.status.success(), "{name}: {}", stderr(&output));
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap()
    };
    let from_file = run("file", &["--problem", &with_section]);
    let from_flags = run(
        "flags",
        &[
            "--problem",
            &plain,
            "--optimizer",
            "ga",
            "--population",
            "10",
            "--nof",
            "95",
            "--setting",
            "mutation_probability=0.3",
        ],
    );
    assert_eq!(from_file["nof"], 95);
    assert_eq!(from_file["budget_nof"], 95);
    assert_eq!(from_file["optimizer"], "ga");
    assert_eq!(from_file["optimizer_settings"]["mutation_probability"], 0.3);
    for key in ["best_design", "best_cost_m", "history", "optimizer_settings"] {
        assert_eq!(from_file[key], from_flags[key], "{key}");
    }
    let overridden = run(
        "over",
        &[
            "--problem",
            &with_section,
            "--nof",
            "40",
            "--setting",
            "mutation_probability=0.2",
        ],
    );
    assert_eq!(overridden["nof"], 40);
    assert_eq!(overridden["optimizer_settings"]["mutation_probability"], 0.2);
    for (section, expected) in [
        ("name = \"pso\"", "optimizer.name = \"pso\""),
        ("population = 0", "optimizer.population = 0"),
        ("nof = 1.5", "optimizer.nof = 1.5"),
        ("generations = 3\nnof = 100", "not both"),
        (
            "name = \"de\"\nmutation_probability = 0.3",
            "unknown field `mutation_probability`",
        ),
    ] {
        let bad = write(dir, "bad.toml", &format!("{task}[optimizer]\n{section}\n"));
        let out = dir.join("bad-out");
        assert_refused(
            &robopt(&[
                "run",
                "--workers",
                "0",
                "--problem",
                &bad,
                "--out",
                out.to_str().unwrap(),
            ]),
            expected,
        );
        assert!(!out.exists(), "{section}: nothing written");
    }
    // Other commands read the same file and leave the section to `run`.
    let cost = json(&robopt(&[
        "cost",
        "--problem",
        &with_section,
        "--design",
        "0.4,0.4,2,2",
        "--json",
    ]));
    assert!(cost["mean_error_m"].as_f64().is_some());
}

fn numbers_of(result: &Value) -> Value {
    let mut v = result.clone();
    for timing in [
        "wall_s",
        "cpu_s",
        "evaluations_per_s",
        "pool",
        "peak_rss_kb",
        "worker_peak_rss_kb",
    ] {
        v.as_object_mut().unwrap().remove(timing);
    }
    v
}

#[test]
fn a_run_reproduces_bit_for_bit_and_cost_reproduces_its_best() {
    let dir = scratch("runs");
    let dir = dir.path();
    let problem = write(dir, "short.toml", "[task]\nduration = 0.4\n");
    let run = |name: &str, optimizer: &str| -> Value {
        let out = dir.join(name);
        let output = robopt(&[
            "run",
            "--problem",
            &problem,
            "--optimizer",
            optimizer,
            "--population",
            "16",
            "--generations",
            "10",
            "--seed",
            "7",
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(output.status.success(), "{}", stderr(&output));
        for file in ["history.csv", "history.svg"] {
            assert!(out.join(file).is_file(), "{file}");
        }
        let csv = std::fs::read_to_string(out.join("history.csv")).unwrap();
        assert_eq!(csv.lines().count(), 12, "header + generations 0..=10");
        serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap()
    };
    for optimizer in ["de", "ga"] {
        let a = run(&format!("{optimizer}-a"), optimizer);
        let b = run(&format!("{optimizer}-b"), optimizer);
        assert_eq!(numbers_of(&a), numbers_of(&b), "{optimizer}: same seed, same numbers");
        assert_eq!(a["nof"], 16 * 11);
        for key in [
            "best_design",
            "best_cost_m",
            "nof",
            "corner_simulations",
            "generations",
            "optimizer",
            "seed",
            "workers",
            "wall_s",
            "cpu_s",
            "history",
            "problem",
            "version",
        ] {
            assert!(a.get(key).is_some(), "result.json lacks {key}");
        }
        let d = &a["best_design"];
        let design = format!("{},{},{},{}", d["l1"], d["l2"], d["m1"], d["m2"]);
        let cost = json(&robopt(&[
            "cost",
            "--problem",
            &problem,
            "--design",
            &design,
            "--seed",
            "7",
            "--json",
        ]));
        assert_eq!(
            cost["mean_error_m"], a["best_cost_m"],
            "{optimizer}: robopt cost reproduces best_cost_m"
        );
        let history = a["history"].as_array().unwrap();
        assert_eq!(history.len(), 11, "the initial population and 10 generations");
        let best: Vec<f64> = history
            .iter()
            .map(|g| g["best_cost_m"].as_f64().expect("every generation has a best cost"))
            .collect();
        for pair in best.windows(2) {
            assert!(pair[1] <= pair[0], "{optimizer}: the best cost rose: {best:?}");
        }
    }
    // A finished result is not overwritten without --force.
    let out = dir.join("de-a");
    let again = robopt(&[
        "run",
        "--problem",
        &problem,
        "--population",
        "16",
        "--generations",
        "10",
        "--seed",
        "7",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_refused(&again, "--force");
}

/// The reference simulations with a given disturbance, through the file
/// interface a user has: a problem file, `--actual`, `--torque-noise-file`.
#[test]
fn simulate_with_a_noise_file_agrees_with_the_reference() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../worker/tests/data/reference_cases.json");
    let reference: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let dir = scratch("oracle");
    let dir = dir.path();
    let mut checked = 0;
    for (i, case) in reference["simulate"].as_array().unwrap().iter().enumerate() {
        let Some(noise) = case.get("torque_noise") else {
            continue;
        };
        let t = &case["task"];
        let problem = write(
            dir,
            &format!("case{i}.toml"),
            &format!(
                "[task]\ntrajectory = {}\nstart = {}\ndestination = {}\nduration = {}\nelbow_sign = {}\n[bounds]\nl1 = [0.01, 2.0]\nl2 = [0.01, 2.0]\n",
                t["trajectory"], t["start"], t["destination"], t["duration"], t["elbow_sign"]
            ),
        );
        let rows: String = noise
            .as_array()
            .unwrap()
            .iter()
            .map(|r| format!("{},{}\n", r[0], r[1]))
            .collect();
        let noise_file = write(dir, &format!("noise{i}.csv"), &format!("tau1_nm,tau2_nm\n{rows}"));
        let d = |key: &str| {
            case[key]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        };
        let csv = dir.join(format!("trajectory{i}.csv"));
        let out = json(&robopt(&[
            "simulate",
            "--problem",
            &problem,
            "--design",
            &d("nominal"),
            "--actual",
            &d("actual"),
            "--torque-noise-file",
            &noise_file,
            "--trajectory-csv",
            csv.to_str().unwrap(),
            "--json",
        ]));
        let got = out["final_error_m"].as_f64().unwrap();
        let want = case["final_error_m"].as_f64().unwrap();
        assert!((got - want).abs() < 1e-9, "case {i}: {got} vs {want}");
        let lines = std::fs::read_to_string(&csv).unwrap().lines().count();
        assert_eq!(
            lines,
            1 + noise.as_array().unwrap().len() + 1,
            "header, one row per step, the final state"
        );
        checked += 1;
    }
    assert!(checked >= 3);
}

#[test]
fn bad_remote_settings_are_refused_before_anything_starts() {
    let dir = scratch("remote");
    let dir = dir.path();
    let out = dir.join("out");
    let o = out.to_str().unwrap();
    let t = ["run", "--task", "paper:det-cubic", "--out", o, "--workers", "0"];
    let with = |extra: &[&str]| robopt(&[&t[..], extra].concat());
    assert_refused(
        &with(&["--listen", "tcp/10.1.2.3:7447"]),
        "--listen tcp/10.1.2.3:7447: a non-loopback address without --tls or --credentials",
    );
    assert_refused(
        &with(&["--listen", "udp/10.1.2.3:7447"]),
        "only tcp/ and tls/ endpoints",
    );
    assert_refused(&with(&["--tls", "x"]), "--listen");
    assert_refused(
        &with(&["--listen", "tcp/127.0.0.1:7447", "--tls", o]),
        "takes a tls/ endpoint, not --listen tcp/127.0.0.1:7447",
    );
    assert_refused(&with(&["--listen", "tcp/10.1.2.3"]), "no port");
    let missing = dir.join("missing").to_string_lossy().into_owned();
    assert_refused(
        &with(&["--listen", "tcp/127.0.0.1:7447", "--credentials", &missing]),
        &format!("--credentials {missing}: cannot read"),
    );
    let two = write(dir, "two", "a:b\nc:d\n");
    assert_refused(
        &with(&["--listen", "tcp/127.0.0.1:7447", "--credentials", &two]),
        "exactly one, user:password",
    );
    assert_refused(
        &with(&["--listen", "tcp/127.0.0.1:7447", "--remote-workers", "0"]),
        "--remote-workers 0 with --workers 0",
    );
    // Options that only mean something with --listen.
    let good = write(dir, "good", "a:b\n");
    assert_refused(&with(&["--credentials", &good]), "--listen");
    assert_refused(&with(&["--insecure"]), "--listen");
    assert_refused(
        &with(&["--listen", "tcp/10.1.2.3:7447", "--insecure", "--credentials", &good]),
        "cannot be used with",
    );
    // A port already taken.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let endpoint = format!("tcp/{}", taken.local_addr().unwrap());
    assert_refused(
        &with(&["--listen", &endpoint]),
        &format!("--listen {endpoint}: cannot listen there"),
    );
    assert!(!out.exists(), "nothing written");

    // The worker's side (the same arguments as robopt-worker).
    assert_refused(
        &robopt(&["worker", "--connect", "tcp/10.1.2.3"]),
        "--connect \"tcp/10.1.2.3\": no port",
    );
    assert_refused(
        &robopt(&["worker", "--connect", "tcp/127.0.0.1:7447", "--threads", "0"]),
        "--threads 0",
    );
    assert_refused(
        &robopt(&["worker", "--connect", "tcp/127.0.0.1:7447", "--credentials", &two]),
        "exactly one",
    );
    assert_refused(&robopt(&["worker", "--credentials", &good]), "--connect");
    assert_refused(&robopt(&["worker"]), "--pool");
    // Nobody listening: the worker gives up after its join timeout.
    let closed = {
        let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
        l.local_addr().unwrap()
    };
    let output = robopt(&[
        "worker",
        "--connect",
        &format!("tcp/{closed}"),
        "--join-timeout-s",
        "0.3",
    ]);
    assert_eq!(output.status.code(), Some(1), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("no coordinator admitted"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn bad_robust_sections_and_flags_are_refused_and_leave_nothing() {
    let scratch = scratch("robust");
    let dir = scratch.path();
    let out = dir.join("out");
    let out_str = out.to_str().unwrap();
    let cases = [
        ("estimator = \"latin\"", "robust.estimator = \"latin\""),
        ("objective = \"median\"", "robust.objective = \"median\""),
        ("estimator = \"mc\"\nsamples = 1", "robust.samples = 1"),
        ("estimator = \"sobol\"\nsamples = 24", "robust.samples = 24"),
        (
            "estimator = \"lhs\"\nobjective = \"quantile\"\nq = 1.5",
            "robust.q = 1.5",
        ),
        ("replicates = 0", "robust.replicates = 0"),
        ("objective = \"quantile\"\nq = 0.9", "robust.objective = \"quantile\""),
    ];
    for (section, expected) in cases {
        let bad = write(dir, "bad.toml", &format!("[robust]\n{section}\n"));
        for command in [
            vec!["run", "--workers", "0", "--problem", &bad, "--out", out_str],
            vec!["cost", "--problem", &bad, "--design", "0.4,0.4,2,2", "--json"],
            vec!["verify", "--problem", &bad, "--design", "0.4,0.4,2,2", "--mc", "10"],
        ] {
            assert_refused(&robopt(&command), expected);
            assert!(!out.exists(), "{section}: nothing written");
        }
    }
    // The same keys by flag, on a DH arm too; the message names the value.
    let dh = concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/elbow-3r.toml");
    for (flags, expected) in [
        (vec!["--estimator", "sobol", "--samples", "12"], "robust.samples = 12"),
        (
            vec!["--estimator", "oa", "--objective", "quantile", "--q", "0.5"],
            "robust.objective = \"quantile\"",
        ),
        (vec!["--replicates", "0"], "robust.replicates = 0"),
        (vec!["--estimator", "nope"], "robust.estimator = \"nope\""),
    ] {
        let mut command = vec!["run", "--workers", "0", "--problem", dh, "--out", out_str];
        command.extend(flags);
        assert_refused(&robopt(&command), expected);
        assert!(!out.exists());
    }
    // A Monte Carlo check too large to hold is refused, not attempted.
    let huge = robopt(&["verify", "--design", "0.4,0.4,2,2", "--mc", "1000000000000"]);
    assert_refused(&huge, "--mc 1000000000000: at most 100000000 samples");
}

#[test]
fn cost_and_verify_say_which_estimator_and_objective_and_agree_with_each_other() {
    let scratch = scratch("estimators");
    let dir = scratch.path();
    let problem = write(
        dir,
        "p.toml",
        "[robust]\nestimator = \"lhs\"\nsamples = 24\nreplicates = 2\nobjective = \"sn\"\n",
    );
    let cost = json(&robopt(&[
        "cost",
        "--problem",
        &problem,
        "--design",
        "0.45,0.4,2,1.5",
        "--json",
    ]));
    assert_eq!(cost["robust"]["estimator"], "lhs");
    assert_eq!(cost["robust"]["simulations_per_candidate"], 48);
    assert_eq!(cost["robust"]["objective"]["name"], "sn");
    assert_eq!(cost["robust"]["cost_unit"], "m²");
    let errors: Vec<f64> = cost["corner_errors_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e.as_f64().unwrap())
        .collect();
    assert_eq!(errors.len(), 48);
    let mean_square = errors.iter().map(|e| e * e).sum::<f64>() / 48.0;
    assert!((cost["cost"].as_f64().unwrap() - mean_square).abs() <= 1e-15 * mean_square);
    let db = cost["robust"]["sn_db"].as_f64().unwrap();
    assert!((db + 10.0 * mean_square.log10()).abs() < 1e-9, "{db}");

    let verify = json(&robopt(&[
        "verify",
        "--problem",
        &problem,
        "--design",
        "0.45,0.4,2,1.5",
        "--mc",
        "2000",
        "--json",
    ]));
    let estimators = verify["estimators"].as_array().unwrap();
    assert_eq!(estimators.len(), 5);
    let lhs = estimators
        .iter()
        .find(|e| e["estimator"] == "lhs 24")
        .expect("the problem's own estimator");
    assert_eq!(lhs["cost"], cost["cost"], "verify costs as cost does");
    let truth = &verify["truth"];
    assert!(truth["low"].as_f64().unwrap() < truth["value"].as_f64().unwrap());
    assert!(truth["value"].as_f64().unwrap() < truth["high"].as_f64().unwrap());
    // A run's result.json says how it costed.
    let out = dir.join("run");
    let run = robopt(&[
        "run",
        "--problem",
        &problem,
        "--workers",
        "0",
        "--nof",
        "80",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(run.status.success(), "{}", stderr(&run));
    let result: Value = serde_json::from_str(&std::fs::read_to_string(out.join("result.json")).unwrap()).unwrap();
    assert_eq!(result["robust"]["simulations_per_candidate"], 48);
    assert_eq!(result["problem"]["robust"]["estimator"], "lhs");
    assert!(result["robust"]["sn_db"].as_f64().unwrap() > 0.0);
}
