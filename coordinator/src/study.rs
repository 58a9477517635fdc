//! `robopt study paper`: every case of the study with DE and GA, K seeds
//! each, the Monte Carlo check of every robust optimum, tables in the
//! study's form and past it, and its figures.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use robopt_protocol::paper::{self, RECONSTRUCTED_NOTE};
use robopt_protocol::Design;
use robopt_worker::montecarlo::{monte_carlo, McStats};
use serde::Serialize;

use crate::cli::StudyArgs;
use crate::evaluator::{Evaluator, InProcess};
use crate::input::write_atomically;
use crate::optimizer::OptimizerKind;
use crate::plot::{self, Series, PALETTE};
use crate::pool::{PoolEvaluator, PoolOptions};
use crate::report;
use crate::run::{optimise, GenerationRecord, RunObserver, RunSettings, RunState};
use crate::stats::{quantile, wilcoxon_signed_rank};
use crate::RunError;

/// One seed's run.
#[derive(Debug, Clone, Serialize)]
pub struct SeedRun {
    pub seed: u64,
    pub best_design: Design,
    pub best_cost_m: f64,
    pub wall_s: f64,
    pub cpu_s: f64,
    #[serde(skip)]
    pub history: Vec<GenerationRecord>,
}

/// One case × optimizer of study.json.
#[derive(Debug, Clone, Serialize)]
pub struct StudyEntry {
    pub case: String,
    pub optimizer: String,
    /// The seed whose run found the best cost.
    pub seed: u64,
    pub best_design: Design,
    pub best_cost_m: f64,
    pub nof: u64,
    pub corner_simulations: u64,
    pub wall_s: f64,
    pub cpu_s: f64,
    pub seed_best_costs_m: Vec<f64>,
    pub median_cost_m: f64,
    pub iqr_cost_m: f64,
    /// Monte Carlo check of the optimum (robust cases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc: Option<McStats>,
    /// The same for the centre of the bounds, for contrast (robust cases).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mc_centre: Option<McStats>,
    pub history_monotone: bool,
    #[serde(skip)]
    pub best_history: Vec<GenerationRecord>,
}

#[derive(Debug, Clone, Serialize)]
pub struct StudyReport {
    pub version: &'static str,
    pub note: &'static str,
    pub seeds: usize,
    pub mc_samples: usize,
    pub workers: usize,
    pub wall_s: f64,
    pub entries: Vec<StudyEntry>,
}

struct Bar(indicatif::ProgressBar);

impl RunObserver for Bar {
    fn generation_done(&mut self, _record: &GenerationRecord, _state: &RunState) -> Result<(), RunError> {
        self.0.inc(1);
        Ok(())
    }
}

fn median_iqr(values: &[f64]) -> (f64, f64) {
    (quantile(values, 0.5), quantile(values, 0.75) - quantile(values, 0.25))
}

