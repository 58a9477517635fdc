//! tables.md: the study's tables, and the comparisons past it — for the
//! source study's cases or for one's own problem, with any optimizers.

use std::fmt::Write as _;

use crate::optimizer::OptimizerKind;
use crate::stats::wilcoxon_signed_rank;

use super::claims::claims;
use super::report::{entry, StudyReport};

/// An optimizer's name with what it is.
fn long_name(name: &str) -> String {
    OptimizerKind::from_name(name).map_or(name.to_string(), |k| format!("{} — {}", name.to_uppercase(), k.about()))
}

/// A 95 % confidence interval of a Monte Carlo mean: mean ± 1.96 s/√n.
pub(crate) fn confidence_95(mc: &robopt_worker::montecarlo::McStats) -> (f64, f64) {
    let half = 1.96 * mc.std_m / (mc.samples as f64).sqrt();
    (mc.mean_m - half, mc.mean_m + half)
}

pub(crate) fn tables(study: &StudyReport) -> String {
    let mut md = String::new();
    if study.is_paper() {
        let _ = writeln!(md, "# robopt: the study \"Optimal manipulator parameter selection using evolutionary optimization technique\" (2009), reproduced\n");
    } else {
        let _ = writeln!(
            md,
            "# robopt: {} compared on {}\n",
            study.optimizers.join(", "),
            study.study
        );
    }
    let _ = writeln!(
        md,
        "A budget of {} function evaluations per run (initial population {}), {} seeds per case and optimizer. Costs are mean positional errors at the destination in m. \
         The design shown per case is chosen by Monte Carlo truth: of the seeds' optima, the one with the lowest mean error over \
         {} random builds and fresh disturbances (deterministic cases: the lowest cost, which is exact); the seed is named. \
         A variable marked ↓ or ↑ ends within 1 % of the range of its lower or upper bound: the optimum may lie outside the box. \
         The nominal error is the design's own error, without tolerance or disturbance (docs/model.md §8).{}\n",
        study.budget_nof,
        study
            .optimizers
            .iter()
            .zip(&study.populations)
            .map(|(o, n)| format!("{o} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        study.seeds,
        study.mc_samples,
        study.note.map_or(String::new(), |n| format!(" Note: {n}."))
    );
    for optimizer in &study.optimizers {
        let heading = if study.is_paper() {
            " (the study's Tables 4, 10–13)"
        } else {
            ""
        };
        let _ = writeln!(md, "## Designs, {}{heading}\n", long_name(optimizer));
        // Every case of a study has the variables of the first.
        let columns: Vec<(String, &str)> = study
            .entries
            .first()
            .map(|e| e.best_design.names.iter().map(|n| (n.clone(), unit_of(n))).collect())
            .unwrap_or_default();
        let heads: String = columns.iter().map(|(n, u)| format!(" {n} ({u}) |")).collect();
        let _ = writeln!(
            md,
            "| case |{heads} cost (m) | nominal error (m) | Monte Carlo mean (m) | NOF | CPU, all seeds (s) | seed (median seed) |"
        );
        let _ = writeln!(md, "|---|{}---|---|---|---|---|---|", "---|".repeat(columns.len()));
        for e in study.entries.iter().filter(|e| &e.optimizer == optimizer) {
            let flag = |name: &str, value: f64| {
                let mark = e
                    .at_bounds
                    .iter()
                    .find(|f| f.starts_with(&format!("{name} =")))
                    .map_or("", |f| if f.contains("upper") { " ↑" } else { " ↓" });
                format!("{value:.4}{mark}")
            };
            let mc = e.mc.map_or("–".to_string(), |m| format!("{:.4e}", m.mean_m));
            let nominal = e.nominal_error_m.map_or("diverged".to_string(), |n| format!("{n:.4e}"));
            let values: String = columns
                .iter()
                .map(|(name, _)| format!(" {} |", flag(name, e.best_design.get(name).unwrap_or(f64::NAN))))
                .collect();
            let _ = writeln!(
                md,
                "| {} |{values} {:.4e} | {nominal} | {mc} | {} | {:.3} | {} ({}) |",
                e.case, e.best_cost_m, e.nof, e.cpu_s, e.seed, e.median_seed
            );
        }
        md.push('\n');
    }
    comparison(&mut md, study);
    monte_carlo(&mut md, study);
    if study.is_paper() && ["de", "ga"].iter().all(|o| study.optimizers.iter().any(|s| s == o)) {
        md.push_str(&claims(study));
    }
    md
}

/// Across seeds: each optimizer's median and IQR, and each against the
/// first named, paired by seed.
fn comparison(md: &mut String, study: &StudyReport) {
    let Some(first) = study.optimizers.first() else {
        return;
    };
    let _ = writeln!(md, "## Across seeds (what the study could not show)\n");
    let _ = writeln!(
        md,
        "Median and interquartile range of each seed's best cost; each optimizer against {} paired by seed, Wilcoxon signed-rank test of the differences, two-sided p: {}.\n",
        first.to_uppercase(),
        wilcoxon_kind(study.seeds)
    );
    let mut header = String::from("| case |");
    let mut rule = String::from("|---|");
    for o in &study.optimizers {
        let _ = write!(header, " {0} median (m) | {0} IQR (m) |", o.to_uppercase());
        rule.push_str("---|---|");
    }
    for o in &study.optimizers[1..] {
        let _ = write!(
            header,
            " {0} below {1} (seeds) | p ({0} vs {1}) |",
            o.to_uppercase(),
            first.to_uppercase()
        );
        rule.push_str("---|---|");
    }
    let _ = writeln!(md, "{header}\n{rule}");
    for case in study.cases() {
        let mut row = format!("| {case} |");
        for o in &study.optimizers {
            match entry(study, case, o) {
                Some(e) => {
                    let _ = write!(row, " {:.4e} | {:.2e} |", e.median_cost_m, e.iqr_cost_m);
                }
                None => row.push_str(" – | – |"),
            }
        }
        let base = entry(study, case, first);
        for o in &study.optimizers[1..] {
            match (entry(study, case, o), base) {
                (Some(e), Some(b)) => {
                    let below = e
                        .seed_best_costs_m
                        .iter()
                        .zip(&b.seed_best_costs_m)
                        .filter(|(x, y)| x < y)
                        .count();
                    let p = wilcoxon_signed_rank(&e.seed_best_costs_m, &b.seed_best_costs_m)
                        .map_or("–".to_string(), |(_, p)| format!("{p:.4}"));
                    let _ = write!(row, " {below}/{} | {p} |", study.seeds);
                }
                _ => row.push_str(" – | – |"),
            }
        }
        let _ = writeln!(md, "{row}");
    }
    md.push('\n');
}

/// The Monte Carlo truth of the reported designs, beside their 8-run cost.
fn monte_carlo(md: &mut String, study: &StudyReport) {
    if study.entries.iter().all(|e| e.mc.is_none()) {
        return;
    }
    let _ = writeln!(
        md,
        "## Monte Carlo check of the reported designs ({} samples)\n",
        study.mc_samples
    );
    let _ = writeln!(md, "Each sample builds the arm with its parameters ~ N(nominal, (tol/3)²) and drives it with a fresh torque disturbance. \"centre\" is the centre of the bounds, for contrast. The last column is the spread of the Monte Carlo means of all seeds' optima.\n");
    let _ = writeln!(md, "| case | optimizer | cost (m) | MC mean (m) | 95 % CI (m) | MC std (m) | p95 (m) | p99 (m) | max (m) | diverged | centre MC mean (m) | seeds' MC means, min–max (m) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|");
    for e in study.entries.iter() {
        let (Some(mc), Some(c)) = (e.mc, e.mc_centre) else {
            continue;
        };
        let (lo, hi) = confidence_95(&mc);
        let means: Vec<f64> = e.seed_runs.iter().filter_map(|r| r.mc.map(|m| m.mean_m)).collect();
        let (min, max) = means
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &m| (a.min(m), b.max(m)));
        let _ = writeln!(
            md,
            "| {} | {} | {:.4e} | {:.4e} | {:.4e}–{:.4e} | {:.2e} | {:.4e} | {:.4e} | {:.4e} | {} | {:.4e} | {:.4e}–{:.4e} |",
            e.case,
            e.optimizer.to_uppercase(),
            e.best_cost_m,
            mc.mean_m,
            lo,
            hi,
            mc.std_m,
            mc.p95_m,
            mc.p99_m,
            mc.max_m,
            mc.diverged,
            c.mean_m,
            min,
            max
        );
    }
    md.push('\n');
}

/// How the p-values were computed: exact (and the smallest possible p) up
/// to 20 pairs, by the normal approximation beyond.
fn wilcoxon_kind(pairs: usize) -> String {
    if pairs <= 20 {
        format!(
            "exact (with {pairs} seeds the smallest possible p is {:.4})",
            2.0 / (1u64 << pairs) as f64
        )
    } else {
        format!("normal approximation without continuity correction ({pairs} seeds)")
    }
}

/// The unit of a design variable by its name: masses `m…` in kg, angles
/// `alpha…`/`theta…` in rad, lengths in m.
fn unit_of(name: &str) -> &'static str {
    if name.starts_with("alpha") || name.starts_with("theta") {
        "rad"
    } else if name.starts_with('m') {
        "kg"
    } else {
        "m"
    }
}
