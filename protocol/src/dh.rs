//! The problem of any serial arm (docs/model.md §7): `[arm] kind = "dh"`, a chain of
//! 1 to 7 revolute joints in standard Denavit–Hartenberg parameters, each
//! parameter fixed, fixed with a tolerance, or a design variable (with or
//! without a tolerance); the task as Cartesian points (through inverse
//! kinematics) or joint configurations; the AR(1) disturbance per joint;
//! the period, the integrator, the controller and the error measure
//! (docs/model.md §8, [`crate::control`]).
//!
//! Read by hand from the TOML tree rather than by serde's derive, so that
//! every refusal names the key path and the value (`arm.link[3].m.bounds =
//! [2, 1]`) and an unknown key is never silently a default.

use std::fmt::Write as _;

use crate::control::{self, Control, ErrorMeasure, Integrator};
use crate::planar::Trajectory;
use crate::robust::{Redraw, Robust};
use crate::ProblemError;

/// Joints a chain may have.
pub const MAX_LINKS: usize = 7;
/// Noise factors an orthogonal array of at most 64 runs takes.
pub const MAX_NOISE_FACTORS: usize = 32;

/// The parameters of a problem that may be designed or toleranced, in the
/// key-major order of design vectors and noise factors: the five of each
/// link, then the controller's gains of each joint (docs/model.md §8: all kp, then
/// all kd).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Key {
    A,
    D,
    Alpha,
    Theta,
    M,
    /// `[control] kp`, one per joint.
    Kp,
    /// `[control] kd`, one per joint.
    Kd,
}

impl Key {
    /// The five keys of a link (the gains are the controller's, not a
    /// link's: [`Key::GAINS`]).
    pub const ALL: [Key; 5] = [Key::A, Key::D, Key::Alpha, Key::Theta, Key::M];
    /// The controller's gains, in their order after the links' keys.
    pub const GAINS: [Key; 2] = [Key::Kp, Key::Kd];

    pub fn name(self) -> &'static str {
        match self {
            Key::A => "a",
            Key::D => "d",
            Key::Alpha => "alpha",
            Key::Theta => "theta",
            Key::M => "m",
            Key::Kp => "kp",
            Key::Kd => "kd",
        }
    }

    pub fn unit(self) -> &'static str {
        match self {
            Key::A | Key::D => "m",
            Key::Alpha | Key::Theta => "rad",
            Key::M => "kg",
            Key::Kp => "N·m/rad",
            Key::Kd => "N·m·s/rad",
        }
    }

    /// Whether the key is a controller gain (kp or kd) rather than a link's.
    pub fn is_gain(self) -> bool {
        matches!(self, Key::Kp | Key::Kd)
    }

    /// The key of a name: a link's (`a`, …, `m`) or a gain's (`kp`, `kd`).
    pub fn from_name(name: &str) -> Option<Key> {
        Key::ALL.into_iter().chain(Key::GAINS).find(|k| k.name() == name)
    }
}

/// One parameter of one link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Param {
    /// Not designed: `value`, built within ±`tolerance` (±3σ; 0 = exact).
    Fixed { value: f64, tolerance: f64 },
    /// A design variable in `bounds`, built within ±`tolerance` of the
    /// value chosen.
    Design { bounds: [f64; 2], tolerance: f64 },
}

impl Param {
    pub fn tolerance(&self) -> f64 {
        match *self {
            Param::Fixed { tolerance, .. } | Param::Design { tolerance, .. } => tolerance,
        }
    }

    pub fn is_design(&self) -> bool {
        matches!(self, Param::Design { .. })
    }

    /// The nominal value, or the centre of the bounds of a variable.
    pub fn nominal_or_centre(&self) -> f64 {
        match *self {
            Param::Fixed { value, .. } => value,
            Param::Design { bounds, .. } => 0.5 * (bounds[0] + bounds[1]),
        }
    }
}

/// The rigid body of a link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LinkBody {
    /// A uniform solid cylinder from the origin of frame i−1 to that of
    /// frame i; radius m, 0 = a thin rod.
    Cylinder { radius: f64 },
    /// `com` (m, frame i) and `inertia` [ixx, iyy, izz, ixy, ixz, iyz]
    /// (kg·m², about the centre of mass, frame-i axes) at `inertia_mass`.
    Explicit {
        com: [f64; 3],
        inertia: [f64; 6],
        inertia_mass: f64,
    },
}

/// One link i and its joint.
#[derive(Debug, Clone, PartialEq)]
pub struct DhLink {
    pub a: Param,
    pub d: Param,
    pub alpha: Param,
    pub theta: Param,
    pub m: Param,
    pub body: LinkBody,
    /// Viscous friction, N·m·s/rad; default 0.
    pub friction: f64,
    /// [min, max] of q_i at the start and destination, rad; default ±π.
    pub joint_limits: [f64; 2],
}

