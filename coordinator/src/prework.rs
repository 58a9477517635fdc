//! docs/model.md §7 "Checks before any work" and §8 "Stability check",
//! along the nominal trajectory of one design: a mass matrix that is not
//! positive definite is refused (naming the link), a friction figure of the
//! integrator above 1 is warned of, and a PD loop that is unstable over one period (its
//! gains, the period, the integrator) is refused, naming the joint, the
//! figure and a stable period or gain.

use robopt_protocol::dh::DhProblem;
use robopt_protocol::{ControlKind, Problem};
use robopt_worker::chain::cost::{chain_task, nominal_chain};
use robopt_worker::chain::{
    euler_check, mass_matrix_check, stability_check, stable_gain_scale, stable_period, Chain, Plan,
};

use crate::RunError;

/// The §8 check of the loop of `chain` (gains in its links) along
/// `configurations`: the refusal where one period grows.
fn check_loop(problem: &Problem, chain: &Chain, configurations: &[Vec<f64>], what: &str) -> Result<(), String> {
    if problem.control().kind != ControlKind::Pd {
        return Ok(());
    }
    let scheme = robopt_worker::scheme::scheme_of(problem, false);
    let (integrator, substeps, dt) = (scheme.integrator, scheme.substeps, problem.dt());
    let Ok(Some(check)) = stability_check(chain, integrator, substeps, dt, configurations) else {
        return Ok(());
    };
    if check.is_stable() {
        return Ok(());
    }
    let joint = check.joint;
    let link = chain.links()[joint - 1];
    let q = &configurations[check.at];
    let period = stable_period(chain, integrator, substeps, dt, q)
        .map(|p| format!("[simulation] dt = {p:e} s"))
        .unwrap_or_else(|| "no smaller dt alone".to_string());
    let list = |c: f64, gain: fn(&robopt_worker::chain::Link) -> f64| {
        // Four significant digits, without trailing zeros.
        let shown = |x: f64| format!("{}", format!("{x:.3e}").parse::<f64>().unwrap_or(x));
        let values: Vec<String> = chain.links().iter().map(|l| shown(c * gain(l))).collect();
        format!("[{}]", values.join(", "))
    };
    let gain = match stable_gain_scale(chain, joint, integrator, substeps, dt, q) {
        Some(c) => format!(
            "kp{joint} = {:.4e} N·m/rad with kd{joint} = {:.4e} N·m·s/rad (×{c})",
            c * link.kp,
            c * link.kd
        ),
        None => match stable_gain_scale(chain, 0, integrator, substeps, dt, q) {
            Some(c) => format!(
                "every gain ×{c}: kp = {}, kd = {} (joint {joint}'s alone is not enough)",
                list(c, |l| l.kp),
                list(c, |l| l.kd)
            ),
            None => "no smaller gains".to_string(),
        },
    };
    let rk4 = if scheme.integrator == robopt_worker::kernel::Integrator::Rk4 {
        String::new()
    } else {
        ", or [simulation] integrator = \"rk4\" or more substeps".to_string()
    };
    Err(format!(
        "the PD loop is unstable{what}: one period of dt = {dt} s ({}, {substeps} substep{}) grows by a factor \
         {:.6} (the spectral radius of the loop linearised about the desired state, above 1) at t = {:.4} s, joint \
         {joint} (kp{joint} = {}, kd{joint} = {}, friction {}). Stable would be {period}, or {gain}{rk4}",
        problem.integrator(),
        if substeps == 1 { "" } else { "s" },
        check.radius,
        check.at as f64 * dt,
        link.kp,
        link.kd,
        link.friction
    ))
}

