//! What a simulation measures and how (docs/model.md §8), for either kind of arm:
//! the controller (`[control]`), the integrator (`[simulation] integrator`
//! and `substeps`) and the error measure and hold (`[task] error` and
//! `settle`). Every default is the study's: open loop, explicit Euler in
//! one step per period, no hold, the final error.
//!
//! `[control]` is read by hand for both kinds (so that every refusal names
//! its key path, `control.kp[1].bounds`, and the value as written); its
//! gains take exactly the forms of a DH link parameter ([`Param`]).

use std::fmt::Write as _;

use serde::Serialize;

use crate::dh::{self, Key, NoiseFactor, Param, Variable};
use crate::planar::{shown, MAX_STEPS};
use crate::ProblemError;

/// Most integration steps per period: a finer step is a smaller `dt`.
pub const MAX_SUBSTEPS: u32 = 1000;

/// Most integration steps one simulation may take, `(N + M) × substeps`
/// (the motion's and the hold's periods times the substeps), so that a
/// typo cannot make one cost take hours.
pub const MAX_INTEGRATION_STEPS: usize = 10_000_000;

/// A closed list of names, as a problem file spells them.
macro_rules! named {
    (
        $(#[$meta:meta])*
        $name:ident, $what:literal, $field:literal,
        { $($(#[$vmeta:meta])* $variant:ident => $text:literal,)+ }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        pub enum $name {
            $($(#[$vmeta])* $variant,)+
        }

        impl $name {
            pub const ALL: &'static [$name] = &[$($name::$variant,)+];

            /// The name a problem file gives it.
            pub fn name(self) -> &'static str {
                match self {
                    $($name::$variant => $text,)+
                }
            }

            pub fn from_name(name: &str) -> Option<$name> {
                $name::ALL.iter().copied().find(|v| v.name() == name)
            }

            /// Reads the value of `field` (its path, for the error).
            pub fn from_toml(field: &str, value: &toml::Value) -> Result<$name, ProblemError> {
                let names = || $name::ALL.iter().map(|v| format!("{:?}", v.name())).collect::<Vec<_>>().join(", ");
                match value {
                    toml::Value::String(text) => $name::from_name(text).ok_or_else(|| {
                        ProblemError::invalid(field, format!("{text:?}"), format!("the {} are {}", $what, names()))
                    }),
                    other => Err(ProblemError::invalid(
                        field,
                        other,
                        format!("must be a string, one of {}", names()),
                    )),
                }
            }
        }

        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(self.name())
            }
        }

        impl<'de> serde::Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<$name, D::Error> {
                let value = toml::Value::deserialize(deserializer)?;
                $name::from_toml($field, &value).map_err(|e| serde::de::Error::custom(reason(e)))
            }
        }
    };
}

named! {
    /// `[control] kind`.
    ControlKind, "kinds of control", "control.kind", {
        /// The feed-forward torque alone (the study).
        #[default]
        OpenLoop => "open-loop",
        /// Feed-forward plus `kp ∘ (q_d − q) + kd ∘ (q̇_d − q̇)`.
        Pd => "pd",
    }
}

named! {
    /// `[simulation] integrator`: how the arm is integrated over one
    /// substep of `dt/substeps`.
    Integrator, "integrators", "simulation.integrator", {
        /// Explicit Euler, both updates from the old state (the study).
        #[default]
        Euler => "euler",
        /// q̇ first, then q with the new q̇.
        SemiImplicit => "semi-implicit",
        /// The classical fourth-order Runge–Kutta step on (q, q̇).
        Rk4 => "rk4",
    }
}

named! {
    /// `[task] error`: what one simulation's error is.
    ErrorMeasure, "error measures", "task.error", {
        /// `‖p(q_{N+M}) − p_desired‖` (the study).
        #[default]
        Final => "final",
        /// The root mean square of the path error over k = 1 … N+M.
        PathRms => "path-rms",
        /// The largest path error over k = 1 … N+M.
        PathMax => "path-max",
        /// `‖p(q_{N+M}) − p_nom‖`, p_nom the nominal design's own end point.
        Spread => "spread",
    }
}

