//! `robopt study paper` end to end (few seeds, few Monte Carlo samples):
//! every case × optimizer is reported, the figures are SVG, deterministic
//! costs are one simulation's error, robust costs are what `robopt cost`
//! gives.

use std::time::Duration;

use robopt_tests::{scratch, Proc};
use serde_json::Value;

fn run(args: &[&str]) -> (Option<i32>, String, String) {
    Proc::start("robopt", args).finish(Duration::from_secs(300))
}

#[test]
fn the_study_reports_every_case_and_its_costs_reproduce() {
    let dir = scratch("study");
    let out = dir.join("study");
    let (code, _, stderr) = run(&[
        "study",
        "paper",
        "--seeds",
        "2",
        "--mc",
        "64",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let study: Value = serde_json::from_str(&std::fs::read_to_string(out.join("study.json")).unwrap()).unwrap();
    let entries = study["entries"].as_array().unwrap();
    assert_eq!(entries.len(), 26, "13 cases × DE, GA");
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    for figure in [
        "history-cubic-de",
        "history-cubic-ga",
        "history-quintic-de",
        "history-quintic-ga",
        "history-det-cubic",
        "history-det-quintic",
        "arm-cubic-i-de",
    ] {
        let svg = std::fs::read_to_string(out.join(format!("{figure}.svg"))).unwrap();
        assert!(
            svg.trim_start().starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{figure} is SVG"
        );
    }
    for e in entries {
        let case = e["case"].as_str().unwrap();
        assert!(tables.contains(&format!("| {case} |")), "{case} in tables.md");
        assert_eq!(e["seed_best_costs_m"].as_array().unwrap().len(), 2);
        let d = &e["best_design"];
        let design = format!("{},{},{},{}", d["l1"], d["l2"], d["m1"], d["m2"]);
        let task = format!("paper:{case}");
        let seed = e["seed"].to_string();
        if case.starts_with("det-") {
            assert!(e.get("mc").is_none());
            let (code, stdout, stderr) = run(&["simulate", "--task", &task, "--design", &design, "--json"]);
            assert_eq!(code, Some(0), "{stderr}");
            let sim: Value = serde_json::from_str(&stdout).unwrap();
            assert_eq!(
                sim["final_error_m"], e["best_cost_m"],
                "{case}: the deterministic cost is one simulation's error"
            );
        } else {
            assert_eq!(e["mc"]["samples"].as_u64(), Some(64));
            let (code, stdout, stderr) =
                run(&["cost", "--task", &task, "--design", &design, "--seed", &seed, "--json"]);
            assert_eq!(code, Some(0), "{stderr}");
            let cost: Value = serde_json::from_str(&stdout).unwrap();
            assert_eq!(
                cost["mean_error_m"], e["best_cost_m"],
                "{case} {}: robopt cost reproduces it",
                e["optimizer"]
            );
        }
    }
    // A finished study is not overwritten without --force.
    let (code, _, stderr) = run(&[
        "study",
        "paper",
        "--seeds",
        "1",
        "--mc",
        "8",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
}

/// `robopt study optimizers` on one's own (short) problem: every optimizer
/// at two budgets, each budget's study in its folder, and a summary whose
/// every figure comes from those studies: medians of the seeds' costs,
/// Holm-adjusted p-values no smaller than the raw ones, ranks 1..6.
#[test]
fn the_optimizers_study_sets_every_optimizer_against_de_at_each_budget() {
    let dir = scratch("study-optimizers");
    let problem = dir.join("short.toml");
    std::fs::write(&problem, "[task]\nduration = 0.3\n").unwrap();
    let out = dir.join("opt");
    let args = |extra: &[&'static str]| -> Vec<String> {
        let mut a: Vec<String> = [
            "study",
            "optimizers",
            "--problem",
            problem.to_str().unwrap(),
            "--seeds",
            "3",
            "--mc",
            "32",
            "--workers",
            "0",
            "--out",
            out.to_str().unwrap(),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let given = args(&["--budgets", "150,300"]);
    let given: Vec<&str> = given.iter().map(String::as_str).collect();
    let (code, stdout, stderr) = run(&given);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(stdout.contains("at NOF 150 and 300"), "{stdout}");
    let summary: Value = serde_json::from_str(&std::fs::read_to_string(out.join("optimizers.json")).unwrap()).unwrap();
    let optimizers: Vec<&str> = summary["optimizers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o.as_str().unwrap())
        .collect();
    assert_eq!(optimizers, ["de", "ga", "jde", "shade", "lshade", "cmaes"]);
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    assert!(
        tables.contains("## Which to use") && tables.contains("## NOF 300"),
        "{tables}"
    );
    for (b, budget) in summary["budgets"].as_array().unwrap().iter().zip([150u64, 300]) {
        assert_eq!(b["budget_nof"], budget);
        let study: Value =
            serde_json::from_str(&std::fs::read_to_string(out.join(format!("nof-{budget}/study.json"))).unwrap())
                .unwrap();
        for e in study["entries"].as_array().unwrap() {
            assert_eq!(e["nof"], budget, "every optimizer spends the budget exactly");
        }
        let cost = &b["measures"][0];
        assert_eq!(cost["measure"], "best_cost");
        for cell in cost["cells"].as_array().unwrap() {
            let e = study["entries"]
                .as_array()
                .unwrap()
                .iter()
                .find(|e| e["optimizer"] == cell["optimizer"])
                .unwrap();
            let mut costs: Vec<f64> = e["seed_best_costs_m"]
                .as_array()
                .unwrap()
                .iter()
                .map(|c| c.as_f64().unwrap())
                .collect();
            costs.sort_by(f64::total_cmp);
            assert_eq!(
                cell["median_m"].as_f64().unwrap(),
                costs[1],
                "the median of three seeds"
            );
            let rank = cell["rank"].as_f64().unwrap();
            assert!((1.0..=6.0).contains(&rank));
            if cell["optimizer"] == "de" {
                assert!(cell["p"].is_null());
            } else {
                let (p, holm) = (cell["p"].as_f64().unwrap(), cell["p_holm"].as_f64().unwrap());
                assert!(holm >= p && holm <= 1.0, "{cell}");
            }
        }
        // Holm over the case's five tests against DE, by hand.
        let tested: Vec<&Value> = cost["cells"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|c| !c["p"].is_null())
            .collect();
        assert_eq!(tested.len(), 5);
        let mut order: Vec<usize> = (0..5).collect();
        order.sort_by(|&a, &b| {
            tested[a]["p"]
                .as_f64()
                .unwrap()
                .total_cmp(&tested[b]["p"].as_f64().unwrap())
        });
        let mut running = 0.0f64;
        for (i, &k) in order.iter().enumerate() {
            running = running.max(((5 - i) as f64 * tested[k]["p"].as_f64().unwrap()).min(1.0));
            assert_eq!(tested[k]["p_holm"].as_f64().unwrap(), running, "{}", tested[k]);
        }
        assert!(out.join(format!("nof-{budget}/compare.svg")).is_file());
    }
    // A finished study is not overwritten without --force; bad budgets are refused.
    let (code, _, stderr) = run(&given);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--force"), "{stderr}");
    for (extra, expected) in [
        (
            &["--budgets", "300,300", "--force"][..],
            "--budgets: 300 is named twice",
        ),
        (&["--budgets", "10", "--force"][..], "--nof 10"),
    ] {
        let a = args(extra);
        let a: Vec<&str> = a.iter().map(String::as_str).collect();
        let (code, _, stderr) = run(&a);
        assert_eq!(code, Some(2), "{extra:?}: {stderr}");
        assert!(stderr.contains(expected), "{extra:?}: {stderr}");
    }
    let (code, _, stderr) = run(&["study", "paper", "--budgets", "100"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("--budgets"), "{stderr}");
}

#[test]
fn the_estimators_study_reports_every_estimator_and_its_optima_reproduce() {
    let dir = scratch("study-estimators");
    let out = dir.join("est");
    let out_str = out.to_str().unwrap();
    let args = [
        "study",
        "estimators",
        "--task",
        "paper:cubic-v",
        "--seeds",
        "2",
        "--designs",
        "12",
        "--mc",
        "200",
        "--nof",
        "120",
        "--simulations",
        "8,16",
        "--workers",
        "2",
        "--out",
        out_str,
    ];
    let (code, _, stderr) = run(&args);
    assert_eq!(code, Some(0), "{stderr}");
    let report: Value = serde_json::from_str(&std::fs::read_to_string(out.join("estimators.json")).unwrap()).unwrap();
    // Five estimators at 8 and 16, but the 16-corner full factorial at 16 only.
    let correlations = report["correlations"].as_array().unwrap();
    assert_eq!(correlations.len(), 9);
    for c in correlations {
        let rho = c["spearman"].as_f64().unwrap();
        assert!((-1.0..=1.0).contains(&rho), "{c}");
    }
    // And the L8 redrawn per generation beside them in the optimisations.
    let optima = report["optima"].as_array().unwrap();
    assert_eq!(optima.len(), 11);
    let tables = std::fs::read_to_string(out.join("tables.md")).unwrap();
    for estimator in ["oa", "full-factorial", "mc", "lhs", "sobol", "oa per-generation"] {
        assert!(tables.contains(&format!("| {estimator} | 8 |")) || estimator == "full-factorial");
        assert!(
            tables.contains(&format!("| {estimator} | 16 |")),
            "{estimator} in tables.md"
        );
    }
    let svg = std::fs::read_to_string(out.join("truth-cubic-v.svg")).unwrap();
    assert!(svg.contains("simulations per candidate") && svg.contains("Monte Carlo mean error of the optimum (m"));
    // An optimum's reported truth is what `verify` says of it, and its cost
    // what `cost` gives with its estimator.
    let sobol = optima
        .iter()
        .find(|o| o["estimator"] == "sobol" && o["simulations"] == 16)
        .unwrap();
    let seed = &sobol["seeds"][1];
    let design: Vec<String> = seed["best_design"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.to_string())
        .collect();
    let design = design.join(",");
    let (code, stdout, stderr) = run(&[
        "cost",
        "--task",
        "paper:cubic-v",
        "--estimator",
        "sobol",
        "--samples",
        "16",
        "--design",
        &design,
        "--seed",
        "2",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let cost: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(cost["cost"], seed["best_cost_m"]);
    let (code, stdout, stderr) = run(&[
        "verify",
        "--task",
        "paper:cubic-v",
        "--design",
        &design,
        "--seed",
        "2",
        "--mc",
        "200",
        "--json",
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    let verify: Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(verify["mc"]["mean_m"], seed["truth_m"]);
    // Bad input: exit 2 and nothing written.
    let bad = dir.join("bad");
    for (flags, expected) in [
        (vec!["--simulations", "1"], "--simulations 1"),
        (vec!["--designs", "2"], "--designs 2"),
        (vec!["--task", "paper:det-cubic"], "no tolerance and no disturbance"),
        (vec!["--budgets", "100"], "--nof"),
    ] {
        let mut args = vec!["study", "estimators", "--out", bad.to_str().unwrap()];
        args.extend(flags);
        let (code, _, stderr) = run(&args);
        assert_eq!(code, Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(expected), "{stderr}");
        assert!(!bad.exists());
    }
}
