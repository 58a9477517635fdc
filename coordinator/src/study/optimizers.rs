//! `robopt study optimizers`: which optimizer to use, at which budget. Per
//! budget every optimizer ran every case over the same seeds (its own
//! folder `nof-B/` holds that budget's study.json, tables.md and figures);
//! here each optimizer is set against DE/rand/1/bin, paired by seed, by a
//! Wilcoxon signed-rank test on the best cost and on the Monte Carlo truth
//! of each seed's optimum, with Holm's correction over each case's tests
//! (its optimizers against DE) per budget and measure, and ranked per case.

use std::fmt::Write as _;
use std::path::Path;

use serde::Serialize;

use crate::input::write_atomically;
use crate::stats::{holm, wilcoxon_signed_rank};
use crate::RunError;

use super::report::{entry, StudyEntry, StudyReport};

/// The level at which a Holm-adjusted difference counts.
const ALPHA: f64 = 0.05;

/// What is compared: the cost the optimizer minimised, or the Monte Carlo
/// mean of its optimum (the cost itself for a deterministic case, where it
/// is exact).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
enum Measure {
    BestCost,
    MonteCarloTruth,
}

impl Measure {
    const BOTH: [Measure; 2] = [Measure::BestCost, Measure::MonteCarloTruth];

    fn of(self, e: &StudyEntry) -> Vec<f64> {
        match self {
            Measure::BestCost => e.seed_best_costs_m.clone(),
            Measure::MonteCarloTruth => e.seed_runs.iter().map(|r| r.truth_m()).collect(),
        }
    }

    fn title(self) -> &'static str {
        match self {
            Measure::BestCost => "best cost (the 8-run objective each optimizer minimised)",
            Measure::MonteCarloTruth => "Monte Carlo truth of each seed's optimum (its mean error over random builds and fresh disturbances; deterministic cases: the exact cost)",
        }
    }
}

/// One optimizer on one case at one budget, in one measure.
#[derive(Debug, Clone, Serialize)]
struct Cell {
    case: String,
    optimizer: String,
    median_m: f64,
    iqr_m: f64,
    /// Rank of the median among the optimizers on this case (1 best, ties
    /// shared).
    rank: f64,
    /// Seeds on which it ended below DE.
    below_de: usize,
    /// Wilcoxon signed-rank p against DE (1 when every pair is equal), and
    /// Holm-adjusted over the budget's family.
    p: Option<f64>,
    p_holm: Option<f64>,
    /// "better" or "worse" than DE at Holm-adjusted p ≤ 0.05, else "–".
    verdict: &'static str,
}

#[derive(Debug, Clone, Serialize)]
struct Standing {
    optimizer: String,
    mean_rank: f64,
    better_than_de: usize,
    worse_than_de: usize,
}

#[derive(Debug, Clone, Serialize)]
struct MeasureSummary {
    measure: Measure,
    cells: Vec<Cell>,
    standings: Vec<Standing>,
}

#[derive(Debug, Clone, Serialize)]
struct BudgetSummary {
    budget_nof: u64,
    populations: Vec<(String, usize)>,
    wall_s: f64,
    measures: Vec<MeasureSummary>,
}

#[derive(Debug, Clone, Serialize)]
struct Summary {
    version: &'static str,
    study: String,
    optimizers: Vec<String>,
    seeds: usize,
    mc_samples: usize,
    alpha: f64,
    wall_s: f64,
    budgets: Vec<BudgetSummary>,
}

/// Ranks of `values` (1 the smallest; ties get their average rank).
fn ranks(values: &[f64]) -> Vec<f64> {
    values
        .iter()
        .map(|v| {
            let below = values.iter().filter(|w| w < &v).count() as f64;
            let equal = values.iter().filter(|w| w == &v).count() as f64;
            below + (equal + 1.0) / 2.0
        })
        .collect()
}