/// The reason of a refusal, for serde to place at its key.
fn reason(error: ProblemError) -> String {
    match error {
        ProblemError::Invalid { reason, .. } => reason,
        other => other.to_string(),
    }
}

/// `[control]`: the controller evaluated once per period (docs/model.md §8).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Control {
    pub kind: ControlKind,
    /// Proportional gains, N·m/rad, one per joint (`pd`); empty for open
    /// loop.
    pub kp: Vec<Param>,
    /// Derivative gains, N·m·s/rad, one per joint (`pd`); empty for open
    /// loop.
    pub kd: Vec<Param>,
    /// |commanded torque| ≤ limit per joint, N·m; None: no clamp.
    pub torque_limit: Option<Vec<f64>>,
}

const KEYS: &str = "kind, kp, kd, torque_limit";

impl Control {
    pub fn is_open_loop(&self) -> bool {
        self.kind == ControlKind::OpenLoop
    }

    /// Every gain as (key, 0-based joint, parameter): all kp, then all kd.
    pub fn gains(&self) -> impl Iterator<Item = (Key, usize, &Param)> + '_ {
        fn list(key: Key, gains: &[Param]) -> impl Iterator<Item = (Key, usize, &Param)> {
            gains.iter().enumerate().map(move |(j, p)| (key, j, p))
        }
        list(Key::Kp, &self.kp).chain(list(Key::Kd, &self.kd))
    }

    /// The gains that are design variables, in design-vector order (they
    /// come after every parameter of the arm).
    pub fn variables(&self) -> Vec<Variable> {
        self.gains()
            .filter_map(|(key, joint, param)| match *param {
                Param::Design { bounds, .. } => Some(Variable {
                    name: gain_name(key, joint),
                    key,
                    link: joint,
                    bounds,
                }),
                Param::Fixed { .. } => None,
            })
            .collect()
    }

    /// The gains built within a tolerance, in noise-factor order.
    pub fn noise_factors(&self) -> Vec<NoiseFactor> {
        self.gains()
            .filter(|(_, _, param)| param.tolerance() > 0.0)
            .map(|(key, joint, param)| NoiseFactor {
                name: gain_name(key, joint),
                key,
                link: joint,
                tolerance: param.tolerance(),
            })
            .collect()
    }

    /// Reads a `[control]` section (None: open loop) of an arm of
    /// `joints` joints.
    pub fn from_toml(section: Option<&toml::Value>, joints: usize) -> Result<Control, ProblemError> {
        let table = match section {
            None => return Ok(Control::default()),
            Some(toml::Value::Table(table)) => table,
            Some(other) => {
                return Err(ProblemError::invalid(
                    "[control]",
                    other,
                    format!("must be a section ([control] and its keys {KEYS})"),
                ))
            }
        };
        if let Some(key) = table
            .keys()
            .find(|k| !KEYS.split(", ").any(|known| known == k.as_str()))
        {
            return Err(ProblemError::invalid(
                format!("control.{key}"),
                &table[key.as_str()],
                format!("an unknown key of [control]; its keys are {KEYS}"),
            ));
        }
        let (kind, kp, kd, torque_limit) = (
            table.get("kind"),
            table.get("kp"),
            table.get("kd"),
            table.get("torque_limit"),
        );
        let kind = match kind {
            None => ControlKind::default(),
            Some(value) => ControlKind::from_toml("control.kind", value)?,
        };
        for (key, given) in [(Key::Kp, kp), (Key::Kd, kd)] {
            match (kind, given) {
                (ControlKind::OpenLoop, Some(value)) => return Err(unused(key, value)),
                (ControlKind::Pd, None) => return Err(missing(key, joints)),
                _ => {}
            }
        }
        let gains = |key: Key, value: Option<&toml::Value>| -> Result<Vec<Param>, ProblemError> {
            let Some(value) = value else {
                return Ok(Vec::new());
            };
            let path = format!("control.{}", key.name());
            let list = match value {
                toml::Value::Array(list) if list.len() == joints => list,
                toml::Value::Array(list) => return Err(wrong_length(&path, value, "gains", joints, list.len())),
                other => {
                    return Err(ProblemError::invalid(
                        path,
                        other,
                        format!(
                            "must be a list of {joints} gains, one per joint ({}): each a number, {{ value = x, tolerance = t }} or {{ bounds = [lo, hi], tolerance = t }}",
                            key.unit()
                        ),
                    ))
                }
            };
            list.iter()
                .enumerate()
                .map(|(j, entry)| {
                    let path = format!("{path}[{j}]");
                    let param = dh::read_param(&path, entry, key.unit())?;
                    check_gain(&path, key, j, &param, Some(entry))?;
                    Ok(param)
                })
                .collect()
        };
        let control = Control {
            kind,
            kp: gains(Key::Kp, kp)?,
            kd: gains(Key::Kd, kd)?,
            torque_limit: torque_limit.map(|value| limits(value, joints)).transpose()?,
        };
        control.validate(joints)?;
        Ok(control)
    }

    /// Checks a controller (read, or built in code) for an arm of `joints`
    /// joints; the error names the key and the value.
    pub fn validate(&self, joints: usize) -> Result<(), ProblemError> {
        for (key, list) in [(Key::Kp, &self.kp), (Key::Kd, &self.kd)] {
            let path = format!("control.{}", key.name());
            match self.kind {
                ControlKind::OpenLoop if !list.is_empty() => {
                    return Err(unused(key, params_toml(list)));
                }
                ControlKind::Pd if list.is_empty() => return Err(missing(key, joints)),
                ControlKind::Pd if list.len() != joints => {
                    return Err(wrong_length(&path, params_toml(list), "gains", joints, list.len()));
                }
                _ => {}
            }
        }
        for (key, joint, param) in self.gains() {
            check_gain(&format!("control.{}[{joint}]", key.name()), key, joint, param, None)?;
        }
        if let Some(limits) = &self.torque_limit {
            if limits.len() != joints {
                return Err(wrong_length(
                    "control.torque_limit",
                    dh::toml_list(limits),
                    "limits",
                    joints,
                    limits.len(),
                ));
            }
            for (j, limit) in limits.iter().enumerate() {
                check_limit(j, *limit, shown(*limit))?;
            }
        }
        Ok(())
    }

    /// The section as TOML lines (after a `[control]` header), read back by
    /// [`Control::from_toml`].
    pub fn to_toml(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(t, "kind = \"{}\"", self.kind);
        for (key, list) in [(Key::Kp, &self.kp), (Key::Kd, &self.kd)] {
            if !list.is_empty() {
                let _ = writeln!(t, "{} = {}", key.name(), params_toml(list));
            }
        }
        if let Some(limits) = &self.torque_limit {
            let _ = writeln!(t, "torque_limit = {}", dh::toml_list(limits));
        }
        t
    }

    /// The section as a TOML table (for result.json and the planar schema).
    pub fn to_table(&self) -> toml::Table {
        toml::from_str(&self.to_toml()).unwrap_or_default()
    }
}