/// Checks `design` of `problem`; the warnings to show, or the refusal. A
/// design whose task is out of reach has no trajectory to check (its
/// feasibility says why).
pub fn check(problem: &DhProblem, design: &[f64]) -> Result<Vec<String>, RunError> {
    if design.len() != problem.variables().len() {
        return Ok(Vec::new());
    }
    let nominal = nominal_chain(problem, design);
    let Ok(plan) = Plan::new(&nominal, &chain_task(problem), problem.dt) else {
        return Ok(Vec::new());
    };
    let dt = problem.dt;
    let configurations: Vec<Vec<f64>> = plan.configurations().collect();
    check_loop(&Problem::Dh(problem.clone()), &nominal, &configurations, "").map_err(RunError::bad_input)?;
    let mass = mass_matrix_check(&nominal, &configurations).map_err(|e| RunError::bad_input(e.to_string()))?;
    if let Some(m) = mass.filter(|m| !m.is_positive_definite()) {
        let link = m.weakest_link;
        return Err(RunError::bad_input(format!(
            "the mass matrix is not positive definite along the nominal trajectory (smallest eigenvalue {:.3e} kg·m² \
             at t = {:.4} s, condition {:.3e}): link {link} has almost no inertia about its joint axis (a thin rod on \
             its own axis, with nothing beyond it). Give [[arm.link]] {link} a radius (e.g. radius = 0.02) or an \
             explicit com and inertia",
            m.min_eigenvalue,
            m.min_eigenvalue_at as f64 * dt,
            m.max_condition
        )));
    }
    let mut warnings = Vec::new();
    if let Some(friction) = friction_check(problem, &nominal, &configurations)? {
        if friction.figure > 1.0 {
            let joint = friction.joint;
            let b = problem.arm.links[joint - 1].friction;
            warnings.push(format!(
                "the friction is near the integrator's limit: h·λmax(M⁻¹B) reaches {:.3} at t = {:.4} s (joint \
                 {joint}, friction {b} N·m·s/rad, substep h = {:.2e} s); above {} ({}) the simulation diverges. \
                 [simulation] substeps = {} (or about {:.3} N·m·s/rad of friction on joint {joint}) would bring it to \
                 1",
                friction.figure,
                friction.at as f64 * dt,
                dt / f64::from(problem.substeps),
                friction.limit,
                problem.integrator,
                friction.substeps_for_one,
                b / friction.figure
            ));
        }
    }
    Ok(warnings)
}

/// How close the joints' viscous friction brings the integrator to its
/// limit along the nominal trajectory (docs/model.md §7): the friction mode
/// `q̈ = −M⁻¹B q̇` decays under a substep h only while `h·λmax(M⁻¹B)` is
/// below 2 (Euler and semi-implicit Euler) or 2.785 (RK4).
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionCheck {
    /// `h·λmax(M⁻¹B)` at its largest, with `h = dt / substeps`.
    pub figure: f64,
    /// The configuration where it is largest (a step of the trajectory).
    pub at: usize,
    /// The joint that drives that mode (1-based).
    pub joint: usize,
    /// Where the integrator diverges.
    pub limit: f64,
    /// The substeps at which the figure would be at most 1.
    pub substeps_for_one: u32,
}

/// [`FrictionCheck`] of `chain` (the problem's nominal arm) along
/// `configurations`; `None` without friction or configurations.
pub fn friction_check(
    problem: &DhProblem,
    chain: &Chain,
    configurations: &[Vec<f64>],
) -> Result<Option<FrictionCheck>, RunError> {
    let substeps = problem.substeps.max(1);
    let h = problem.dt / f64::from(substeps);
    let Some(e) = euler_check(chain, h, configurations).map_err(|e| RunError::bad_input(e.to_string()))? else {
        return Ok(None);
    };
    if e.figure.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Ok(None);
    }
    let limit = match problem.integrator {
        robopt_protocol::Integrator::Rk4 => 2.785,
        _ => 2.0,
    };
    let total = (e.figure * f64::from(substeps)).ceil();
    Ok(Some(FrictionCheck {
        figure: e.figure,
        at: e.at,
        joint: e.joint,
        limit,
        substeps_for_one: if total.is_finite() && total < f64::from(u32::MAX) {
            total.max(1.0) as u32
        } else {
            u32::MAX
        },
    }))
}

