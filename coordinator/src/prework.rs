//! docs/model.md §7 "Checks before any work" for a DH arm, along the nominal
//! trajectory of one design: a mass matrix that is not positive definite is
//! refused (naming the link), an explicit-Euler figure above 1 is warned of.

use robopt_protocol::dh::DhProblem;
use robopt_worker::chain::cost::{chain_task, nominal_chain};
use robopt_worker::chain::{euler_check, mass_matrix_check, Plan};

use crate::RunError;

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
    if let Some(e) = euler_check(&nominal, dt, &configurations).map_err(|e| RunError::bad_input(e.to_string()))? {
        if e.figure > 1.0 {
            let joint = e.joint;
            let friction = problem.arm.links[joint - 1].friction;
            warnings.push(format!(
                "explicit Euler is near its limit: dt·λmax(M⁻¹B) reaches {:.3} at t = {:.4} s (joint {joint}, friction \
                 {friction} N·m·s/rad); above 2 the simulation diverges. [simulation] dt = {:.2e} s (or about {:.3} \
                 N·m·s/rad of friction on joint {joint}) would bring it to 1",
                e.figure,
                e.at as f64 * dt,
                e.dt_for_figure_one,
                friction / e.figure
            ));
        }
    }
    Ok(warnings)
}

/// [`check`] for any problem (the planar arm has none), its warnings on
/// standard error. `design` None: the centre of the variables' bounds, the
/// design a run's checks stand for.
pub fn check_and_warn(problem: &robopt_protocol::Problem, design: Option<&[f64]>) -> Result<(), RunError> {
    let robopt_protocol::Problem::Dh(dh) = problem else {
        return Ok(());
    };
    let centre: Vec<f64> = dh
        .variables()
        .iter()
        .map(|v| 0.5 * (v.bounds[0] + v.bounds[1]))
        .collect();
    for warning in check(dh, design.unwrap_or(&centre))? {
        eprintln!("warning: {warning}");
    }
    Ok(())
}