impl DhLink {
    /// The link's parameter of one of [`Key::ALL`].
    ///
    /// # Panics
    ///
    /// On a gain key ([`Key::GAINS`]): the gains are the controller's, not
    /// a link's ([`DhProblem::param`] takes every key).
    pub fn param(&self, key: Key) -> &Param {
        match key {
            Key::A => &self.a,
            Key::D => &self.d,
            Key::Alpha => &self.alpha,
            Key::Theta => &self.theta,
            Key::M => &self.m,
            Key::Kp | Key::Kd => panic!("{} is a gain of [control], not a parameter of a link", key.name()),
        }
    }
}

/// The arm.
#[derive(Debug, Clone, PartialEq)]
pub struct DhArm {
    /// Where frame 0 is in the world (`[arm] base = { xyz, rpy }`); default
    /// the world itself. Gravity, the task's points and every position
    /// reported are in the world.
    pub base: crate::Pose,
    /// In the world, m/s²; default [0, 0, −9.81].
    pub gravity: [f64; 3],
    /// The end-effector point in frame n, m; default [0, 0, 0].
    pub tool: [f64; 3],
    pub links: Vec<DhLink>,
}

/// Where the motion starts and ends.
#[derive(Debug, Clone, PartialEq)]
pub enum TaskPoints {
    /// Points [x, y, z] (m, frame 0) through position-only inverse
    /// kinematics from `ik_seed` (rad, default zeros).
    Cartesian {
        start: [f64; 3],
        destination: [f64; 3],
        ik_seed: Vec<f64>,
    },
    /// Joint configurations (rad, one value per joint).
    Joints { start_q: Vec<f64>, destination_q: Vec<f64> },
}

#[derive(Debug, Clone, PartialEq)]
pub struct DhTask {
    pub trajectory: Trajectory,
    /// Tg, s; default 1.0.
    pub duration: f64,
    pub points: TaskPoints,
    /// Hold time at the destination after the motion, s; default 0
    /// (docs/model.md §8).
    pub settle: f64,
    /// What a simulation's error measures; default the final error.
    pub error: ErrorMeasure,
}

/// A design variable of the problem.
#[derive(Debug, Clone, PartialEq)]
pub struct Variable {
    /// `a2`, `m3`, `kp1`, …
    pub name: String,
    pub key: Key,
    /// 0-based: the link, or for a gain ([`Key::Kp`], [`Key::Kd`]) the
    /// joint.
    pub link: usize,
    pub bounds: [f64; 2],
}

/// A noise factor: a parameter built within ±tolerance.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseFactor {
    pub name: String,
    pub key: Key,
    /// 0-based: the link, or the joint of a gain.
    pub link: usize,
    pub tolerance: f64,
}

/// A whole problem of a serial arm.
#[derive(Debug, Clone, PartialEq)]
pub struct DhProblem {
    pub arm: DhArm,
    pub task: DhTask,
    /// στ per joint, N·m; default 0.01 each.
    pub torque_sigma: Vec<f64>,
    /// AR(1) weight; default 0.8.
    pub phi: f64,
    /// When the realisations are drawn anew; default never (common random
    /// numbers).
    pub common_random_numbers: Redraw,
    /// The controller's period, s; default 0.001.
    pub dt: f64,
    /// How the arm is integrated over a period; default explicit Euler.
    pub integrator: Integrator,
    /// Integration steps per period (each dt/substeps); default 1.
    pub substeps: u32,
    /// `[control]`; default open loop (docs/model.md §8).
    pub control: Control,
    /// How the robust cost is estimated and scored.
    pub robust: Robust,
}

impl DhProblem {
    pub fn joints(&self) -> usize {
        self.arm.links.len()
    }

    /// `N = round(Tg/dt)`: the motion's periods.
    pub fn steps(&self) -> usize {
        (self.task.duration / self.dt).round() as usize
    }

    /// `M = round(settle/dt)`: the hold's periods after the motion.
    pub fn hold_steps(&self) -> usize {
        (self.task.settle / self.dt).round() as usize
    }

    /// `N + M`: the periods one simulation takes.
    pub fn total_steps(&self) -> usize {
        self.steps() + self.hold_steps()
    }

    /// The parameter of `key` at `index` (0-based: the link, or the joint
    /// of a gain); None for an index out of range or a gain of an
    /// open-loop problem.
    pub fn param(&self, key: Key, index: usize) -> Option<&Param> {
        match key {
            Key::Kp => self.control.kp.get(index),
            Key::Kd => self.control.kd.get(index),
            _ => self.arm.links.get(index).map(|link| link.param(key)),
        }
    }

