//! Reading what a user gives on the command line: the problem (a file or a
//! built-in task), designs, and torque-disturbance files. Everything is
//! checked here, before any work starts.

use std::path::Path;

use robopt_protocol::{paper, Design, Problem};

use crate::RunError;

/// Where a problem came from, and a short label for folder names.
#[derive(Debug, Clone)]
pub struct LoadedProblem {
    pub problem: Problem,
    /// `cubic-i` for `paper:cubic-i`, the file stem for a problem file.
    pub label: String,
    /// `paper:cubic-i` or the file path, for people.
    pub source: String,
    /// The problem file's `[optimizer]` section (empty for a built-in task).
    pub optimizer: OptimizerSection,
}

/// A problem file's `[optimizer]` section: which optimizer, how large a
/// start, how much budget, and that optimizer's own settings (every other
/// key). The flags override each.
///
/// ```toml
/// [optimizer]
/// name = "lshade"
/// nof = 8160
/// memory_size = 6
/// ```
#[derive(Debug, Clone, Default, PartialEq)]
pub struct OptimizerSection {
    pub name: Option<crate::optimizer::OptimizerKind>,
    pub population: Option<usize>,
    pub generations: Option<usize>,
    pub nof: Option<u64>,
    /// The optimizer's own keys, as `--setting` gives them.
    pub settings: crate::optimizer::SettingsTable,
}

impl OptimizerSection {
    /// Reads the section; every error names `optimizer.KEY` and the value.
    pub fn from_value(value: toml::Value) -> Result<OptimizerSection, String> {
        let toml::Value::Table(mut table) = value else {
            return Err(format!("[optimizer] = {value}: must be a section (a table)"));
        };
        let mut section = OptimizerSection::default();
        if let Some(name) = table.remove("name") {
            let kind = name
                .as_str()
                .and_then(crate::optimizer::OptimizerKind::from_name)
                .ok_or_else(|| {
                    let names: Vec<&str> = crate::optimizer::OptimizerKind::ALL.iter().map(|k| k.name()).collect();
                    format!("optimizer.name = {name}: the optimizers are {}", names.join(", "))
                })?;
            section.name = Some(kind);
        }
        let count = |table: &mut toml::Table, key: &str, least: i64| -> Result<Option<u64>, String> {
            match table.remove(key) {
                None => Ok(None),
                Some(toml::Value::Integer(n)) if n >= least => Ok(Some(n as u64)),
                Some(other) => Err(format!("optimizer.{key} = {other}: must be a whole number >= {least}")),
            }
        };
        section.population = count(&mut table, "population", 1)?.map(|n| n as usize);
        section.generations = count(&mut table, "generations", 1)?.map(|n| n as usize);
        section.nof = count(&mut table, "nof", 1)?;
        if section.generations.is_some() && section.nof.is_some() {
            return Err("optimizer.generations and optimizer.nof: give the budget one way, not both".to_string());
        }
        section.settings = table;
        Ok(section)
    }

    /// The section as its file holds it (empty when nothing was given), so
    /// that [`OptimizerSection::from_value`] reads it back.
    pub fn to_table(&self) -> toml::Table {
        let mut table = self.settings.clone();
        if let Some(kind) = self.name {
            table.insert("name".into(), toml::Value::String(kind.name().to_string()));
        }
        let counts = [
            ("population", self.population.map(|n| n as u64)),
            ("generations", self.generations.map(|n| n as u64)),
            ("nof", self.nof),
        ];
        for (key, value) in counts {
            if let Some(n) = value.and_then(|n| i64::try_from(n).ok()) {
                table.insert(key.into(), toml::Value::Integer(n));
            }
        }
        table
    }

    /// The settings to run with: `--setting` pairs over this section's.
    pub fn settings_with(&self, flags: &[String]) -> Result<crate::optimizer::SettingsTable, String> {
        let mut settings = self.settings.clone();
        settings.extend(crate::optimizer::parse_settings(flags)?);
        Ok(settings)
    }
}

