//! The problem of the study's arm, `[arm] kind = "planar-2r"` (the
//! default, docs/model.md §2–§5): the task, the design box, the tolerances, the
//! torque disturbance and the simulation settings. Every
//! section of a problem file is optional and falls back to the defaults of
//! docs/model.md §3; an unknown key is an error, so a typo never silently becomes a
//! default.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::control::{self, Control, ErrorMeasure, Integrator};
use crate::robust::{Redraw, Robust};
use crate::ProblemError;

/// The joint-space time law `r(s)` of the trajectory.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Trajectory {
    /// `r(s) = 3s² − 2s³`: zero end velocities.
    Cubic,
    /// `r(s) = 10s³ − 15s⁴ + 6s⁵`: zero end velocities and accelerations.
    Quintic,
}

impl std::fmt::Display for Trajectory {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Trajectory::Cubic => "cubic",
            Trajectory::Quintic => "quintic",
        })
    }
}

/// A point-to-point task of the end effector.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Task {
    /// Time law; default cubic.
    pub trajectory: Trajectory,
    /// Start point [x, y], m; default (0.45, 0.15).
    pub start: [f64; 2],
    /// Destination [x, y], m; default (0.15, 0.45).
    pub destination: [f64; 2],
    /// Motion time Tg, s; default 1.0.
    pub duration: f64,
    /// Sign of θ2 in the inverse kinematics, +1 or −1; default +1.
    pub elbow_sign: i32,
    /// Hold time at the destination after the motion, s; default 0
    /// (docs/model.md §8).
    pub settle: f64,
    /// What a simulation's error measures; default the final error.
    pub error: ErrorMeasure,
}

impl Default for Task {
    fn default() -> Self {
        Task {
            trajectory: Trajectory::Cubic,
            start: [0.45, 0.15],
            destination: [0.15, 0.45],
            duration: 1.0,
            elbow_sign: 1,
            settle: 0.0,
            error: ErrorMeasure::Final,
        }
    }
}

/// The design box and the joint limits; each pair is [min, max].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Bounds {
    /// m; default [0.2, 0.6].
    pub l1: [f64; 2],
    /// m; default [0.2, 0.6].
    pub l2: [f64; 2],
    /// kg; default [1, 5].
    pub m1: [f64; 2],
    /// kg; default [1, 5].
    pub m2: [f64; 2],
    /// [θ1, θ2] limits at the task's end points, rad; default ±π.
    pub joint_limits: [[f64; 2]; 2],
}

impl Default for Bounds {
    fn default() -> Self {
        use std::f64::consts::PI;
        Bounds {
            l1: [0.2, 0.6],
            l2: [0.2, 0.6],
            m1: [1.0, 5.0],
            m2: [1.0, 5.0],
            joint_limits: [[-PI, PI], [-PI, PI]],
        }
    }
}

impl Bounds {
    /// The box as (lower, upper) in design-vector order l1, l2, m1, m2.
    pub fn as_box(&self) -> ([f64; 4], [f64; 4]) {
        (
            [self.l1[0], self.l2[0], self.m1[0], self.m2[0]],
            [self.l1[1], self.l2[1], self.m1[1], self.m2[1]],
        )
    }

    /// The centre of the box, in design-vector order.
    pub fn centre(&self) -> [f64; 4] {
        let (lo, hi) = self.as_box();
        std::array::from_fn(|i| 0.5 * (lo[i] + hi[i]))
    }
}

/// Manufacturing tolerances: ±3σ half-widths around the nominal design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Tolerance {
    /// m; default 1e-4 (±0.1 mm).
    pub l1: f64,
    /// m; default 1e-4.
    pub l2: f64,
    /// kg; default 1e-3 (±1 g).
    pub m1: f64,
    /// kg; default 1e-3.
    pub m2: f64,
}

impl Default for Tolerance {
    fn default() -> Self {
        Tolerance {
            l1: 1e-4,
            l2: 1e-4,
            m1: 1e-3,
            m2: 1e-3,
        }
    }
}

impl Tolerance {
    pub fn as_array(&self) -> [f64; 4] {
        [self.l1, self.l2, self.m1, self.m2]
    }

    pub fn is_zero(&self) -> bool {
        self.as_array().iter().all(|&t| t == 0.0)
    }
}

