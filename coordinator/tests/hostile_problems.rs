//! Hostile problem files (issue 19, item 3): every example problem, the
//! built-in tasks and the `robopt init` template, mutated, read through the
//! function `--problem` is read with (`input::load_problem`), and the same
//! tables as JSON objects (`input::problem_from_json`, Python's dicts).
//!
//! Nothing may panic. A problem that is read validates, and a value read
//! in place of another is of a form the schema allows. A refusal names the
//! file; a refused value names its key and the value (as written, or a
//! rendering of it); a deleted key that was needed is named; an unknown key
//! is named; text that is not TOML is named by file, line and column. A few
//! mutated files go through `robopt cost` too: exit code 2, `robopt: ` and
//! the key on stderr, nothing on stdout.
//!
//! The refusals found to fall short are listed in [`known_gap`] and
//! [`check_text_mutation`] (and shown still open by
//! `every_known_gap_is_still_open`): the properties hold strictly
//! everywhere else. (The first run of these tests found more: planar
//! values of the wrong type or length named by type only, a planar section
//! written as a list read by position, an extreme task.duration blamed on
//! simulation.dt alone, a DH file without its [arm] refused as planar with
//! no word of [arm]; those are fixed.)
//!
//! Each property runs a fixed number of cases from a fixed seed, so CI runs
//! the same cases every time; the file takes about 2 s in release
//! (`cargo test --release -p robopt-coordinator --test hostile_problems`).

use std::path::Path;
use std::sync::OnceLock;

use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};
use robopt_coordinator::input::{load_problem, problem_from_json, LoadedProblem};
use robopt_coordinator::optimizer::OptimizerKind;
use robopt_protocol::error::cause_chain;
use toml::Value;

/// The budget of one property: `cases` cases from a fixed seed, no
/// regression files written, a bounded shrink on failure.
fn budget(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(0x1903),
        max_shrink_iters: 4096,
        ..ProptestConfig::default()
    }
}

/// A problem file to start from: its name and its text.
#[derive(Debug)]
struct Source {
    name: String,
    text: String,
}

/// The examples (as written, comments and all), the built-in tasks and the
/// default problem (as `to_toml` writes them, every key given), the
/// template, and the template with an `[optimizer]` section.
fn sources() -> &'static [Source] {
    static SOURCES: OnceLock<Vec<Source>> = OnceLock::new();
    SOURCES.get_or_init(|| {
        let examples = Path::new(env!("CARGO_MANIFEST_DIR")).join("../examples");
        let mut files: Vec<_> = std::fs::read_dir(&examples)
            .unwrap_or_else(|e| panic!("{}: {e}", examples.display()))
            .map(|entry| entry.expect("an example").path())
            .filter(|path| path.extension().is_some_and(|e| e == "toml"))
            .collect();
        files.sort();
        assert!(files.len() >= 5, "examples in {}", examples.display());
        let mut sources: Vec<Source> = files
            .iter()
            .map(|path| Source {
                name: path.file_name().unwrap().to_string_lossy().into_owned(),
                text: std::fs::read_to_string(path).expect("an example is text"),
            })
            .collect();
        for name in robopt_protocol::paper::case_names() {
            let problem = robopt_protocol::paper::case(&name).expect("a built-in task");
            sources.push(Source {
                name: format!("paper:{name}"),
                text: problem.to_toml(),
            });
        }
        sources.push(Source {
            name: "default".to_string(),
            text: robopt_protocol::Problem::default().to_toml(),
        });
        let template = robopt_coordinator::commands::TEMPLATE;
        sources.push(Source {
            name: "template".to_string(),
            text: template.to_string(),
        });
        sources.push(Source {
            name: "template+optimizer".to_string(),
            text: format!("{template}\n[optimizer]\nname = \"de\"\npopulation = 20\nnof = 2040\nf = 0.8\ncr = 0.5\n"),
        });
        for source in &sources {
            let table: Result<toml::Table, _> = toml::from_str(&source.text);
            assert!(table.is_ok(), "{} is not TOML", source.name);
        }
        sources
    })
}

fn source(name: &str) -> &'static Source {
    sources()
        .iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("no source {name}"))
}

/// One step of a path into a TOML document.
#[derive(Debug, Clone, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
}

type KeyPath = Vec<Step>;

/// `arm.link.1.m` as a path.
fn path_of(text: &str) -> KeyPath {
    text.split('.')
        .map(|s| s.parse().map_or_else(|_| Step::Key(s.to_string()), Step::Index))
        .collect()
}