/// A problem file, its `[optimizer]` section taken out (the problem's
/// schema is the arm's and the task's; the optimizer is the coordinator's).
fn read_problem_file(path: &Path) -> Result<(Problem, OptimizerSection), RunError> {
    let refused = |e: robopt_protocol::ProblemError| match e {
        robopt_protocol::ProblemError::Invalid { .. } => {
            RunError::bad_input(format!("{e} (in problem file {})", path.display()))
        }
        other => RunError::bad_input(other),
    };
    // Unreadable files and TOML syntax errors are reported as the problem
    // reader reports them.
    let Some(table) = std::fs::read_to_string(path)
        .ok()
        .and_then(|text| toml::from_str::<toml::Table>(&text).ok())
    else {
        return Err(Problem::from_file(path).err().map_or_else(
            || RunError::bad_input(format!("{}: unreadable", path.display())),
            refused,
        ));
    };
    problem_from_table(table, &format!("file {}", path.display()), path)
}

/// A problem's table (a file's, or a dict from Python) read as a file is:
/// its `[optimizer]` section taken out, every error naming `shown`.
fn problem_from_table(
    mut table: toml::Table,
    shown: &str,
    path: &Path,
) -> Result<(Problem, OptimizerSection), RunError> {
    let refused = |e: robopt_protocol::ProblemError| match e {
        robopt_protocol::ProblemError::Invalid { .. } => RunError::bad_input(format!("{e} (in problem {shown})")),
        other => RunError::bad_input(other),
    };
    let section = match table.remove("optimizer") {
        Some(value) => {
            OptimizerSection::from_value(value).map_err(|e| RunError::bad_input(format!("{e} (in problem {shown})")))?
        }
        None => OptimizerSection::default(),
    };
    let problem = Problem::from_table(table)
        .map_err(|e| match e {
            robopt_protocol::ProblemError::Syntax { message, .. } => robopt_protocol::ProblemError::Syntax {
                path: path.to_path_buf(),
                message,
            },
            other => other,
        })
        .map_err(refused)?;
    Ok((problem, section))
}

/// A problem given as the TOML schema in JSON objects (`Problem.from_dict`
/// in Python, or a result.json's `problem`), read as a file would be.
pub fn problem_from_json(value: &serde_json::Value, source: &str, label: &str) -> Result<LoadedProblem, RunError> {
    let table: toml::Table = serde_json::from_value(value.clone())
        .map_err(|e| RunError::bad_input(format!("problem {source}: not the schema of a problem file: {e}")))?;
    let (problem, optimizer) = problem_from_table(table, source, Path::new(source))?;
    Ok(LoadedProblem {
        problem,
        label: label.to_string(),
        source: source.to_string(),
        optimizer,
    })
}

/// `--problem FILE` or `--task NAME` (clap makes them exclusive); with
/// neither, the default problem of docs/model.md §3.
pub fn load_problem(file: Option<&Path>, task: Option<&str>) -> Result<LoadedProblem, RunError> {
    match (file, task) {
        (Some(path), _) => {
            let (problem, optimizer) = read_problem_file(path)?;
            let label = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "problem".into());
            Ok(LoadedProblem {
                problem,
                label,
                source: path.display().to_string(),
                optimizer,
            })
        }
        (None, Some(name)) => {
            let problem = paper::case(name).map_err(|e| RunError::bad_input(format!("{e} (in --task)")))?;
            let label = name.strip_prefix("paper:").unwrap_or(name).to_string();
            let source = format!("paper:{label}");
            Ok(LoadedProblem {
                problem,
                label,
                source,
                optimizer: OptimizerSection::default(),
            })
        }
        (None, None) => Ok(LoadedProblem {
            problem: Problem::default(),
            label: "default".into(),
            source: "defaults (docs/model.md §3)".into(),
            optimizer: OptimizerSection::default(),
        }),
    }
}

