//! How a candidate's robustness is estimated and scored: the problem file's
//! `[robust]` section (for either kind of arm) and the redraw rule of
//! `[disturbance] common_random_numbers`.
//!
//! A candidate's cost takes `runs × replicates` simulations: the runs are
//! the points of the tolerance space the estimator picks (the orthogonal
//! array's corners, all 2^k corners, or N samples of N(nominal, (t/3)²)), and
//! each run is simulated under `replicates` torque-disturbance realisations.
//! The objective reduces the simulations' final errors to one number.

use std::fmt::Write as _;

use serde::Serialize;

use crate::ProblemError;

/// Which points of the tolerance space a cost simulates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimator {
    /// The orthogonal array of docs/model.md §2/§7 (L8 for the planar arm; the
    /// smallest two-level array for the factor count of a DH chain), levels
    /// nominal ± t. The study's, and the default.
    Oa,
    /// All 2^k corners nominal ± t.
    FullFactorial,
    /// N independent samples of N(nominal, (t/3)²).
    Mc,
    /// A Latin hypercube of N points over the same normal margins.
    Lhs,
    /// N scrambled Sobol' points through the normal quantile (N a power of
    /// two).
    Sobol,
}

impl Estimator {
    pub const ALL: [Estimator; 5] = [
        Estimator::Oa,
        Estimator::FullFactorial,
        Estimator::Mc,
        Estimator::Lhs,
        Estimator::Sobol,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Estimator::Oa => "oa",
            Estimator::FullFactorial => "full-factorial",
            Estimator::Mc => "mc",
            Estimator::Lhs => "lhs",
            Estimator::Sobol => "sobol",
        }
    }

    pub fn from_name(name: &str) -> Option<Estimator> {
        Estimator::ALL.into_iter().find(|e| e.name() == name)
    }

    /// Whether the runs are N samples of the tolerance distribution (so `samples`
    /// sets N and a quantile means something).
    pub fn is_sampling(self) -> bool {
        matches!(self, Estimator::Mc | Estimator::Lhs | Estimator::Sobol)
    }
}

impl std::fmt::Display for Estimator {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What one number a cost is, of the simulations' final errors e_i.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "name", rename_all = "kebab-case")]
pub enum Objective {
    /// mean e (the study's).
    Mean,
    /// mean e + k·s, s the sample standard deviation (n − 1).
    #[serde(rename = "mean+ks")]
    MeanKs { k: f64 },
    /// max e.
    Max,
    /// The q-quantile of e (type 7); sampling estimators only.
    Quantile { q: f64 },
    /// Taguchi's smaller-the-better S/N = −10·log10(mean e²), dB; minimised
    /// as mean e² (m²).
    Sn,
}

impl Objective {
    pub const NAMES: [&'static str; 5] = ["mean", "mean+ks", "max", "quantile", "sn"];

    pub fn name(&self) -> &'static str {
        match self {
            Objective::Mean => "mean",
            Objective::MeanKs { .. } => "mean+ks",
            Objective::Max => "max",
            Objective::Quantile { .. } => "quantile",
            Objective::Sn => "sn",
        }
    }

    /// The objective as a user reads it: `mean`, `mean+3s`, `quantile 0.9`.
    pub fn label(&self) -> String {
        match self {
            Objective::MeanKs { k } => format!("mean+{k}s"),
            Objective::Quantile { q } => format!("quantile {q}"),
            other => other.name().to_string(),
        }
    }

    /// The unit of the minimised value.
    pub fn unit(&self) -> &'static str {
        match self {
            Objective::Sn => "m²",
            _ => "m",
        }
    }
}

/// When the disturbance realisations (and the sampling estimators' points)
/// are drawn anew.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Redraw {
    /// `common_random_numbers = true` (default): every candidate of a run
    /// sees the same draw (draw 0), so the cost is a function of design and
    /// seed.
    Never,
    /// `"per-generation"`: draw g for every candidate of generation g (the
    /// initial population is generation 0).
    PerGeneration,
    /// `false`: each evaluation draws its own (draw = its place in the run,
    /// 1, 2, …).
    PerEvaluation,
}