/// The path as a reader shows it: `arm.link[0].m.bounds[1]` (0-based).
fn shown(path: &[Step]) -> String {
    let mut text = String::new();
    for step in path {
        match step {
            Step::Key(key) if text.is_empty() => text.push_str(key),
            Step::Key(key) => {
                text.push('.');
                text.push_str(key);
            }
            Step::Index(i) => text.push_str(&format!("[{i}]")),
        }
    }
    text
}

/// Every value of the document, parents before children.
fn value_paths(table: &toml::Table) -> Vec<KeyPath> {
    fn walk(value: &Value, path: &mut KeyPath, out: &mut Vec<KeyPath>) {
        out.push(path.clone());
        match value {
            Value::Table(table) => {
                for (key, child) in table {
                    path.push(Step::Key(key.clone()));
                    walk(child, path, out);
                    path.pop();
                }
            }
            Value::Array(list) => {
                for (i, child) in list.iter().enumerate() {
                    path.push(Step::Index(i));
                    walk(child, path, out);
                    path.pop();
                }
            }
            _ => {}
        }
    }
    let mut out = Vec::new();
    for (key, value) in table {
        walk(value, &mut vec![Step::Key(key.clone())], &mut out);
    }
    out
}

fn value_at<'a>(root: &'a toml::Table, path: &[Step]) -> Option<&'a Value> {
    let (Step::Key(first), rest) = path.split_first()? else {
        return None;
    };
    let mut value = root.get(first)?;
    for step in rest {
        value = match (step, value) {
            (Step::Key(key), Value::Table(table)) => table.get(key)?,
            (Step::Index(i), Value::Array(list)) => list.get(*i)?,
            _ => return None,
        };
    }
    Some(value)
}

fn value_at_mut<'a>(root: &'a mut toml::Table, path: &[Step]) -> Option<&'a mut Value> {
    let (Step::Key(first), rest) = path.split_first()? else {
        return None;
    };
    let mut value = root.get_mut(first)?;
    for step in rest {
        value = match (step, value) {
            (Step::Key(key), Value::Table(table)) => table.get_mut(key)?,
            (Step::Index(i), Value::Array(list)) => list.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(value)
}

/// The table at `path` (the root for an empty path).
fn table_at_mut<'a>(root: &'a mut toml::Table, path: &[Step]) -> Option<&'a mut toml::Table> {
    if path.is_empty() {
        return Some(root);
    }
    match value_at_mut(root, path)? {
        Value::Table(table) => Some(table),
        _ => None,
    }
}

/// What a hostile value replaces a value with.
fn hostile_value() -> impl Strategy<Value = Value> {
    let pieces = &[
        "x", "cubic", "dh", "mc", " ", "\"", "\\", "é", "\n", "\u{0}", "1.0", "-",
    ][..];
    let text = prop::collection::vec(prop::sample::select(pieces), 1..5).prop_map(|p| Value::String(p.concat()));
    prop_oneof![
        Just(Value::Float(-1.5)),
        Just(Value::Float(-0.001)),
        Just(Value::Float(0.0)),
        Just(Value::Float(f64::NAN)),
        Just(Value::Float(f64::INFINITY)),
        Just(Value::Float(f64::NEG_INFINITY)),
        Just(Value::Float(1e308)),
        Just(Value::Float(-1e308)),
        Just(Value::Float(5e-324)),
        Just(Value::Float(1e9)),
        Just(Value::Integer(0)),
        Just(Value::Integer(-1)),
        Just(Value::Integer(7)),
        Just(Value::Integer(i64::MAX)),
        Just(Value::Integer(i64::MIN)),
        Just(Value::String(String::new())),
        text,
        Just(Value::Array(Vec::new())),
        Just(Value::Array(vec![Value::String("x".into())])),
        Just(Value::Array(vec![
            Value::Float(1.5),
            Value::Float(2.5),
            Value::Float(3.5)
        ])),
        Just(Value::Table(toml::Table::new())),
        Just(Value::Table(toml::Table::from_iter([(
            "zz".to_string(),
            Value::Integer(1)
        )]))),
        Just(Value::Boolean(true)),
        Just(Value::Boolean(false)),
    ]
}

/// A key no reader knows.
fn unknown_key() -> impl Strategy<Value = String> {
    let pieces = &["zz", "q", "typo", "_", "x", "2", "é", "-"][..];
    prop::collection::vec(prop::sample::select(pieces), 1..4).prop_map(|p| format!("zz{}", p.concat()))
}

