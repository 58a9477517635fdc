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