impl Redraw {
    /// The TOML value of `common_random_numbers`.
    pub fn to_toml(self) -> &'static str {
        match self {
            Redraw::Never => "true",
            Redraw::PerGeneration => "\"per-generation\"",
            Redraw::PerEvaluation => "false",
        }
    }

    /// Reads `common_random_numbers` (`field` names it in errors).
    pub fn from_toml(field: &str, value: &toml::Value) -> Result<Redraw, ProblemError> {
        match value {
            toml::Value::Boolean(true) => Ok(Redraw::Never),
            toml::Value::Boolean(false) => Ok(Redraw::PerEvaluation),
            toml::Value::String(s) if s == "per-generation" => Ok(Redraw::PerGeneration),
            other => Err(ProblemError::invalid(
                field,
                other,
                "must be true (one draw for the whole run), false (a draw per evaluation) or \"per-generation\"",
            )),
        }
    }
}

impl Serialize for Redraw {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self {
            Redraw::Never => serializer.serialize_bool(true),
            Redraw::PerEvaluation => serializer.serialize_bool(false),
            Redraw::PerGeneration => serializer.serialize_str("per-generation"),
        }
    }
}

impl<'de> serde::Deserialize<'de> for Redraw {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Redraw, D::Error> {
        let value = toml::Value::deserialize(deserializer)?;
        // The reason alone: serde places it at its key, and the planar
        // reader names the key and the value.
        Redraw::from_toml("disturbance.common_random_numbers", &value).map_err(|e| match e {
            ProblemError::Invalid { reason, .. } => serde::de::Error::custom(reason),
            other => serde::de::Error::custom(other),
        })
    }
}

/// Samples a sampling estimator takes when `samples` is not given: the L8's
/// eight runs.
pub const DEFAULT_SAMPLES: u32 = 8;

/// Most simulations one cost may take (`runs × replicates`), and the most
/// points a Sobol' sequence gives here.
pub const MAX_SIMULATIONS: usize = 1 << 16;

/// Most noise factors a full factorial takes (2^16 corners).
pub const MAX_FULL_FACTORIAL_FACTORS: usize = 16;

/// The runs of the orthogonal array docs/model.md §2/§7 picks for `factors` noise
/// factors: L1 (the nominal run) without factors, else the smallest 2^p
/// whose 2^(p−1) odd-weight columns hold them (L8 for the planar arm's 4).
pub fn array_runs(factors: usize) -> usize {
    if factors == 0 {
        1
    } else {
        2 * factors.next_power_of_two()
    }
}

/// The `[robust]` section.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Robust {
    pub estimator: Estimator,
    /// N, for the sampling estimators (default [`DEFAULT_SAMPLES`]); None for
    /// the arrays, whose runs are fixed.
    pub samples: Option<u32>,
    /// R disturbance realisations per run; default 1 (the study).
    pub replicates: u32,
    pub objective: Objective,
}

impl Default for Robust {
    fn default() -> Self {
        Robust {
            estimator: Estimator::Oa,
            samples: None,
            replicates: 1,
            objective: Objective::Mean,
        }
    }
}

const KEYS: &str = "estimator, samples, replicates, objective, k, q";