/// A change to a parsed problem file, at the value (or key, array or
/// table) a [`TreeMutation`]'s index picks.
#[derive(Debug, Clone)]
enum Change {
    /// A value (a leaf, an array, a table) becomes a hostile one.
    Replace(Value),
    /// A key and its value go.
    Delete,
    /// An array loses its last element.
    Shorten,
    /// An unknown key appears in a table.
    AddUnknown(String, Value),
}

#[derive(Debug, Clone)]
struct TreeMutation {
    change: Change,
    target: Index,
}

fn tree_mutation() -> impl Strategy<Value = TreeMutation> {
    let change = prop_oneof![
        5 => hostile_value().prop_map(Change::Replace),
        2 => Just(Change::Delete),
        1 => Just(Change::Shorten),
        2 => (unknown_key(), prop_oneof![Just(Value::Float(1.0)), hostile_value()])
            .prop_map(|(key, value)| Change::AddUnknown(key, value)),
    ];
    (change, any::<Index>()).prop_map(|(change, target)| TreeMutation { change, target })
}

/// What a tree mutation did: where, the value that was there and the one
/// written there (none for a deletion).
#[derive(Debug)]
struct Applied {
    what: &'static str,
    path: KeyPath,
    old: Option<Value>,
    value: Option<Value>,
}

impl Applied {
    fn describe(&self) -> String {
        let value = self.value.as_ref().map(|v| format!(" = {v}")).unwrap_or_default();
        format!("{} {}{value}", self.what, shown(&self.path))
    }
}

/// Makes `change` to `table` at the candidate `pick` chooses (given how
/// many there are); None when there is none (no array to shorten) or the
/// key to add is there already.
fn apply(table: &mut toml::Table, change: &Change, pick: impl Fn(usize) -> usize) -> Option<Applied> {
    let paths = value_paths(table);
    let candidates: Vec<KeyPath> = match change {
        Change::Replace(_) => paths,
        Change::Delete => paths
            .into_iter()
            .filter(|p| matches!(p.last(), Some(Step::Key(_))))
            .collect(),
        Change::Shorten => paths
            .into_iter()
            .filter(|p| matches!(value_at(table, p), Some(Value::Array(a)) if !a.is_empty()))
            .collect(),
        Change::AddUnknown(..) => std::iter::once(Vec::new())
            .chain(
                paths
                    .into_iter()
                    .filter(|p| matches!(value_at(table, p), Some(Value::Table(_)))),
            )
            .collect(),
    };
    if candidates.is_empty() {
        return None;
    }
    let mut path = candidates[pick(candidates.len())].clone();
    let old = value_at(table, &path).cloned();
    let (what, value) = match change {
        Change::Replace(value) => {
            *value_at_mut(table, &path)? = value.clone();
            ("replaced", Some(value.clone()))
        }
        Change::Delete => {
            let (Some(Step::Key(key)), parent) = (path.last(), &path[..path.len() - 1]) else {
                return None;
            };
            table_at_mut(table, parent)?.remove(key)?;
            ("deleted", None)
        }
        Change::Shorten => {
            let Some(Value::Array(list)) = value_at_mut(table, &path) else {
                return None;
            };
            list.pop();
            ("shortened", Some(Value::Array(list.clone())))
        }
        Change::AddUnknown(key, value) => {
            let parent = table_at_mut(table, &path)?;
            if parent.contains_key(key) {
                return None;
            }
            parent.insert(key.clone(), value.clone());
            path.push(Step::Key(key.clone()));
            ("added", Some(value.clone()))
        }
    };
    Some(Applied { what, path, old, value })
}

/// `source`'s table after `change`, written `PATH = VALUE` (a TOML value;
/// a key not there is added), `PATH = delete` or `PATH = shorten`; a
/// missing section is made.
fn mutated(source: &Source, change: &str) -> (toml::Table, Applied) {
    let mut table: toml::Table = toml::from_str(&source.text).expect("TOML");
    let (at, value) = change.split_once(" = ").expect("PATH = VALUE");
    let path = path_of(at);
    let (Some(Step::Key(key)), parent) = (path.last(), &path[..path.len() - 1]) else {
        panic!("{change}: a path ends with a key");
    };
    if let [Step::Key(section)] = parent {
        table
            .entry(section.clone())
            .or_insert_with(|| Value::Table(toml::Table::new()));
    }
    let old = value_at(&table, &path).cloned();
    let (what, new) = match value {
        "delete" => {
            table_at_mut(&mut table, parent)
                .expect(change)
                .remove(key)
                .expect(change);
            ("deleted", None)
        }
        "shorten" => {
            let Some(Value::Array(list)) = value_at_mut(&mut table, &path) else {
                panic!("{change}: no array");
            };
            list.pop();
            ("shortened", Some(Value::Array(list.clone())))
        }
        value => {
            let value = toml::from_str::<toml::Table>(&format!("v = {value}")).expect(change)["v"].clone();
            let at = table_at_mut(&mut table, parent).expect(change);
            let what = if at.insert(key.clone(), value.clone()).is_some() {
                "replaced"
            } else {
                "added"
            };
            (what, Some(value))
        }
    };
    let applied = Applied {
        what,
        path,
        old,
        value: new,
    };
    (table, applied)
}