/// [`friction_check`] of `design` of `problem` along its nominal
/// trajectory; `None` where the task is out of reach or there is no friction.
pub fn friction_of(problem: &DhProblem, design: &[f64]) -> Result<Option<FrictionCheck>, RunError> {
    if design.len() != problem.variables().len() {
        return Ok(None);
    }
    let nominal = nominal_chain(problem, design);
    let Ok(plan) = Plan::new(&nominal, &chain_task(problem), problem.dt) else {
        return Ok(None);
    };
    let configurations: Vec<Vec<f64>> = plan.configurations().collect();
    friction_check(problem, &nominal, &configurations)
}

/// The planar arm's checks: its mass matrix is positive definite for
/// positive lengths and masses; a PD loop is checked as the chain's is.
fn check_planar(problem: &Problem, design: &[f64], what: &str) -> Result<(), String> {
    let Problem::Planar(planar) = problem else {
        return Ok(());
    };
    let Some(build) = robopt_worker::planar::cost::nominal_build(planar, design) else {
        return Ok(());
    };
    let arm = robopt_worker::planar::cost::arm_of(&build, planar);
    let (Ok(chain), Ok(plan)) = (
        arm.chain(),
        robopt_worker::CommandPlan::new(
            planar,
            robopt_protocol::Design::new(build[0], build[1], build[2], build[3]),
        ),
    ) else {
        return Ok(());
    };
    let configurations: Vec<Vec<f64>> = (0..=plan.motion_steps)
        .map(|k| {
            let [q1, q2, ..] = plan.desired(k);
            vec![q1, q2]
        })
        .collect();
    check_loop(problem, &chain, &configurations, what)
}

/// The checks of `design` for either kind of arm, and where a PD loop's
/// gains are design variables, a warning if the loop is unstable with the
/// gains at their upper bounds (such designs diverge: infeasible).
fn check_any(problem: &Problem, design: &[f64]) -> Result<Vec<String>, RunError> {
    let mut warnings = match problem {
        Problem::Planar(_) => {
            check_planar(problem, design, "").map_err(RunError::bad_input)?;
            Vec::new()
        }
        Problem::Dh(dh) => check(dh, design)?,
    };
    let variables = problem.variables();
    let gains: Vec<usize> = (0..variables.len())
        .filter(|&i| variables[i].0.starts_with("kp") || variables[i].0.starts_with("kd"))
        .collect();
    if !gains.is_empty() && design.len() == variables.len() {
        let mut stiff = design.to_vec();
        for &i in &gains {
            stiff[i] = variables[i].2[1];
        }
        let what = " with the gains at their upper bounds";
        let refused = match problem {
            Problem::Planar(_) => check_planar(problem, &stiff, what).err(),
            Problem::Dh(dh) => {
                let nominal = nominal_chain(dh, &stiff);
                Plan::new(&nominal, &chain_task(dh), dh.dt).ok().and_then(|plan| {
                    let configurations: Vec<Vec<f64>> = plan.configurations().collect();
                    check_loop(problem, &nominal, &configurations, what).err()
                })
            }
        };
        if let Some(why) = refused {
            warnings.push(format!(
                "{why}; designs near those bounds diverge and count as infeasible"
            ));
        }
    }
    Ok(warnings)
}

/// [`check`] for any problem, its warnings on standard error. `design`
/// None: the centre of the variables' bounds, the design a run's checks
/// stand for.
pub fn check_and_warn(problem: &Problem, design: Option<&[f64]>) -> Result<(), RunError> {
    let centre: Vec<f64> = problem
        .variables()
        .iter()
        .map(|(_, _, bounds)| 0.5 * (bounds[0] + bounds[1]))
        .collect();
    for warning in check_any(problem, design.unwrap_or(&centre))? {
        eprintln!("warning: {warning}");
    }
    Ok(())
}
