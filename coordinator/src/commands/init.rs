//! `robopt init [FILE]`: a commented problem file to start from, with every
//! key at its default value.

use std::path::PathBuf;

use crate::input::write_atomically;
use crate::RunError;

/// The commented template: every section and key with its default, unit
/// and meaning. It reads back as the default problem (a test checks it,
/// and that the README shows it).
pub const TEMPLATE: &str = include_str!("template.toml");

#[derive(Debug, Clone, clap::Args)]
pub struct InitArgs {
    /// Where to write the template (default: print it).
    pub file: Option<PathBuf>,
    /// Overwrite FILE if it exists.
    #[arg(long)]
    pub force: bool,
}

/// `robopt init`.
pub fn init(args: &InitArgs) -> Result<String, RunError> {
    let Some(file) = &args.file else {
        return Ok(TEMPLATE.to_string());
    };
    if file.exists() && !args.force {
        return Err(RunError::bad_input(format!(
            "{}: the file exists; pass --force to overwrite it",
            file.display()
        )));
    }
    write_atomically(file, TEMPLATE.as_bytes()).map_err(RunError::io(format!("cannot write {}", file.display())))?;
    Ok(format!(
        "wrote {} (every key at its default; edit it, then: robopt run --problem {})",
        file.display(),
        file.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use robopt_protocol::Problem;

    #[test]
    fn the_template_reads_back_as_the_default_problem() {
        assert_eq!(Problem::from_toml(TEMPLATE).unwrap(), Problem::default());
    }

    #[test]
    fn the_template_names_every_key_of_every_section() {
        let problem = toml::Value::try_from(Problem::default()).unwrap();
        let template: toml::Table = toml::from_str(TEMPLATE).unwrap();
        for (section, keys) in problem.as_table().unwrap() {
            for key in keys.as_table().unwrap().keys() {
                assert!(
                    template.get(section).and_then(|s| s.get(key)).is_some(),
                    "[{section}] {key} is missing from the template"
                );
            }
        }
    }

    #[test]
    fn the_readme_shows_the_template() {
        let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md")).unwrap();
        assert!(
            readme.contains(TEMPLATE.trim_end()),
            "the README's problem file must be coordinator/src/commands/template.toml, verbatim"
        );
    }
}