/// A problem file holding `bytes`, read as `--problem` reads it; a refusal
/// as the binary prints it (with its causes).
fn load_bytes(bytes: &[u8]) -> (tempfile::TempPath, Result<LoadedProblem, String>) {
    let file = tempfile::Builder::new()
        .prefix("hostile-")
        .suffix(".toml")
        .tempfile()
        .expect("a temporary file");
    std::fs::write(file.path(), bytes).expect("written");
    let path = file.into_temp_path();
    let result = load_problem(Some(&path), None).map_err(|e| cause_chain(&e));
    (path, result)
}

/// Whether `message` shows `word` whole: not inside a longer name or
/// number (`1` is not in `0.1` or `-1`).
fn mentions(message: &str, word: &str) -> bool {
    let number = word.starts_with(|c: char| c.is_ascii_digit());
    let inside = |c: char| c.is_alphanumeric() || c == '_' || (number && (c == '.' || c == '-'));
    !word.is_empty()
        && message.match_indices(word).any(|(at, _)| {
            let before = message[..at].chars().next_back();
            let after = message[at + word.len()..].chars().next();
            !before.is_some_and(inside) && !after.is_some_and(|c| inside(c) || (number && c == '.'))
        })
}

/// Whether `message` names the key `key`. A name of one or two letters
/// (`a`, `m`, `f`, `dt`) counts only in a path, quoted or assigned (`.m`,
/// `` `m` ``, `f = …`), not as an English word.
fn mentions_key(message: &str, key: &str) -> bool {
    if key.len() > 2 {
        return mentions(message, key);
    }
    message.match_indices(key).any(|(at, _)| {
        let before = message[..at].chars().next_back();
        let rest = &message[at + key.len()..];
        let whole = !before.is_some_and(|c| c.is_alphanumeric() || c == '_')
            && !rest.starts_with(|c: char| c.is_alphanumeric() || c == '_');
        whole && (matches!(before, Some('.' | '`' | '"' | '\'' | '[')) || rest.starts_with(" = "))
    })
}

/// The keys and the leaves inside a value (itself, for a leaf).
fn inner(value: &Value, keys: &mut Vec<String>, leaves: &mut Vec<Value>) {
    match value {
        Value::Table(table) => {
            for (key, child) in table {
                keys.push(key.clone());
                inner(child, keys, leaves);
            }
        }
        Value::Array(list) => list.iter().for_each(|child| inner(child, keys, leaves)),
        leaf => leaves.push(leaf.clone()),
    }
}

/// Whether a refusal of `applied` names its key: the key or a key above it
/// below the section (`start` for `task.start[1]`, `bounds` or `m` for
/// `arm.link[1].m.bounds[0]`), the section when the message's field is the
/// section itself (`task = … -> …`), a key inside the value written (the
/// first unknown key of a table written in place of another), or, when the
/// number of links changed, a per-joint list that no longer fits.
fn names_key(message: &str, applied: &Applied) -> bool {
    let keys: Vec<&str> = applied
        .path
        .iter()
        .filter_map(|s| match s {
            Step::Key(k) => Some(k.as_str()),
            Step::Index(_) => None,
        })
        .collect();
    let Some((section, below)) = keys.split_first() else {
        return false;
    };
    let (mut inner_keys, mut leaves) = (Vec::new(), Vec::new());
    if let Some(value) = &applied.value {
        inner(value, &mut inner_keys, &mut leaves);
    }
    let named = if below.is_empty() {
        mentions_key(message, section)
    } else {
        below.iter().any(|key| mentions_key(message, key))
            || message.contains(&format!("{section} = "))
            || message.contains(&format!("[{section}] = "))
    };
    named
        || inner_keys.iter().any(|key| mentions_key(message, key))
        || (shown(&applied.path) == "arm.link" && message.contains("one per joint"))
}

