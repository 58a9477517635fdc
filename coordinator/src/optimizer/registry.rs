//! The list of optimizers turned into what the rest of robopt needs: the
//! kind a user picks (`--optimizer`, with each one's reference in
//! `--help`), its name in results, its minimum population, building it
//! from its settings, and the snapshot that checkpoints it. Every entry
//! comes from the optimizer's own [`Algorithm`](super::Algorithm) facts.

use serde::de::DeserializeOwned;

use super::{Algorithm, Start};

/// Settings as the user gave them (`--setting KEY=VALUE`), before the
/// optimizer reads them into its own type.
pub type SettingsTable = toml::Table;

/// Parses `KEY=VALUE` pairs; VALUE is a TOML value (a number, `true`, a
/// quoted string) or else taken as a string.
pub fn parse_settings(pairs: &[String]) -> Result<SettingsTable, String> {
    let mut table = SettingsTable::new();
    for pair in pairs {
        let Some((key, value)) = pair.split_once('=') else {
            return Err(format!("--setting {pair:?}: expected KEY=VALUE, e.g. --setting cr=0.9"));
        };
        let key = key.trim();
        if key.is_empty() {
            return Err(format!("--setting {pair:?}: the key is empty"));
        }
        let value = value.trim();
        let parsed = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| toml::Value::String(value.to_string()));
        if table.insert(key.to_string(), parsed).is_some() {
            return Err(format!("--setting {key}: given twice"));
        }
    }
    Ok(table)
}

/// `A`'s settings from `given` (defaults for what is not given), checked.
pub fn settings_of<A: Algorithm>(given: &SettingsTable) -> Result<A::Settings, String> {
    // Whether from --setting, the problem file's [optimizer] or Python's
    // `settings`: named by the optimizer, not by one of those.
    let refused = |e: String| format!("settings of optimizer {}: {e}", A::NAME);
    let settings: A::Settings = read(given).map_err(refused)?;
    A::check(&settings).map_err(refused)?;
    Ok(settings)
}

fn read<T: DeserializeOwned>(given: &SettingsTable) -> Result<T, String> {
    toml::Value::Table(given.clone())
        .try_into()
        .map_err(|e: toml::de::Error| e.to_string().trim_end().replace('\n', " "))
}

/// A fresh `A` from the user's settings.
pub fn build<A: Algorithm>(given: &SettingsTable, start: Start) -> Result<A, String> {
    Ok(A::new(settings_of::<A>(given)?, start))
}