    /// The design variables in design-vector order (key-major: all a, then
    /// d, alpha, theta, m; then the gains, all kp, then all kd).
    pub fn variables(&self) -> Vec<Variable> {
        let mut out = Vec::new();
        for key in Key::ALL {
            for (i, link) in self.arm.links.iter().enumerate() {
                if let Param::Design { bounds, .. } = *link.param(key) {
                    out.push(Variable {
                        name: format!("{}{}", key.name(), i + 1),
                        key,
                        link: i,
                        bounds,
                    });
                }
            }
        }
        out.extend(self.control.variables());
        out
    }

    /// The noise factors in the same order.
    pub fn noise_factors(&self) -> Vec<NoiseFactor> {
        let mut out = Vec::new();
        for key in Key::ALL {
            for (i, link) in self.arm.links.iter().enumerate() {
                let tolerance = link.param(key).tolerance();
                if tolerance > 0.0 {
                    out.push(NoiseFactor {
                        name: format!("{}{}", key.name(), i + 1),
                        key,
                        link: i,
                        tolerance,
                    });
                }
            }
        }
        out.extend(self.control.noise_factors());
        out
    }

    /// No tolerance (the gains' included) and no disturbance: one nominal
    /// simulation is the cost.
    pub fn is_deterministic(&self) -> bool {
        self.noise_factors().is_empty() && self.torque_sigma.iter().all(|&s| s == 0.0)
    }

    /// Reads `[arm]`, `[task]`, `[disturbance]`, `[simulation]`,
    /// `[control]` and `[robust]` of a problem whose `arm.kind` is "dh",
    /// refusing anything else.
    pub fn from_table(root: &toml::Table) -> Result<DhProblem, ProblemError> {
        for key in root.keys() {
            match key.as_str() {
                "arm" | "task" | "disturbance" | "simulation" | "control" | "robust" => {}
                "bounds" | "tolerance" => {
                    return Err(ProblemError::invalid(
                        format!("[{key}]"),
                        "a section",
                        format!(
                            "belongs to kind \"planar-2r\"; a \"dh\" arm gives its {} in each [[arm.link]] (e.g. a = {{ bounds = [0.2, 0.6], tolerance = 1e-4 }})",
                            if key == "bounds" { "bounds" } else { "tolerances" }
                        ),
                    ))
                }
                other => {
                    return Err(unknown(
                        other,
                        "a problem's sections are arm, task, disturbance, simulation, control, robust",
                    ))
                }
            }
        }
        let mut arm = Reader::section(root, "arm")?;
        let _kind = arm.text("kind")?;
        let base = arm.pose("base")?.unwrap_or_default();
        let gravity = arm.vec3("gravity")?.unwrap_or([0.0, 0.0, -9.81]);
        let tool = arm.vec3("tool")?.unwrap_or([0.0; 3]);
        let links = arm.links()?;
        arm.finish()?;
        let n = links.len();
        let arm = DhArm {
            base,
            gravity,
            tool,
            links,
        };

        let mut task = Reader::section(root, "task")?;
        let trajectory = match task.text("trajectory")?.as_deref() {
            None | Some("cubic") => Trajectory::Cubic,
            Some("quintic") => Trajectory::Quintic,
            Some(other) => {
                return Err(ProblemError::invalid(
                    task.path("trajectory"),
                    format!("{other:?}"),
                    "a time law is \"cubic\" or \"quintic\"",
                ))
            }
        };
        let duration = task.number("duration")?.unwrap_or(1.0);
        positive(&task.path("duration"), duration, "s")?;
        let settle = task.number("settle")?.unwrap_or(0.0);
        control::check_settle(settle)?;
        let error = match task.get("error") {
            None => ErrorMeasure::default(),
            Some(value) => ErrorMeasure::from_toml("task.error", value)?,
        };
        let start = task.vec3("start")?;
        let destination = task.vec3("destination")?;
        let ik_seed = task.vector("ik_seed", n)?;
        let start_q = task.vector("start_q", n)?;
        let destination_q = task.vector("destination_q", n)?;
        let points = match (start, destination, start_q, destination_q) {
            (Some(start), Some(destination), None, None) => TaskPoints::Cartesian {
                start,
                destination,
                ik_seed: ik_seed.unwrap_or_else(|| vec![0.0; n]),
            },
            (None, None, Some(start_q), Some(destination_q)) => {
                if ik_seed.is_some() {
                    return Err(ProblemError::invalid(
                        task.path("ik_seed"),
                        "given",
                        "a joint-space task (start_q, destination_q) needs no inverse kinematics",
                    ));
                }
                TaskPoints::Joints { start_q, destination_q }
            }
            _ => {
                return Err(ProblemError::invalid(
                    "task",
                    "its points",
                    "give either start and destination ([x, y, z], m) or start_q and destination_q (one angle per joint, rad)",
                ))
            }
        };
        task.finish()?;
        let task = DhTask {
            trajectory,
            duration,
            points,
            settle,
            error,
        };

        let mut disturbance = Reader::optional_section(root, "disturbance")?;
        let torque_sigma = disturbance.vector("torque_sigma", n)?.unwrap_or_else(|| vec![0.01; n]);
        for (j, s) in torque_sigma.iter().enumerate() {
            if *s < 0.0 {
                return Err(ProblemError::invalid(
                    format!("disturbance.torque_sigma[{j}]"),
                    s,
                    "a standard deviation must be >= 0 (N·m)",
                ));
            }
        }
        let phi = disturbance.number("phi")?.unwrap_or(0.8);
        if phi.abs() >= 1.0 {
            return Err(ProblemError::invalid(
                "disturbance.phi",
                phi,
                "an AR(1) weight must satisfy |phi| < 1",
            ));
        }
        let redraw_path = disturbance.path("common_random_numbers");
        let common_random_numbers = match disturbance.get("common_random_numbers") {
            None => Redraw::Never,
            Some(value) => Redraw::from_toml(&redraw_path, value)?,
        };
        disturbance.finish()?;

        let mut simulation = Reader::optional_section(root, "simulation")?;
        for planar in ["friction", "gravity"] {
            if simulation.has(planar) {
                return Err(ProblemError::invalid(
                    simulation.path(planar),
                    "given",
                    format!(
                        "a \"dh\" arm gives its {planar} in [arm] ({})",
                        if planar == "gravity" {
                            "gravity = [x, y, z], m/s²"
                        } else {
                            "friction per [[arm.link]], N·m·s/rad"
                        }
                    ),
                ));
            }
        }
        let dt = simulation.number("dt")?.unwrap_or(0.001);
        positive("simulation.dt", dt, "s")?;
        let integrator = match simulation.get("integrator") {
            None => Integrator::default(),
            Some(value) => Integrator::from_toml("simulation.integrator", value)?,
        };
        let substeps = match simulation.get("substeps") {
            None => 1,
            Some(value) => control::read_substeps("simulation.substeps", value)?,
        };
        simulation.finish()?;

        let control = Control::from_toml(root.get("control"), n)?;

        let problem = DhProblem {
            arm,
            task,
            torque_sigma,
            phi,
            common_random_numbers,
            dt,
            integrator,
            substeps,
            control,
            robust: Robust::default(),
        };
        problem.validate()?;
        let robust = Robust::from_toml(root.get("robust"), problem.noise_factors().len())?;
        let problem = DhProblem { robust, ..problem };
        Ok(problem)
    }