/// The AR(1) torque disturbance added to the commanded torque.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Disturbance {
    /// Process standard deviation στ per joint, N·m; default [0.01, 0.01].
    pub torque_sigma: [f64; 2],
    /// AR(1) weight φ, |φ| < 1; default 0.8.
    pub phi: f64,
    /// true (default): every candidate of a run sees the same realisations
    /// (common random numbers), so the cost is a function of design and
    /// seed; false: each evaluation draws its own; "per-generation": every
    /// generation draws anew.
    pub common_random_numbers: Redraw,
}

impl Default for Disturbance {
    fn default() -> Self {
        Disturbance {
            torque_sigma: [0.01, 0.01],
            phi: 0.8,
            common_random_numbers: Redraw::Never,
        }
    }
}

impl Disturbance {
    pub fn is_off(&self) -> bool {
        self.torque_sigma == [0.0, 0.0]
    }
}

/// Integration and plant constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationSettings {
    /// The controller's period, s; default 0.001.
    pub dt: f64,
    /// Viscous friction B per joint, N·m·s/rad; default [2.0, 3.5].
    pub friction: [f64; 2],
    /// Gravity along −y, m/s²; default 9.81.
    pub gravity: f64,
    /// How the arm is integrated over a period; default explicit Euler.
    pub integrator: Integrator,
    /// Integration steps per period (each dt/substeps), 1 to
    /// [`control::MAX_SUBSTEPS`]; default 1.
    #[serde(deserialize_with = "control::deserialize_substeps")]
    pub substeps: u32,
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings {
            dt: 0.001,
            friction: [2.0, 3.5],
            gravity: 9.81,
            integrator: Integrator::Euler,
            substeps: 1,
        }
    }
}

/// A whole problem: what to simulate and where to search.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanarProblem {
    pub task: Task,
    pub bounds: Bounds,
    pub tolerance: Tolerance,
    pub disturbance: Disturbance,
    pub simulation: SimulationSettings,
    /// The controller; default open loop. Written by serde but read by hand
    /// ([`crate::Problem::from_table`] takes `[control]` out of the document
    /// before serde reads the rest), so that a refusal names its key path.
    #[serde(skip_deserializing)]
    pub control: Control,
    /// How the robust cost is estimated and scored; default the study's L8
    /// mean. Read, like `[control]`, after the rest (its checks need the
    /// noise-factor count, which the gains change).
    pub robust: Robust,
}

/// Fewest steps one simulation may take: `dt = 1.0` on a 1 s task is no
/// simulation of anything.
pub const MIN_STEPS: usize = 50;

/// Most steps one simulation may take (1000 s of motion at 1 ms; the common random numbers take 128 MB then), so that a
/// typo in `dt` cannot ask for gigabytes of commanded torque.
pub const MAX_STEPS: usize = 1_000_000;

