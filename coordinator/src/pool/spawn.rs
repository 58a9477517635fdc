//! Starting and stopping the worker processes of a run.

use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use robopt_protocol::services::PoolName;

use crate::RunError;

/// The worker executable: this executable's own `worker` subcommand (the
/// same code as `robopt-worker`). Never a `robopt-worker` found beside it or
/// on PATH: that one may be left from another build, whose model computes
/// other numbers (the handshake would refuse it, and the run would have no
/// workers).
pub fn worker_command() -> Result<(PathBuf, Vec<String>), RunError> {
    let me = std::env::current_exe().map_err(RunError::because("cannot find this executable"))?;
    Ok((me, vec!["worker".to_string()]))
}

/// When spawned workers may open the pool's shared services.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Gate {
    /// Not before [`open_gates`]: the coordinator is still creating them.
    /// The workers start meanwhile (process, node, their own channel).
    Closed,
    /// At once: the services exist.
    Open,
}

/// Starts `count` workers on `pool`.
pub fn spawn_workers(pool: &PoolName, count: usize, gate: Gate) -> Result<Vec<Child>, RunError> {
    let (program, leading) = worker_command()?;
    let mut children = Vec::with_capacity(count);
    for _ in 0..count {
        let child = Command::new(&program)
            .args(&leading)
            .args(["--pool", pool.as_str(), "--join-timeout-s", "30", "--start-on-stdin"])
            // A worker opens the pool once its stdin has a byte or ends: at
            // once from /dev/null, at open_gates() from a pipe (or when this
            // process dies and the pipe closes).
            .stdin(match gate {
                Gate::Closed => Stdio::piped(),
                Gate::Open => Stdio::null(),
            })
            .stdout(Stdio::null())
            .stderr(Stdio::inherit())
            .spawn();
        match child {
            Ok(child) => children.push(child),
            Err(e) => {
                stop_children(&mut children, Duration::ZERO);
                return Err(RunError::failed_because(
                    format!("cannot start {}", program.display()),
                    e,
                ));
            }
        }
    }
    Ok(children)
}

/// Lets workers spawned with [`Gate::Closed`] open the pool.
pub fn open_gates(children: &mut [Child]) {
    use std::io::Write;
    for child in children {
        if let Some(mut stdin) = child.stdin.take() {
            // A worker that already died has closed its end: nothing to do.
            let _ = stdin.write_all(b"\n");
        }
    }
}

/// Pids of children that have exited (reaped).
pub fn exited(children: &mut [Child]) -> Vec<u32> {
    children
        .iter_mut()
        .filter_map(|c| matches!(c.try_wait(), Ok(Some(_))).then(|| c.id()))
        .collect()
}

/// Waits up to `grace` for every child to exit, then kills the rest; every
/// child is reaped.
pub fn stop_children(children: &mut Vec<Child>, grace: Duration) {
    let deadline = Instant::now() + grace;
    while Instant::now() < deadline && children.iter_mut().any(|c| matches!(c.try_wait(), Ok(None))) {
        std::thread::sleep(Duration::from_micros(100));
    }
    for child in children.iter_mut() {
        if matches!(child.try_wait(), Ok(None)) {
            let _ = child.kill();
        }
        let _ = child.wait();
    }
    children.clear();
}

/// How many workers may still be started to replace ones that died, and how
/// many were.
#[derive(Debug, Clone, Copy, Default)]
pub struct Replacements {
    pub left: usize,
    pub started: u64,
}

impl Replacements {
    /// Starts one replacement worker on `pool` if the budget allows;
    /// Ok(false) when it is spent.
    pub fn replace_one(&mut self, pool: &PoolName, children: &mut Vec<Child>) -> Result<bool, RunError> {
        if self.left == 0 {
            return Ok(false);
        }
        self.left -= 1;
        self.started += 1;
        children.append(&mut spawn_workers(pool, 1, Gate::Open)?);
        Ok(true)
    }
}
