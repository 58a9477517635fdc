//! A full disk under a run's output folder (a small tmpfs): at a checkpoint
//! mid-run, at the first checkpoint, at history.csv or history.svg, at
//! result.json, at the folder itself. The run fails with one error naming
//! the file and the OS's "No space left on device", leaves no half-written
//! file and keeps its last good checkpoint; `--resume`, once there is room,
//! ends with the numbers of an uninterrupted run. Mounting needs root: the
//! tests say so and pass without it.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

use robopt_tests::{assert_pool_gone, read_result, result_numbers, scratch, unique_pool, Proc};
use serde_json::Value;

const RUN_TIMEOUT: Duration = Duration::from_secs(60);
/// tmpfs counts its room in pages.
const PAGE: u64 = 4096;
/// Room enough for any run here, once the disk is "freed".
const ROOMY: u64 = 4 << 20;
/// The checkpoint crosses a page (4 kB) at about generation 86 of these:
/// a disk that fills there fills mid-run.
const GENERATIONS: &str = "150";
const CHECKPOINTS: [&str; 2] = ["checkpoint.a.bin", "checkpoint.b.bin"];
const OUTPUTS: [&str; 3] = ["history.csv", "history.svg", "result.json"];

/// A tmpfs mounted at a folder of its own, unmounted (lazily, so nothing
/// holding it open can keep it) when dropped, however the test ends.
struct Tmpfs {
    dir: PathBuf,
}

impl Tmpfs {
    /// A tmpfs at `dir` with mount `options`, or None (the reason printed)
    /// when this process cannot mount one.
    fn mount(dir: &Path, options: &str) -> Option<Tmpfs> {
        // SAFETY: geteuid has no preconditions.
        if unsafe { libc::geteuid() } != 0 {
            println!("skipped: mounting a tmpfs needs root");
            return None;
        }
        std::fs::create_dir_all(dir).expect("the mount point");
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", options, "tmpfs"])
            .arg(dir)
            .output();
        match mounted {
            Ok(output) if output.status.success() => Some(Tmpfs { dir: dir.to_path_buf() }),
            Ok(output) => {
                println!(
                    "skipped: mount -t tmpfs -o {options} failed: {}",
                    String::from_utf8_lossy(&output.stderr).trim()
                );
                None
            }
            Err(e) => {
                println!("skipped: cannot run mount: {e}");
                None
            }
        }
    }

    /// A tmpfs of `bytes` (rounded up to pages).
    fn of_size(dir: &Path, bytes: u64) -> Option<Tmpfs> {
        Tmpfs::mount(dir, &format!("size={bytes}"))
    }

    /// Changes its mount options: more room, more files.
    fn remount(&self, options: &str) {
        let status = Command::new("mount")
            .args(["-o", &format!("remount,{options}")])
            .arg(&self.dir)
            .status()
            .expect("mount runs");
        assert!(status.success(), "remount {options} of {}", self.dir.display());
    }

    /// Frees the disk: room for any run here.
    fn free(&self) {
        self.remount(&format!("size={ROOMY}"));
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.dir).status();
    }
}

/// The problem every test runs: a short task, so a run takes milliseconds.
fn problem_file(dir: &Path) -> String {
    let path = dir.join("short.toml");
    std::fs::write(&path, "[task]\nduration = 0.3\n").expect("the problem file");
    path.to_string_lossy().into_owned()
}

/// `robopt run` of the problem in `scratch` into `out`, with `extra`.
fn run(scratch: &Path, out: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    let problem = problem_file(scratch);
    let out = out.to_string_lossy();
    let mut args = vec![
        "run",
        "--problem",
        &problem,
        "--population",
        "16",
        "--generations",
        GENERATIONS,
        "--seed",
        "5",
        "--out",
        &out,
    ];
    args.extend_from_slice(extra);
    Proc::start("robopt", &args).finish(RUN_TIMEOUT)
}

fn resume(out: &Path, workers: &str) -> (Option<i32>, String, String) {
    Proc::start(
        "robopt",
        &["run", "--resume", &out.to_string_lossy(), "--workers", workers],
    )
    .finish(RUN_TIMEOUT)
}

/// The uninterrupted in-process run on an ordinary disk.
fn reference() -> &'static Value {
    static REFERENCE: OnceLock<Value> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let dir = scratch("disk-reference");
        let out = dir.join("out");
        let (code, _, stderr) = run(&dir, &out, &["--workers", "0"]);
        assert_eq!(code, Some(0), "{stderr}");
        read_result(&out)
    })
}

#[track_caller]
fn assert_reference_numbers(result: &Value, what: &str) {
    let reference = reference();
    assert_eq!(result_numbers(result), result_numbers(reference), "{what}");
    assert_eq!(result["nof"], reference["nof"], "{what}");
}