/// `robopt study paper`.
pub fn study(args: &StudyArgs) -> Result<String, RunError> {
    if args.name != "paper" {
        return Err(RunError::bad_input(format!(
            "study {:?}: the one study built in is \"paper\"",
            args.name
        )));
    }
    if args.seeds == 0 {
        return Err(RunError::bad_input(
            "--seeds 0: a study needs at least one seed per case",
        ));
    }
    if args.mc == 0 {
        return Err(RunError::bad_input(
            "--mc 0: the Monte Carlo check needs at least one sample",
        ));
    }
    let out = args.out.clone().unwrap_or_else(|| PathBuf::from("runs/study-paper"));
    if out.join("study.json").exists() && !args.force {
        return Err(RunError::bad_input(format!(
            "--out {}: it already holds a finished study; pass --force to overwrite it",
            out.display()
        )));
    }
    report::prepare_output(&out, true)?;
    let workers = args
        .workers
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let cases = paper::case_names();
    let (population, generations) = (40usize, 50usize);

    let started = Instant::now();
    let total_generations = (cases.len() * 2 * args.seeds * (generations + 1)) as u64;
    let bar = indicatif::ProgressBar::new(total_generations);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:30} {pos}/{len} generations  {msg}  {eta} left")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let mut progress = Bar(bar);
    let first = paper::case("paper:det-cubic").map_err(RunError::failed)?;
    let listen = args.listen.resolve(workers)?;
    let mut pool = if workers > 0 || listen.is_some() {
        Some(PoolEvaluator::start(
            &first,
            1,
            &PoolOptions {
                pool: None,
                workers,
                spawn: true,
                join_timeout: Duration::from_secs(60),
                listen,
            },
        )?)
    } else {
        None
    };

    let mut entries = Vec::new();
    for case in &cases {
        let problem = paper::case(case).map_err(RunError::failed)?;
        let robust = !problem.is_deterministic();
        let centre = Design::from_array(problem.bounds.centre());
        let mc_centre = if robust {
            Some(monte_carlo(&problem, centre, args.mc, 1, threads).map_err(RunError::failed)?)
        } else {
            None
        };
        for optimizer in [OptimizerKind::De, OptimizerKind::Ga] {
            progress.0.set_message(format!("{case} {optimizer}"));
            let mut runs: Vec<SeedRun> = Vec::with_capacity(args.seeds);
            let mut last = None;
            for seed in 1..=args.seeds as u64 {
                let settings = RunSettings {
                    optimizer,
                    population,
                    generations,
                    seed,
                };
                let (wall0, cpu0) = (Instant::now(), report::cpu_seconds());
                let (outcome, worker_cpu) = match pool.as_mut() {
                    Some(pool) => {
                        pool.retarget(&problem, seed);
                        let before = pool.worker_compute_s();
                        let outcome = optimise(&problem, &settings, pool, &mut progress)?;
                        (outcome, pool.worker_compute_s() - before)
                    }
                    None => {
                        let mut evaluator = InProcess::new(&problem, seed);
                        (
                            optimise(&problem, &settings, &mut evaluator as &mut dyn Evaluator, &mut progress)?,
                            0.0,
                        )
                    }
                };
                runs.push(SeedRun {
                    seed,
                    best_design: outcome.best_design,
                    best_cost_m: outcome.best_cost_m,
                    wall_s: wall0.elapsed().as_secs_f64(),
                    cpu_s: report::cpu_seconds() - cpu0 + worker_cpu,
                    history: outcome.history.clone(),
                });
                last = Some(outcome);
            }
            let outcome = last.ok_or_else(|| RunError::failed("no seed ran"))?;
            let best = runs
                .iter()
                .min_by(|a, b| a.best_cost_m.total_cmp(&b.best_cost_m))
                .cloned()
                .ok_or_else(|| RunError::failed("no seed ran"))?;
            let costs: Vec<f64> = runs.iter().map(|r| r.best_cost_m).collect();
            let (median, iqr) = median_iqr(&costs);
            let mc = if robust {
                Some(monte_carlo(&problem, best.best_design, args.mc, best.seed, threads).map_err(RunError::failed)?)
            } else {
                None
            };
            entries.push(StudyEntry {
                case: case.clone(),
                optimizer: optimizer.name().to_string(),
                seed: best.seed,
                best_design: best.best_design,
                best_cost_m: best.best_cost_m,
                nof: outcome.nof,
                corner_simulations: outcome.corner_simulations,
                wall_s: best.wall_s,
                cpu_s: best.cpu_s,
                seed_best_costs_m: costs,
                median_cost_m: median,
                iqr_cost_m: iqr,
                mc,
                mc_centre,
                history_monotone: runs
                    .iter()
                    .all(|r| r.history.windows(2).all(|w| w[1].best_cost_m <= w[0].best_cost_m)),
                best_history: best.history,
            });
        }
    }
    if let Some(mut pool) = pool.take() {
        pool.finish();
    }
    progress.0.finish_and_clear();
    let wall_s = started.elapsed().as_secs_f64();
    let study = StudyReport {
        version: env!("CARGO_PKG_VERSION"),
        note: RECONSTRUCTED_NOTE,
        seeds: args.seeds,
        mc_samples: args.mc,
        workers,
        wall_s,
        entries,
    };
    write_outputs(&out, &study)?;
    Ok(format!(
        "study of {} cases × DE, GA × {} seeds (Monte Carlo {} samples) in {wall_s:.1} s\nwrote {}/study.json, tables.md and figures\n",
        cases.len(),
        args.seeds,
        args.mc,
        out.display()
    ))
}

fn entry<'a>(study: &'a StudyReport, case: &str, optimizer: &str) -> Option<&'a StudyEntry> {
    study
        .entries
        .iter()
        .find(|e| e.case == case && e.optimizer == optimizer)
}