impl Robust {
    /// Reads a `[robust]` section (None: the defaults); `factors` is the
    /// problem's noise-factor count, which bounds the full factorial.
    pub fn from_toml(section: Option<&toml::Value>, factors: usize) -> Result<Robust, ProblemError> {
        let table = match section {
            None => return Ok(Robust::default()),
            Some(toml::Value::Table(t)) => t,
            Some(other) => return Err(ProblemError::invalid("[robust]", other, "must be a section (a table)")),
        };
        if let Some(key) = table
            .keys()
            .find(|k| !KEYS.split(", ").any(|known| known == k.as_str()))
        {
            return Err(ProblemError::invalid(
                format!("robust.{key}"),
                &table[key.as_str()],
                format!("is not a key of [robust]; its keys are {KEYS}"),
            ));
        }
        let text = |key: &str| -> Result<Option<&str>, ProblemError> {
            match table.get(key) {
                None => Ok(None),
                Some(toml::Value::String(s)) => Ok(Some(s.as_str())),
                Some(other) => Err(ProblemError::invalid(
                    format!("robust.{key}"),
                    other,
                    "must be a string",
                )),
            }
        };
        let count = |key: &str| -> Result<Option<i64>, ProblemError> {
            match table.get(key) {
                None => Ok(None),
                Some(toml::Value::Integer(n)) => Ok(Some(*n)),
                Some(other) => Err(ProblemError::invalid(
                    format!("robust.{key}"),
                    other,
                    "must be a whole number",
                )),
            }
        };
        let number = |key: &str| -> Result<Option<f64>, ProblemError> {
            match table.get(key) {
                None => Ok(None),
                Some(toml::Value::Float(x)) => Ok(Some(*x)),
                Some(toml::Value::Integer(n)) => Ok(Some(*n as f64)),
                Some(other) => Err(ProblemError::invalid(
                    format!("robust.{key}"),
                    other,
                    "must be a number",
                )),
            }
        };
        let estimator = match text("estimator")? {
            None => Estimator::Oa,
            Some(name) => Estimator::from_name(name).ok_or_else(|| {
                ProblemError::invalid(
                    "robust.estimator",
                    format!("{name:?}"),
                    format!(
                        "the estimators are {}",
                        Estimator::ALL.map(|e| format!("{:?}", e.name())).join(", ")
                    ),
                )
            })?,
        };
        let samples = count("samples")?
            .map(|n| {
                u32::try_from(n).map_err(|_| ProblemError::invalid("robust.samples", n, "must be a whole number >= 2"))
            })
            .transpose()?;
        let replicates = match count("replicates")? {
            None => 1,
            Some(r) => u32::try_from(r)
                .ok()
                .filter(|&r| r >= 1)
                .ok_or_else(|| ProblemError::invalid("robust.replicates", r, "must be a whole number >= 1"))?,
        };
        let (k, q) = (number("k")?, number("q")?);
        let objective = match text("objective")?.unwrap_or("mean") {
            "mean" => Objective::Mean,
            "mean+ks" => Objective::MeanKs {
                k: k.ok_or_else(|| {
                    ProblemError::invalid(
                        "robust.objective",
                        "\"mean+ks\"",
                        "needs k, the weight of the standard deviation (e.g. k = 3)",
                    )
                })?,
            },
            "max" => Objective::Max,
            "quantile" => Objective::Quantile {
                q: q.ok_or_else(|| {
                    ProblemError::invalid(
                        "robust.objective",
                        "\"quantile\"",
                        "needs q, the quantile's level in (0, 1) (e.g. q = 0.9)",
                    )
                })?,
            },
            "sn" => Objective::Sn,
            other => {
                return Err(ProblemError::invalid(
                    "robust.objective",
                    format!("{other:?}"),
                    format!(
                        "the objectives are {}",
                        Objective::NAMES.map(|n| format!("{n:?}")).join(", ")
                    ),
                ))
            }
        };
        if let (Some(k), false) = (k, matches!(objective, Objective::MeanKs { .. })) {
            return Err(ProblemError::invalid(
                "robust.k",
                k,
                "is read only with objective = \"mean+ks\"",
            ));
        }
        if let (Some(q), false) = (q, matches!(objective, Objective::Quantile { .. })) {
            return Err(ProblemError::invalid(
                "robust.q",
                q,
                "is read only with objective = \"quantile\"",
            ));
        }
        let robust = Robust {
            estimator,
            samples: samples.or(estimator.is_sampling().then_some(DEFAULT_SAMPLES)),
            replicates,
            objective,
        };
        robust.validate(factors)?;
        Ok(robust)
    }