fn summarise(study: &StudyReport, measure: Measure) -> MeasureSummary {
    let base = study.optimizers.first().cloned().unwrap_or_default();
    let mut cells = Vec::new();
    for case in study.cases() {
        let entries: Vec<&StudyEntry> = study.optimizers.iter().filter_map(|o| entry(study, case, o)).collect();
        let values: Vec<Vec<f64>> = entries.iter().map(|e| measure.of(e)).collect();
        let medians: Vec<f64> = values.iter().map(|v| crate::stats::quantile(v, 0.5)).collect();
        let rank = ranks(&medians);
        let reference = entries.iter().position(|e| e.optimizer == base);
        for (k, e) in entries.iter().enumerate() {
            let v = &values[k];
            let (below_de, p) = match reference {
                Some(r) if r != k => (
                    v.iter().zip(&values[r]).filter(|(x, y)| x < y).count(),
                    Some(wilcoxon_signed_rank(v, &values[r]).map_or(1.0, |(_, p)| p)),
                ),
                _ => (0, None),
            };
            cells.push(Cell {
                case: case.to_string(),
                optimizer: e.optimizer.clone(),
                median_m: medians[k],
                iqr_m: crate::stats::quantile(v, 0.75) - crate::stats::quantile(v, 0.25),
                rank: rank[k],
                below_de,
                p,
                p_holm: None,
                verdict: "–",
            });
        }
    }
    // One family per case: its comparisons against DE. (Over every case at
    // once, 13 × 5 tests, no difference could count with 11 seeds: the
    // smallest exact p, 2/2¹¹, times 65 is 0.063.)
    let seeds = study.seeds;
    for case in study.cases() {
        let tested: Vec<usize> = (0..cells.len())
            .filter(|&i| cells[i].case == case && cells[i].p.is_some())
            .collect();
        let adjusted = holm(&tested.iter().filter_map(|&i| cells[i].p).collect::<Vec<_>>());
        for (&i, &p) in tested.iter().zip(&adjusted) {
            let cell = &mut cells[i];
            cell.p_holm = Some(p);
            if p <= ALPHA {
                // The direction of the paired differences: below DE on most seeds.
                cell.verdict = if 2 * cell.below_de > seeds { "better" } else { "worse" };
            }
        }
    }
    let standings = study
        .optimizers
        .iter()
        .map(|o| {
            let mine: Vec<&Cell> = cells.iter().filter(|c| &c.optimizer == o).collect();
            Standing {
                optimizer: o.clone(),
                mean_rank: mine.iter().map(|c| c.rank).sum::<f64>() / mine.len().max(1) as f64,
                better_than_de: mine.iter().filter(|c| c.verdict == "better").count(),
                worse_than_de: mine.iter().filter(|c| c.verdict == "worse").count(),
            }
        })
        .collect();
    MeasureSummary {
        measure,
        cells,
        standings,
    }
}

/// Writes optimizers.json and tables.md for the studies of each budget.
pub(crate) fn write_summary(out: &Path, studies: &[StudyReport], wall_s: f64) -> Result<(), RunError> {
    let Some(first) = studies.first() else {
        return Ok(());
    };
    let summary = Summary {
        version: env!("CARGO_PKG_VERSION"),
        study: first.study.clone(),
        optimizers: first.optimizers.clone(),
        seeds: first.seeds,
        mc_samples: first.mc_samples,
        alpha: ALPHA,
        wall_s,
        budgets: studies
            .iter()
            .map(|s| BudgetSummary {
                budget_nof: s.budget_nof,
                populations: s
                    .optimizers
                    .iter()
                    .cloned()
                    .zip(s.populations.iter().copied())
                    .collect(),
                wall_s: s.wall_s,
                measures: Measure::BOTH.iter().map(|&m| summarise(s, m)).collect(),
            })
            .collect(),
    };
    let json = serde_json::to_string_pretty(&summary).map_err(RunError::because("cannot encode the summary"))?;
    write_atomically(&out.join("tables.md"), markdown(&summary).as_bytes())
        .map_err(RunError::io(format!("cannot write tables.md in {}", out.display())))?;
    write_atomically(&out.join("optimizers.json"), json.as_bytes()).map_err(RunError::io(format!(
        "cannot write optimizers.json in {}",
        out.display()
    )))
}

