//! tables.md: the study's tables, and the comparisons past it.

use std::fmt::Write as _;

use robopt_protocol::paper::{self};

use crate::stats::wilcoxon_signed_rank;

use super::claims::claims;
use super::report::{entry, StudyReport};

pub(crate) fn tables(study: &StudyReport) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# robopt: the study \"Optimal manipulator parameter selection using evolutionary optimization technique\" (2009), reproduced\n");
    let _ = writeln!(
        md,
        "NP 40, 50 generations, {} seeds per case and optimizer; the best seed's run is shown. Costs are mean positional errors at the destination in m. Note: {}.\n",
        study.seeds, study.note
    );
    for optimizer in ["de", "ga"] {
        let name = if optimizer == "de" {
            "differential evolution (DE/rand/1/bin)"
        } else {
            "real-coded GA"
        };
        let _ = writeln!(md, "## Optimal designs, {name} (the study's Tables 4, 10–13)\n");
        let _ = writeln!(
            md,
            "| case | l1 (m) | l2 (m) | m1 (kg) | m2 (kg) | cost (m) | NOF | CPU (s) | seed |"
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
        for e in study.entries.iter().filter(|e| e.optimizer == optimizer) {
            let d = e.best_design;
            let _ = writeln!(
                md,
                "| {} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4e} | {} | {:.3} | {} |",
                e.case, d.l1, d.l2, d.m1, d.m2, e.best_cost_m, e.nof, e.cpu_s, e.seed
            );
        }
        md.push('\n');
    }
    let _ = writeln!(md, "## Across seeds: DE against GA (what the study could not show)\n");
    let _ = writeln!(
        md,
        "Paired by seed; Wilcoxon signed-rank test of DE − GA, two-sided p: {}.\n",
        wilcoxon_kind(study.seeds)
    );
    let _ = writeln!(
        md,
        "| case | DE median (m) | DE IQR (m) | GA median (m) | GA IQR (m) | DE below GA (seeds) | Wilcoxon p |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|");
    for case in paper::case_names() {
        let (Some(de), Some(ga)) = (entry(study, &case, "de"), entry(study, &case, "ga")) else {
            continue;
        };
        let below = de
            .seed_best_costs_m
            .iter()
            .zip(&ga.seed_best_costs_m)
            .filter(|(a, b)| a < b)
            .count();
        let p = wilcoxon_signed_rank(&de.seed_best_costs_m, &ga.seed_best_costs_m)
            .map_or("–".to_string(), |(_, p)| format!("{p:.4}"));
        let _ = writeln!(
            md,
            "| {case} | {:.4e} | {:.2e} | {:.4e} | {:.2e} | {below}/{} | {p} |",
            de.median_cost_m, de.iqr_cost_m, ga.median_cost_m, ga.iqr_cost_m, study.seeds
        );
    }
    let _ = writeln!(
        md,
        "\n## Monte Carlo check of the robust optima ({} samples)\n",
        study.mc_samples
    );
    let _ = writeln!(md, "Each sample builds the arm with l, m ~ N(nominal, (tol/3)²) and a fresh torque disturbance. \"centre\" is the centre of the bounds, for contrast.\n");
    let _ = writeln!(md, "| case | optimizer | 8-corner cost (m) | MC mean (m) | MC std (m) | p95 (m) | p99 (m) | max (m) | centre MC mean (m) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    for e in study.entries.iter().filter(|e| e.mc.is_some()) {
        let (Some(mc), Some(c)) = (e.mc, e.mc_centre) else {
            continue;
        };
        let _ = writeln!(
            md,
            "| {} | {} | {:.4e} | {:.4e} | {:.2e} | {:.4e} | {:.4e} | {:.4e} | {:.4e} |",
            e.case,
            e.optimizer.to_uppercase(),
            e.best_cost_m,
            mc.mean_m,
            mc.std_m,
            mc.p95_m,
            mc.p99_m,
            mc.max_m,
            c.mean_m
        );
    }
    md.push_str(&claims(study));
    md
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