/// Ways a message may show a leaf value as written.
fn leaf_renderings(value: &Value) -> Vec<String> {
    let mut out = vec![value.to_string()];
    match value {
        Value::Float(x) => {
            // robopt shows a huge or tiny value with an exponent (1e9, 5e-324).
            out.extend([format!("{x}"), format!("{x:?}"), format!("{x:e}")]);
            if x.is_nan() {
                out.extend(["nan".to_string(), "NaN".to_string()]);
            }
        }
        Value::Integer(n) => out.extend([
            format!("{n}"),
            format!("{}", *n as f64),
            format!("{:?}", *n as f64),
            format!("{:e}", *n as f64),
        ]),
        Value::String(s) => {
            out.extend([format!("{s:?}"), format!("`{s}`")]);
            if !s.trim().is_empty() {
                out.push(s.clone());
            }
        }
        _ => {}
    }
    out
}

fn names_rendering(message: &str, rendering: &str) -> bool {
    if rendering.starts_with(|c: char| c.is_ascii_digit() || c == '-') {
        mentions(message, rendering)
    } else {
        message.contains(rendering)
    }
}

/// Whether a refusal shows `value`: whole (`[0.6, 0.2]`, `{ zz = 1 }`, an
/// empty list as `0 …`), or, for a list or table, the element or key
/// inside it that the reader refused (`arm.link[1].a.zz = 1`).
fn names_value(message: &str, value: &Value) -> bool {
    let whole = value.to_string();
    if message.contains(&whole) || message.contains(&whole.replace(' ', "")) {
        return true;
    }
    match value {
        Value::Array(list) if list.is_empty() => mentions(message, "0"),
        Value::Table(table) if table.is_empty() => message.contains("{}"),
        Value::Array(_) | Value::Table(_) => {
            let (mut keys, mut leaves) = (Vec::new(), Vec::new());
            inner(value, &mut keys, &mut leaves);
            keys.iter().any(|key| mentions_key(message, key))
                || leaves
                    .iter()
                    .any(|leaf| leaf_renderings(leaf).iter().any(|r| names_rendering(message, r)))
        }
        leaf => leaf_renderings(leaf).iter().any(|r| names_rendering(message, r)),
    }
}

/// Whether `new` in place of `old` at `path` is a form the schema has
/// there: the same kind (an integer for a float too), a number or a table
/// for a DH link parameter, a boolean or a string for
/// `common_random_numbers`.
fn same_form(path: &[Step], old: &Value, new: &Value) -> bool {
    let kind = |v: &Value| match v {
        Value::Integer(_) | Value::Float(_) => "number",
        other => other.type_str(),
    };
    let (old, new) = (kind(old), kind(new));
    let key = |i: usize| match path.get(i) {
        Some(Step::Key(k)) => Some(k.as_str()),
        _ => None,
    };
    let dh_parameter = path.len() == 4
        && key(0) == Some("arm")
        && key(1) == Some("link")
        && matches!(key(3), Some("a" | "d" | "alpha" | "theta" | "m"));
    old == new
        || dh_parameter && [old, new].iter().all(|k| matches!(*k, "number" | "table"))
        || key(path.len() - 1) == Some("common_random_numbers")
            && [old, new].iter().all(|k| matches!(*k, "boolean" | "string"))
}

/// The refusals found to fall short of the properties (issue 19, item 3):
/// which one `message` is, if any. Each is shown still open by
/// `every_known_gap_is_still_open`; when its message is fixed, delete its
/// lines here.
fn known_gap(applied: &Applied, message: &str) -> Option<&'static str> {
    let type_only = [
        "invalid type: map",
        "invalid type: sequence",
        "invalid type: unit variant",
        "wanted exactly 1 element",
    ];
    let setting = shown(&applied.path).starts_with("optimizer.");
    (setting && type_only.iter().any(|m| message.contains(m)))
        .then_some("an optimizer setting of the wrong type is named by its type only (and as a --setting)")
}

/// The optimizer a problem's `[optimizer]` section names (DE by default),
/// checking the section's own settings as `robopt run` does.
fn check_optimizer_settings(loaded: &LoadedProblem) -> Result<(), String> {
    loaded
        .optimizer
        .name
        .unwrap_or(OptimizerKind::De)
        .check_settings(&loaded.optimizer.settings)
}