/// The names of the entries of `dir` (none if it is gone).
fn entries(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .map(|read| {
            read.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

fn has_checkpoint(out: &Path) -> bool {
    CHECKPOINTS.iter().any(|f| out.join(f).exists())
}

/// The generation a finished run's last checkpoint holds (the next one to
/// run: the initial population is generation 0).
fn last_generation() -> u64 {
    GENERATIONS.parse::<u64>().expect("a number") + 1
}

/// The generation in the header of the newest checkpoint file of `out`
/// (checkpoint.rs: 8 bytes of magic, then the generation, little-endian).
fn checkpoint_generation(out: &Path) -> Option<u64> {
    CHECKPOINTS
        .iter()
        .filter_map(|f| std::fs::read(out.join(f)).ok())
        .filter(|bytes| bytes.len() >= 16 && &bytes[..8] == b"ROBOPTCK")
        .map(|bytes| u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes")))
        .max()
}

/// A run into `out` that failed on a full disk: exit 1, no panic, one error
/// naming a file of `out` with the OS's "No space left on device", the
/// command that continues it when a checkpoint stays, no result.json and
/// no temporary or other half-written file. Returns the file named.
#[track_caller]
fn assert_failed_on_full_disk(out: &Path, (code, _, stderr): &(Option<i32>, String, String)) -> &'static str {
    assert_eq!(*code, Some(1), "a failed run, not a panic or a hang: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let errors: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("robopt: ") && !l.starts_with("robopt: warning"))
        .collect();
    assert_eq!(errors.len(), 1, "one error: {stderr}");
    let error = errors[0];
    let named = CHECKPOINTS
        .iter()
        .chain(&OUTPUTS)
        .copied()
        .find(|f| error.contains(&out.join(f).display().to_string()))
        .unwrap_or_else(|| panic!("the error names the file it could not write: {stderr}"));
    assert!(stderr.contains("No space left on device"), "{stderr}");
    assert!(!stderr.contains("at path"), "no temporary named: {stderr}");
    let continue_with = format!("robopt run --resume {}", out.display());
    assert_eq!(
        error.contains(&continue_with),
        has_checkpoint(out),
        "the command that continues the run, exactly when a checkpoint stays: {stderr}"
    );
    let left = entries(out);
    assert!(!left.iter().any(|f| f == "result.json"), "no result: {left:?}");
    let expected: Vec<&str> = CHECKPOINTS.iter().chain(&OUTPUTS[..2]).copied().collect();
    assert!(
        left.iter().all(|f| expected.contains(&f.as_str())),
        "nothing half-written, no temporary: {left:?}"
    );
    named
}

/// `--resume` of `out`, with room now: the numbers of the uninterrupted run,
/// and only the run's outputs left.
#[track_caller]
fn assert_resumes_to_the_reference(out: &Path, workers: &str, what: &str) {
    let (code, _, stderr) = resume(out, workers);
    assert_eq!(code, Some(0), "{what}: {stderr}");
    let result = read_result(out);
    assert_eq!(result["resumed"], Value::Bool(true), "{what}");
    assert_reference_numbers(&result, what);
    assert_eq!(entries(out), OUTPUTS, "{what}: the result supersedes the checkpoints");
}

#[test]
fn at_every_fill_level_a_run_finishes_or_fails_clearly_and_resumes_to_the_same_numbers() {
    let dir = scratch("disk-levels");
    reference();
    // (room in pages, the file the error named, the generation checkpointed)
    let mut failures: Vec<(u64, &str, Option<u64>)> = Vec::new();
    let mut finished_at = None;
    for pages in 1..=64 {
        let Some(disk) = Tmpfs::of_size(&dir.join(format!("disk{pages}")), pages * PAGE) else {
            return;
        };
        let out = disk.dir.join("out");
        let outcome = run(&dir, &out, &["--workers", "0"]);
        if outcome.0 == Some(0) {
            assert_reference_numbers(&read_result(&out), "a run with room enough");
            finished_at = Some(pages);
            break;
        }
        let what = format!("{pages} pages");
        let named = assert_failed_on_full_disk(&out, &outcome);
        let generation = checkpoint_generation(&out);
        failures.push((pages, named, generation));
        if !has_checkpoint(&out) {
            // The first checkpoint did not fit (its writer started late and
            // wrote a later, larger state): nothing left, a fresh run works.
            assert!(!out.exists(), "{what}: no checkpoint, not even the folder");
            disk.free();
            let (code, _, stderr) = run(&dir, &out, &["--workers", "0"]);
            assert_eq!(code, Some(0), "{what}: {stderr}");
            assert_reference_numbers(&read_result(&out), &what);
            continue;
        }
        // Still full: a resume fails the same way, or finishes if the
        // failed write freed enough, and never spoils the last checkpoint.
        let again = resume(&out, "0");
        if again.0 == Some(0) {
            assert_reference_numbers(&read_result(&out), &what);
            continue;
        }
        assert_failed_on_full_disk(&out, &again);
        assert!(
            checkpoint_generation(&out) >= generation,
            "{what}: the last good checkpoint stays"
        );
        disk.free();
        assert_resumes_to_the_reference(&out, "0", &what);
    }
    println!("failures (pages, file, generation): {failures:?}; finished with {finished_at:?} pages");
    assert!(finished_at.is_some(), "a run finishes with room enough: {failures:?}");
    assert!(
        failures.iter().any(|&(_, file, generation)| CHECKPOINTS.contains(&file)
            && generation.is_some_and(|g| g > 1 && g < last_generation())),
        "a disk filled at a checkpoint mid-run: {failures:?}"
    );
    for file in OUTPUTS {
        assert!(
            failures.iter().any(|&(_, named, _)| named == file),
            "a disk filled at {file}: {failures:?}"
        );
    }
}

#[test]
fn a_disk_full_from_the_start_fails_at_the_first_checkpoint_and_leaves_nothing() {
    let dir = scratch("disk-full");
    let Some(disk) = Tmpfs::of_size(&dir.join("disk"), ROOMY) else {
        return;
    };
    let filler = disk.dir.join("filler");
    {
        use std::io::Write;
        let mut file = std::fs::File::create(&filler).expect("the filler");
        let page = [0u8; PAGE as usize];
        while file.write_all(&page).is_ok() {}
    }
    let out = disk.dir.join("out");
    let outcome = run(&dir, &out, &["--workers", "0"]);
    let named = assert_failed_on_full_disk(&out, &outcome);
    assert_eq!(named, CHECKPOINTS[0], "{}", outcome.2);
    assert!(!out.exists(), "no checkpoint, not even the folder it made");
    let (code, _, stderr) = resume(&out, "0");
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("no checkpoint") && !stderr.contains("damaged"),
        "{stderr}"
    );

    std::fs::remove_file(&filler).expect("the filler goes");
    let (code, _, stderr) = run(&dir, &out, &["--workers", "0"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_reference_numbers(&read_result(&out), "a fresh run once there is room");
}

#[test]
fn a_disk_without_room_for_the_folder_refuses_the_run_before_any_work() {
    let dir = scratch("disk-inodes");
    // Two files: the root and one more (the run's folder); no room for the
    // probe prepare_output writes in it.
    let Some(disk) = Tmpfs::mount(&dir.join("disk"), "size=1m,nr_inodes=2") else {
        return;
    };
    let out = disk.dir.join("out");
    let (code, _, stderr) = run(&dir, &out, &["--workers", "0"]);
    assert_eq!(code, Some(2), "refused before any work: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(
        stderr.contains(&format!("--out {}", out.display())) && stderr.contains("No space left on device"),
        "{stderr}"
    );
    assert!(!out.exists(), "the folder it made goes");

    disk.remount("nr_inodes=64");
    let (code, _, stderr) = run(&dir, &out, &["--workers", "0"]);
    assert_eq!(code, Some(0), "{stderr}");
    assert_reference_numbers(&read_result(&out), "a run once there is room");
}

#[test]
fn with_two_workers_a_full_disk_mid_run_and_at_the_result_resumes_to_the_same_numbers() {
    let dir = scratch("disk-pool");
    reference();
    let pool = unique_pool("disk");
    let _files = robopt_tests::PoolGuard(pool.clone());
    // The first fill level that fails at a checkpoint mid-run, then the
    // first that fails at result.json.
    let mut wanted = vec!["a checkpoint mid-run", "result.json"];
    for pages in 1..=64 {
        let Some(disk) = Tmpfs::of_size(&dir.join(format!("disk{pages}")), pages * PAGE) else {
            return;
        };
        let out = disk.dir.join("out");
        let outcome = run(&dir, &out, &["--workers", "2", "--pool", &pool]);
        assert_pool_gone(&pool);
        assert_ne!(
            outcome.0,
            Some(0),
            "{pages} pages: the run finished before its result failed"
        );
        let named = assert_failed_on_full_disk(&out, &outcome);
        let mid_run = checkpoint_generation(&out).is_some_and(|g| g > 1 && g < last_generation());
        let kind = if CHECKPOINTS.contains(&named) && mid_run {
            "a checkpoint mid-run"
        } else {
            named
        };
        let Some(i) = wanted.iter().position(|&w| w == kind) else {
            continue;
        };
        wanted.remove(i);
        disk.free();
        assert_resumes_to_the_reference(&out, "2", &format!("{pages} pages, full at {kind}"));
        assert_pool_gone(&pool);
        if wanted.is_empty() {
            return;
        }
    }
    panic!("no fill level failed at {wanted:?}");
}
