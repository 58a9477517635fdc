//! `robopt simulate`: one experiment, the commanded design driving the arm
//! as built, optionally with its trajectory as CSV.

use std::fmt::Write as _;

use robopt_worker::planar::cost::{arm_of, nominal_build};
use robopt_worker::{disturbance, simulate_observed, CommandPlan};
use serde_json::json;

use robopt_protocol::{Design, PlanarProblem, Problem};

use super::common::{json_report, subject, Subject, TextReport};
use crate::cli::SimulateArgs;
use crate::input::{design_object, parse_design, read_torque_noise, write_atomically};
use crate::RunError;

/// `robopt simulate`: one experiment.
pub fn simulate(args: &SimulateArgs) -> Result<String, RunError> {
    simulate_subject(args, subject(&args.problem, &args.design, args.seed)?)
}

/// `robopt simulate` of a subject already read (the Python package's
/// `Problem.simulate`): `args`' problem, design and seed are not looked at.
pub fn simulate_subject(args: &SimulateArgs, subject: Subject) -> Result<String, RunError> {
    match &subject.loaded.problem {
        Problem::Planar(p) => {
            let p = p.clone();
            simulate_planar(args, &p, subject)
        }
        Problem::Dh(_) => super::simulate_chain::simulate(args, subject),
    }
}

fn planar(design: &[f64]) -> Design {
    Design::new(design[0], design[1], design[2], design[3])
}

fn simulate_planar(args: &SimulateArgs, problem: &PlanarProblem, subject: Subject) -> Result<String, RunError> {
    let Subject { loaded, design, seed } = subject;
    crate::prework::check_and_warn(&loaded.problem, Some(&design))?;
    let actual_vector = match &args.actual {
        Some(text) => parse_design(text, "--actual", &loaded.problem)?,
        None => design.clone(),
    };
    let (design_vector, design, actual) = (design.clone(), planar(&design), planar(&actual_vector));
    let build_of = |vector: &[f64], flag: &str| {
        nominal_build(problem, vector).ok_or_else(|| {
            RunError::bad_input(format!(
                "{flag}: {} values; the problem has {} variables",
                vector.len(),
                loaded.problem.variables().len()
            ))
        })
    };
    let (nominal_arm, actual_arm) = (
        arm_of(&build_of(&design_vector, "--design")?, problem),
        arm_of(&build_of(&actual_vector, "--actual")?, problem),
    );
    let steps = problem.total_steps();
    let (noise, noise_source) = match &args.torque_noise_file {
        Some(path) => (
            Some(
                read_torque_noise(path, steps, 2)?
                    .chunks_exact(2)
                    .map(|r| [r[0], r[1]])
                    .collect::<Vec<_>>(),
            ),
            format!("file {}", path.display()),
        ),
        None if problem.disturbance.is_off() => (None, "none".to_string()),
        None => {
            let d = &problem.disturbance;
            (
                Some(disturbance::realisation(seed, 0, 0, d.torque_sigma, d.phi, steps)),
                format!(
                    "AR(1), στ = {:?} N·m, φ = {}, stream (seed {}, corner 0, replicate 0)",
                    d.torque_sigma, d.phi, seed
                ),
            )
        }
    };
    let plan = CommandPlan::tracking(problem, design).map_err(|e| RunError::bad_input(format!("{e} (in --design)")))?;

    let mut trajectory_rows = args.trajectory_csv.as_ref().map(|_| String::with_capacity(steps * 160));
    if let Some(csv) = trajectory_rows.as_mut() {
        csv.push_str(
            "t_s,theta1_rad,theta2_rad,theta1_dot_rad_s,theta2_dot_rad_s,tau1_nm,tau2_nm,x_m,y_m,theta1_desired_rad,theta2_desired_rad\n",
        );
    }
    let dt = problem.simulation.dt;
    let outcome = simulate_observed(&plan, &actual_arm, noise.as_deref(), |record| {
        if let Some(csv) = trajectory_rows.as_mut() {
            let [x, y] = robopt_worker::planar::kinematics::forward_kinematics(actual.l1, actual.l2, record.q);
            let [d1, d2, ..] = plan.desired(record.step);
            let _ = writeln!(
                csv,
                "{},{},{},{},{},{},{},{},{},{},{}",
                record.step as f64 * dt,
                record.q[0],
                record.q[1],
                record.qd[0],
                record.qd[1],
                record.applied_torque[0],
                record.applied_torque[1],
                x,
                y,
                d1,
                d2
            );
        }
    });
    let nominal_end = robopt_worker::simulate(&plan, &nominal_arm, None).final_position;
    let spread_m = robopt_worker::planar::kinematics::distance(outcome.final_position, nominal_end);
    if let (Some(path), Some(mut csv)) = (&args.trajectory_csv, trajectory_rows) {
        // The final state has no torque: the motion is over.
        let [x, y] = outcome.final_position;
        let [d1, d2, ..] = plan.desired(steps);
        let _ = writeln!(
            csv,
            "{},{},{},{},{},,,{},{},{},{}",
            steps as f64 * dt,
            outcome.final_q[0],
            outcome.final_q[1],
            outcome.final_qd[0],
            outcome.final_qd[1],
            x,
            y,
            d1,
            d2
        );
        write_atomically(path, csv.as_bytes()).map_err(RunError::io(format!(
            "cannot write --trajectory-csv {}",
            path.display()
        )))?;
    }

    let measures = Measures {
        final_error_m: outcome.final_error_m,
        path_rms_m: outcome.path_rms_m.unwrap_or(f64::NAN),
        path_max_m: outcome.path_max_m.unwrap_or(f64::NAN),
        spread_m,
    };
    if args.json {
        let mut fields = json!({
            "final_error_m": outcome.final_error_m,
            "final_q": [outcome.final_q[0], outcome.final_q[1]],
            "final_qd": [outcome.final_qd[0], outcome.final_qd[1]],
            "final_position": outcome.final_position,
            "design": design_object(&loaded.problem, &design_vector),
            "actual": design_object(&loaded.problem, &actual_vector),
            "steps": steps,
            "disturbance": noise_source,
        });
        super::cost::merge(&mut fields, measures.json(&loaded.problem));
        return Ok(json_report(fields, &loaded, seed));
    }
    let mut text = TextReport::new(&loaded);
    text.line("commanded", super::common::show_design(&loaded.problem, &design_vector));
    text.line("as built", super::common::show_design(&loaded.problem, &actual_vector));
    text.line("disturbance", &noise_source);
    text.line(
        "final angles",
        format_args!("θ1 = {:.9} rad, θ2 = {:.9} rad", outcome.final_q[0], outcome.final_q[1]),
    );
    text.line(
        "final rates",
        format_args!(
            "θ̇1 = {:.6e} rad/s, θ̇2 = {:.6e} rad/s",
            outcome.final_qd[0], outcome.final_qd[1]
        ),
    );
    text.line(
        "final point",
        format_args!("({:.9}, {:.9}) m", outcome.final_position[0], outcome.final_position[1]),
    );
    measures.lines(&loaded.problem, &mut text);
    Ok(text.finish())
}