impl Serialize for Control {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.to_table().serialize(serializer)
    }
}

/// `kp1`, `kd3`: a gain's name, by key and 0-based joint.
pub fn gain_name(key: Key, joint: usize) -> String {
    format!("{}{}", key.name(), joint + 1)
}

fn params_toml(list: &[Param]) -> String {
    format!("[{}]", list.iter().map(dh::param_toml).collect::<Vec<_>>().join(", "))
}

fn unused(key: Key, value: impl std::fmt::Display) -> ProblemError {
    ProblemError::invalid(
        format!("control.{}", key.name()),
        value,
        "is unused with kind = \"open-loop\" (the default: the feed-forward torque alone); set kind = \"pd\" to use the gains, or remove them",
    )
}

fn missing(key: Key, joints: usize) -> ProblemError {
    let what = match key {
        Key::Kp => "proportional",
        _ => "derivative",
    };
    ProblemError::invalid(
        format!("control.{}", key.name()),
        "missing",
        format!(
            "kind = \"pd\" needs {} = [...], one {what} gain per joint ({joints} values, {})",
            key.name(),
            key.unit()
        ),
    )
}

fn wrong_length(path: &str, value: impl std::fmt::Display, what: &str, joints: usize, len: usize) -> ProblemError {
    ProblemError::invalid(
        path,
        value,
        format!(
            "needs {joints} {what}, one per joint (the arm has {joints} joint{}), but has {len}",
            if joints == 1 { "" } else { "s" }
        ),
    )
}

