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
}

/// `--problem FILE` or `--task NAME` (clap makes them exclusive); with
/// neither, the default problem of SPEC §3.
pub fn load_problem(file: Option<&Path>, task: Option<&str>) -> Result<LoadedProblem, RunError> {
    match (file, task) {
        (Some(path), _) => {
            let problem = Problem::from_file(path).map_err(|e| match e {
                robopt_protocol::ProblemError::Invalid { .. } => {
                    RunError::bad_input(format!("{e} (in problem file {})", path.display()))
                }
                other => RunError::bad_input(other),
            })?;
            let label = path
                .file_stem()
                .map(|s| s.to_string_lossy().into_owned())
                .unwrap_or_else(|| "problem".into());
            Ok(LoadedProblem {
                problem,
                label,
                source: path.display().to_string(),
            })
        }
        (None, Some(name)) => {
            let problem = paper::case(name).map_err(|e| RunError::bad_input(format!("{e} (in --task)")))?;
            let label = name.strip_prefix("paper:").unwrap_or(name).to_string();
            let source = format!("paper:{label}");
            Ok(LoadedProblem { problem, label, source })
        }
        (None, None) => Ok(LoadedProblem {
            problem: Problem::default(),
            label: "default".into(),
            source: "defaults (SPEC §3)".into(),
        }),
    }
}

pub fn parse_design(text: &str, flag: &str) -> Result<Design, RunError> {
    Design::parse(text, flag).map_err(RunError::bad_input)
}

/// A torque-disturbance file: CSV, one row per step (`steps` rows), two
/// columns τ1, τ2 in N·m, after an optional header line.
pub fn read_torque_noise(path: &Path, steps: usize) -> Result<Vec<[f64; 2]>, RunError> {
    let where_ = |line: usize| format!("torque noise file {}, line {line}", path.display());
    let text = std::fs::read_to_string(path)
        .map_err(|e| RunError::bad_input(format!("cannot read torque noise file {}: {e}", path.display())))?;
    let mut rows = Vec::with_capacity(steps);
    for (index, line) in text.lines().enumerate() {
        let line_no = index + 1;
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = fields.iter().map(|f| f.parse::<f64>()).collect();
        match parsed {
            Err(_) if rows.is_empty() && index == 0 => continue, // the header line
            Err(_) => {
                let bad = fields.iter().find(|f| f.parse::<f64>().is_err()).unwrap_or(&"");
                return Err(RunError::bad_input(format!(
                    "{}: {bad:?} is not a number",
                    where_(line_no)
                )));
            }
            Ok(values) if values.len() != 2 => {
                return Err(RunError::bad_input(format!(
                    "{}: {} columns, a row holds two (τ1, τ2 in N·m)",
                    where_(line_no),
                    values.len()
                )));
            }
            Ok(values) => {
                if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                    return Err(RunError::bad_input(format!(
                        "{}: {v} is not a finite torque",
                        where_(line_no)
                    )));
                }
                rows.push([values[0], values[1]]);
            }
        }
    }
    if rows.len() != steps {
        return Err(RunError::bad_input(format!(
            "torque noise file {} has {} rows: the task needs one per step, round(Tg/dt) = {steps}",
            path.display(),
            rows.len()
        )));
    }
    Ok(rows)
}

/// Writes `contents` to `path` through a temporary file in the same folder
/// and a rename, so a reader never sees half a file and a failed write
/// leaves the old file as it was.
pub fn write_atomically(path: &Path, contents: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let folder = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    let mut temporary = tempfile::NamedTempFile::new_in(folder)?;
    temporary.write_all(contents)?;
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
        assert_eq!(read_torque_noise(&p, 2).unwrap(), vec![[0.1, -0.2], [0.3, 0.4]]);
        let p = file_with("0.1,-0.2\n0.3,0.4\n");
        assert_eq!(read_torque_noise(&p, 2).unwrap().len(), 2);
    }

    #[test]
    fn refuses_wrong_length_non_numbers_and_wrong_columns() {
        let e = read_torque_noise(&file_with("0.1,0.2\n"), 1000)
            .unwrap_err()
            .to_string();
        assert!(e.contains("1 rows") && e.contains("1000"), "{e}");
        let e = read_torque_noise(&file_with("tau1,tau2\n0.1,0.2\n0.1,abc\n"), 2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("abc"), "{e}");
        let e = read_torque_noise(&file_with("0.1,0.2,0.3\n"), 1)
            .unwrap_err()
            .to_string();
        assert!(e.contains("3 columns"), "{e}");
        let e = read_torque_noise(&file_with("0.1,NaN\n"), 1).unwrap_err().to_string();
        assert!(e.contains("NaN"), "{e}");
    }
}