/// A run's error in every measure (docs/model.md §8), whatever the
/// problem's: to its end point, along its path, and from the nominal
/// design's own undisturbed end point.
pub(crate) struct Measures {
    pub final_error_m: f64,
    pub path_rms_m: f64,
    pub path_max_m: f64,
    pub spread_m: f64,
}

impl Measures {
    /// Each in m (null where not finite), and `error_m`, the one the
    /// problem's measure names.
    pub fn json(&self, problem: &Problem) -> serde_json::Value {
        let finite = |x: f64| x.is_finite().then_some(x);
        json!({
            "final_error_m": finite(self.final_error_m),
            "path_rms_m": finite(self.path_rms_m),
            "path_max_m": finite(self.path_max_m),
            "spread_m": finite(self.spread_m),
            "error_measure": problem.error_measure(),
            "error_m": finite(self.of(problem.error_measure())),
        })
    }

    pub fn of(&self, measure: robopt_protocol::ErrorMeasure) -> f64 {
        match measure {
            robopt_protocol::ErrorMeasure::Final => self.final_error_m,
            robopt_protocol::ErrorMeasure::PathRms => self.path_rms_m,
            robopt_protocol::ErrorMeasure::PathMax => self.path_max_m,
            robopt_protocol::ErrorMeasure::Spread => self.spread_m,
        }
    }

    pub fn lines(&self, problem: &Problem, text: &mut TextReport) {
        let measure = problem.error_measure();
        let mark = |m: robopt_protocol::ErrorMeasure| if m == measure { "  (the problem's measure)" } else { "" };
        text.line(
            "final error",
            format_args!(
                "{:.6e} m{}",
                self.final_error_m,
                mark(robopt_protocol::ErrorMeasure::Final)
            ),
        );
        text.line(
            "path error",
            format_args!(
                "RMS {:.6e} m{}, max {:.6e} m{}",
                self.path_rms_m,
                mark(robopt_protocol::ErrorMeasure::PathRms),
                self.path_max_m,
                mark(robopt_protocol::ErrorMeasure::PathMax)
            ),
        );
        text.line(
            "spread",
            format_args!(
                "{:.6e} m from the nominal design's own end point{}",
                self.spread_m,
                mark(robopt_protocol::ErrorMeasure::Spread)
            ),
        );
    }
}