/// `torque_limit`: one finite limit > 0 per joint.
fn limits(value: &toml::Value, joints: usize) -> Result<Vec<f64>, ProblemError> {
    let path = "control.torque_limit";
    let toml::Value::Array(list) = value else {
        return Err(ProblemError::invalid(
            path,
            value,
            format!("must be a list of {joints} torque limits, one per joint (N·m)"),
        ));
    };
    if list.len() != joints {
        return Err(wrong_length(path, value, "limits", joints, list.len()));
    }
    list.iter()
        .enumerate()
        .map(|(j, entry)| {
            let limit = dh::number(&format!("{path}[{j}]"), entry)?;
            check_limit(j, limit, entry)?;
            Ok(limit)
        })
        .collect()
}

fn check_limit(joint: usize, limit: f64, written: impl std::fmt::Display) -> Result<(), ProblemError> {
    if limit.is_finite() && limit > 0.0 {
        return Ok(());
    }
    Err(ProblemError::invalid(
        format!("control.torque_limit[{joint}]"),
        written,
        format!(
            "a torque limit is a finite number > 0 (N·m, joint {}): the commanded torque is clamped to ±limit; leave torque_limit out for no clamp",
            joint + 1
        ),
    ))
}

/// A gain at `path`: finite, >= 0 (its value, both bounds, and less its
/// tolerance, so that no corner builds a negative gain), lo <= hi, a
/// tolerance >= 0. `written` is the entry as the file gives it (None for a
/// problem built in code).
fn check_gain(
    path: &str,
    key: Key,
    joint: usize,
    param: &Param,
    written: Option<&toml::Value>,
) -> Result<(), ProblemError> {
    let name = gain_name(key, joint);
    let unit = key.unit();
    let whole = || written.map_or_else(|| dh::param_toml(param), |v| v.to_string());
    let lowest = match *param {
        Param::Fixed { value, .. } => {
            if !(value.is_finite() && value >= 0.0) {
                return Err(ProblemError::invalid(
                    path,
                    whole(),
                    format!("a gain is a finite number >= 0 ({name}, {unit})"),
                ));
            }
            value
        }
        Param::Design { bounds, .. } => {
            let bounds_path = format!("{path}.bounds");
            let shown_bounds = written
                .and_then(|v| v.get("bounds"))
                .map_or_else(|| dh::toml_list(&bounds), |v| v.to_string());
            if !(bounds[0].is_finite() && bounds[1].is_finite()) {
                return Err(ProblemError::invalid(
                    bounds_path,
                    shown_bounds,
                    format!("a gain's bounds are finite ({name}, {unit})"),
                ));
            }
            if bounds[0] > bounds[1] {
                return Err(ProblemError::invalid(
                    bounds_path,
                    shown_bounds,
                    "min must not exceed max",
                ));
            }
            if bounds[0] < 0.0 {
                return Err(ProblemError::invalid(
                    bounds_path,
                    shown_bounds,
                    format!("a gain's bounds are >= 0 ({name}, {unit}): make the lower bound 0 or more"),
                ));
            }
            bounds[0]
        }
    };
    let tolerance = param.tolerance();
    if !(tolerance.is_finite() && tolerance >= 0.0) {
        return Err(ProblemError::invalid(
            format!("{path}.tolerance"),
            written
                .and_then(|v| v.get("tolerance"))
                .map_or_else(|| shown(tolerance), |v| v.to_string()),
            format!("a tolerance is a finite ±3σ half-width >= 0 ({unit})"),
        ));
    }
    if lowest - tolerance < 0.0 {
        return Err(ProblemError::invalid(
            path,
            whole(),
            format!(
                "{name} less its tolerance is {}: a corner would build a negative gain; make the tolerance at most {} {unit}{}",
                shown(lowest - tolerance),
                shown(lowest),
                if param.is_design() { " (the lower bound) or raise the lower bound" } else { "" }
            ),
        ));
    }
    Ok(())
}

