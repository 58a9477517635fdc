//! The study's claims, checked against the numbers.

use std::fmt::Write as _;

use robopt_protocol::paper::{self};

use super::report::{entry, StudyEntry, StudyReport};

/// A plain account of the study's claims, from the numbers above.
pub(crate) fn claims(study: &StudyReport) -> String {
    let mut md = String::from("\n## The study's claims, checked\n\n");
    let robust: Vec<String> = paper::case_names()
        .into_iter()
        .filter(|c| !c.starts_with("det-"))
        .collect();
    let pairs: Vec<(&StudyEntry, &StudyEntry)> = robust
        .iter()
        .filter_map(|c| Some((entry(study, c, "de")?, entry(study, c, "ga")?)))
        .collect();
    let truth = |e: &StudyEntry| e.mc.map_or(f64::NAN, |m| m.mean_m);
    let de_truth = pairs.iter().filter(|(d, g)| truth(d) < truth(g)).count();
    let de_median = pairs.iter().filter(|(d, g)| d.median_cost_m < g.median_cost_m).count();
    let nof = pairs.first().map(|(d, g)| (d.nof, g.nof)).unwrap_or_default();
    let _ = writeln!(
        md,
        "- **DE below GA**: DE's reported design has the lower Monte Carlo mean error in {de_truth} of {} robust cases; DE's median cost over seeds is the lower in {de_median} of {}. Both ran the same budget here ({} and {} evaluations), so the study's \"with fewer NOF\" is not what is tested; the study reports 3030 for its GA.",
        pairs.len(), pairs.len(), nof.0, nof.1
    );
    let designs: Vec<&[f64]> = study
        .entries
        .iter()
        .filter(|e| e.optimizer == "de")
        .map(|e| e.best_design.values.as_slice())
        .collect();
    let mut distinct = 0;
    for (i, a) in designs.iter().enumerate() {
        if designs[..i]
            .iter()
            .all(|b| a.iter().zip(b.iter()).any(|(x, y)| (x - y).abs() > 1e-3))
        {
            distinct += 1;
        }
    }
    let _ = writeln!(md, "- **Optima differ by task and trajectory**: the {} DE optima hold {distinct} designs that differ by more than 1e-3 in some parameter.", designs.len());
    let mut quintic_below = 0;
    let mut compared = 0;
    for numeral in ["i", "ii", "iii", "iv", "v"] {
        if let (Some(c), Some(q)) = (
            entry(study, &format!("cubic-{numeral}"), "de"),
            entry(study, &format!("quintic-{numeral}"), "de"),
        ) {
            compared += 1;
            if truth(q) < truth(c) {
                quintic_below += 1;
            }
        }
    }
    let _ = writeln!(md, "- **Quintic below cubic**: for tasks i–v the quintic optimum's Monte Carlo mean error is below the cubic one's in {quintic_below} of {compared} (DE).");
    let optimistic = pairs
        .iter()
        .flat_map(|(d, g)| [d, g])
        .filter(|e| e.mc.is_some_and(|m| m.mean_m < e.best_cost_m))
        .count();
    let _ = writeln!(
        md,
        "- **The 8-run cost as an estimate** (not tested by the study): it lies above the Monte Carlo mean of the same design in {optimistic} of {} robust entries; the Monte Carlo means of the seeds' optima spread by the factor in the Monte Carlo table's last column, so which seed is \"best\" by its own 8 draws is largely luck.",
        2 * pairs.len()
    );
    let at_bound = study.entries.iter().filter(|e| !e.at_bounds.is_empty()).count();
    let _ = writeln!(
        md,
        "- **Optima at the bounds** (not a claim of the study, but what it rests on): {at_bound} of {} reported designs have a variable within 1 % of a bound (↓/↑ above), so the box, a reconstruction, decides them as much as the method does.",
        study.entries.len()
    );
    let monotone = study.entries.iter().filter(|e| e.history_monotone).count();
    let _ = writeln!(
        md,
        "- **Monotone histories**: the best cost never rose in {monotone} of {} case × optimizer entries (all seeds).",
        study.entries.len()
    );
    md
}
