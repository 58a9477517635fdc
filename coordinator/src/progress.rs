//! Progress of a run on stderr, only when stderr is a terminal (indicatif
//! hides it otherwise): `generation 1009/3000`, the best cost, evaluations
//! per second and the time left. The initial population is named as such,
//! and the time left is measured from the end of the first generation this
//! process ran, so the start of the pool does not skew it and it settles
//! after a few generations.

use std::time::{Duration, Instant};

use crate::run::{GenerationRecord, RunObserver, RunState};
use crate::RunError;

pub struct Progress {
    pub bar: indicatif::ProgressBar,
    budget_nof: u64,
    estimate: TimeLeft,
    started: Instant,
    nof_at_start: u64,
}

impl Progress {
    pub fn new(state: &RunState) -> Progress {
        let budget_nof = state.settings.budget_nof;
        let bar = indicatif::ProgressBar::new(budget_nof);
        bar.set_position(state.nof);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:30} {msg}")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        Progress {
            bar,
            budget_nof,
            estimate: TimeLeft::default(),
            started: Instant::now(),
            nof_at_start: state.nof,
        }
    }
}

impl RunObserver for Progress {
    fn generation_done(&mut self, record: &GenerationRecord, _state: &RunState) -> Result<(), RunError> {
        let rate = (record.nof - self.nof_at_start) as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
        let left = self.estimate.after(record.nof, self.budget_nof, Instant::now());
        self.bar.set_message(progress_line(record, self.budget_nof, rate, left));
        self.bar.set_position(record.nof);
        Ok(())
    }
}

/// The line after generation `record.generation`, with `record.nof` of
/// `budget_nof` evaluations spent.
pub fn progress_line(record: &GenerationRecord, budget_nof: u64, rate: f64, left: Option<Duration>) -> String {
    let stage = if record.generation == 0 {
        format!("initial population  {}/{budget_nof} evaluations", record.nof)
    } else {
        format!(
            "generation {}  {}/{budget_nof} evaluations",
            record.generation, record.nof
        )
    };
    let left = left.map_or("time left: estimating".to_string(), |d| format!("{} left", clock(d)));
    format!(
        "{stage}  best {:.4e} m  {rate:.0} evaluations/s  {left}",
        record.best_cost_m
    )
}

/// `1 h 02 min`, `3 min 05 s`, `12 s`.
fn clock(d: Duration) -> String {
    let s = d.as_secs();
    match s {
        0..=59 => format!("{s} s"),
        60..=3599 => format!("{} min {:02} s", s / 60, s % 60),
        _ => format!("{} h {:02} min", s / 3600, s / 60 % 60),
    }
}

/// The time left, from the evaluations this process has spent since the end
/// of its first generation.
#[derive(Debug, Default, Clone, Copy)]
pub struct TimeLeft {
    /// The evaluations spent when this process's first generation ended, and when.
    first: Option<(u64, Instant)>,
}

impl TimeLeft {
    /// With `done` of `budget` evaluations spent at `now`: `None` until a
    /// second generation has ended.
    pub fn after(&mut self, done: u64, budget: u64, now: Instant) -> Option<Duration> {
        let &mut (first, at) = self.first.get_or_insert((done, now));
        let run = done.checked_sub(first).filter(|&n| n > 0)?;
        let per_evaluation = now.duration_since(at).as_secs_f64() / run as f64;
        Some(Duration::from_secs_f64(
            per_evaluation * budget.saturating_sub(done) as f64,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(generation: usize) -> GenerationRecord {
        GenerationRecord {
            generation,
            best_cost_m: 1.5e-4,
            mean_cost_m: 2e-4,
            worst_cost_m: 3e-4,
            feasible: 40,
            nof: 40 * (generation as u64 + 1),
        }
    }

    #[test]
    fn the_line_counts_generations_after_the_initial_population() {
        let line = progress_line(&record(1009), 40 * 3001, 16000.0, Some(Duration::from_secs(125)));
        assert!(
            line.starts_with("generation 1009  40400/120040 evaluations  best 1.5000e-4 m"),
            "{line}"
        );
        assert!(line.ends_with("2 min 05 s left"), "{line}");
        let first = progress_line(&record(0), 40 * 3001, 0.0, None);
        assert!(
            first.starts_with("initial population") && first.contains("estimating"),
            "{first}"
        );
    }

    #[test]
    fn the_time_left_settles_within_a_few_generations_despite_a_slow_start() {
        // The initial population takes 2 s (the pool starting), then every
        // generation of 40 evaluations 0.1 s: 50 generations.
        let t0 = Instant::now();
        let end = |g: u64| t0 + Duration::from_millis(2000 + 100 * g);
        let nof = |g: u64| 40 * (g + 1);
        let mut estimate = TimeLeft::default();
        assert_eq!(estimate.after(nof(0), nof(50), end(0)), None);
        for g in 1..=3 {
            let left = estimate
                .after(nof(g), nof(50), end(g))
                .expect("an estimate from generation 1 on");
            let truth = 0.1 * (50 - g) as f64;
            assert!((left.as_secs_f64() - truth).abs() < 1e-6 * truth, "after {g}: {left:?}");
        }
    }
}
