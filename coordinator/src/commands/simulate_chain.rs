//! `robopt simulate` of a DH chain: one experiment of the commanded design
//! driving the arm as built (`--actual`: the design's variables, and any
//! fixed parameter of any link by name), optionally with its trajectory as
//! CSV.

use std::fmt::Write as _;

use robopt_protocol::dh::DhProblem;
use robopt_protocol::Problem;
use robopt_worker::chain::cost::{chain_task, nominal_chain};
use robopt_worker::chain::{simulate_observed, Chain, Parameter, Plan};
use robopt_worker::disturbance;
use robopt_worker::disturbance::fill_ar1_joints;
use serde_json::json;

use super::common::{json_report, show_design, Subject, TextReport};
use crate::cli::SimulateArgs;
use crate::input::{design_object, parse_design, read_torque_noise, write_atomically};
use crate::RunError;

/// The arm as built: the design vector it was made to, and the fixed
/// parameters set otherwise (`d4=0.10916`), in the order given.
struct Actual {
    design: Vec<f64>,
    overrides: Vec<(Parameter, f64)>,
}

impl Actual {
    fn chain(&self, problem: &DhProblem) -> Result<Chain, RunError> {
        let mut chain = nominal_chain(problem, &self.design);
        for &(parameter, value) in &self.overrides {
            chain
                .set(parameter, value)
                .map_err(|e| RunError::bad_input(format!("--actual {parameter} = {value}: {e}")))?;
        }
        chain
            .validate()
            .map_err(|e| RunError::bad_input(format!("--actual: the arm as built is not physical: {e}")))?;
        Ok(chain)
    }
}

/// `--actual`: all variables in order, or `name=value` pairs where a
/// variable not named keeps the commanded design's value and any other
/// parameter name (a1 … m7) sets that fixed parameter of the arm as built.
fn parse_actual(text: &str, problem: &Problem, dh: &DhProblem, commanded: &[f64]) -> Result<Actual, RunError> {
    if !text.contains('=') {
        return Ok(Actual {
            design: parse_design(text, "--actual", problem)?,
            overrides: Vec::new(),
        });
    }
    let names = problem.variable_names();
    let mut design = commanded.to_vec();
    let mut overrides: Vec<(Parameter, f64)> = Vec::new();
    let mut seen: Vec<String> = Vec::new();
    for part in text.split(',').map(str::trim) {
        let Some((name, value)) = part.split_once('=') else {
            return Err(RunError::bad_input(format!(
                "--actual: {part:?} is not name=value (e.g. a2=0.4001,d4=0.10916)"
            )));
        };
        let (name, value) = (name.trim(), value.trim());
        let number = value
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| RunError::bad_input(format!("--actual: {name} = {value:?} is not a finite number")))?;
        if seen.iter().any(|s| s == name) {
            return Err(RunError::bad_input(format!("--actual: {name} is given twice")));
        }
        seen.push(name.to_string());
        if let Some(i) = names.iter().position(|n| n == name) {
            design[i] = number;
            continue;
        }
        let parameter = Parameter::parse(name).map_err(|e| RunError::bad_input(format!("--actual: {e}")))?;
        if parameter.link > dh.joints() {
            return Err(RunError::bad_input(format!(
                "--actual: {name}: the arm has {} links",
                dh.joints()
            )));
        }
        overrides.push((parameter, number));
    }
    Ok(Actual { design, overrides })
}