    /// The checks that need the whole problem (the rest are made while
    /// reading): the step count and the work of a simulation, the
    /// controller, the noise factors and design variables.
    pub fn validate(&self) -> Result<(), ProblemError> {
        crate::planar::check_steps(self.task.duration, self.dt)?;
        control::check_settle(self.task.settle)?;
        control::check_substeps(self.substeps)?;
        control::check_work(self.task.duration, self.task.settle, self.dt, self.substeps)?;
        self.control.validate(self.joints())?;
        let factors = self.noise_factors();
        if factors.len() > MAX_NOISE_FACTORS {
            let field = if factors.iter().any(|f| f.key.is_gain()) {
                "arm.link and control"
            } else {
                "arm.link"
            };
            return Err(ProblemError::invalid(
                field,
                format!("{} toleranced parameters ({})", factors.len(), names(&factors)),
                format!("an orthogonal array of at most 64 runs takes {MAX_NOISE_FACTORS} noise factors; fix some tolerances at 0"),
            ));
        }
        crate::problem::check_design_size(&self.variables().into_iter().map(|v| v.name).collect::<Vec<_>>())?;
        Ok(())
    }

    /// The problem as a TOML document in the schema it is read from (for
    /// result.json, checkpoints and the wire), such that reading it gives
    /// it back.
    pub fn to_toml(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(t, "[arm]\nkind = \"dh\"");
        if !self.arm.base.is_identity() {
            let _ = writeln!(
                t,
                "base = {{ xyz = {}, rpy = {} }}",
                toml_list(&self.arm.base.xyz),
                toml_list(&self.arm.base.rpy)
            );
        }
        let _ = writeln!(t, "gravity = {}", toml_list(&self.arm.gravity));
        let _ = writeln!(t, "tool = {}", toml_list(&self.arm.tool));
        for link in &self.arm.links {
            let _ = writeln!(t, "\n[[arm.link]]");
            for key in Key::ALL {
                let _ = writeln!(t, "{} = {}", key.name(), param_toml(link.param(key)));
            }
            match link.body {
                LinkBody::Cylinder { radius } => {
                    let _ = writeln!(t, "radius = {}", float(radius));
                }
                LinkBody::Explicit {
                    com,
                    inertia,
                    inertia_mass,
                } => {
                    let _ = writeln!(t, "com = {}", toml_list(&com));
                    let _ = writeln!(t, "inertia = {}", toml_list(&inertia));
                    let _ = writeln!(t, "inertia_mass = {}", float(inertia_mass));
                }
            }
            let _ = writeln!(t, "friction = {}", float(link.friction));
            let _ = writeln!(t, "joint_limits = {}", toml_list(&link.joint_limits));
        }
        let _ = writeln!(t, "\n[task]\ntrajectory = \"{}\"", self.task.trajectory);
        let _ = writeln!(t, "duration = {}", float(self.task.duration));
        match &self.task.points {
            TaskPoints::Cartesian {
                start,
                destination,
                ik_seed,
            } => {
                let _ = writeln!(t, "start = {}", toml_list(start));
                let _ = writeln!(t, "destination = {}", toml_list(destination));
                let _ = writeln!(t, "ik_seed = {}", toml_list(ik_seed));
            }
            TaskPoints::Joints { start_q, destination_q } => {
                let _ = writeln!(t, "start_q = {}", toml_list(start_q));
                let _ = writeln!(t, "destination_q = {}", toml_list(destination_q));
            }
        }
        let _ = writeln!(t, "settle = {}", float(self.task.settle));
        let _ = writeln!(t, "error = \"{}\"", self.task.error);
        let _ = writeln!(t, "\n[disturbance]\ntorque_sigma = {}", toml_list(&self.torque_sigma));
        let _ = writeln!(t, "phi = {}", float(self.phi));
        let _ = writeln!(t, "common_random_numbers = {}", self.common_random_numbers.to_toml());
        let _ = writeln!(t, "\n[simulation]\ndt = {}", float(self.dt));
        let _ = writeln!(t, "integrator = \"{}\"", self.integrator);
        let _ = writeln!(t, "substeps = {}", self.substeps);
        let _ = write!(t, "\n[control]\n{}", self.control.to_toml());
        let _ = write!(t, "\n[robust]\n{}", self.robust.to_toml());
        t
    }
}