impl PlanarProblem {
    /// Reads and validates a TOML problem file.
    pub fn from_file(path: &Path) -> Result<PlanarProblem, ProblemError> {
        let text = std::fs::read_to_string(path).map_err(|source| ProblemError::Unreadable {
            path: path.to_path_buf(),
            source,
        })?;
        let problem = PlanarProblem::from_toml(&text).map_err(|e| match e {
            ProblemError::Syntax { message, .. } => ProblemError::Syntax {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        })?;
        Ok(problem)
    }

    /// Parses and validates a problem from TOML text (without `[arm]`:
    /// [`crate::Problem::from_toml`] reads either kind).
    pub fn from_toml(text: &str) -> Result<PlanarProblem, ProblemError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ProblemError::Syntax {
            path: "<text>".into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        crate::problem::planar_from_table(table)
    }

    /// No tolerance (the gains' included) and no disturbance: one
    /// simulation of the nominal arm is the whole cost (the study's
    /// "computational error").
    pub fn is_deterministic(&self) -> bool {
        self.tolerance.is_zero() && self.control.noise_factors().is_empty() && self.disturbance.is_off()
    }

    /// `N = round(Tg/dt)`: the motion's periods.
    pub fn steps(&self) -> usize {
        (self.task.duration / self.simulation.dt).round() as usize
    }

    /// `M = round(settle/dt)`: the hold's periods after the motion.
    pub fn hold_steps(&self) -> usize {
        (self.task.settle / self.simulation.dt).round() as usize
    }

    /// `N + M`: the periods one simulation takes.
    pub fn total_steps(&self) -> usize {
        self.steps() + self.hold_steps()
    }

    /// The noise factors' names: l1, l2, m1, m2 (always, as in the study),
    /// then the gains built within a tolerance (kp, then kd).
    pub fn noise_factor_names(&self) -> Vec<String> {
        crate::design::PARAMETERS
            .iter()
            .map(|(name, _)| name.to_string())
            .chain(self.control.noise_factors().into_iter().map(|f| f.name))
            .collect()
    }

    /// `4 +` the toleranced gains.
    pub fn noise_factor_count(&self) -> usize {
        4 + self.control.noise_factors().len()
    }

    /// Checks every field, so that no work starts on a problem that cannot
    /// mean anything. The error names the field and the value.
    pub fn validate(&self) -> Result<(), ProblemError> {
        let task = &self.task;
        control::check_settle(task.settle)?;
        for (name, point) in [("task.start", task.start), ("task.destination", task.destination)] {
            if !point.iter().all(|v| v.is_finite()) {
                return Err(ProblemError::invalid(
                    name,
                    fmt_pair(point),
                    "a task point must be finite (m)",
                ));
            }
        }
        positive_finite("task.duration", task.duration, "s")?;
        if task.elbow_sign != 1 && task.elbow_sign != -1 {
            return Err(ProblemError::invalid(
                "task.elbow_sign",
                task.elbow_sign,
                "must be 1 or -1",
            ));
        }

        let bounds = &self.bounds;
        for (name, pair, unit) in [
            ("bounds.l1", bounds.l1, "m"),
            ("bounds.l2", bounds.l2, "m"),
            ("bounds.m1", bounds.m1, "kg"),
            ("bounds.m2", bounds.m2, "kg"),
        ] {
            if !(pair[0].is_finite() && pair[1].is_finite()) {
                return Err(ProblemError::invalid(
                    name,
                    fmt_pair(pair),
                    format!("bounds must be finite ({unit})"),
                ));
            }
            if pair[0] > pair[1] {
                return Err(ProblemError::invalid(name, fmt_pair(pair), "min must not exceed max"));
            }
            if pair[0] <= 0.0 {
                return Err(ProblemError::invalid(
                    name,
                    fmt_pair(pair),
                    format!("a link length or mass must be positive, so the lower bound must be > 0 {unit}"),
                ));
            }
        }
        for (j, pair) in bounds.joint_limits.iter().enumerate() {
            let name = format!("bounds.joint_limits[{j}]");
            if !(pair[0].is_finite() && pair[1].is_finite()) {
                return Err(ProblemError::invalid(
                    name,
                    fmt_pair(*pair),
                    "joint limits must be finite (rad)",
                ));
            }
            if pair[0] > pair[1] {
                return Err(ProblemError::invalid(name, fmt_pair(*pair), "min must not exceed max"));
            }
        }

        let (lower, _) = bounds.as_box();
        for (i, (name, tol)) in ["tolerance.l1", "tolerance.l2", "tolerance.m1", "tolerance.m2"]
            .iter()
            .zip(self.tolerance.as_array())
            .enumerate()
        {
            if !(tol.is_finite() && tol >= 0.0) {
                return Err(ProblemError::invalid(
                    *name,
                    tol,
                    "a tolerance must be a finite number >= 0",
                ));
            }
            if tol >= lower[i] {
                return Err(ProblemError::invalid(
                    *name,
                    tol,
                    format!(
                        "the tolerance must be smaller than the lower bound {} so every corner stays physical",
                        lower[i]
                    ),
                ));
            }
        }

        let disturbance = &self.disturbance;
        for (j, sigma) in disturbance.torque_sigma.iter().enumerate() {
            if !(sigma.is_finite() && *sigma >= 0.0) {
                return Err(ProblemError::invalid(
                    format!("disturbance.torque_sigma[{j}]"),
                    sigma,
                    "a standard deviation must be a finite number >= 0 (N·m)",
                ));
            }
        }
        if !(disturbance.phi.is_finite() && disturbance.phi.abs() < 1.0) {
            return Err(ProblemError::invalid(
                "disturbance.phi",
                disturbance.phi,
                "an AR(1) weight must satisfy |phi| < 1",
            ));
        }

        let sim = &self.simulation;
        positive_finite("simulation.dt", sim.dt, "s")?;
        for (j, b) in sim.friction.iter().enumerate() {
            if !(b.is_finite() && *b >= 0.0) {
                return Err(ProblemError::invalid(
                    format!("simulation.friction[{j}]"),
                    b,
                    "viscous friction must be a finite number >= 0 (N·m·s/rad)",
                ));
            }
        }
        if !sim.gravity.is_finite() {
            return Err(ProblemError::invalid(
                "simulation.gravity",
                sim.gravity,
                "must be finite (m/s²)",
            ));
        }
        check_steps(task.duration, sim.dt)?;
        control::check_substeps(sim.substeps)?;
        control::check_work(task.duration, task.settle, sim.dt, sim.substeps)?;
        self.control.validate(2)?;

        if !self.reachable_by_some_design() {
            return Err(ProblemError::invalid(
                "task",
                format!("{} -> {}", fmt_pair(task.start), fmt_pair(task.destination)),
                format!(
                    "no design within the bounds can reach the task: both points need (l1-l2)² <= x²+y² <= (l1+l2)² with l1 in {} and l2 in {}",
                    fmt_pair(bounds.l1),
                    fmt_pair(bounds.l2)
                ),
            ));
        }
        Ok(())
    }

    /// Whether some (l1, l2) in the box reaches both task points:
    /// `|l1 − l2| ≤ r_min` and `l1 + l2 ≥ r_max`. For fixed l1 the admissible
    /// l2 form the interval [max(lo2, l1 − r_min, r_max − l1), min(hi2, l1 + r_min)];
    /// its width is concave and piecewise linear in l1, so its maximum lies
    /// at an end of [lo1, hi1] or where two of the five lines cross.
    pub fn reachable_by_some_design(&self) -> bool {
        let radius = |p: [f64; 2]| p[0].hypot(p[1]);
        let (r_a, r_b) = (radius(self.task.start), radius(self.task.destination));
        let (r_min, r_max) = (r_a.min(r_b), r_a.max(r_b));
        let [lo1, hi1] = self.bounds.l1;
        let [lo2, hi2] = self.bounds.l2;
        // Lines l2 = a·l1 + b.
        let lines = [(0.0, lo2), (1.0, -r_min), (-1.0, r_max), (0.0, hi2), (1.0, r_min)];
        let width = |l1: f64| {
            let lower = lo2.max(l1 - r_min).max(r_max - l1);
            let upper = hi2.min(l1 + r_min);
            upper - lower
        };
        let mut candidates = vec![lo1, hi1];
        for (i, &(a1, b1)) in lines.iter().enumerate() {
            for &(a2, b2) in &lines[i + 1..] {
                let slope: f64 = a1 - a2;
                if slope != 0.0 {
                    let l1: f64 = (b2 - b1) / slope;
                    if (lo1..=hi1).contains(&l1) {
                        candidates.push(l1);
                    }
                }
            }
        }
        // A sliver of width 1e-12 m is no design anybody can build.
        candidates.into_iter().any(|l1| width(l1) >= -1e-12)
    }
}

fn positive_finite(field: &str, value: f64, unit: &str) -> Result<(), ProblemError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(ProblemError::invalid(
            field,
            value,
            format!("must be a positive finite number ({unit})"),
        ))
    }
}

