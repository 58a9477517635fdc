//! `robopt bench`: the figures the speed targets are judged by, measured
//! over repeated runs on this machine (medians):
//! - the single-core throughput of the robust-cost kernel on
//!   `paper:cubic-i` (random feasible designs, the full L8 cost with the
//!   torque disturbance on, command plan included), in corner-steps/s,
//!   beside the scalar reference simulation;
//! - the end-to-end wall time of the study's DE case (cubic-i, NP 40, 50
//!   generations) with 0, 1 and 2 workers, and peak memory.

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;
use std::time::Instant;

use robopt_protocol::paper;
use robopt_worker::planar::lanes::Isa;
use robopt_worker::{simulate, Arm, CommandPlan, CostModel};
use serde::Serialize;
use serde_json::json;

use crate::cli::BenchArgs;
use crate::optimizer::optimizer_rng;
use crate::run::{initial_population, search_box};
use crate::RunError;

#[derive(Debug, Clone, Serialize)]
pub struct KernelFigures {
    pub isa: &'static str,
    pub designs: usize,
    pub rounds: usize,
    pub corner_steps_per_s: f64,
    pub ns_per_corner_step: f64,
    pub min_corner_steps_per_s: f64,
    pub max_corner_steps_per_s: f64,
    /// The scalar reference simulation (simulation.rs), same work.
    pub scalar_reference_corner_steps_per_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct EndToEnd {
    pub workers: usize,
    /// Median over rounds of the process wall time (start to exit), s.
    pub wall_s: f64,
    pub runs_s: Vec<f64>,
    pub best_cost_m: f64,
    pub peak_rss_kb: u64,
    pub worker_peak_rss_kb: u64,
}

/// The median of `values` (the one quantile robopt uses).
fn median(values: &mut [f64]) -> f64 {
    robopt_worker::stats::quantile(values, 0.5)
}

/// Throughput of `CostModel::corner_errors` over `designs` random feasible
/// designs of paper:cubic-i, `rounds` times.
pub fn kernel(designs: usize, rounds: usize) -> Result<KernelFigures, RunError> {
    let planar = paper::planar_case("paper:cubic-i").map_err(RunError::failed)?;
    let problem = robopt_protocol::Problem::Planar(planar.clone());
    let mut rng = optimizer_rng(2024);
    let points = initial_population(&problem, &search_box(&problem), designs, &mut rng)?;
    let designs_list: Vec<_> = points
        .iter()
        .map(|p| robopt_protocol::Design::new(p[0], p[1], p[2], p[3]))
        .collect();
    let mut model = CostModel::new(&problem, 1);
    let corners: Vec<usize> = (0..8).collect();
    let mut errors = [0.0; 8];
    let steps_per_design = (8 * problem.steps()) as f64;
    let mut rates = Vec::with_capacity(rounds);
    let mut checksum = 0.0;
    for _ in 0..rounds {
        let started = Instant::now();
        for point in &points {
            model
                .corner_errors(point, 0, &corners, &mut errors)
                .map_err(RunError::failed)?;
            checksum += errors[3];
        }
        rates.push(steps_per_design * designs_list.len() as f64 / started.elapsed().as_secs_f64());
    }
    // The scalar reference: one corner at a time through Arm (fewer rounds;
    // it is several times slower).
    let noise: Vec<Vec<[f64; 2]>> = (0..8)
        .map(|c| robopt_worker::disturbance::realisation(1, c, 0, [0.01, 0.01], 0.8, problem.steps()))
        .collect();
    let mut scalar_rates = Vec::new();
    for _ in 0..rounds.div_ceil(3) {
        let started = Instant::now();
        for &design in &designs_list {
            let plan = CommandPlan::new(&planar, design).map_err(RunError::failed)?;
            for (corner, d) in robopt_worker::planar::corners::corner_designs(design, planar.tolerance.as_array())
                .iter()
                .enumerate()
            {
                checksum += simulate(&plan, &Arm::new(*d, &planar.simulation), Some(&noise[corner])).final_error_m;
            }
        }
        scalar_rates.push(steps_per_design * designs_list.len() as f64 / started.elapsed().as_secs_f64());
    }
    std::hint::black_box(checksum);
    let (min, max) = (
        rates.iter().copied().fold(f64::INFINITY, f64::min),
        rates.iter().copied().fold(0.0, f64::max),
    );
    let rate = median(&mut rates);
    Ok(KernelFigures {
        isa: Isa::detect().name(),
        designs: designs_list.len(),
        rounds,
        corner_steps_per_s: rate,
        ns_per_corner_step: 1e9 / rate,
        min_corner_steps_per_s: min,
        max_corner_steps_per_s: max,
        scalar_reference_corner_steps_per_s: median(&mut scalar_rates),
    })
}

/// The chain problems `robopt bench` times: n = 2, 3 and 6 (the examples).
const CHAIN_PROBLEMS: [(&str, &str); 3] = [
    (
        "planar-2r-dh (n = 2, L8)",
        include_str!("../../examples/planar-2r-dh.toml"),
    ),
    ("planar-3r (n = 3, L16)", include_str!("../../examples/planar-3r.toml")),
    (
        "ur5-like-6r (n = 6, L64)",
        include_str!("../../examples/ur5-like-6r.toml"),
    ),
];

/// One chain problem's figures: the whole cost of random feasible designs
/// (plan, every run with its disturbance), and the scalar path on the same
/// runs.
#[derive(Debug, Clone, Serialize)]
pub struct ChainFigures {
    pub problem: &'static str,
    pub joints: usize,
    pub runs: usize,
    pub steps: usize,
    pub designs: usize,
    pub rounds: usize,
    pub corner_steps_per_s: f64,
    pub min_corner_steps_per_s: f64,
    pub max_corner_steps_per_s: f64,
    /// Seconds per candidate (all its runs), median.
    pub candidate_s: f64,
    pub scalar_corner_steps_per_s: f64,
}

/// [`ChainFigures`] of each of [`CHAIN_PROBLEMS`].
pub fn chain_kernel(designs: usize, rounds: usize) -> Result<Vec<ChainFigures>, RunError> {
    use robopt_protocol::Problem;
    use robopt_worker::chain::cost::{chain_task, nominal_chain, ChainCost};
    use robopt_worker::chain::{simulate as chain_simulate, Plan};
    let mut figures = Vec::new();
    for (name, toml) in CHAIN_PROBLEMS {
        let problem = Problem::from_toml(toml).map_err(RunError::failed)?;
        let Problem::Dh(dh) = &problem else {
            return Err(RunError::failed(format!("{name} is not a DH problem")));
        };
        let mut rng = optimizer_rng(2024);
        let points = initial_population(&problem, &search_box(&problem), designs, &mut rng)?;
        let mut model = CostModel::new(&problem, 1);
        let runs: Vec<usize> = (0..model.runs()).collect();
        let mut errors = vec![0.0; runs.len()];
        let work = (runs.len() * problem.steps()) as f64;
        let (mut rates, mut checksum) = (Vec::new(), 0.0);
        for _ in 0..rounds {
            let started = Instant::now();
            for point in &points {
                // A new design each time: the plan is built for every one.
                model
                    .corner_errors(point, 0, &runs, &mut errors)
                    .map_err(RunError::failed)?;
                checksum += errors[0];
            }
            rates.push(work * points.len() as f64 / started.elapsed().as_secs_f64());
        }
        let mut cost = ChainCost::new(dh, 1);
        let mut scalar = Vec::new();
        for _ in 0..rounds.div_ceil(3) {
            let started = Instant::now();
            for point in &points {
                let plan = Plan::new(&nominal_chain(dh, point), &chain_task(dh), dh.dt).map_err(RunError::failed)?;
                for (r, chain) in cost.run_chains(point).map_err(RunError::failed)?.iter().enumerate() {
                    let noise = cost.realisation_of(r, 0);
                    let outcome = chain_simulate(&plan, chain, (!noise.is_empty()).then_some(noise.as_slice()))
                        .map_err(RunError::failed)?;
                    checksum += outcome.final_error_m;
                }
            }
            scalar.push(work * points.len() as f64 / started.elapsed().as_secs_f64());
        }
        std::hint::black_box(checksum);
        let (min, max) = (
            rates.iter().copied().fold(f64::INFINITY, f64::min),
            rates.iter().copied().fold(0.0, f64::max),
        );
        let rate = median(&mut rates);
        figures.push(ChainFigures {
            problem: name,
            joints: dh.joints(),
            runs: runs.len(),
            steps: problem.steps(),
            designs: points.len(),
            rounds,
            corner_steps_per_s: rate,
            min_corner_steps_per_s: min,
            max_corner_steps_per_s: max,
            candidate_s: work / rate,
            scalar_corner_steps_per_s: median(&mut scalar),
        });
    }
    Ok(figures)
}

/// The study's DE case through the real binary, `rounds` alternated runs
/// per worker count.
pub fn end_to_end(worker_counts: &[usize], rounds: usize, scratch: &Path) -> Result<Vec<EndToEnd>, RunError> {
    let me = std::env::current_exe().map_err(RunError::because("cannot find this executable"))?;
    let mut runs: Vec<Vec<(f64, serde_json::Value)>> = vec![Vec::new(); worker_counts.len()];
    for round in 0..rounds {
        for (slot, &workers) in worker_counts.iter().enumerate() {
            let out = scratch.join(format!("w{workers}-r{round}"));
            let started = Instant::now();
            let status = Command::new(&me)
                .args([
                    "run",
                    "--task",
                    "paper:cubic-i",
                    "--seed",
                    "1",
                    "--force",
                    "--workers",
                    &workers.to_string(),
                    "--out",
                ])
                .arg(&out)
                .stdout(std::process::Stdio::null())
                .status()
                .map_err(RunError::because(format!("cannot start {}", me.display())))?;
            let wall = started.elapsed().as_secs_f64();
            if !status.success() {
                return Err(RunError::failed(format!(
                    "the benchmark run with {workers} workers failed ({status})"
                )));
            }
            let text = std::fs::read_to_string(out.join("result.json"))
                .map_err(RunError::io("cannot read the bench run's result.json"))?;
            let result: serde_json::Value =
                serde_json::from_str(&text).map_err(RunError::because("the bench run's result.json is not JSON"))?;
            runs[slot].push((wall, result));
        }
    }
    Ok(worker_counts
        .iter()
        .zip(runs)
        .map(|(&workers, runs)| {
            let mut walls: Vec<f64> = runs.iter().map(|r| r.0).collect();
            let runs_s = walls.clone();
            let peak = |key: &str| runs.iter().filter_map(|r| r.1[key].as_u64()).max().unwrap_or(0);
            EndToEnd {
                workers,
                wall_s: median(&mut walls),
                runs_s,
                best_cost_m: runs
                    .first()
                    .and_then(|r| r.1["best_cost_m"].as_f64())
                    .unwrap_or(f64::NAN),
                peak_rss_kb: peak("peak_rss_kb"),
                worker_peak_rss_kb: peak("worker_peak_rss_kb"),
            }
        })
        .collect())
}

/// `robopt bench --optimizers`: every optimizer on the benchmark
/// functions, the quartiles of the best value over the seeds.
fn optimizer_benchmark(seeds: u64, as_json: bool) -> Result<String, RunError> {
    use crate::optimizer::benchmark::{benchmark_runs, BENCHMARK};
    use crate::optimizer::OptimizerKind;
    if seeds == 0 {
        return Err(RunError::bad_input("--seeds 0: quartiles need at least one seed"));
    }
    let mut rows = Vec::new();
    for &kind in OptimizerKind::ALL {
        for n in [4usize, 10] {
            for (name, function) in BENCHMARK {
                crate::interrupt::check()?;
                let started = Instant::now();
                let best = benchmark_runs(kind, function, n, seeds);
                let q = |p| crate::stats::quantile(&best, p);
                rows.push(json!({
                    "optimizer": kind.name(), "function": name, "dimension": n,
                    "budget_nof": 10_000 * n, "population": kind.default_population(n),
                    "q25": q(0.25), "median": q(0.5), "q75": q(0.75), "seeds": seeds,
                    "wall_s": started.elapsed().as_secs_f64(),
                }));
            }
        }
    }
    if as_json {
        return Ok(serde_json::to_string_pretty(&json!({ "optimizer_benchmark": rows })).unwrap_or_default());
    }
    let mut out = format!(
        "optimizers on [-5, 5]^n, 10 000 n evaluations, best value over seeds 1..={seeds}: median [q25, q75]\n"
    );
    for row in &rows {
        let _ = writeln!(
            out,
            "{:<7} {:>2} D {:<11} {:>10.3e} [{:.2e}, {:.2e}]  {:.2} s",
            row["optimizer"].as_str().unwrap_or(""),
            row["dimension"],
            row["function"].as_str().unwrap_or(""),
            row["median"].as_f64().unwrap_or(f64::NAN),
            row["q25"].as_f64().unwrap_or(f64::NAN),
            row["q75"].as_f64().unwrap_or(f64::NAN),
            row["wall_s"].as_f64().unwrap_or(f64::NAN)
        );
    }
    Ok(out)
}

/// One scheme's throughput on one arm: the whole cost of a candidate (its
/// runs, plan included, disturbance on), in corner-steps (a run's period).
#[derive(Debug, Clone, Serialize)]
pub struct SchemeFigures {
    pub arm: &'static str,
    pub scheme: &'static str,
    pub runs: usize,
    pub periods: usize,
    pub corner_steps_per_s: f64,
    pub min_corner_steps_per_s: f64,
    pub max_corner_steps_per_s: f64,
    /// The median over rounds of this scheme's time over open-loop Euler's
    /// in the same round (1 for open-loop Euler itself).
    pub time_over_open_loop_euler: f64,
}

/// The schemes [`scheme_kernel`] times: open-loop Euler (the study's), PD
/// with Euler, PD with RK4, each one substep a period.
const SCHEMES: [&str; 3] = ["open-loop euler", "pd euler", "pd rk4"];

/// `problem` with one of [`SCHEMES`]; `kp`, `kd` per joint for PD.
fn with_scheme(problem: &robopt_protocol::Problem, scheme: &str, kp: &[f64], kd: &[f64]) -> robopt_protocol::Problem {
    use robopt_protocol::dh::Param;
    use robopt_protocol::{Control, ControlKind, Integrator, Problem};
    let fixed = |v: &[f64]| v.iter().map(|&value| Param::Fixed { value, tolerance: 0.0 }).collect();
    let control = match scheme {
        "open-loop euler" => Control::default(),
        _ => Control {
            kind: ControlKind::Pd,
            kp: fixed(kp),
            kd: fixed(kd),
            torque_limit: None,
        },
    };
    let integrator = if scheme == "pd rk4" {
        Integrator::Rk4
    } else {
        Integrator::Euler
    };
    let mut problem = problem.clone();
    match &mut problem {
        Problem::Planar(p) => {
            p.control = control;
            p.simulation.integrator = integrator;
        }
        Problem::Dh(p) => {
            p.control = control;
            p.integrator = integrator;
        }
    }
    problem
}

/// corner-steps/s of each of [`SCHEMES`] on paper:cubic-i (L8, 1000
/// periods) and the UR5-like 6R (L64, 300 periods), `designs` random
/// feasible designs a round, the schemes alternated within each round so
/// that their ratios are taken side by side. PD gains from a 10 Hz
/// bandwidth at critical damping over each joint's largest inertia along
/// the nominal motion (kp = I ω², kd = 2 I ω − B, at least 0).
pub fn scheme_kernel(designs: usize, rounds: usize) -> Result<Vec<SchemeFigures>, RunError> {
    use robopt_protocol::Problem;
    let planar = Problem::Planar(paper::planar_case("paper:cubic-i").map_err(RunError::failed)?);
    let ur5 = Problem::from_toml(include_str!("../../examples/ur5-like-6r.toml")).map_err(RunError::failed)?;
    let arms: [(&'static str, Problem, Vec<f64>, Vec<f64>); 2] = [
        (
            "planar-2r (paper:cubic-i, L8)",
            planar,
            vec![2600.0, 630.0],
            vec![80.0, 16.6],
        ),
        (
            "ur5-like-6r (L64)",
            ur5,
            vec![4900.0, 10000.0, 2300.0, 29.0, 5.8, 0.45],
            vec![150.0, 320.0, 72.0, 0.6, 0.0, 0.0],
        ),
    ];
    let mut figures = Vec::new();
    for (arm, base, kp, kd) in arms {
        let mut rng = optimizer_rng(2024);
        let points = initial_population(&base, &search_box(&base), designs, &mut rng)?;
        let problems: Vec<Problem> = SCHEMES.iter().map(|s| with_scheme(&base, s, &kp, &kd)).collect();
        let mut models: Vec<CostModel> = problems.iter().map(|p| CostModel::new(p, 1)).collect();
        let runs: Vec<usize> = (0..models[0].runs()).collect();
        let mut errors = vec![0.0; runs.len()];
        let work = (runs.len() * base.total_steps() * points.len()) as f64;
        let mut rates = vec![Vec::new(); SCHEMES.len()];
        let mut ratios = vec![Vec::new(); SCHEMES.len()];
        let mut checksum = 0.0;
        for _ in 0..rounds {
            let mut times = Vec::new();
            for model in models.iter_mut() {
                let started = Instant::now();
                for point in &points {
                    model
                        .corner_errors(point, 0, &runs, &mut errors)
                        .map_err(RunError::failed)?;
                    checksum += errors[0];
                }
                times.push(started.elapsed().as_secs_f64());
            }
            for (s, &t) in times.iter().enumerate() {
                rates[s].push(work / t);
                ratios[s].push(t / times[0]);
            }
        }
        std::hint::black_box(checksum);
        for (s, scheme) in SCHEMES.iter().enumerate() {
            figures.push(SchemeFigures {
                arm,
                scheme,
                runs: runs.len(),
                periods: base.total_steps(),
                min_corner_steps_per_s: rates[s].iter().copied().fold(f64::INFINITY, f64::min),
                max_corner_steps_per_s: rates[s].iter().copied().fold(0.0, f64::max),
                corner_steps_per_s: median(&mut rates[s]),
                time_over_open_loop_euler: median(&mut ratios[s]),
            });
        }
    }
    Ok(figures)
}

/// `robopt bench`.
pub fn bench(args: &BenchArgs) -> Result<String, RunError> {
    if args.rounds == 0 {
        return Err(RunError::bad_input("--rounds 0: a median needs at least one round"));
    }
    if args.optimizers {
        return optimizer_benchmark(args.seeds, args.json);
    }
    if args.schemes {
        let figures = scheme_kernel(16, args.rounds.max(3) * 3)?;
        if args.json {
            return Ok(serde_json::to_string_pretty(&json!({ "schemes": figures })).unwrap_or_default());
        }
        let mut out = format!(
            "simulation schemes ({}, one core, the whole cost of a candidate with disturbance, plan included, 16 designs, \
             schemes alternated each round; medians)\n",
            Isa::detect().name()
        );
        for f in &figures {
            let _ = writeln!(
                out,
                "  {:<30} {:<16} {} runs × {} periods: {:.2} M corner-steps/s (min {:.2}, max {:.2}), {:.2}× open-loop Euler's time",
                f.arm,
                f.scheme,
                f.runs,
                f.periods,
                f.corner_steps_per_s / 1e6,
                f.min_corner_steps_per_s / 1e6,
                f.max_corner_steps_per_s / 1e6,
                f.time_over_open_loop_euler
            );
        }
        return Ok(out);
    }
    let kernel = kernel(64, args.rounds.max(3) * 3)?;
    let chains = chain_kernel(16, args.rounds.max(3) * 3)?;
    let scratch = std::env::temp_dir().join(format!("robopt-bench-{}", std::process::id()));
    let e2e = if args.kernel_only {
        Ok(Vec::new())
    } else {
        end_to_end(&[0, 1, 2], args.rounds, &scratch)
    };
    let _ = std::fs::remove_dir_all(&scratch);
    let e2e = e2e?;
    if args.json {
        let value = json!({ "kernel": kernel, "chain_kernel": chains, "end_to_end": e2e, "case": "paper:cubic-i, DE NP 40, 50 generations, seed 1" });
        return Ok(serde_json::to_string_pretty(&value).unwrap_or_default());
    }
    let mut out = String::new();
    let _ = writeln!(
        out,
        "kernel ({}, one core, paper:cubic-i, full L8 cost with disturbance, {} designs × {} rounds)",
        kernel.isa, kernel.designs, kernel.rounds
    );
    let _ = writeln!(
        out,
        "  median {:.1} M corner-steps/s = {:.2} ns per corner-step (min {:.1} M, max {:.1} M); scalar reference {:.1} M ({:.1}× slower)",
        kernel.corner_steps_per_s / 1e6,
        kernel.ns_per_corner_step,
        kernel.min_corner_steps_per_s / 1e6,
        kernel.max_corner_steps_per_s / 1e6,
        kernel.scalar_reference_corner_steps_per_s / 1e6,
        kernel.corner_steps_per_s / kernel.scalar_reference_corner_steps_per_s
    );
    let _ = writeln!(
        out,
        "chain kernel ({}, one core, the whole cost of a candidate with disturbance, plan included, 16 designs)",
        Isa::detect().name()
    );
    for c in &chains {
        let _ = writeln!(
            out,
            "  {}: {} runs × {} steps, median {:.2} M corner-steps/s (min {:.2}, max {:.2}) = {:.2} ms a candidate; scalar path {:.2} M ({:.1}× slower)",
            c.problem,
            c.runs,
            c.steps,
            c.corner_steps_per_s / 1e6,
            c.min_corner_steps_per_s / 1e6,
            c.max_corner_steps_per_s / 1e6,
            c.candidate_s * 1e3,
            c.scalar_corner_steps_per_s / 1e6,
            c.corner_steps_per_s / c.scalar_corner_steps_per_s
        );
    }
    if !e2e.is_empty() {
        let _ = writeln!(
            out,
            "end to end: DE on paper:cubic-i, NP 40, 50 generations ({} alternated rounds, median process wall time)",
            args.rounds
        );
        for e in &e2e {
            let _ = writeln!(
                out,
                "  workers {}: {:.3} s   best cost {:.6e} m   peak memory coordinator {} kB, worker {} kB",
                e.workers, e.wall_s, e.best_cost_m, e.peak_rss_kb, e.worker_peak_rss_kb
            );
        }
        if let (Some(one), Some(two)) = (e2e.iter().find(|e| e.workers == 1), e2e.iter().find(|e| e.workers == 2)) {
            let _ = writeln!(out, "  2 workers over 1: {:.2}×", one.wall_s / two.wall_s);
        }
    }
    Ok(out)
}
