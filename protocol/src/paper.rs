//! The built-in cases of the study (docs/model.md §3): `paper:det-cubic`,
//! `paper:det-quintic`, `paper:cubic-i` … `paper:cubic-v` and
//! `paper:quintic-i` … `paper:quintic-vi`. Their bounds, tolerances and
//! disturbance are reconstructions (the study's tables are lost).

use crate::planar::{Disturbance, PlanarProblem, Task, Tolerance, Trajectory};
use crate::Problem;
use crate::ProblemError;

/// Stated by every output that rests on the §3 defaults.
pub const RECONSTRUCTED_NOTE: &str = "bounds, tolerances and torque disturbance are reconstructed defaults \
(docs/model.md §3: the study's tables are lost), chosen to match its reported magnitudes (about 1e-3 m)";

/// The robust tasks i–vi: (numeral, start, destination, Tg).
pub const ROBUST_TASKS: [(&str, [f64; 2], [f64; 2], f64); 6] = [
    ("i", [0.45, 0.15], [0.15, 0.45], 1.0),
    ("ii", [0.50, 0.00], [0.00, 0.50], 1.5),
    ("iii", [0.35, -0.20], [0.35, 0.30], 1.0),
    ("iv", [0.30, 0.30], [0.55, -0.10], 1.2),
    ("v", [0.20, 0.40], [0.40, 0.40], 0.8),
    ("vi", [0.60, 0.20], [-0.20, 0.50], 2.0),
];

/// Every built-in case name, in the study's order.
pub fn case_names() -> Vec<String> {
    let mut names = vec!["det-cubic".to_string(), "det-quintic".to_string()];
    // The study ran cubic trajectories for tasks i–v and quintic for i–vi.
    names.extend(ROBUST_TASKS[..5].iter().map(|t| format!("cubic-{}", t.0)));
    names.extend(ROBUST_TASKS.iter().map(|t| format!("quintic-{}", t.0)));
    names
}

/// The problem of a built-in case, by its name with or without `paper:`.
pub fn case(name: &str) -> Result<Problem, ProblemError> {
    planar_case(name).map(Problem::Planar)
}

/// [`case`], as the planar problem it is.
pub fn planar_case(name: &str) -> Result<PlanarProblem, ProblemError> {
    let short = name.strip_prefix("paper:").unwrap_or(name);
    let unknown = || ProblemError::UnknownTask {
        name: name.to_string(),
        known: case_names()
            .iter()
            .map(|n| format!("paper:{n}"))
            .collect::<Vec<_>>()
            .join(", "),
    };
    let (kind, numeral) = short.split_once('-').ok_or_else(unknown)?;
    let mut problem = PlanarProblem::default();
    match (kind, numeral) {
        ("det", law) => {
            problem.task = Task {
                trajectory: parse_law(law).ok_or_else(unknown)?,
                ..Task::default()
            };
            problem.tolerance = Tolerance {
                l1: 0.0,
                l2: 0.0,
                m1: 0.0,
                m2: 0.0,
            };
            problem.disturbance = Disturbance {
                torque_sigma: [0.0, 0.0],
                ..Disturbance::default()
            };
        }
        (law, numeral) => {
            let trajectory = parse_law(law).ok_or_else(unknown)?;
            let &(_, start, destination, duration) = ROBUST_TASKS
                .iter()
                .find(|t| t.0 == numeral && (trajectory == Trajectory::Quintic || t.0 != "vi"))
                .ok_or_else(unknown)?;
            problem.task = Task {
                trajectory,
                start,
                destination,
                duration,
                elbow_sign: 1,
                ..Task::default()
            };
        }
    }
    Ok(problem)
}

fn parse_law(text: &str) -> Option<Trajectory> {
    match text {
        "cubic" => Some(Trajectory::Cubic),
        "quintic" => Some(Trajectory::Quintic),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_named_case_loads_and_validates() {
        let names = case_names();
        assert_eq!(names.len(), 13);
        for name in names {
            let p = planar_case(&format!("paper:{name}")).unwrap();
            p.validate().unwrap();
            assert_eq!(p.is_deterministic(), name.starts_with("det-"), "{name}");
        }
    }

    #[test]
    fn cases_carry_the_study_tasks() {
        let p = planar_case("paper:quintic-vi").unwrap();
        assert_eq!(p.task.trajectory, Trajectory::Quintic);
        assert_eq!(p.task.destination, [-0.20, 0.50]);
        assert_eq!(p.task.duration, 2.0);
        assert_eq!(planar_case("det-quintic").unwrap().task.start, [0.45, 0.15]);
    }

    #[test]
    fn unknown_cases_are_refused_with_the_list() {
        for bad in ["paper:cubic-vi", "paper:cubic-vii", "paper:foo", "paper:det-septic"] {
            let e = case(bad).unwrap_err().to_string();
            assert!(e.contains(bad) && e.contains("paper:quintic-vi"), "{e}");
        }
    }
}