fn markdown(summary: &Summary) -> String {
    let mut md = String::new();
    let base = summary.optimizers.first().map_or(String::new(), |o| o.to_uppercase());
    let _ = writeln!(
        md,
        "# robopt: which optimizer? {} on {}\n",
        summary.optimizers.join(", "),
        if summary.study == "paper" {
            "the study's 13 cases".to_string()
        } else {
            summary.study.clone()
        }
    );
    let _ = writeln!(
        md,
        "Every optimizer ran every case with seeds 1–{} at each budget, counted in function evaluations (NOF: every candidate asked for), \
         from its own default initial population. Each seed's optimum was checked by Monte Carlo ({} samples). Each optimizer is set against {base} \
         paired by seed: Wilcoxon signed-rank test, two-sided (exact), Holm's correction over each case's tests (every optimizer against {base}) per budget and measure; \
         \"better\"/\"worse\" means a Holm-adjusted p ≤ {ALPHA}, in the direction of most seeds (the test pairs the seeds; \
         the medians may lie the other way). Ranks are of the medians per case (1 best), averaged over the cases. \
         The whole study took {:.0} s. Each budget's own tables and figures (the convergence of every optimizer, median and IQR band \
         against NOF, per case) are in `nof-<budget>/`.\n",
        summary.seeds, summary.mc_samples, summary.wall_s
    );
    let _ = writeln!(md, "## Which to use\n");
    for b in &summary.budgets {
        // Truly better than DE in the most cases (net of the cases where it
        // is worse, after Holm), then the best mean rank: a rank alone moves
        // with differences no test can tell from the seeds' luck.
        let pick = |measure: Measure| {
            b.measures.iter().find(|m| m.measure == measure).and_then(|m| {
                m.standings.iter().min_by(|x, y| {
                    let net = |s: &Standing| s.better_than_de as i64 - s.worse_than_de as i64;
                    net(y).cmp(&net(x)).then(x.mean_rank.total_cmp(&y.mean_rank))
                })
            })
        };
        if let (Some(truth), Some(cost)) = (pick(Measure::MonteCarloTruth), pick(Measure::BestCost)) {
            let why = if truth.better_than_de == truth.worse_than_de && truth.better_than_de == 0 {
                "no test tells it from DE, and it has the best mean rank".to_string()
            } else {
                "the most net wins of any".to_string()
            };
            let _ = writeln!(
                md,
                "**At NOF {}, use {}**: by the Monte Carlo truth of its optima it is better than {base} in {} cases and worse in {} \
                 (after Holm), {why}, mean rank {:.2} of {}. {}\n",
                b.budget_nof,
                truth.optimizer.to_uppercase(),
                truth.better_than_de,
                truth.worse_than_de,
                truth.mean_rank,
                summary.optimizers.len(),
                if cost.optimizer == truth.optimizer {
                    "It also wins most by the cost it minimises.".to_string()
                } else {
                    format!(
                        "By the 8-run cost the optimizers minimise, {} wins most (better than {base} in {} cases, worse in {}): \
                         a lower cost is not a truer optimum.",
                        cost.optimizer.to_uppercase(),
                        cost.better_than_de,
                        cost.worse_than_de
                    )
                }
            );
        }
    }
    for b in &summary.budgets {
        let mut line = format!("- **NOF {}**:", b.budget_nof);
        for m in &b.measures {
            let mut order: Vec<&Standing> = m.standings.iter().collect();
            order.sort_by(|x, y| x.mean_rank.total_cmp(&y.mean_rank));
            let listing: Vec<String> = order
                .iter()
                .map(|s| {
                    format!(
                        "{} {:.2} (+{}/−{})",
                        s.optimizer.to_uppercase(),
                        s.mean_rank,
                        s.better_than_de,
                        s.worse_than_de
                    )
                })
                .collect();
            let _ = write!(
                line,
                " by {}, mean rank (cases better/worse than {base}): {};",
                match m.measure {
                    Measure::BestCost => "best cost",
                    Measure::MonteCarloTruth => "Monte Carlo truth",
                },
                listing.join(", ")
            );
        }
        let _ = writeln!(md, "{}", line.trim_end_matches(';'));
    }
    md.push('\n');
    for b in &summary.budgets {
        let populations: Vec<String> = b
            .populations
            .iter()
            .map(|(o, n)| format!("{} {n}", o.to_uppercase()))
            .collect();
        let _ = writeln!(
            md,
            "## NOF {} (initial populations: {}; {:.0} s)\n",
            b.budget_nof,
            populations.join(", "),
            b.wall_s
        );
        for m in &b.measures {
            let _ = writeln!(md, "### {}\n", m.measure.title());
            let _ = writeln!(
                md,
                "Median (IQR) over seeds, m; ▲/▼: better/worse than {base} after Holm; then seeds below {base} and the adjusted p.\n"
            );
            let mut header = String::from("| case |");
            let mut rule = String::from("|---|");
            for o in &summary.optimizers {
                let _ = write!(header, " {} |", o.to_uppercase());
                rule.push_str("---|");
            }
            let _ = writeln!(md, "{header}\n{rule}");
            let mut cases: Vec<&str> = Vec::new();
            for c in &m.cells {
                if !cases.contains(&c.case.as_str()) {
                    cases.push(&c.case);
                }
            }
            for case in cases {
                let mut row = format!("| {case} |");
                for o in &summary.optimizers {
                    match m.cells.iter().find(|c| c.case == case && &c.optimizer == o) {
                        Some(c) => {
                            let mark = match c.verdict {
                                "better" => " ▲",
                                "worse" => " ▼",
                                _ => "",
                            };
                            let test = c.p_holm.map_or(String::new(), |p| {
                                format!(" {}/{} p {:.3}", c.below_de, summary.seeds, p)
                            });
                            let _ = write!(row, " {:.4e} ({:.1e}){mark}{test} |", c.median_m, c.iqr_m);
                        }
                        None => row.push_str(" – |"),
                    }
                }
                let _ = writeln!(md, "{row}");
            }
            let mut ranks = String::from("| mean rank |");
            for s in &m.standings {
                let _ = write!(
                    ranks,
                    " {:.2} (+{}/−{}) |",
                    s.mean_rank, s.better_than_de, s.worse_than_de
                );
            }
            let _ = writeln!(md, "{ranks}\n");
        }
    }
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ties_share_their_average_rank() {
        assert_eq!(ranks(&[3.0, 1.0, 2.0]), vec![3.0, 1.0, 2.0]);
        assert_eq!(ranks(&[1.0, 1.0, 2.0]), vec![1.5, 1.5, 3.0]);
        assert_eq!(ranks(&[5.0; 4]), vec![2.5; 4]);
    }
}