/// A parameter as the TOML value it is read from: a number, `{ value,
/// tolerance }`, `{ bounds }` or `{ bounds, tolerance }`.
pub(crate) fn param_toml(param: &Param) -> String {
    match *param {
        Param::Fixed { value, tolerance: 0.0 } => float(value),
        Param::Fixed { value, tolerance } => {
            format!("{{ value = {}, tolerance = {} }}", float(value), float(tolerance))
        }
        Param::Design { bounds, tolerance: 0.0 } => format!("{{ bounds = {} }}", toml_list(&bounds)),
        Param::Design { bounds, tolerance } => {
            format!(
                "{{ bounds = {}, tolerance = {} }}",
                toml_list(&bounds),
                float(tolerance)
            )
        }
    }
}

/// Numbers as a TOML list that reads back exactly.
pub(crate) fn toml_list(values: &[f64]) -> String {
    format!("[{}]", values.iter().map(|v| float(*v)).collect::<Vec<_>>().join(", "))
}

fn names(factors: &[NoiseFactor]) -> String {
    factors.iter().map(|f| f.name.as_str()).collect::<Vec<_>>().join(", ")
}

/// An f64 as TOML writes it back exactly (shortest round-trip digits, a
/// decimal point or exponent always).
pub(crate) fn float(v: f64) -> String {
    let text = format!("{v:?}");
    if text.contains(['.', 'e', 'E', 'n', 'i']) {
        text
    } else {
        format!("{text}.0")
    }
}

fn unknown(key: &str, known: &str) -> ProblemError {
    ProblemError::invalid(key, "an unknown key", format!("not part of a problem file ({known})"))
}

fn positive(path: &str, value: f64, unit: &str) -> Result<(), ProblemError> {
    if value > 0.0 {
        Ok(())
    } else {
        Err(ProblemError::invalid(path, value, format!("must be positive ({unit})")))
    }
}

/// The keys of one TOML table, read by name and path; every key must be
/// read or it is refused as unknown.
struct Reader<'a> {
    path: String,
    table: Option<&'a toml::Table>,
    read: Vec<String>,
}