fn write_outputs(out: &Path, study: &StudyReport) -> Result<(), RunError> {
    let io = |what: &str, e: std::io::Error| RunError::failed(format!("cannot write {what} in {}: {e}", out.display()));
    let json =
        serde_json::to_string_pretty(study).map_err(|e| RunError::failed(format!("cannot encode the study: {e}")))?;
    for (name, law) in [("cubic", "cubic"), ("quintic", "quintic")] {
        for optimizer in ["de", "ga"] {
            let series: Vec<Series> = study
                .entries
                .iter()
                .filter(|e| e.optimizer == optimizer && e.case.starts_with(&format!("{law}-")))
                .enumerate()
                .map(|(i, e)| {
                    let points = e
                        .best_history
                        .iter()
                        .map(|r| (r.generation as f64, r.best_cost_m))
                        .collect();
                    Series::new(
                        format!("task {}", e.case.trim_start_matches(&format!("{law}-"))),
                        points,
                        PALETTE[i % 8],
                        false,
                    )
                })
                .collect();
            let title = format!(
                "{} trajectories, {} (best seed): best cost per generation",
                name,
                optimizer.to_uppercase()
            );
            plot::cost_history(&out.join(format!("history-{name}-{optimizer}.svg")), &title, &series)?;
        }
        let det: Vec<Series> = ["de", "ga"]
            .iter()
            .enumerate()
            .filter_map(|(i, o)| {
                entry(study, &format!("det-{law}"), o).map(|e| {
                    let points = e
                        .best_history
                        .iter()
                        .map(|r| (r.generation as f64, r.best_cost_m))
                        .collect();
                    Series::new(o.to_uppercase(), points, PALETTE[i], i == 1)
                })
            })
            .collect();
        let title = format!("deterministic case, {name} trajectory: computational error per generation");
        plot::cost_history(&out.join(format!("history-det-{name}.svg")), &title, &det)?;
    }
    if let (Some(e), Ok(problem)) = (entry(study, "cubic-i", "de"), paper::case("paper:cubic-i")) {
        plot::arm_motion(&out.join("arm-cubic-i-de.svg"), &problem, e.best_design)?;
    }
    write_atomically(&out.join("tables.md"), tables(study).as_bytes()).map_err(|e| io("tables.md", e))?;
    write_atomically(&out.join("study.json"), json.as_bytes()).map_err(|e| io("study.json", e))
}

fn tables(study: &StudyReport) -> String {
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
    let _ = writeln!(md, "Paired by seed; Wilcoxon signed-rank test of DE − GA, exact two-sided p (with {} seeds the smallest possible p is {:.4}).\n", study.seeds, 2.0 / f64::from(1u32 << study.seeds.min(20)));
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

/// A plain account of the study's claims, from the numbers above.
fn claims(study: &StudyReport) -> String {
    let mut md = String::from("\n## The study's claims, checked\n\n");
    let robust: Vec<String> = paper::case_names()
        .into_iter()
        .filter(|c| !c.starts_with("det-"))
        .collect();
    let pairs: Vec<(&StudyEntry, &StudyEntry)> = robust
        .iter()
        .filter_map(|c| Some((entry(study, c, "de")?, entry(study, c, "ga")?)))
        .collect();
    let de_best = pairs.iter().filter(|(d, g)| d.best_cost_m < g.best_cost_m).count();
    let de_median = pairs.iter().filter(|(d, g)| d.median_cost_m < g.median_cost_m).count();
    let nof = pairs.first().map(|(d, g)| (d.nof, g.nof)).unwrap_or_default();
    let _ = writeln!(
        md,
        "- **DE below GA**: DE's best cost is below GA's in {de_best} of {} robust cases, its median over seeds in {de_median} of {}. Both ran the same budget here ({} and {} evaluations), so the study's \"with fewer NOF\" is not what is tested; the study reports 3030 for its GA.",
        pairs.len(), pairs.len(), nof.0, nof.1
    );
    let designs: Vec<[f64; 4]> = study
        .entries
        .iter()
        .filter(|e| e.optimizer == "de")
        .map(|e| e.best_design.to_array())
        .collect();
    let mut distinct = 0;
    for (i, a) in designs.iter().enumerate() {
        if designs[..i]
            .iter()
            .all(|b| a.iter().zip(b).any(|(x, y)| (x - y).abs() > 1e-3))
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
            if q.best_cost_m < c.best_cost_m {
                quintic_below += 1;
            }
        }
    }
    let _ = writeln!(md, "- **Quintic below cubic**: for tasks i–v the quintic optimum costs less than the cubic one in {quintic_below} of {compared} (DE).");
    let monotone = study.entries.iter().filter(|e| e.history_monotone).count();
    let _ = writeln!(
        md,
        "- **Monotone histories**: the best cost never rose in {monotone} of {} case × optimizer entries (all seeds).",
        study.entries.len()
    );
    md
}
