//! Whether a design may be simulated at all (docs/model.md §2 "Constraints"): inside
//! its bounds, both task points reachable, and the end-point joint angles
//! within the joint limits. The total violation orders infeasible designs
//! (Deb's rules); it is never turned into a made-up cost.

use robopt_protocol::{Design, PlanarProblem};

use crate::feasibility::{Feasibility, Shown};
use crate::planar::kinematics::{inverse_kinematics, reach_violation};

/// The checks of `design`, the problem's variables in order: l1, l2, m1,
/// m2, then the gains that are design variables (their bounds only).
pub fn check(problem: &PlanarProblem, design: &[f64]) -> Feasibility {
    let gains = problem.control.variables();
    if design.len() != 4 + gains.len() {
        let why = format!(
            "the design has {} values; the problem has {} variables",
            design.len(),
            4 + gains.len()
        );
        return Feasibility {
            violation: f64::MAX,
            reasons: vec![why.clone()],
            unreachable: Some(why),
        };
    }
    let mut violation = 0.0;
    let mut reasons = Vec::new();
    let mut unreachable = None;
    let (lower, upper) = problem.bounds.as_box();
    let arm = robopt_protocol::design::PARAMETERS
        .iter()
        .enumerate()
        .map(|(i, (name, unit))| (name.to_string(), *unit, [lower[i], upper[i]]));
    let gain_bounds = gains.iter().map(|v| (v.name.clone(), v.key.unit(), v.bounds));
    for ((name, unit, [low, high]), &value) in arm.chain(gain_bounds).zip(design) {
        let excess = (low - value).max(0.0) + (value - high).max(0.0);
        if excess > 0.0 || !value.is_finite() {
            let width = (high - low).max(f64::EPSILON);
            violation += if value.is_finite() { excess / width } else { f64::MAX };
            reasons.push(format!(
                "{name} = {} {unit} is outside its bounds [{low}, {high}]",
                Shown(value)
            ));
        }
    }
    let design = Design::new(design[0], design[1], design[2], design[3]);
    let task = &problem.task;
    for (label, point) in [("start", task.start), ("destination", task.destination)] {
        let reach = reach_violation(design.l1, design.l2, point);
        if reach > 0.0 {
            violation += reach;
            let why = format!(
                "the {label} ({}, {}) is {} m outside the reach of l1 = {}, l2 = {}",
                point[0],
                point[1],
                if reach < 1e7 {
                    format!("{reach:.6}")
                } else {
                    format!("{reach:.6e}")
                },
                Shown(design.l1),
                Shown(design.l2)
            );
            unreachable.get_or_insert_with(|| why.clone());
            reasons.push(why);
            continue;
        }
        let Some(q) = inverse_kinematics(design.l1, design.l2, point, task.elbow_sign) else {
            continue;
        };
        for (j, limits) in problem.bounds.joint_limits.iter().enumerate() {
            let excess = (limits[0] - q[j]).max(0.0) + (q[j] - limits[1]).max(0.0);
            if excess > 0.0 {
                violation += excess;
                reasons.push(format!(
                    "at the {label}, θ{} = {:.6} rad is outside its joint limits [{}, {}]",
                    j + 1,
                    q[j],
                    limits[0],
                    limits[1]
                ));
            }
        }
    }
    Feasibility {
        violation,
        reasons,
        unreachable,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_design_inside_the_box_that_reaches_both_points_is_feasible() {
        let f = check(&PlanarProblem::default(), &[0.4, 0.4, 2.0, 2.0]);
        assert!(f.is_feasible(), "{:?}", f.reasons);
    }

    #[test]
    fn violations_add_up_and_grow_with_distance() {
        let p = PlanarProblem::default();
        let near = check(&p, &[0.61, 0.4, 2.0, 2.0]);
        let far = check(&p, &[0.65, 0.4, 2.0, 5.5]);
        assert!(!near.is_feasible() && !far.is_feasible());
        assert!(far.violation > near.violation);
        assert_eq!(far.reasons.len(), 2);
        // Too short to reach (0.45, 0.15): |p| = 0.474 > 0.2 + 0.2.
        let short = check(&p, &[0.2, 0.2, 2.0, 2.0]);
        assert!(
            short.violation > 0.07 && short.reasons[0].contains("start"),
            "{:?}",
            short
        );
    }

    #[test]
    fn joint_limits_at_the_end_points_are_enforced() {
        let mut p = PlanarProblem::default();
        p.bounds.joint_limits[1] = [-0.5, 0.5];
        let f = check(&p, &[0.4, 0.4, 2.0, 2.0]);
        assert!(!f.is_feasible());
        assert!(f.reasons.iter().all(|r| r.contains("θ2")), "{:?}", f.reasons);
    }
}