impl<'a> Reader<'a> {
    /// The keys of `table`, whose path is `path` (`control`, `arm.link[2]`).
    fn table(path: impl Into<String>, table: &'a toml::Table) -> Reader<'a> {
        Reader {
            path: path.into(),
            table: Some(table),
            read: Vec::new(),
        }
    }

    fn section(root: &'a toml::Table, name: &str) -> Result<Reader<'a>, ProblemError> {
        match root.get(name) {
            Some(toml::Value::Table(table)) => Ok(Reader {
                path: name.to_string(),
                table: Some(table),
                read: Vec::new(),
            }),
            Some(other) => Err(ProblemError::invalid(
                format!("[{name}]"),
                other,
                "must be a section (a table)",
            )),
            None => Err(ProblemError::invalid(
                format!("[{name}]"),
                "missing",
                "a \"dh\" problem needs it",
            )),
        }
    }

    fn optional_section(root: &'a toml::Table, name: &str) -> Result<Reader<'a>, ProblemError> {
        match root.get(name) {
            None => Ok(Reader {
                path: name.to_string(),
                table: None,
                read: Vec::new(),
            }),
            Some(_) => Reader::section(root, name),
        }
    }

    fn path(&self, key: &str) -> String {
        format!("{}.{key}", self.path)
    }

    fn has(&self, key: &str) -> bool {
        self.table.is_some_and(|t| t.contains_key(key))
    }

    fn get(&mut self, key: &str) -> Option<&'a toml::Value> {
        self.read.push(key.to_string());
        self.table.and_then(|t| t.get(key))
    }

    fn finish(self) -> Result<(), ProblemError> {
        if let Some(table) = self.table {
            if let Some(key) = table.keys().find(|k| !self.read.contains(k)) {
                return Err(ProblemError::invalid(
                    self.path(key),
                    table[key.as_str()].clone(),
                    format!("an unknown key of [{}]", self.path),
                ));
            }
        }
        Ok(())
    }

    fn number(&mut self, key: &str) -> Result<Option<f64>, ProblemError> {
        let path = self.path(key);
        self.get(key).map(|v| number(&path, v)).transpose()
    }

    fn text(&mut self, key: &str) -> Result<Option<String>, ProblemError> {
        let path = self.path(key);
        match self.get(key) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s.clone())),
            Some(other) => Err(ProblemError::invalid(path, other, "must be a string")),
        }
    }

    /// A list of `len` numbers (any length for `len` 0).
    fn vector(&mut self, key: &str, len: usize) -> Result<Option<Vec<f64>>, ProblemError> {
        let path = self.path(key);
        let Some(value) = self.get(key) else {
            return Ok(None);
        };
        let list = numbers(&path, value)?;
        if len > 0 && list.len() != len {
            return Err(ProblemError::invalid(
                path,
                value,
                format!("needs {len} values, one per joint, but has {}", list.len()),
            ));
        }
        Ok(Some(list))
    }

    fn vec3(&mut self, key: &str) -> Result<Option<[f64; 3]>, ProblemError> {
        let path = self.path(key);
        let Some(value) = self.get(key) else {
            return Ok(None);
        };
        let list = numbers(&path, value)?;
        <[f64; 3]>::try_from(list.as_slice())
            .map(Some)
            .map_err(|_| ProblemError::invalid(path, value, "must be three numbers [x, y, z]"))
    }

    /// `{ xyz = [x, y, z], rpy = [roll, pitch, yaw] }` (each optional, 0).
    fn pose(&mut self, key: &str) -> Result<Option<crate::Pose>, ProblemError> {
        let path = self.path(key);
        let Some(value) = self.get(key) else {
            return Ok(None);
        };
        let Some(table) = value.as_table() else {
            return Err(ProblemError::invalid(
                path,
                value,
                "a pose is { xyz = [x, y, z] (m), rpy = [roll, pitch, yaw] (rad, fixed axes, as in URDF) }",
            ));
        };
        let mut pose = Reader::table(path, table);
        let xyz = pose.vec3("xyz")?.unwrap_or([0.0; 3]);
        let rpy = pose.vec3("rpy")?.unwrap_or([0.0; 3]);
        pose.finish()?;
        Ok(Some(crate::Pose { xyz, rpy }))
    }

    fn pair(&mut self, key: &str) -> Result<Option<[f64; 2]>, ProblemError> {
        let path = self.path(key);
        let Some(value) = self.get(key) else {
            return Ok(None);
        };
        let list = numbers(&path, value)?;
        let pair = <[f64; 2]>::try_from(list.as_slice())
            .map_err(|_| ProblemError::invalid(path.clone(), value, "must be two numbers [min, max]"))?;
        if pair[0] > pair[1] {
            return Err(ProblemError::invalid(path, value, "min must not exceed max"));
        }
        Ok(Some(pair))
    }

    /// `[[arm.link]]`: 1 to 7 links.
    fn links(&mut self) -> Result<Vec<DhLink>, ProblemError> {
        let path = self.path("link");
        let list = match self.get("link") {
            Some(toml::Value::Array(list)) => list,
            Some(other) => {
                return Err(ProblemError::invalid(
                    path,
                    other,
                    "must be [[arm.link]] tables, one per link",
                ))
            }
            None => {
                return Err(ProblemError::invalid(
                    path,
                    "missing",
                    format!("a \"dh\" arm needs 1 to {MAX_LINKS} [[arm.link]] tables"),
                ))
            }
        };
        if list.is_empty() || list.len() > MAX_LINKS {
            return Err(ProblemError::invalid(
                path,
                format!("{} links", list.len()),
                format!("a chain has 1 to {MAX_LINKS} links"),
            ));
        }
        list.iter()
            .enumerate()
            .map(|(i, value)| {
                let path = format!("arm.link[{}]", i + 1);
                let toml::Value::Table(table) = value else {
                    return Err(ProblemError::invalid(path, value, "a link is a table"));
                };
                Reader {
                    path,
                    table: Some(table),
                    read: Vec::new(),
                }
                .link()
            })
            .collect()
    }

    /// One `[[arm.link]]`.
    fn link(mut self) -> Result<DhLink, ProblemError> {
        let a = self.param(Key::A)?.unwrap_or(Param::Fixed {
            value: 0.0,
            tolerance: 0.0,
        });
        let d = self.param(Key::D)?.unwrap_or(Param::Fixed {
            value: 0.0,
            tolerance: 0.0,
        });
        let alpha = self.param(Key::Alpha)?.unwrap_or(Param::Fixed {
            value: 0.0,
            tolerance: 0.0,
        });
        let theta = self.param(Key::Theta)?.unwrap_or(Param::Fixed {
            value: 0.0,
            tolerance: 0.0,
        });
        let m = self.param(Key::M)?.ok_or_else(|| {
            ProblemError::invalid(
                self.path("m"),
                "missing",
                "every link gives its mass m (kg): a number, { value, tolerance } or { bounds, tolerance }",
            )
        })?;
        // A mass that the corners or the bounds could make 0 or negative.
        let lowest_mass = match m {
            Param::Fixed { value, tolerance } => value - tolerance,
            Param::Design { bounds, tolerance } => bounds[0] - tolerance,
        };
        if lowest_mass <= 0.0 {
            return Err(ProblemError::invalid(
                self.path("m"),
                describe(&m),
                "the mass (less its tolerance, at the lower bound) must stay positive",
            ));
        }
        // a = d = 0: the body is a disc, and a tolerance would switch it
        // between a cylinder and a disc at the corners.
        let zero = |p: &Param| matches!(p, Param::Fixed { value, .. } if *value == 0.0);
        if zero(&a) && zero(&d) && (a.tolerance() > 0.0 || d.tolerance() > 0.0) {
            let key = if a.tolerance() > 0.0 { "a" } else { "d" };
            return Err(ProblemError::invalid(
                self.path(key),
                describe(self_param(&a, &d, key)),
                "a link with a = d = 0 carries no tolerance on a or d (its body would switch between a disc and a cylinder at the corners)",
            ));
        }
        let radius = self.number("radius")?;
        let com = self.vec3("com")?;
        let inertia = self.vector("inertia", 6)?;
        let inertia_mass = self.number("inertia_mass")?;
        let body = match (radius, com, inertia) {
            (radius, None, None) => {
                if inertia_mass.is_some() {
                    return Err(ProblemError::invalid(
                        self.path("inertia_mass"),
                        "given",
                        "belongs with com and inertia",
                    ));
                }
                let radius = radius.unwrap_or(0.0);
                if radius < 0.0 {
                    return Err(ProblemError::invalid(
                        self.path("radius"),
                        radius,
                        "a radius is >= 0 (m)",
                    ));
                }
                LinkBody::Cylinder { radius }
            }
            (None, Some(com), Some(inertia)) => {
                let inertia_mass = match (inertia_mass, m) {
                    (Some(mass), _) => mass,
                    (None, Param::Fixed { value, .. }) => value,
                    (None, Param::Design { .. }) => {
                        return Err(ProblemError::invalid(
                            self.path("inertia_mass"),
                            "missing",
                            "m is a design variable: say at which mass (kg) the inertia is given",
                        ))
                    }
                };
                positive(&self.path("inertia_mass"), inertia_mass, "kg")?;
                let inertia: [f64; 6] = inertia.try_into().unwrap_or([0.0; 6]);
                LinkBody::Explicit {
                    com,
                    inertia,
                    inertia_mass,
                }
            }
            (Some(_), _, _) => {
                return Err(ProblemError::invalid(
                    self.path("radius"),
                    "given with com or inertia",
                    "a link is a cylinder (radius) or an explicit body (com and inertia), not both",
                ))
            }
            _ => return Err(ProblemError::invalid(
                self.path(if com.is_some() { "inertia" } else { "com" }),
                "missing",
                "an explicit body gives both com ([x, y, z], m) and inertia ([ixx, iyy, izz, ixy, ixz, iyz], kg·m²)",
            )),
        };
        let friction = self.number("friction")?.unwrap_or(0.0);
        if friction < 0.0 {
            return Err(ProblemError::invalid(
                self.path("friction"),
                friction,
                "viscous friction is >= 0 (N·m·s/rad)",
            ));
        }
        let joint_limits = self
            .pair("joint_limits")?
            .unwrap_or([-std::f64::consts::PI, std::f64::consts::PI]);
        let link = DhLink {
            a,
            d,
            alpha,
            theta,
            m,
            body,
            friction,
            joint_limits,
        };
        self.finish()?;
        Ok(link)
    }

    /// A parameter: a number, `{ value, tolerance }` or `{ bounds, tolerance }`.
    fn param(&mut self, key: Key) -> Result<Option<Param>, ProblemError> {
        let path = self.path(key.name());
        self.get(key.name())
            .map(|value| read_param(&path, value, key.unit()))
            .transpose()
    }
}