fn has_non_finite(value: &Value) -> bool {
    match value {
        Value::Float(x) => !x.is_finite(),
        Value::Array(list) => list.iter().any(has_non_finite),
        Value::Table(table) => table.values().any(has_non_finite),
        _ => false,
    }
}

/// Fails with `message` unless `condition`, or the failure is a known gap
/// (when `gaps` are allowed).
fn ensure(
    condition: bool,
    gap: Option<&'static str>,
    gaps: bool,
    message: impl FnOnce() -> String,
) -> Result<(), String> {
    if condition || (gaps && gap.is_some()) {
        Ok(())
    } else {
        Err(message())
    }
}

/// The properties of a mutated table of `source`: read as a file (and as
/// JSON objects), it is refused naming the file, the key and the value, or
/// it is a problem that validates, with the value in a form the schema
/// allows; with `gaps`, the known gaps pass.
fn check_tree_mutation(source: &Source, table: &toml::Table, applied: &Applied, gaps: bool) -> Result<(), String> {
    let Ok(text) = toml::to_string(table) else {
        return Ok(());
    };
    let context = format!("{}: {}", source.name, applied.describe());
    let (path, result) = load_bytes(text.as_bytes());
    match &result {
        Ok(loaded) => {
            ensure(loaded.problem.validate().is_ok(), None, gaps, || {
                format!("{context}: read, but does not validate")
            })?;
            // `[optimizer]`'s settings are the optimizer's to check (as `robopt
            // run` does); everything else is the problem's.
            match check_optimizer_settings(loaded) {
                Err(message) => {
                    let gap = known_gap(applied, &message);
                    ensure(names_key(&message, applied), gap, gaps, || {
                        format!("{context}: [optimizer] refused without the key: {message}")
                    })?;
                    if let (Some(value), "replaced") = (&applied.value, applied.what) {
                        ensure(names_value(&message, value), gap, gaps, || {
                            format!("{context}: [optimizer] refused without the value: {message}")
                        })?;
                    }
                }
                Ok(()) => {
                    ensure(applied.what != "added", None, gaps, || {
                        format!("{context}: an unknown key was read")
                    })?;
                    if let (Some(old), Some(new), "replaced") = (&applied.old, &applied.value, applied.what) {
                        ensure(same_form(&applied.path, old, new), None, gaps, || {
                            format!(
                                "{context}: read a {} where the file had a {}",
                                new.type_str(),
                                old.type_str()
                            )
                        })?;
                    }
                }
            }
        }
        Err(message) => {
            let gap = known_gap(applied, message);
            ensure(message.contains(&path.display().to_string()), None, gaps, || {
                format!("{context}: the file is not named: {message}")
            })?;
            ensure(names_key(message, applied), gap, gaps, || {
                format!("{context}: the key is not named: {message}")
            })?;
            // A table in place of a table: its keys are what is new.
            let table_for_table = matches!(
                (&applied.old, &applied.value),
                (Some(Value::Table(_)), Some(Value::Table(_)))
            );
            if let (Some(value), "replaced" | "shortened", false) = (&applied.value, applied.what, table_for_table) {
                ensure(names_value(message, value), gap, gaps, || {
                    format!("{context}: the value is not named: {message}")
                })?;
            }
        }
    }

    // The same table as a dict from Python or a result.json's problem.
    let json = serde_json::to_value(table).expect("a TOML table is JSON");
    let from_json = problem_from_json(&json, "dict", "dict").map_err(|e| cause_chain(&e));
    if let Ok(loaded) = &from_json {
        ensure(loaded.problem.validate().is_ok(), None, gaps, || {
            format!("{context}: read from JSON, but does not validate")
        })?;
    }
    // JSON has no NaN or infinity: only a table without them is the same.
    if !table.values().any(has_non_finite) {
        let same = match (&result, &from_json) {
            (Ok(file), Ok(dict)) => file.problem == dict.problem && file.optimizer == dict.optimizer,
            (Err(_), Err(_)) => true,
            _ => false,
        };
        ensure(same, None, gaps, || {
            format!(
                "{context}: the file gave {:?}, the dict {:?}",
                result.as_ref().map(|_| "a problem"),
                from_json.as_ref().map(|_| "a problem")
            )
        })?;
    }
    Ok(())
}

/// A message of a TOML syntax error names the line and the column.
fn names_line_and_column(message: &str) -> bool {
    message.contains("line ") && message.contains("column ")
}