/// A number as a person reads it: plain, or with an exponent where plain
/// would run to hundreds of digits (1e308, 5e-324).
pub fn shown(value: f64) -> String {
    let magnitude = value.abs();
    if value == 0.0 || !value.is_finite() || (1e-4..1e7).contains(&magnitude) {
        format!("{value}")
    } else {
        format!("{value:e}")
    }
}

/// `N = round(Tg/dt)` within [`MIN_STEPS`] … [`MAX_STEPS`]: the error names
/// `simulation.dt` and the task's duration, either of which may be off.
pub(crate) fn check_steps(duration: f64, dt: f64) -> Result<(), ProblemError> {
    let exact = duration / dt;
    let steps = exact.round();
    let what = |steps: f64| {
        format!(
            "round(Tg/dt) = {} step{} for task.duration = {} s",
            shown(steps),
            if steps == 1.0 { "" } else { "s" },
            shown(duration)
        )
    };
    // A NaN (a problem built in code, not read) is refused too.
    if steps.is_nan() || steps < MIN_STEPS as f64 {
        return Err(ProblemError::invalid(
            "simulation.dt",
            shown(dt),
            format!(
                "{}: fewer than the {MIN_STEPS} a simulated motion needs (explicit Euler follows nothing in \
                 fewer); choose dt <= {} s or a longer task",
                what(steps),
                shown(duration / MIN_STEPS as f64)
            ),
        ));
    }
    if steps > MAX_STEPS as f64 {
        return Err(ProblemError::invalid(
            "simulation.dt",
            shown(dt),
            format!("{} is more than the {MAX_STEPS} one simulation may take", what(steps)),
        ));
    }
    Ok(())
}