pub fn simulate(args: &SimulateArgs, subject: Subject) -> Result<String, RunError> {
    let Subject { loaded, design, seed } = subject;
    let Problem::Dh(problem) = &loaded.problem else {
        return Err(RunError::failed("simulate_chain takes a dh problem"));
    };
    crate::prework::check_and_warn(&loaded.problem, Some(&design))?;
    let actual = match &args.actual {
        Some(text) => parse_actual(text, &loaded.problem, problem, &design)?,
        None => Actual {
            design: design.clone(),
            overrides: Vec::new(),
        },
    };
    let actual_chain = actual.chain(problem)?;
    let nominal = nominal_chain(problem, &design);
    let scheme = robopt_worker::scheme::scheme_of(&loaded.problem, true);
    let plan = Plan::with_scheme(&nominal, &chain_task(problem), problem.dt, scheme)
        .map_err(|e| RunError::bad_input(format!("{e} (in --design)")))?;
    let (steps, n) = (plan.steps(), plan.joints());
    let (noise, noise_source) = match &args.torque_noise_file {
        Some(path) => (
            Some(read_torque_noise(path, steps, n)?),
            format!("file {}", path.display()),
        ),
        None if problem.torque_sigma.iter().all(|&s| s == 0.0) => (None, "none".to_string()),
        None => {
            let mut values = vec![0.0; steps * n];
            let mut rng = disturbance::stream(seed, 0, 0);
            fill_ar1_joints(&mut rng, &problem.torque_sigma, problem.phi, &mut values);
            (
                Some(values),
                format!(
                    "AR(1), στ = {:?} N·m, φ = {}, stream (seed {seed}, run 0, replicate 0)",
                    problem.torque_sigma, problem.phi
                ),
            )
        }
    };

    let mut rows = args.trajectory_csv.as_ref().map(|_| {
        let mut header = String::from("t_s");
        for prefix in ["q", "qd", "tau"] {
            for j in 1..=n {
                let unit = match prefix {
                    "q" => "rad",
                    "qd" => "rad_s",
                    _ => "nm",
                };
                let _ = write!(header, ",{prefix}{j}_{unit}");
            }
        }
        header.push_str(",x_m,y_m,z_m");
        for j in 1..=n {
            let _ = write!(header, ",q{j}_desired_rad");
        }
        header.push('\n');
        header
    });
    let dt = problem.dt;
    let row = |csv: &mut String, k: usize, q: &[f64], qd: &[f64], tau: Option<&[f64]>| {
        let _ = write!(csv, "{}", k as f64 * dt);
        for v in q.iter().chain(qd) {
            let _ = write!(csv, ",{v}");
        }
        for j in 0..n {
            match tau {
                Some(tau) => {
                    let _ = write!(csv, ",{}", tau[j]);
                }
                None => csv.push(','),
            }
        }
        let p = robopt_worker::chain::forward_kinematics(&actual_chain, q).unwrap_or([f64::NAN; 3]);
        let p = robopt_worker::chain::cost::point_in_world(problem, p);
        let _ = write!(csv, ",{},{},{}", p[0], p[1], p[2]);
        for j in 0..n {
            let _ = write!(csv, ",{}", plan.desired(k, j)[0]);
        }
        csv.push('\n');
    };
    let outcome = simulate_observed(&plan, &actual_chain, noise.as_deref(), |k, q, qd, tau| {
        if let Some(csv) = rows.as_mut() {
            row(csv, k, q, qd, Some(tau));
        }
    })
    .map_err(|e| RunError::bad_input(e.to_string()))?;
    if let (Some(path), Some(mut csv)) = (&args.trajectory_csv, rows) {
        // The final state has no torque: the motion is over.
        row(&mut csv, steps, outcome.final_q(), outcome.final_qd(), None);
        write_atomically(path, csv.as_bytes()).map_err(RunError::io(format!(
            "cannot write --trajectory-csv {}",
            path.display()
        )))?;
    }
    let diverged = robopt_worker::kernel::diverged(&plan.start_q, outcome.final_q(), outcome.final_qd());
    // Positions are reported in the world ([arm] base places frame 0 in it).
    let world = |p: [f64; 3]| robopt_worker::chain::cost::point_in_world(problem, p);
    let nominal_end = robopt_worker::chain::simulate(&plan, &nominal, None)
        .map_err(|e| RunError::bad_input(e.to_string()))?
        .final_position;
    let measures = super::simulate::Measures {
        final_error_m: outcome.final_error_m,
        path_rms_m: outcome.path_rms_m.unwrap_or(f64::NAN),
        path_max_m: outcome.path_max_m.unwrap_or(f64::NAN),
        spread_m: robopt_worker::chain::distance(outcome.final_position, nominal_end),
    };

    let overrides: serde_json::Map<String, serde_json::Value> = actual
        .overrides
        .iter()
        .map(|(p, v)| (p.to_string(), json!(v)))
        .collect();
    if args.json {
        let mut fields = json!({
            "final_error_m": outcome.final_error_m,
            "diverged": diverged,
            "final_q": outcome.final_q(),
            "final_qd": outcome.final_qd(),
            "final_position": world(outcome.final_position),
            "desired_point": world(plan.desired_point),
            "start_q": plan.start_q,
            "destination_q": plan.destination_q,
            "design": design_object(&loaded.problem, &design),
            "actual": design_object(&loaded.problem, &actual.design),
            "actual_fixed": overrides,
            "steps": steps,
            "disturbance": noise_source,
        });
        super::cost::merge(&mut fields, measures.json(&loaded.problem));
        if diverged {
            super::cost::merge(&mut fields, json!({ "final_error_m": null, "error_m": null }));
        }
        return Ok(json_report(fields, &loaded, seed));
    }
    let list = |v: &[f64], digits: usize| v.iter().map(|x| format!("{x:.digits$}")).collect::<Vec<_>>().join(", ");
    let mut text = TextReport::new(&loaded);
    text.line("commanded", show_design(&loaded.problem, &design));
    let mut built = show_design(&loaded.problem, &actual.design);
    for (p, v) in &actual.overrides {
        let _ = write!(built, ", {p} = {v}");
    }
    text.line("as built", built);
    text.line("disturbance", &noise_source);
    text.line("from q", format_args!("({}) rad", list(&plan.start_q, 6)));
    text.line("final angles", format_args!("({}) rad", list(outcome.final_q(), 9)));
    text.line(
        "final rates",
        format_args!(
            "({}) rad/s",
            outcome
                .final_qd()
                .iter()
                .map(|x| format!("{x:.6e}"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    );
    text.line(
        "final point",
        format_args!("({}) m", list(&world(outcome.final_position), 9)),
    );
    text.line("desired", format_args!("({}) m", list(&world(plan.desired_point), 9)));
    if diverged {
        text.line(
            "final error",
            "the simulation diverged (explicit Euler unstable at this dt, or the arm spun away)",
        );
    } else {
        measures.lines(&loaded.problem, &mut text);
    }
    Ok(text.finish())
}