/// `optimizers! { De => de::DifferentialEvolution, … }`: one line per
/// optimizer, its variant and its file and type.
macro_rules! optimizers {
    ($($variant:ident => $module:ident :: $ty:ident),+ $(,)?) => {
        $(
            mod $module;
            pub use $module::$ty;
        )+

        /// The optimizers a user can pick.
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        pub enum OptimizerKind {
            $($variant,)+
        }

        impl OptimizerKind {
            /// Every optimizer, in the order of the list.
            pub const ALL: &'static [OptimizerKind] = &[$(OptimizerKind::$variant,)+];

            pub fn name(self) -> &'static str {
                match self {
                    $(OptimizerKind::$variant => <$ty as Algorithm>::NAME,)+
                }
            }

            /// One line, with the reference.
            pub fn about(self) -> &'static str {
                match self {
                    $(OptimizerKind::$variant => <$ty as Algorithm>::ABOUT,)+
                }
            }

            /// The smallest population the method works with.
            pub fn minimum_population(self) -> usize {
                match self {
                    $(OptimizerKind::$variant => <$ty as Algorithm>::MINIMUM_POPULATION,)+
                }
            }

            /// The initial population when the user names none.
            pub fn default_population(self, dimension: usize) -> usize {
                match self {
                    $(OptimizerKind::$variant => <$ty as Algorithm>::default_population(dimension),)+
                }
            }

            /// The kind called `name`.
            pub fn from_name(name: &str) -> Option<OptimizerKind> {
                OptimizerKind::ALL.iter().copied().find(|k| k.name() == name)
            }

            /// Checks `given` against this optimizer's settings.
            pub fn check_settings(self, given: &registry::SettingsTable) -> Result<(), String> {
                match self {
                    $(OptimizerKind::$variant => registry::settings_of::<$ty>(given).map(|_| ()),)+
                }
            }

            /// A fresh optimizer from `start`, with `given` settings
            /// (defaults for the rest).
            pub fn build(self, given: &registry::SettingsTable, start: Start) -> Result<OptimizerSnapshot, String> {
                match self {
                    $(OptimizerKind::$variant => Ok(OptimizerSnapshot::$variant(
                        registry::build::<$ty>(given, start)?,
                    )),)+
                }
            }
        }

        impl std::fmt::Display for OptimizerKind {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl serde::Serialize for OptimizerKind {
            fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
                serializer.serialize_str(self.name())
            }
        }

        impl<'de> serde::Deserialize<'de> for OptimizerKind {
            fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
                let name = <String as serde::Deserialize>::deserialize(deserializer)?;
                OptimizerKind::from_name(&name)
                    .ok_or_else(|| serde::de::Error::custom(format!("unknown optimizer {name:?}")))
            }
        }

        impl clap::ValueEnum for OptimizerKind {
            fn value_variants<'a>() -> &'a [Self] {
                OptimizerKind::ALL
            }

            fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
                Some(clap::builder::PossibleValue::new(self.name()).help(self.about()))
            }
        }

        /// An optimizer with its whole state (settings, population, random
        /// generator), so a run can be checkpointed between generations and
        /// continued bit for bit.
        #[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
        pub enum OptimizerSnapshot {
            $($variant($ty),)+
        }

        impl OptimizerSnapshot {
            pub fn as_optimizer(&mut self) -> &mut dyn Optimizer {
                match self {
                    $(OptimizerSnapshot::$variant(o) => o,)+
                }
            }

            pub fn kind(&self) -> OptimizerKind {
                match self {
                    $(OptimizerSnapshot::$variant(_) => OptimizerKind::$variant,)+
                }
            }

            /// The settings it runs with, for result.json.
            pub fn settings_json(&self) -> serde_json::Value {
                match self {
                    $(OptimizerSnapshot::$variant(o) => {
                        serde_json::to_value(<$ty as Algorithm>::settings(o)).unwrap_or_default()
                    })+
                }
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::super::{optimizer_rng, test_problems, OptimizerKind};
    use super::*;

    #[test]
    fn every_optimizer_is_found_by_its_name_and_serialised_as_it() {
        for &kind in OptimizerKind::ALL {
            assert_eq!(OptimizerKind::from_name(kind.name()), Some(kind));
            let json = serde_json::to_string(&kind).unwrap();
            assert_eq!(json, format!("{:?}", kind.name()));
            assert_eq!(serde_json::from_str::<OptimizerKind>(&json).unwrap(), kind);
            assert!(kind.minimum_population() >= 2 && !kind.about().is_empty());
            assert!(
                kind.check_settings(&SettingsTable::new()).is_ok(),
                "{kind}: defaults must pass"
            );
        }
        assert!(serde_json::from_str::<OptimizerKind>("\"cmaes-x\"").is_err());
    }

    #[test]
    fn settings_are_read_by_key_and_refused_by_key_and_value() {
        let given = parse_settings(&["cr=0.9".to_string(), "f = 0.5".to_string()]).unwrap();
        let bounds = test_problems::cube(2, 0.0, 1.0);
        let mut rng = optimizer_rng(1);
        let initial = (0..4).map(|_| bounds.sample(&mut rng)).collect();
        let start = Start {
            bounds,
            initial,
            rng,
            budget_nof: 40,
        };
        let snapshot = OptimizerKind::De.build(&given, start).unwrap();
        assert_eq!(snapshot.settings_json(), serde_json::json!({"f": 0.5, "cr": 0.9}));
        assert_eq!(snapshot.kind(), OptimizerKind::De);
        for (pairs, expected) in [
            (vec!["cr=1.5"], "cr = 1.5"),
            (vec!["x=1"], "unknown field `x`"),
            (vec!["f=fast"], "string \"fast\", expected f64 in `f`"),
            (vec!["cr"], "expected KEY=VALUE"),
            (vec!["cr=0.1", "cr=0.2"], "given twice"),
        ] {
            let pairs: Vec<String> = pairs.into_iter().map(String::from).collect();
            let e = parse_settings(&pairs)
                .and_then(|given| OptimizerKind::De.check_settings(&given))
                .unwrap_err();
            assert!(e.contains(expected), "{pairs:?}: {e}");
        }
        let ga = parse_settings(&["mutation_probability=2".to_string()]).unwrap();
        assert!(OptimizerKind::Ga
            .check_settings(&ga)
            .unwrap_err()
            .contains("mutation_probability = 2"));
    }
}
