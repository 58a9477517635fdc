//! A problem of either kind: the study's planar 2R arm (`[arm] kind =
//! "planar-2r"`, the default, docs/model.md §2–§5) or any serial arm in DH
//! parameters (`kind = "dh"`, docs/model.md §7). Read from a file, validated, and
//! written back in the same schema (for results, checkpoints and the
//! workers, which read it as if from a file).

use std::path::Path;

use crate::control::{Control, ErrorMeasure, Integrator};
use crate::dh::DhProblem;
use crate::planar::PlanarProblem;
use crate::robust::Robust;
use crate::ProblemError;

#[derive(Debug, Clone, PartialEq)]
pub enum Problem {
    Planar(PlanarProblem),
    Dh(DhProblem),
}

/// The sections of a planar problem: each a table of keys (a list in their
/// place would be read field by field, by position).
const PLANAR_SECTIONS: [&str; 7] = [
    "task",
    "bounds",
    "tolerance",
    "disturbance",
    "simulation",
    "control",
    "robust",
];

/// Design variables a problem may have: as many as a work item of the pool
/// carries (five parameters of each of seven links).
pub const MAX_DESIGN_VARIABLES: usize = 35;

/// A planar problem from its document (without `[arm]`), validated: serde
/// reads every section but `[control]` and `[robust]`, which are read by
/// hand after it (`[control]` so that a refusal names its key path,
/// `[robust]` with the noise-factor count the gains change). A value of the
/// wrong type or length is named with the value as written, not only its
/// type.
pub(crate) fn planar_from_table(mut table: toml::Table) -> Result<PlanarProblem, ProblemError> {
    for (key, value) in &table {
        if PLANAR_SECTIONS.contains(&key.as_str()) && !value.is_table() {
            return Err(ProblemError::invalid(
                key.as_str(),
                value,
                format!("must be a section ([{key}] and its keys)"),
            ));
        }
    }
    // A DH file that lost its [arm] reads as planar: say what it lacks.
    let task = table.get("task").and_then(|t| t.as_table());
    if let Some(key) = ["start_q", "destination_q", "ik_seed"]
        .iter()
        .find(|k| task.is_some_and(|t| t.contains_key(**k)))
    {
        return Err(ProblemError::invalid(
            format!("task.{key}"),
            task.map(|t| &t[*key]).map(|v| v.to_string()).unwrap_or_default(),
            "a key of an arm described by its links: such a file needs [arm] kind = \"dh\" and its [[arm.link]] (without [arm] the arm is the planar 2R)",
        ));
    }
    let control = table.remove("control");
    let robust = table.remove("robust");
    let mut problem = planar_serde(table)?;
    problem.control = Control::from_toml(control.as_ref(), 2)?;
    problem.validate()?;
    problem.robust = Robust::from_toml(robust.as_ref(), problem.noise_factor_count())?;
    Ok(problem)
}

/// What serde reads of a planar document.
fn planar_serde(table: toml::Table) -> Result<PlanarProblem, ProblemError> {
    let document = toml::Value::Table(table);
    document.clone().try_into().map_err(|e: toml::de::Error| {
        let message = e.to_string();
        let message = message.trim_end();
        // serde's "…\nin `task.duration`": the key, and so its value.
        let located = message.rsplit_once("in `").and_then(|(reason, rest)| {
            let path = rest.strip_suffix('`')?;
            let value = path.split('.').try_fold(&document, |at, key| {
                let (name, index) = match key.split_once('[') {
                    Some((name, index)) => (name, index.trim_end_matches(']').parse::<usize>().ok()),
                    None => (key, None),
                };
                let at = at.get(name)?;
                match index {
                    Some(i) => at.get(i),
                    None => Some(at),
                }
            })?;
            Some(ProblemError::invalid(path, value, reason.trim_end()))
        });
        located.unwrap_or_else(|| ProblemError::Syntax {
            path: "<text>".into(),
            message: message.to_string(),
        })
    })
}

impl Default for Problem {
    fn default() -> Self {
        Problem::Planar(PlanarProblem::default())
    }
}

/// The kinds of arm, as `[arm] kind` names them.
pub const KINDS: [&str; 2] = ["planar-2r", "dh"];