/// A parameter at `path` (a link's key or an entry of a gain list): a
/// number, `{ value = x, tolerance = t }` or `{ bounds = [lo, hi] }` with or
/// without `tolerance`; finite, lo <= hi, t >= 0.
pub(crate) fn read_param(path: &str, value: &toml::Value, unit: &str) -> Result<Param, ProblemError> {
    let table = match value {
        toml::Value::Integer(_) | toml::Value::Float(_) => {
            return Ok(Param::Fixed {
                value: number(path, value)?,
                tolerance: 0.0,
            })
        }
        toml::Value::Table(table) => table,
        other => {
            return Err(ProblemError::invalid(
                path,
                other,
                format!(
                    "a parameter is a number ({unit}), {{ value = x, tolerance = t }} or {{ bounds = [lo, hi], tolerance = t }}"
                ),
            ))
        }
    };
    let mut inner = Reader::table(path, table);
    let fixed = inner.number("value")?;
    let bounds = inner.pair("bounds")?;
    let tolerance = inner.number("tolerance")?.unwrap_or(0.0);
    inner.finish()?;
    if tolerance < 0.0 {
        return Err(ProblemError::invalid(
            format!("{path}.tolerance"),
            tolerance,
            format!("a tolerance is a ±3σ half-width >= 0 ({unit})"),
        ));
    }
    match (fixed, bounds) {
        (Some(value), None) => Ok(Param::Fixed { value, tolerance }),
        (None, Some(bounds)) => Ok(Param::Design { bounds, tolerance }),
        (Some(_), Some(_)) => Err(ProblemError::invalid(
            path,
            value,
            "give value (a fixed parameter) or bounds (a design variable), not both",
        )),
        (None, None) => Err(ProblemError::invalid(
            path,
            value,
            "needs value (a fixed parameter) or bounds (a design variable)",
        )),
    }
}

