//! Nothing moves: every `result.json` number of the 13 built-in cases (seed
//! 1, NP 40, 50 generations, DE and GA) equals, bit for bit, what the build
//! before the groundwork issue computed (`tests/data/golden_results.json`,
//! made with robopt at commit aee45fa). A change to the model, the random
//! streams, the optimizers or the run loop that moves any of them fails here.
//!
//! The runs cost in-process (`--workers 0`) except one per optimizer through
//! two spawned workers: the pool tests show that the worker count does not
//! matter, this shows that nothing else changed.

use std::path::PathBuf;
use std::time::Duration;

use robopt_tests::{read_result, scratch, Proc};
use serde_json::Value;

const KEYS: [&str; 7] = [
    "best_design",
    "best_cost_m",
    "best_replicate",
    "nof",
    "corner_simulations",
    "infeasible_candidates",
    "history",
];

fn golden() -> Value {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("data/golden_results.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).expect("golden results are JSON")
}

/// Every number of `value`, in order, as bits (so that -0.0 and 0.0, or two
/// values one ulp apart, differ).
fn bits(value: &Value, out: &mut Vec<(String, u64)>, path: &str) {
    match value {
        Value::Number(n) => out.push((path.to_string(), n.as_f64().expect("a number").to_bits())),
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                bits(item, out, &format!("{path}[{i}]"));
            }
        }
        Value::Object(map) => {
            for (key, item) in map {
                bits(item, out, &format!("{path}.{key}"));
            }
        }
        other => out.push((path.to_string(), u64::from(other.as_bool().unwrap_or(false)))),
    }
}

#[test]
fn every_built_in_case_gives_the_numbers_of_the_build_before_the_groundwork() {
    let golden = golden();
    let runs = golden["runs"].as_array().expect("runs");
    assert_eq!(runs.len(), 26, "13 cases × DE, GA");
    let dir = scratch("golden");
    let mut pooled = std::collections::BTreeSet::new();
    for expected in runs {
        let task = expected["task"].as_str().expect("task");
        let optimizer = expected["optimizer"].as_str().expect("optimizer");
        // One case per optimizer goes through two workers.
        let workers = if task == "paper:quintic-iv" && pooled.insert(optimizer) {
            "2"
        } else {
            "0"
        };
        let out = dir.join(format!("{}-{optimizer}", task.trim_start_matches("paper:")));
        let out_text = out.to_string_lossy().into_owned();
        let args = [
            "run",
            "--task",
            task,
            "--optimizer",
            optimizer,
            "--seed",
            "1",
            "--workers",
            workers,
            "--out",
            &out_text,
        ];
        let (code, _, stderr) = Proc::start("robopt", &args).finish(Duration::from_secs(120));
        assert_eq!(code, Some(0), "{task} {optimizer}: {stderr}");
        let result = read_result(&out);
        for key in KEYS {
            let (mut want, mut got) = (Vec::new(), Vec::new());
            bits(&expected[key], &mut want, key);
            bits(&result[key], &mut got, key);
            assert_eq!(got, want, "{task} {optimizer} ({workers} workers): {key} moved");
        }
    }
    assert_eq!(pooled.len(), 2, "a pooled run per optimizer");
}