/// Lines that define a key (`key = …`) or open a table (`[name]`), with
/// the key or table's name.
fn defining_lines(text: &str) -> Vec<(usize, String)> {
    text.lines()
        .enumerate()
        .filter_map(|(i, line)| {
            let line = line.trim_start();
            if let Some(header) = line.strip_prefix('[').filter(|rest| !rest.starts_with('[')) {
                return header.split(']').next().map(|name| (i, name.trim().to_string()));
            }
            let (key, _) = line.split_once('=')?;
            let key = key.trim();
            (!key.is_empty() && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_'))
                .then(|| (i, key.to_string()))
        })
        .collect()
}

/// A change to a problem file's text.
#[derive(Debug, Clone)]
enum TextMutation {
    /// A key's line (or a table's header) written twice.
    Duplicate { line: Index },
    /// The text cut after a random byte.
    Truncate { at: Index },
    /// Bytes changed: XOR with a mask (ASCII-preserving when the mask is
    /// below 0x80 and the byte is ASCII).
    Flip { flips: Vec<(Index, u8)> },
}

fn text_mutation() -> impl Strategy<Value = TextMutation> {
    prop_oneof![
        any::<Index>().prop_map(|line| TextMutation::Duplicate { line }),
        any::<Index>().prop_map(|at| TextMutation::Truncate { at }),
        prop::collection::vec((any::<Index>(), prop_oneof![3 => 1u8..0x80, 1 => 0x80u8..=0xff]), 1..4)
            .prop_map(|flips| TextMutation::Flip { flips }),
    ]
}

/// The text of `source` after `mutation`, and the key or table a
/// duplicated line defines.
fn damaged(source: &Source, mutation: &TextMutation) -> (Vec<u8>, Option<String>) {
    let original = source.text.as_bytes();
    match mutation {
        TextMutation::Duplicate { line } => {
            let lines = defining_lines(&source.text);
            let (n, name) = &lines[line.index(lines.len())];
            let mut out: Vec<&str> = source.text.lines().collect();
            out.insert(*n + 1, out[*n]);
            (out.join("\n").into_bytes(), Some(name.clone()))
        }
        TextMutation::Truncate { at } => (original[..at.index(original.len() + 1)].to_vec(), None),
        TextMutation::Flip { flips } => {
            let mut out = original.to_vec();
            for (at, mask) in flips {
                out[at.index(original.len())] ^= mask;
            }
            (out, None)
        }
    }
}

/// The properties of a damaged file: read valid, or refused naming the
/// file, and for text that is not TOML its line and column (and a
/// duplicated key or table by name); with `gaps`, the known gap (a file
/// that is not UTF-8 is named without a place) passes.
fn check_text_mutation(source: &Source, bytes: &[u8], duplicated: Option<&str>, gaps: bool) -> Result<(), String> {
    let context = format!("{}, damaged:\n{}\n", source.name, String::from_utf8_lossy(bytes));
    let (path, result) = load_bytes(bytes);
    let Err(message) = &result else {
        let valid = result.as_ref().is_ok_and(|loaded| loaded.problem.validate().is_ok());
        return ensure(valid, None, gaps, || format!("{context}: read, but does not validate"));
    };
    ensure(message.contains(&path.display().to_string()), None, gaps, || {
        format!("{context}: the file is not named: {message}")
    })?;
    let toml = std::str::from_utf8(bytes).ok().map(|text| text.parse::<toml::Table>());
    if !matches!(toml, Some(Ok(_))) {
        let gap = toml
            .is_none()
            .then_some("a file that is not UTF-8 is refused without a line and column (or byte offset)");
        ensure(names_line_and_column(message), gap, gaps, || {
            format!("{context}: no line and column: {message}")
        })?;
    }
    if let Some(name) = duplicated {
        ensure(message.contains(name), None, gaps, || {
            format!("{context}: the duplicated {name} is not named: {message}")
        })?;
    }
    Ok(())
}

proptest! {
    // About 2.5 ms a case (the file written and read, and read as JSON):
    // 3000 cases, a few seconds.
    #![proptest_config(budget(3000))]

    /// A parsed problem file with one value replaced, one key deleted, one
    /// list shortened or one unknown key added, read as a file and as JSON
    /// objects.
    #[test]
    fn a_mutated_problem_is_refused_naming_key_and_value_or_read_valid(
        which in any::<Index>(),
        mutation in tree_mutation(),
    ) {
        let source = which.get(sources());
        let mut table: toml::Table = toml::from_str(&source.text).expect("a source is TOML");
        if let Some(applied) = apply(&mut table, &mutation.change, |n| mutation.target.index(n)) {
            check_tree_mutation(source, &table, &applied, true).map_err(TestCaseError::fail)?;
        }
    }
}

proptest! {
    // About 1 ms a case: 2000 cases, about two seconds.
    #![proptest_config(budget(2000))]

    /// A problem file's text with a line written twice, cut short, or bytes
    /// changed: read valid, or refused naming the file, and for text that
    /// is not TOML the line and the column too.
    #[test]
    fn a_damaged_problem_file_is_refused_naming_file_and_place_or_read_valid(
        which in any::<Index>(),
        mutation in text_mutation(),
    ) {
        let source = which.get(sources());
        let (bytes, duplicated) = damaged(source, &mutation);
        check_text_mutation(source, &bytes, duplicated.as_deref(), true).map_err(TestCaseError::fail)?;
    }
}

/// Each known gap's smallest case still fails the strict property: when
/// one passes, its message was fixed, and its line in [`known_gap`] can go.
#[test]
fn every_known_gap_is_still_open() {
    let cases = [("template+optimizer", "optimizer.f = [1.5, 2.5, 3.5]")];
    for (name, change) in cases {
        let source = source(name);
        let (table, applied) = mutated(source, change);
        let strict = check_tree_mutation(source, &table, &applied, false);
        assert!(
            strict.is_err(),
            "{name}: {change} passes now: delete its gap from known_gap"
        );
        check_tree_mutation(source, &table, &applied, true).unwrap_or_else(|e| panic!("{e}"));
    }
    // Cut inside the `−` (U+2212) of "gravity along −y" in its comment.
    let source = source("planar-2r-dh.toml");
    let cut = source.text.find('−').expect("a minus sign") + 1;
    let bytes = &source.text.as_bytes()[..cut];
    assert!(
        check_text_mutation(source, bytes, None, false).is_err(),
        "not UTF-8: passes now"
    );
    check_text_mutation(source, bytes, None, true).unwrap_or_else(|e| panic!("{e}"));
}

/// Mutated files through the binary: `robopt cost --problem F` refuses
/// each with exit code 2, `robopt: ` and the key on stderr, nothing on
/// stdout.
#[test]
fn robopt_cost_refuses_mutated_files_with_exit_code_2_naming_the_key() {
    let cases: [(&str, &str, &[&str]); 12] = [
        ("default", "tolerance.m1 = -0.001", &["tolerance.m1 = -0.001"]),
        ("default", "task.duration = nan", &["task.duration = NaN"]),
        ("default", "simulation.dt = \"fast\"", &["simulation.dt", "\"fast\""]),
        ("default", "disturbance.phi = 1.0", &["disturbance.phi = 1"]),
        ("default", "task.elbow_sign = 0", &["task.elbow_sign = 0"]),
        ("default", "task.zz_typo = 1", &["zz_typo"]),
        (
            "default",
            "robust.estimator = \"latin\"",
            &["robust.estimator = \"latin\""],
        ),
        ("default", "optimizer.population = 0", &["optimizer.population = 0"]),
        ("elbow-3r.toml", "arm.link.1.m = delete", &["arm.link[2].m"]),
        (
            "elbow-3r.toml",
            "arm.link.2.a.bounds = [0.45, 0.25]",
            &["arm.link[3].a.bounds = [0.45, 0.25]"],
        ),
        ("ur5-like-6r.toml", "task.start_q = [0.0]", &["task.start_q = [0.0]"]),
        ("planar-3r.toml", "disturbance.zz = 1", &["disturbance.zz"]),
    ];
    let dir = tempfile::tempdir().expect("a scratch folder");
    for (i, (name, change, expected)) in cases.into_iter().enumerate() {
        let (table, _) = mutated(source(name), change);
        let file = dir.path().join(format!("mutated-{i}.toml"));
        std::fs::write(&file, toml::to_string(&table).expect("TOML")).expect("written");
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_robopt"))
            .args(["cost", "--problem"])
            .arg(&file)
            .args(["--design", "0.4,0.4,2,2"])
            .output()
            .expect("robopt starts");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{change}: {stderr}");
        assert!(
            output.stdout.is_empty(),
            "{change}: stdout {:?}",
            String::from_utf8_lossy(&output.stdout)
        );
        assert!(stderr.starts_with("robopt: "), "{change}: {stderr}");
        for word in expected {
            assert!(stderr.contains(word), "{change}: {stderr:?} should name {word:?}");
        }
        assert!(!stderr.contains("panicked"), "{change}: {stderr}");
    }
}