fn self_param<'p>(a: &'p Param, d: &'p Param, key: &str) -> &'p Param {
    if key == "a" {
        a
    } else {
        d
    }
}

/// How a parameter reads in a message.
fn describe(p: &Param) -> String {
    match *p {
        Param::Fixed { value, tolerance: 0.0 } => format!("{value}"),
        Param::Fixed { value, tolerance } => format!("{{ value = {value}, tolerance = {tolerance} }}"),
        Param::Design { bounds, tolerance } => {
            format!("{{ bounds = {}, tolerance = {tolerance} }}", toml_list(&bounds))
        }
    }
}

/// A finite number (a TOML integer or float).
pub(crate) fn number(path: &str, value: &toml::Value) -> Result<f64, ProblemError> {
    let v = match value {
        toml::Value::Float(f) => *f,
        toml::Value::Integer(i) => *i as f64,
        other => return Err(ProblemError::invalid(path, other, "must be a number")),
    };
    if v.is_finite() {
        Ok(v)
    } else {
        Err(ProblemError::invalid(path, v, "must be a finite number"))
    }
}

fn numbers(path: &str, value: &toml::Value) -> Result<Vec<f64>, ProblemError> {
    let toml::Value::Array(list) = value else {
        return Err(ProblemError::invalid(path, value, "must be a list of numbers"));
    };
    list.iter()
        .enumerate()
        .map(|(i, v)| number(&format!("{path}[{i}]"), v))
        .collect()
}