    /// Checks the section against itself and the problem's noise-factor
    /// count; the error names the key and the value.
    pub fn validate(&self, factors: usize) -> Result<(), ProblemError> {
        if let Some(n) = self.samples.filter(|&n| n as usize > MAX_SIMULATIONS) {
            return Err(ProblemError::invalid(
                "robust.samples",
                n,
                format!("at most {MAX_SIMULATIONS} samples per candidate"),
            ));
        }
        match (self.estimator.is_sampling(), self.samples) {
            (false, Some(n)) => {
                return Err(ProblemError::invalid(
                    "robust.samples",
                    n,
                    format!(
                        "the {} estimator's runs are fixed by its array; use a sampling estimator (mc, lhs, sobol) to choose N, or replicates to simulate each run more often",
                        self.estimator
                    ),
                ))
            }
            (true, None) => return Err(ProblemError::invalid("robust.samples", "none", "a sampling estimator needs N")),
            (true, Some(n)) if n < 2 => {
                return Err(ProblemError::invalid(
                    "robust.samples",
                    n,
                    "a sampling estimator needs N >= 2 samples",
                ))
            }
            (true, Some(n)) if self.estimator == Estimator::Sobol && !n.is_power_of_two() => {
                return Err(ProblemError::invalid(
                    "robust.samples",
                    n,
                    format!(
                        "a Sobol' sample is balanced only at a power of two: use {} or {}",
                        n.next_power_of_two() / 2,
                        n.next_power_of_two()
                    ),
                ))
            }
            _ => {}
        }
        if self.estimator == Estimator::FullFactorial && factors > MAX_FULL_FACTORIAL_FACTORS {
            return Err(ProblemError::invalid(
                "robust.estimator",
                "\"full-factorial\"",
                format!(
                    "{factors} noise factors would make 2^{factors} corners; a full factorial takes at most {MAX_FULL_FACTORIAL_FACTORS} factors"
                ),
            ));
        }
        match self.objective {
            Objective::MeanKs { k } if !k.is_finite() || k < 0.0 => {
                return Err(ProblemError::invalid("robust.k", k, "must be a finite number >= 0"))
            }
            Objective::Quantile { q } if !(q > 0.0 && q < 1.0) => {
                return Err(ProblemError::invalid("robust.q", q, "a quantile's level must lie in (0, 1)"))
            }
            Objective::Quantile { .. } if !self.estimator.is_sampling() => {
                return Err(ProblemError::invalid(
                    "robust.objective",
                    "\"quantile\"",
                    format!(
                        "a quantile of the {} estimator's corners is no quantile of the error's distribution; use estimator = \"mc\", \"lhs\" or \"sobol\"",
                        self.estimator
                    ),
                ))
            }
            _ => {}
        }
        let runs = self.runs(factors, array_runs(factors));
        let simulations = runs.saturating_mul(self.replicates as usize);
        if simulations > MAX_SIMULATIONS {
            return Err(ProblemError::invalid(
                "robust.replicates",
                self.replicates,
                format!(
                    "{runs} runs × {} replicates = {simulations} simulations per candidate; at most {MAX_SIMULATIONS}",
                    self.replicates
                ),
            ));
        }
        Ok(())
    }

    /// The runs (points of the tolerance space) one cost takes, given the
    /// problem's noise-factor count and the runs of its orthogonal array.
    pub fn runs(&self, factors: usize, array_runs: usize) -> usize {
        match self.estimator {
            Estimator::Oa => array_runs,
            Estimator::FullFactorial => 1usize << factors.min(MAX_FULL_FACTORIAL_FACTORS),
            _ => self.samples.unwrap_or(DEFAULT_SAMPLES) as usize,
        }
    }

    /// The section as TOML lines (after a `[robust]` header), read back by
    /// [`Robust::from_toml`].
    pub fn to_toml(&self) -> String {
        let mut t = String::new();
        let _ = writeln!(t, "estimator = \"{}\"", self.estimator);
        if let Some(n) = self.samples {
            let _ = writeln!(t, "samples = {n}");
        }
        let _ = writeln!(t, "replicates = {}", self.replicates);
        let _ = writeln!(t, "objective = \"{}\"", self.objective.name());
        match self.objective {
            Objective::MeanKs { k } => {
                let _ = writeln!(t, "k = {k:?}");
            }
            Objective::Quantile { q } => {
                let _ = writeln!(t, "q = {q:?}");
            }
            _ => {}
        }
        t
    }

    /// The section as a TOML table (for result.json and the planar schema).
    pub fn to_table(&self) -> toml::Table {
        toml::from_str(&self.to_toml()).unwrap_or_default()
    }
}

impl Serialize for Robust {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.to_table().serialize(serializer)
    }
}

/// The planar arm's four noise factors (l1, l2, m1, m2) bound the full
/// factorial of a `[robust]` read through serde.
impl<'de> serde::Deserialize<'de> for Robust {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Robust, D::Error> {
        let value = toml::Value::deserialize(deserializer)?;
        Robust::from_toml(Some(&value), 4).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str, factors: usize) -> Result<Robust, ProblemError> {
        let table: toml::Table = toml::from_str(text).unwrap();
        Robust::from_toml(table.get("robust"), factors)
    }

    #[test]
    fn no_section_is_the_study_l8_mean() {
        assert_eq!(read("", 4).unwrap(), Robust::default());
        assert_eq!(Robust::default().runs(4, 8), 8);
    }

