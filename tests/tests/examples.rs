//! Every problem file in `examples/` is one a user can run as it is: it
//! loads, and a short optimisation of it finishes with a result.

use std::path::PathBuf;
use std::time::Duration;

use robopt_tests::{read_result, scratch, Proc};

#[test]
fn every_example_problem_runs() {
    let examples = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../examples");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&examples)
        .expect("the examples folder")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    assert!(files.len() >= 3, "examples: {files:?}");
    let dir = scratch("examples");
    for file in files {
        let name = file.file_stem().unwrap().to_string_lossy().into_owned();
        let out = dir.join(&name);
        let args = [
            "run",
            "--problem",
            file.to_str().unwrap(),
            "--population",
            "8",
            "--generations",
            "2",
            "--workers",
            "0",
            "--out",
            out.to_str().unwrap(),
        ];
        let (code, _, stderr) = Proc::start("robopt", &args).finish(Duration::from_secs(300));
        assert_eq!(code, Some(0), "{name}: {stderr}");
        let result = read_result(&out);
        assert!(
            result["best_cost_m"].as_f64().is_some_and(|c| c > 0.0),
            "{name}: {result}"
        );
        assert_eq!(result["nof"].as_u64(), Some(24), "{name}");
    }
}