impl Problem {
    /// Reads and validates a TOML problem file.
    pub fn from_file(path: &Path) -> Result<Problem, ProblemError> {
        let text = std::fs::read_to_string(path).map_err(|source| ProblemError::Unreadable {
            path: path.to_path_buf(),
            source,
        })?;
        Problem::from_toml(&text).map_err(|e| match e {
            ProblemError::Syntax { message, .. } => ProblemError::Syntax {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        })
    }

    /// Parses and validates a problem from TOML text; `[arm] kind` (default
    /// "planar-2r") says which schema the rest follows.
    pub fn from_toml(text: &str) -> Result<Problem, ProblemError> {
        let table: toml::Table = toml::from_str(text).map_err(|e| ProblemError::Syntax {
            path: "<text>".into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        Problem::from_table(table)
    }

    /// The problem of a parsed TOML document.
    pub fn from_table(mut table: toml::Table) -> Result<Problem, ProblemError> {
        let kind = match table.get("arm") {
            None => "planar-2r".to_string(),
            Some(toml::Value::Table(arm)) => match arm.get("kind") {
                None => "planar-2r".to_string(),
                Some(toml::Value::String(kind)) => kind.clone(),
                Some(other) => return Err(ProblemError::invalid("arm.kind", other, "must be a string")),
            },
            Some(other) => return Err(ProblemError::invalid("[arm]", other, "must be a section (a table)")),
        };
        match kind.as_str() {
            "planar-2r" => {
                // The planar arm is the study's; [arm] names it and holds
                // nothing else.
                if let Some(toml::Value::Table(arm)) = table.remove("arm") {
                    if let Some(key) = arm.keys().find(|k| *k != "kind") {
                        return Err(ProblemError::invalid(
                            format!("arm.{key}"),
                            &arm[key.as_str()],
                            "kind \"planar-2r\" has its lengths and masses in [bounds] and [tolerance]; use kind = \"dh\" to describe an arm by its links",
                        ));
                    }
                }
                Ok(Problem::Planar(planar_from_table(table)?))
            }
            "dh" => Ok(Problem::Dh(DhProblem::from_table(&table)?)),
            other => Err(ProblemError::invalid(
                "arm.kind",
                format!("{other:?}"),
                format!("the kinds of arm are {}", KINDS.map(|k| format!("{k:?}")).join(", ")),
            )),
        }
    }

    /// The problem as a TOML document in its own schema, defaults filled in;
    /// reading it gives the problem back.
    pub fn to_toml(&self) -> String {
        match self {
            Problem::Planar(p) => toml::to_string(p).unwrap_or_default(),
            Problem::Dh(p) => p.to_toml(),
        }
    }

    /// The problem as JSON (in result.json): the TOML schema as objects.
    pub fn to_json(&self) -> serde_json::Value {
        match self {
            Problem::Planar(p) => serde_json::to_value(p).unwrap_or_default(),
            Problem::Dh(p) => toml::from_str::<toml::Table>(&p.to_toml())
                .ok()
                .and_then(|t| serde_json::to_value(t).ok())
                .unwrap_or_default(),
        }
    }

    /// The problem a result.json holds, validated like a file.
    pub fn from_json(value: &serde_json::Value) -> Result<Problem, ProblemError> {
        let table: toml::Table = serde_json::from_value(value.clone()).map_err(|e| ProblemError::Syntax {
            path: "<json>".into(),
            message: e.to_string(),
        })?;
        Problem::from_table(table)
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Problem::Planar(_) => KINDS[0],
            Problem::Dh(_) => KINDS[1],
        }
    }

    pub fn planar(&self) -> Option<&PlanarProblem> {
        match self {
            Problem::Planar(p) => Some(p),
            Problem::Dh(_) => None,
        }
    }

    pub fn validate(&self) -> Result<(), ProblemError> {
        match self {
            Problem::Planar(p) => p.validate(),
            Problem::Dh(p) => p.validate(),
        }
    }

    /// `N = round(Tg/dt)`: the motion's periods.
    pub fn steps(&self) -> usize {
        match self {
            Problem::Planar(p) => p.steps(),
            Problem::Dh(p) => p.steps(),
        }
    }

    /// `M = round(settle/dt)`: the hold's periods at the destination after
    /// the motion (docs/model.md §8).
    pub fn hold_steps(&self) -> usize {
        match self {
            Problem::Planar(p) => p.hold_steps(),
            Problem::Dh(p) => p.hold_steps(),
        }
    }

    /// `N + M`: the periods one simulation takes.
    pub fn total_steps(&self) -> usize {
        self.steps() + self.hold_steps()
    }

    /// The controller's period, s (the integrator's step is
    /// `dt / substeps`).
    pub fn dt(&self) -> f64 {
        match self {
            Problem::Planar(p) => p.simulation.dt,
            Problem::Dh(p) => p.dt,
        }
    }

    /// `[control]`: open loop by default.
    pub fn control(&self) -> &Control {
        match self {
            Problem::Planar(p) => &p.control,
            Problem::Dh(p) => &p.control,
        }
    }

    /// `[simulation] integrator`.
    pub fn integrator(&self) -> Integrator {
        match self {
            Problem::Planar(p) => p.simulation.integrator,
            Problem::Dh(p) => p.integrator,
        }
    }

    /// `[simulation] substeps`: integration steps per period.
    pub fn substeps(&self) -> u32 {
        match self {
            Problem::Planar(p) => p.simulation.substeps,
            Problem::Dh(p) => p.substeps,
        }
    }

    /// `[task] settle`, s.
    pub fn settle(&self) -> f64 {
        match self {
            Problem::Planar(p) => p.task.settle,
            Problem::Dh(p) => p.task.settle,
        }
    }

    /// `[task] error`.
    pub fn error_measure(&self) -> ErrorMeasure {
        match self {
            Problem::Planar(p) => p.task.error,
            Problem::Dh(p) => p.task.error,
        }
    }

    /// Joints of the arm.
    pub fn joints(&self) -> usize {
        match self {
            Problem::Planar(_) => 2,
            Problem::Dh(p) => p.joints(),
        }
    }

    /// No tolerance (the gains' included) and no disturbance: one nominal
    /// simulation is the cost.
    pub fn is_deterministic(&self) -> bool {
        match self {
            Problem::Planar(p) => p.is_deterministic(),
            Problem::Dh(p) => p.is_deterministic(),
        }
    }

    /// When the disturbance realisations (and a sampling estimator's
    /// points) are drawn anew.
    pub fn redraw(&self) -> crate::Redraw {
        match self {
            Problem::Planar(p) => p.disturbance.common_random_numbers,
            Problem::Dh(p) => p.common_random_numbers,
        }
    }

    /// How the robust cost is estimated and scored.
    pub fn robust(&self) -> &crate::Robust {
        match self {
            Problem::Planar(p) => &p.robust,
            Problem::Dh(p) => &p.robust,
        }
    }

    /// Replaces the `[robust]` section (already validated for this
    /// problem's noise factors).
    pub fn set_robust(&mut self, robust: crate::Robust) {
        match self {
            Problem::Planar(p) => p.robust = robust,
            Problem::Dh(p) => p.robust = robust,
        }
    }

    /// The noise factors the estimators perturb: l1, l2, m1, m2 of the
    /// planar arm (always) and its toleranced gains; the toleranced
    /// parameters of a DH chain, gains included.
    pub fn noise_factor_count(&self) -> usize {
        match self {
            Problem::Planar(p) => p.noise_factor_count(),
            Problem::Dh(p) => p.noise_factors().len(),
        }
    }

    /// The noise factors' names, in their order: `l1, l2, m1, m2` of the
    /// planar arm, the toleranced parameters of a DH chain in key-major
    /// order; then the toleranced gains (all kp, then all kd).
    pub fn noise_factor_names(&self) -> Vec<String> {
        match self {
            Problem::Planar(p) => p.noise_factor_names(),
            Problem::Dh(p) => p.noise_factors().into_iter().map(|f| f.name).collect(),
        }
    }

    /// The design variables' names, units and bounds, in design-vector
    /// order (`l1, l2, m1, m2` for the planar arm; key-major `a…, d…,
    /// alpha…, theta…, m…` for a DH chain; then the gains that are design
    /// variables, all `kp…`, then all `kd…`).
    pub fn variables(&self) -> Vec<(String, &'static str, [f64; 2])> {
        match self {
            Problem::Planar(p) => {
                let (lo, hi) = p.bounds.as_box();
                crate::design::PARAMETERS
                    .iter()
                    .enumerate()
                    .map(|(i, (name, unit))| (name.to_string(), *unit, [lo[i], hi[i]]))
                    .chain(
                        p.control
                            .variables()
                            .into_iter()
                            .map(|v| (v.name, v.key.unit(), v.bounds)),
                    )
                    .collect()
            }
            Problem::Dh(p) => p
                .variables()
                .into_iter()
                .map(|v| (v.name, v.key.unit(), v.bounds))
                .collect(),
        }
    }

    /// The names of the design variables, in order.
    pub fn variable_names(&self) -> Vec<String> {
        self.variables().into_iter().map(|(name, ..)| name).collect()
    }
}

/// At most [`MAX_DESIGN_VARIABLES`] design variables (`names`, in order).
pub(crate) fn check_design_size(names: &[String]) -> Result<(), ProblemError> {
    if names.len() <= MAX_DESIGN_VARIABLES {
        return Ok(());
    }
    Err(ProblemError::invalid(
        "arm.link and control",
        format!("{} design variables ({})", names.len(), names.join(", ")),
        format!(
            "a design vector holds at most {MAX_DESIGN_VARIABLES} variables (what a work item of the pool carries); fix some parameters or gains at a value"
        ),
    ))
}

impl serde::Serialize for Problem {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            Problem::Planar(p) => p.serialize(serializer),
            Problem::Dh(_) => self.to_json().serialize(serializer),
        }
    }
}