/// Reads `[simulation] substeps` at `path`: a whole number 1 …
/// [`MAX_SUBSTEPS`].
pub(crate) fn read_substeps(path: &str, value: &toml::Value) -> Result<u32, ProblemError> {
    match value {
        toml::Value::Integer(n) => {
            let n = *n;
            if (1..=i64::from(MAX_SUBSTEPS)).contains(&n) {
                Ok(n as u32)
            } else {
                Err(substeps_out_of_range(path, n))
            }
        }
        other => Err(ProblemError::invalid(
            path,
            other,
            format!(
                "must be a whole number of integration steps per period, 1 to {MAX_SUBSTEPS} (written without a decimal point)"
            ),
        )),
    }
}

fn substeps_out_of_range(path: &str, n: impl std::fmt::Display) -> ProblemError {
    ProblemError::invalid(
        path,
        n,
        format!(
            "the integration steps per period are 1 (one step of dt, the default) to {MAX_SUBSTEPS}; for a finer step choose a smaller simulation.dt as well"
        ),
    )
}

/// `substeps` of the planar schema, through serde.
pub(crate) fn deserialize_substeps<'de, D: serde::Deserializer<'de>>(deserializer: D) -> Result<u32, D::Error> {
    use serde::Deserialize;
    let value = toml::Value::deserialize(deserializer)?;
    read_substeps("simulation.substeps", &value).map_err(|e| serde::de::Error::custom(reason(e)))
}

/// `substeps` of a problem built in code: 1 … [`MAX_SUBSTEPS`].
pub(crate) fn check_substeps(substeps: u32) -> Result<(), ProblemError> {
    if (1..=MAX_SUBSTEPS).contains(&substeps) {
        Ok(())
    } else {
        Err(substeps_out_of_range("simulation.substeps", substeps))
    }
}

/// `[task] settle`: a finite hold time >= 0, s.
pub(crate) fn check_settle(settle: f64) -> Result<(), ProblemError> {
    if settle.is_finite() && settle >= 0.0 {
        Ok(())
    } else {
        Err(ProblemError::invalid(
            "task.settle",
            shown(settle),
            "a hold time at the destination is a finite number >= 0 (s; 0, the default, is no hold)",
        ))
    }
}

/// The work of one simulation: `N + M = round(Tg/dt) + round(settle/dt)`
/// periods, at most [`MAX_STEPS`] (the commanded torque and the
/// disturbance are held per period), each of `substeps` integration steps,
/// at most [`MAX_INTEGRATION_STEPS`] in all. `N` alone is
/// [`crate::planar::check_steps`]'s.
pub(crate) fn check_work(duration: f64, settle: f64, dt: f64, substeps: u32) -> Result<(), ProblemError> {
    let motion = (duration / dt).round();
    let hold = (settle / dt).round();
    let periods = motion + hold;
    let grid = || {
        format!(
            "round(Tg/dt) + round(settle/dt) = {} + {} = {} periods (task.duration = {} s, task.settle = {} s, simulation.dt = {} s)",
            shown(motion),
            shown(hold),
            shown(periods),
            shown(duration),
            shown(settle),
            shown(dt)
        )
    };
    if periods.is_nan() || periods > MAX_STEPS as f64 {
        return Err(ProblemError::invalid(
            "task.settle",
            shown(settle),
            format!(
                "{} is more than the {MAX_STEPS} one simulation may take; shorten task.settle or task.duration, or choose a larger dt",
                grid()
            ),
        ));
    }
    let work = periods * f64::from(substeps);
    if work > MAX_INTEGRATION_STEPS as f64 {
        let most = (MAX_INTEGRATION_STEPS as f64 / periods).floor();
        return Err(ProblemError::invalid(
            "simulation.substeps",
            substeps,
            format!(
                "{} × {substeps} substeps = {} integration steps per simulation, more than the {MAX_INTEGRATION_STEPS} one simulation may take; lower simulation.substeps (at most {} here), or shorten task.duration or task.settle",
                grid(),
                shown(work),
                shown(most)
            ),
        ));
    }
    Ok(())
}