pub(crate) fn fmt_pair(pair: [f64; 2]) -> String {
    format!("[{}, {}]", pair[0], pair[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_is_the_default_problem() {
        let p = PlanarProblem::from_toml("").unwrap();
        assert_eq!(p, PlanarProblem::default());
        assert_eq!(p.steps(), 1000);
        assert!(!p.is_deterministic());
    }

    #[test]
    fn sections_override_only_what_they_name() {
        let p = PlanarProblem::from_toml("[task]\ntrajectory = \"quintic\"\nduration = 2.0\n").unwrap();
        assert_eq!(p.task.trajectory, Trajectory::Quintic);
        assert_eq!(p.task.duration, 2.0);
        assert_eq!(p.task.start, Task::default().start);
        assert_eq!(p.bounds, Bounds::default());
    }

    #[test]
    fn the_default_problem_round_trips_through_toml() {
        let p = PlanarProblem::default();
        assert_eq!(PlanarProblem::from_toml(&toml::to_string(&p).unwrap()).unwrap(), p);
    }

    fn refusal(text: &str) -> String {
        PlanarProblem::from_toml(text).unwrap_err().to_string()
    }

    #[test]
    fn an_unknown_key_is_refused_not_defaulted() {
        let e = refusal("[tolerance]\nl3 = 1e-4\n");
        assert!(e.contains("l3"), "{e}");
        let e = refusal("[tolerances]\nl1 = 1e-4\n");
        assert!(e.contains("tolerances"), "{e}");
    }

    #[test]
    fn an_unknown_trajectory_is_refused_by_name() {
        let e = refusal("[task]\ntrajectory = \"septic\"\n");
        assert!(e.contains("septic"), "{e}");
    }

    #[test]
    fn bad_values_name_field_and_value() {
        let cases = [
            ("[bounds]\nl1 = [0.6, 0.2]\n", "bounds.l1 = [0.6, 0.2]"),
            ("[bounds]\nm2 = [-1.0, 5.0]\n", "bounds.m2 = [-1, 5]"),
            ("[task]\nduration = 0.0\n", "task.duration = 0"),
            ("[task]\nduration = -1.0\n", "task.duration = -1"),
            ("[task]\nduration = nan\n", "task.duration = NaN"),
            ("[simulation]\ndt = 0.0\n", "simulation.dt = 0"),
            (
                "[simulation]\ndt = 1.0\n",
                "simulation.dt = 1: round(Tg/dt) = 1 step for task.duration = 1 s",
            ),
            ("[simulation]\ndt = 0.05\n[task]\nduration = 0.8\n", "16 steps"),
            ("[simulation]\ndt = -0.001\n", "simulation.dt = -0.001"),
            ("[task]\nelbow_sign = 0\n", "task.elbow_sign = 0"),
            ("[disturbance]\nphi = 1.0\n", "disturbance.phi = 1"),
            (
                "[disturbance]\ntorque_sigma = [0.01, -0.01]\n",
                "disturbance.torque_sigma[1] = -0.01",
            ),
            ("[tolerance]\nm1 = -0.001\n", "tolerance.m1 = -0.001"),
            (
                "[task]\ndestination = [2.0, 0.0]\n",
                "no design within the bounds can reach the task",
            ),
        ];
        for (text, expected) in cases {
            let e = refusal(text);
            assert!(
                e.contains(expected),
                "{text:?} gave {e:?}, expected it to contain {expected:?}"
            );
        }
    }

    #[test]
    fn reachability_is_decided_by_the_link_length_box() {
        let mut p = PlanarProblem::default();
        // r = 1.2 needs l1 + l2 = 1.2: exactly the corner of the default box.
        p.task.destination = [1.2, 0.0];
        p.task.start = [0.0, 1.2];
        assert!(p.reachable_by_some_design());
        p.task.destination = [1.2001, 0.0];
        assert!(!p.reachable_by_some_design());
        // A point near the base needs |l1 - l2| <= r.
        p.task.destination = [0.05, 0.0];
        p.task.start = [0.5, 0.0];
        assert!(p.reachable_by_some_design());
        p.bounds.l1 = [0.5, 0.6];
        p.bounds.l2 = [0.2, 0.3];
        assert!(!p.reachable_by_some_design(), "|l1 - l2| >= 0.2 > 0.05");
    }
}