    #[test]
    fn every_section_round_trips_through_its_toml() {
        for text in [
            "[robust]\nestimator = \"sobol\"\nsamples = 64\nobjective = \"quantile\"\nq = 0.9\n",
            "[robust]\nestimator = \"lhs\"\nreplicates = 3\nobjective = \"mean+ks\"\nk = 2.5\n",
            "[robust]\nestimator = \"full-factorial\"\nobjective = \"sn\"\n",
            "[robust]\nestimator = \"mc\"\n",
        ] {
            let robust = read(text, 4).unwrap();
            let again = Robust::from_toml(Some(&toml::Value::Table(robust.to_table())), 4).unwrap();
            assert_eq!(again, robust, "{text}");
        }
        assert_eq!(read("[robust]\nestimator = \"mc\"\n", 4).unwrap().samples, Some(8));
    }

    #[test]
    fn the_runs_are_the_estimators() {
        let ff = read("[robust]\nestimator = \"full-factorial\"\nreplicates = 2\n", 4).unwrap();
        assert_eq!(ff.runs(4, 8), 16);
        let mc = read("[robust]\nestimator = \"mc\"\nsamples = 40\n", 4).unwrap();
        assert_eq!(mc.runs(4, 8), 40);
    }

    #[test]
    fn bad_sections_name_the_key_and_the_value() {
        let cases = [
            ("estimator = \"latin\"", "robust.estimator = \"latin\""),
            ("objective = \"median\"", "robust.objective = \"median\""),
            ("estimator = \"mc\"\nsamples = 1", "robust.samples = 1"),
            ("estimator = \"mc\"\nsamples = -4", "robust.samples = -4"),
            ("estimator = \"sobol\"\nsamples = 48", "robust.samples = 48"),
            ("estimator = \"mc\"\nobjective = \"quantile\"\nq = 1.0", "robust.q = 1"),
            ("estimator = \"mc\"\nobjective = \"quantile\"\nq = 0.0", "robust.q = 0"),
            ("replicates = 0", "robust.replicates = 0"),
            ("objective = \"quantile\"\nq = 0.9", "robust.objective = \"quantile\""),
            (
                "estimator = \"full-factorial\"\nobjective = \"quantile\"\nq = 0.9",
                "robust.objective = \"quantile\"",
            ),
            ("samples = 16", "robust.samples = 16"),
            ("objective = \"mean+ks\"", "robust.objective = \"mean+ks\""),
            ("objective = \"mean+ks\"\nk = -1", "robust.k = -1"),
            ("k = 3", "robust.k = 3"),
            ("estimators = \"mc\"", "robust.estimators"),
            (
                "estimator = \"mc\"\nsamples = 65536\nreplicates = 2",
                "robust.replicates = 2",
            ),
            (
                "estimator = \"sobol\"\nsamples = 3000000000",
                "robust.samples = 3000000000",
            ),
            ("estimator = \"mc\"\nsamples = 100000", "robust.samples = 100000"),
            ("replicates = 8193", "robust.replicates = 8193"),
        ];
        for (body, expected) in cases {
            let e = read(&format!("[robust]\n{body}\n"), 4).unwrap_err().to_string();
            assert!(e.contains(expected), "{body:?} gave {e:?}");
        }
        let e = read("[robust]\nestimator = \"full-factorial\"\n", 17)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("robust.estimator = \"full-factorial\"") && e.contains("2^17"),
            "{e}"
        );
    }

    #[test]
    fn common_random_numbers_reads_all_three_rules() {
        for (text, rule) in [
            ("true", Redraw::Never),
            ("false", Redraw::PerEvaluation),
            ("\"per-generation\"", Redraw::PerGeneration),
        ] {
            let value: toml::Table = toml::from_str(&format!("x = {text}")).unwrap();
            assert_eq!(Redraw::from_toml("x", &value["x"]).unwrap(), rule);
            assert_eq!(rule.to_toml(), text);
        }
        let value: toml::Table = toml::from_str("x = \"sometimes\"").unwrap();
        let e = Redraw::from_toml("disturbance.common_random_numbers", &value["x"]).unwrap_err();
        assert!(
            e.to_string()
                .contains("disturbance.common_random_numbers = \"sometimes\""),
            "{e}"
        );
    }
}