/// A design of `problem` from the command line: its variables' values in
/// order (`0.4,0.3,2,1.5`) or by name (`l1=0.4,l2=0.3,m1=2,m2=1.5`; for a
/// DH chain `a2=0.4,m3=1.2,…`), every variable once.
pub fn parse_design(text: &str, flag: &str, problem: &Problem) -> Result<Vec<f64>, RunError> {
    let names = problem.variable_names();
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let listing = || names.join(",");
    if !text.contains('=') {
        if let Problem::Planar(_) = problem {
            return Design::parse(text, flag)
                .map(|d| d.to_array().to_vec())
                .map_err(RunError::bad_input);
        }
        if parts.len() != names.len() {
            return Err(RunError::bad_input(format!(
                "{flag} {text:?}: {} values; the problem has {} variables ({}), given in that order or as name=value",
                parts.len(),
                names.len(),
                listing()
            )));
        }
        let mut design = Vec::with_capacity(names.len());
        for (part, name) in parts.iter().zip(&names) {
            design.push(number(part, name, flag)?);
        }
        check_design(problem, &design, flag)?;
        return Ok(design);
    }
    let mut values: Vec<Option<f64>> = vec![None; names.len()];
    for part in &parts {
        let Some((name, value)) = part.split_once('=') else {
            return Err(RunError::bad_input(format!(
                "{flag}: {part:?} is not name=value (give every variable by name, or all values in order: {})",
                listing()
            )));
        };
        let name = name.trim();
        let Some(index) = names.iter().position(|n| n == name) else {
            return Err(RunError::bad_input(format!(
                "{flag}: {name:?} is not a design variable of the problem; its variables are {}",
                listing()
            )));
        };
        if values[index].is_some() {
            return Err(RunError::bad_input(format!("{flag}: {name} is given twice")));
        }
        values[index] = Some(number(value.trim(), name, flag)?);
    }
    let missing: Vec<&str> = names
        .iter()
        .zip(&values)
        .filter(|(_, v)| v.is_none())
        .map(|(n, _)| n.as_str())
        .collect();
    if !missing.is_empty() {
        return Err(RunError::bad_input(format!(
            "{flag}: no value for {} (every design variable needs one)",
            missing.join(", ")
        )));
    }
    let design: Vec<f64> = values.into_iter().flatten().collect();
    check_design(problem, &design, flag)?;
    Ok(design)
}

fn number(text: &str, name: &str, flag: &str) -> Result<f64, RunError> {
    text.parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| RunError::bad_input(format!("{flag}: {name} = {text:?} is not a finite number")))
}

/// Values the model cannot mean anything with, whatever the bounds: a
/// mass (and a planar link length) must be positive. A design outside its
/// bounds is still costed, and reported infeasible.
pub fn check_design(problem: &Problem, design: &[f64], source: &str) -> Result<(), RunError> {
    let variables = problem.variables();
    if design.len() != variables.len() {
        return Err(RunError::bad_input(format!(
            "{source}: {} values; the problem has {} variables ({})",
            design.len(),
            variables.len(),
            problem.variable_names().join(",")
        )));
    }
    if let Problem::Planar(_) = problem {
        let d = Design::new(design[0], design[1], design[2], design[3]);
        return d.check_physical(source).map_err(RunError::bad_input);
    }
    for ((name, unit, _), &value) in variables.iter().zip(design) {
        if !value.is_finite() || (*unit == "kg" && value <= 0.0) {
            return Err(RunError::bad_input(format!(
                "{source}: {name} = {value} {unit}: a mass must be positive and finite"
            )));
        }
    }
    Ok(())
}

/// A design as JSON: an object of the variables' values by name.
pub fn design_object(problem: &Problem, design: &[f64]) -> serde_json::Value {
    let map: serde_json::Map<String, serde_json::Value> = problem
        .variable_names()
        .into_iter()
        .zip(design)
        .map(|(name, &value)| (name, serde_json::json!(value)))
        .collect();
    serde_json::Value::Object(map)
}

/// A design of `problem` from its JSON object (as [`design_object`] writes
/// it), checked like one from the command line.
pub fn design_from_object(problem: &Problem, value: &serde_json::Value, source: &str) -> Result<Vec<f64>, RunError> {
    let object = value
        .as_object()
        .ok_or_else(|| RunError::bad_input(format!("{source}: not an object of design variables by name")))?;
    let mut design = Vec::new();
    for name in problem.variable_names() {
        let v = object.get(&name).ok_or_else(|| {
            RunError::bad_input(format!(
                "{source}: missing field `{name}` (the problem's variables are {})",
                problem.variable_names().join(", ")
            ))
        })?;
        design.push(
            v.as_f64()
                .ok_or_else(|| RunError::bad_input(format!("{source}: {name} = {v} is not a number")))?,
        );
    }
    if let Some(extra) = object.keys().find(|k| !problem.variable_names().contains(k)) {
        return Err(RunError::bad_input(format!(
            "{source}: {extra:?} is not a design variable of the problem"
        )));
    }
    check_design(problem, &design, source)?;
    Ok(design)
}

