//! SIGINT and SIGTERM end any command within a second, whatever it is doing:
//! the handler only notes the signal, and every loop that can run long
//! (drawing a population, checking candidates, costing in this process,
//! waiting for workers, a Monte Carlo check, a study) asks [`check`]. The
//! command then unwinds as from any error: workers are stopped and reaped,
//! the pool's files removed, the last checkpoint kept.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, OnceLock};

use crate::RunError;

/// The signal received, 0 for none.
fn received() -> &'static Arc<AtomicUsize> {
    static RECEIVED: OnceLock<Arc<AtomicUsize>> = OnceLock::new();
    RECEIVED.get_or_init(|| Arc::new(AtomicUsize::new(0)))
}

/// Notes SIGINT and SIGTERM from now on instead of dying of them.
pub fn install() -> Result<(), RunError> {
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_usize(signal, Arc::clone(received()), signal as usize)
            .map_err(RunError::because(format!("cannot handle signal {signal}")))?;
    }
    Ok(())
}

/// The signal that asked this process to stop, if one did.
pub fn requested() -> Option<i32> {
    match received().load(Ordering::Relaxed) {
        0 => None,
        signal => i32::try_from(signal).ok(),
    }
}

/// Asks every long loop to stop as `signal` would: for a host that receives
/// the signal itself (the Python package, where Python's handler takes
/// Ctrl-C and tells robopt).
pub fn request(signal: i32) {
    received().store(usize::try_from(signal).unwrap_or(1), Ordering::Relaxed);
}

/// Forgets a stop asked for, once the work it stopped has unwound (a
/// process that goes on, as a Python session does after a Ctrl-C).
pub fn clear() {
    received().store(0, Ordering::Relaxed);
}

/// `Err(RunError::Interrupted)` once a stop was asked for.
pub fn check() -> Result<(), RunError> {
    match requested() {
        Some(signal) => Err(RunError::Interrupted {
            signal,
            continue_with: None,
        }),
        None => Ok(()),
    }
}

/// The name of a stopping signal, for messages.
pub fn signal_name(signal: i32) -> &'static str {
    match signal {
        signal_hook::consts::SIGINT => "SIGINT",
        signal_hook::consts::SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// The Monte Carlo check of `design`, stopped by SIGINT/SIGTERM like every
/// other long loop; an unreachable design is `bad_input`'s to word.
pub fn monte_carlo(
    problem: &robopt_protocol::Problem,
    design: &[f64],
    samples: usize,
    seed: u64,
    bad_input: impl FnOnce(String) -> RunError,
) -> Result<robopt_worker::montecarlo::McStats, RunError> {
    let mut errors = monte_carlo_errors(problem, design, samples, seed, bad_input)?;
    Ok(robopt_worker::montecarlo::McStats::of(&mut errors))
}

/// Each Monte Carlo sample's final error, m (+∞ where it diverged), on
/// every core, stopped by Ctrl-C like [`monte_carlo`].
pub fn monte_carlo_errors(
    problem: &robopt_protocol::Problem,
    design: &[f64],
    samples: usize,
    seed: u64,
    bad_input: impl FnOnce(String) -> RunError,
) -> Result<Vec<f64>, RunError> {
    use robopt_worker::montecarlo::{monte_carlo_errors_until, McError};
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    match monte_carlo_errors_until(problem, design, samples, seed, threads, &|| requested().is_some()) {
        Ok(errors) => Ok(errors),
        Err(McError::Unreachable(e)) => Err(bad_input(e)),
        Err(McError::Stopped) => Err(check()
            .err()
            .unwrap_or_else(|| RunError::failed("the Monte Carlo check stopped"))),
    }
}
