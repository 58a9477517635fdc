//! Helpers for the end-to-end tests: the built binaries, processes that are
//! always stopped, and the traces a run may leave (processes, /dev/shm).

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// A binary of the workspace, built beside the test executable
/// (`cargo test --workspace` builds both `robopt` and `robopt-worker`).
pub fn bin(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable has a path");
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} is not built: run `cargo test --release --workspace`",
        path.display()
    );
    path
}

/// A child process that is killed and reaped when dropped, whatever the test
/// did.
pub struct Proc {
    pub child: Option<Child>,
}

impl Proc {
    pub fn start(program: &str, args: &[&str]) -> Proc {
        Proc::start_with_env(program, args, &[])
    }

    /// [`Proc::start`] with environment variables `env` (name, value) set.
    pub fn start_with_env(program: &str, args: &[&str], env: &[(&str, &str)]) -> Proc {
        let child = Command::new(bin(program))
            .args(args)
            .envs(env.iter().copied())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {program}: {e}"));
        Proc { child: Some(child) }
    }

    /// Starts `program` with `args`, inside network namespace `netns` when
    /// given, with its stderr written to `stderr_log` when given (so a test
    /// can watch it while the process runs).
    pub fn start_in(netns: Option<&str>, program: &str, args: &[&str], stderr_log: Option<&std::path::Path>) -> Proc {
        let mut command = match netns {
            Some(ns) => {
                // `ip netns exec` execs the program: the pid is the program's.
                let mut c = Command::new("ip");
                c.args(["netns", "exec", ns]).arg(bin(program));
                c
            }
            None => Command::new(bin(program)),
        };
        command.args(args).stdin(Stdio::null()).stdout(Stdio::piped());
        match stderr_log {
            Some(path) => {
                let file = std::fs::File::create(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                command.stderr(file);
            }
            None => {
                command.stderr(Stdio::piped());
            }
        }
        let child = command
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {program}: {e}"));
        Proc { child: Some(child) }
    }

    /// The child's pid.
    ///
    /// # Panics
    /// If the child is gone (a pid of 0 would address the whole process
    /// group in kill(2)).
    pub fn pid(&self) -> u32 {
        self.child
            .as_ref()
            .map(|c| c.id())
            .expect("the process was already finished")
    }

    /// Sends `signal` to the child, if there still is one; whether it was sent.
    pub fn signal(&self, signal: i32) -> bool {
        let Some(pid) = self
            .child
            .as_ref()
            .map(|c| c.id())
            .and_then(|pid| i32::try_from(pid).ok())
        else {
            return false;
        };
        if pid <= 0 {
            return false;
        }
        // SAFETY: kill(2) on our own child's (positive) pid.
        unsafe { libc::kill(pid, signal) == 0 }
    }

    /// Waits up to `timeout` for the process to end; kills it past that.
    /// Returns (exit code, stdout, stderr); the code is None if killed.
    pub fn finish(mut self, timeout: Duration) -> (Option<i32>, String, String) {
        let mut child = self.child.take().expect("not finished twice");
        let deadline = Instant::now() + timeout;
        let mut killed = false;
        while matches!(child.try_wait(), Ok(None)) {
            if Instant::now() > deadline {
                let _ = child.kill();
                killed = true;
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let output = child.wait_with_output().expect("output");
        let code = if killed { None } else { output.status.code() };
        (
            code,
            String::from_utf8_lossy(&output.stdout).into_owned(),
            String::from_utf8_lossy(&output.stderr).into_owned(),
        )
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut child) = self.child.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// Polls `condition` every 20 ms up to `timeout`.
pub fn wait_until(timeout: Duration, mut condition: impl FnMut() -> bool) -> bool {
    let deadline = Instant::now() + timeout;
    loop {
        if condition() {
            return true;
        }
        if Instant::now() > deadline {
            return false;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Files of a pool in /dev/shm and under the pool root.
pub fn pool_files(pool: &str) -> Vec<String> {
    // SAFETY: getuid has no preconditions.
    let uid = unsafe { libc::getuid() };
    let prefix = format!("robopt{uid}_{pool}_");
    let mut found: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|entries| {
            entries
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(&prefix))
                .collect()
        })
        .unwrap_or_default();
    let root = PathBuf::from(format!("/dev/shm/rbp-{uid}/{pool}"));
    if root.exists() {
        found.push(root.display().to_string());
    }
    found
}

/// Paths of the pool's files in /dev/shm, with their permission bits.
pub fn pool_file_modes(pool: &str) -> Vec<(String, u32)> {
    use std::os::unix::fs::PermissionsExt;
    pool_files(pool)
        .into_iter()
        .map(|name| {
            if name.starts_with('/') {
                name
            } else {
                format!("/dev/shm/{name}")
            }
        })
        .filter_map(|path| {
            std::fs::metadata(&path)
                .ok()
                .map(|m| (path, m.permissions().mode() & 0o777))
        })
        .collect()
}

/// Asserts that no process mentioning `needle` (a pool name, an endpoint)
/// and no file of `pool` outlives a run, allowing them a moment to go.
#[track_caller]
pub fn assert_gone(needle: &str, pool: &str) {
    assert!(
        wait_until(Duration::from_secs(10), || processes_mentioning(needle).is_empty()),
        "processes of {needle} left: {:?}",
        processes_mentioning(needle)
    );
    assert!(
        wait_until(Duration::from_secs(5), || pool_files(pool).is_empty()),
        "files of {pool} left: {:?}",
        pool_files(pool)
    );
}

/// [`assert_gone`] for a pool's own processes and files.
#[track_caller]
pub fn assert_pool_gone(pool: &str) {
    assert_gone(pool, pool);
}

/// A problem file in `dir` whose task takes 2 s (2 000 steps): long enough
/// that a fault lands mid-run. Returns its path.
pub fn heavy_problem(dir: &std::path::Path) -> String {
    let path = dir.join("heavy.toml");
    std::fs::write(
        &path,
        "[task]
duration = 2.0
",
    )
    .expect("the problem file");
    path.to_string_lossy().into_owned()
}

/// `robopt run` of `problem` for `generations` under `seed`, into `out`.
pub fn run_args<'a>(problem: &'a str, generations: &'a str, seed: &'a str, out: &'a str) -> Vec<&'a str> {
    vec![
        "run",
        "--problem",
        problem,
        "--generations",
        generations,
        "--seed",
        seed,
        "--out",
        out,
    ]
}

/// Pids of living `robopt-worker` processes of `pool`.
pub fn worker_pids(pool: &str) -> Vec<u32> {
    processes_mentioning(pool)
        .into_iter()
        .filter(|pid| {
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let first = String::from_utf8_lossy(&cmdline)
                .split('\0')
                .next()
                .unwrap_or("")
                .to_string();
            first.ends_with("robopt-worker") || String::from_utf8_lossy(&cmdline).split('\0').nth(1) == Some("worker")
        })
        .collect()
}

/// Pids of living processes whose command line mentions `needle`.
pub fn processes_mentioning(needle: &str) -> Vec<u32> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_string_lossy().parse::<u32>().ok())
        .filter(|pid| {
            let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
            let state = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
            let zombie = state
                .rsplit(')')
                .next()
                .is_some_and(|rest| rest.trim_start().starts_with('Z'));
            !zombie && String::from_utf8_lossy(&cmdline).split('\0').any(|arg| arg == needle)
        })
        .collect()
}

/// Removes the files of a pool when a test fails: its processes are killed
/// then (see [`Proc`]), and a SIGKILL leaves them. Made before the test's
/// processes, it is dropped after them.
pub struct PoolGuard(pub String);

impl Drop for PoolGuard {
    fn drop(&mut self) {
        if std::thread::panicking() {
            if let Ok(pool) = robopt_protocol::services::PoolName::parse(&self.0) {
                robopt_protocol::services::remove_pool_files(&pool);
            }
        }
    }
}

/// A pool name unique to this test process and `tag`.
pub fn unique_pool(tag: &str) -> String {
    let mut name = format!("t{}-{tag}", std::process::id());
    name.truncate(18); // the longest pool name
    name
}

/// A scratch folder of its own, removed when dropped (however the test
/// ends); it derefs to its path.
pub struct Scratch(tempfile::TempDir);

impl std::ops::Deref for Scratch {
    type Target = std::path::Path;
    fn deref(&self) -> &std::path::Path {
        self.0.path()
    }
}

impl AsRef<std::path::Path> for Scratch {
    fn as_ref(&self) -> &std::path::Path {
        self.0.path()
    }
}

/// A fresh scratch folder; `tag` shows in its name.
pub fn scratch(tag: &str) -> Scratch {
    Scratch(
        tempfile::Builder::new()
            .prefix(&format!("robopt-e2e-{tag}-"))
            .tempdir()
            .expect("a scratch folder"),
    )
}

/// The `result.json` a run wrote into `dir`.
pub fn read_result(dir: &std::path::Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("result.json")).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
}

/// What must not depend on how a run was costed: its best design and cost,
/// its history, its number of corner simulations.
pub fn result_numbers(result: &serde_json::Value) -> [serde_json::Value; 4] {
    ["best_design", "best_cost_m", "history", "corner_simulations"].map(|key| result[key].clone())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_finished_process_is_never_signalled() {
        // Without a child there is nothing to signal: kill(0, …) would go to
        // this whole process group.
        let gone = Proc { child: None };
        assert!(!gone.signal(libc::SIGTERM));
        let sleeper = Command::new("sleep").arg("30").spawn().expect("sleep starts");
        let proc = Proc { child: Some(sleeper) };
        assert!(proc.signal(libc::SIGTERM));
        let (code, _, _) = proc.finish(Duration::from_secs(5));
        assert_eq!(code, None, "ended by the signal, not by an exit code");
    }
}