/// A torque-disturbance file: CSV, one row per step (`steps` rows), one
/// column per joint (τ1, τ2, … in N·m), after an optional header line.
/// Returned step-major: `joints` values a step.
pub fn read_torque_noise(path: &Path, steps: usize, joints: usize) -> Result<Vec<f64>, RunError> {
    let where_ = |line: usize| format!("torque noise file {}, line {line}", path.display());
    let text = std::fs::read_to_string(path)
        .map_err(|e| RunError::bad_input(format!("cannot read torque noise file {}: {e}", path.display())))?;
    let mut rows: Vec<f64> = Vec::with_capacity(steps * joints);
    let mut count = 0;
    for (index, line) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        match parsed {
            Err(_) if count == 0 && index == 0 => continue, // the header line
            Err(_) => {
                let bad = fields.iter().find(|f| f.parse::<f64>().is_err()).unwrap_or(&"");
                return Err(RunError::bad_input(format!(
                    "{}: {bad:?} is not a number",
                    where_(line_no)
                )));
            }
            Ok(values) if values.len() != joints => {
                let names: Vec<String> = (1..=joints).map(|j| format!("τ{j}")).collect();
                return Err(RunError::bad_input(format!(
                    "{}: {} columns, a row holds {joints}, one per joint ({} in N·m)",
                    where_(line_no),
                    values.len(),
                    names.join(", ")
                )));
            }
            Ok(values) => {
                if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                    return Err(RunError::bad_input(format!(
                        "{}: {v} is not a finite torque",
                        where_(line_no)
                    )));
                }
                rows.extend_from_slice(&values);
                count += 1;
            }
        }
    }
    if count != steps {
        return Err(RunError::bad_input(format!(
            "torque noise file {} has {count} rows: the task needs one per step, round(Tg/dt) = {steps}",
            path.display(),
        )));
    }
    Ok(rows)
}

/// Writes `contents` to `path` through a temporary file in the same folder
/// and a rename, so a reader never sees half a file and a failed write (a
/// full disk) leaves the old file as it was and no temporary behind. The
/// error is the OS's own: it does not name the temporary, gone by then.
pub fn write_atomically(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let folder = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    // `.result.json.XXXXXX`: one a kill left behind says whose it is.
    let prefix = format!(".{}.", path.file_name().unwrap_or_default().to_string_lossy());
    let mut temporary = tempfile::Builder::new().prefix(&prefix).make_in(folder, |temporary| {
        // Private until renamed, as tempfile's own.
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(temporary)
    })?;
    // Through the file itself: tempfile's wrapper adds the temporary's path
    // to every error.
    temporary.as_file_mut().write_all(contents)?;
    temporary.as_file().sync_data()?;
    temporary.persist(path).map_err(|e| e.error)?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file holding `text`, removed when dropped.
    fn file_with(text: &str) -> tempfile::TempPath {
        let file = tempfile::NamedTempFile::new().unwrap();
        std::fs::write(file.path(), text).unwrap();
        file.into_temp_path()
    }

    #[test]
    fn reads_rows_after_an_optional_header() {
        let p = file_with("tau1,tau2\n0.1,-0.2\n0.3,0.4\n");
        assert_eq!(read_torque_noise(&p, 2, 2).unwrap(), vec![0.1, -0.2, 0.3, 0.4]);
        let p = file_with("0.1,-0.2\n0.3,0.4\n");
        assert_eq!(read_torque_noise(&p, 2, 2).unwrap().len(), 4);
        let p = file_with("t1,t2,t3\n0.1,-0.2,0.5\n");
        assert_eq!(read_torque_noise(&p, 1, 3).unwrap(), vec![0.1, -0.2, 0.5]);
    }

    #[test]
    fn refuses_wrong_length_non_numbers_and_wrong_columns() {
        let e = read_torque_noise(&file_with("0.1,0.2\n"), 1000, 2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("1 rows") && e.contains("1000"), "{e}");
        let e = read_torque_noise(&file_with("tau1,tau2\n0.1,0.2\n0.1,abc\n"), 2, 2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("abc"), "{e}");
        let e = read_torque_noise(&file_with("0.1,0.2,0.3\n"), 1, 2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 columns") && e.contains("τ1, τ2"), "{e}");
        let e = read_torque_noise(&file_with("0.1,NaN\n"), 1, 2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("NaN"), "{e}");
    }

    #[test]
    fn a_design_is_given_in_order_or_by_name_and_checked() {
        let planar = Problem::default();
        assert_eq!(
            parse_design("0.4,0.3,2,1.5", "--design", &planar).unwrap(),
            vec![0.4, 0.3, 2.0, 1.5]
        );
        assert_eq!(
            parse_design("m2=1.5, l1=0.4,l2=0.3,m1=2", "--design", &planar).unwrap(),
            vec![0.4, 0.3, 2.0, 1.5]
        );
        let e = parse_design("l1=0.4,l2=0.3,m1=2", "--design", &planar)
            .unwrap_err()
            .to_string();
        assert!(e.contains("no value for m2"), "{e}");
        let e = parse_design("l1=0.4,l2=0.3,m1=2,m2=1,x9=3", "--design", &planar)
            .unwrap_err()
            .to_string();
        assert!(e.contains("\"x9\"") && e.contains("l1,l2,m1,m2"), "{e}");
        let e = parse_design("l1=0.4,l1=0.3,m1=2,m2=1", "--design", &planar)
            .unwrap_err()
            .to_string();
        assert!(e.contains("l1 is given twice"), "{e}");
        let e = parse_design("l1=0.4,l2=0.3,m1=-2,m2=1", "--design", &planar)
            .unwrap_err()
            .to_string();
        assert!(e.contains("m1") && e.contains("-2"), "{e}");
        let e = parse_design("l1=0.4,l2=zz,m1=2,m2=1", "--design", &planar)
            .unwrap_err()
            .to_string();
        assert!(e.contains("l2") && e.contains("zz"), "{e}");
        let object = design_object(&planar, &[0.4, 0.3, 2.0, 1.5]);
        assert_eq!(object["m1"], 2.0);
        assert_eq!(
            design_from_object(&planar, &object, "x").unwrap(),
            vec![0.4, 0.3, 2.0, 1.5]
        );
    }

    #[test]
    fn a_problem_as_json_objects_reads_as_its_file_does() {
        let text = "[task]\nduration = 0.5\n[optimizer]\nname = \"jde\"\npopulation = 12\nnof = 60\nF_lower = 0.2\n";
        let path = file_with(text);
        let from_file = load_problem(Some(path.as_ref()), None).unwrap();
        let mut json = from_file.problem.to_json();
        json.as_object_mut().unwrap().insert(
            "optimizer".into(),
            serde_json::to_value(from_file.optimizer.to_table()).unwrap(),
        );
        let from_json = problem_from_json(&json, "dict", "dict").unwrap();
        assert_eq!(from_json.problem, from_file.problem);
        assert_eq!(from_json.optimizer, from_file.optimizer);
        assert_eq!(from_json.optimizer.population, Some(12));
        assert_eq!(
            from_json.optimizer.settings.get("F_lower"),
            Some(&toml::Value::Float(0.2))
        );
        // No section, no keys.
        assert!(OptimizerSection::default().to_table().is_empty());
        // Bad values are named as in a file, with where they came from.
        json["tolerance"]["l1"] = serde_json::json!(-1.0);
        let e = problem_from_json(&json, "dict", "dict").unwrap_err().to_string();
        assert!(
            e.contains("tolerance.l1") && e.contains("-1") && e.contains("(in problem dict)"),
            "{e}"
        );
        let e = problem_from_json(&serde_json::json!([1, 2]), "dict", "dict")
            .unwrap_err()
            .to_string();
        assert!(e.contains("problem dict: not the schema of a problem file"), "{e}");
    }
}
