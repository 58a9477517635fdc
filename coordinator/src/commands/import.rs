//! `robopt import urdf FILE --tip LINK`: a problem file of a URDF robot's
//! serial chain (`crate::import`).

use std::path::PathBuf;

use clap::{Args, Subcommand};

use crate::import::{problem_toml, urdf};
use crate::input::write_atomically;
use crate::prework::friction_check;
use crate::RunError;

#[derive(Debug, Clone, Args)]
pub struct ImportArgs {
    #[command(subcommand)]
    pub format: ImportFormat,
}

#[derive(Debug, Clone, Subcommand)]
pub enum ImportFormat {
    /// The serial chain of a URDF robot from --root (default: its root link) to --tip, as a
    /// complete, commented DH problem file: the URDF's joint coordinates, a base pose, each link's
    /// merged body in its DH frame, limits, damping, a task stub and the study's disturbance.
    Urdf(UrdfArgs),
}

#[derive(Debug, Clone, Args)]
pub struct UrdfArgs {
    /// The URDF file (XML; xacro must be expanded first).
    #[arg(value_name = "FILE")]
    pub file: PathBuf,
    /// The link the chain ends at (its origin is the tool point).
    #[arg(long, value_name = "LINK")]
    pub tip: String,
    /// The link the chain starts from (fixed: the world); default the URDF's root link.
    #[arg(long, value_name = "LINK")]
    pub root: Option<String>,
    /// Where to write the problem file (default: standard output).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
    /// Overwrite --out if it exists.
    #[arg(long)]
    pub force: bool,
}

/// `robopt import`.
pub fn import(args: &ImportArgs) -> Result<String, RunError> {
    let ImportFormat::Urdf(args) = &args.format;
    let text = std::fs::read_to_string(&args.file)
        .map_err(RunError::io(format!("cannot read the URDF {}", args.file.display())))?;
    let imported = urdf::import(&text, args.root.as_deref(), &args.tip)
        .map_err(|e| RunError::bad_input(format!("{}: {e}", args.file.display())))?;
    let source = args.file.display().to_string();
    // What it writes must read as a problem (a check of the writer).
    let read = |toml: &str| match robopt_protocol::Problem::from_toml(toml) {
        Ok(robopt_protocol::Problem::Dh(problem)) => Ok(problem),
        Ok(_) => Err(RunError::failed(
            "the imported problem reads back as a planar arm".to_string(),
        )),
        Err(e) => Err(RunError::failed(format!(
            "the imported problem does not read back: {e}"
        ))),
    };
    let mut toml = problem_toml(&imported, &source, None);
    // The URDF's damping may need substeps for a stable integration
    // anywhere in the joints' range.
    let problem = read(&toml)?;
    let chain = robopt_worker::chain::cost::nominal_chain(&problem, &[]);
    if let Some(friction) = friction_check(&problem, &chain, &urdf::sample_configurations(&imported.links))? {
        if friction.figure > 1.0 {
            toml = problem_toml(
                &imported,
                &source,
                Some((friction.figure, friction.joint, friction.substeps_for_one)),
            );
            read(&toml)?;
        }
    }
    let Some(out) = &args.out else {
        return Ok(toml);
    };
    if out.exists() && !args.force {
        return Err(RunError::bad_input(format!(
            "--out {}: it exists; pass --force to overwrite it",
            out.display()
        )));
    }
    write_atomically(out, toml.as_bytes()).map_err(RunError::io(format!("cannot write {}", out.display())))?;
    Ok(format!(
        "wrote {}: {} joints from {:?} to {:?} of {:?}; the DH model's tool is within {:.1e} m of the URDF's tip{}",
        out.display(),
        imported.links.len(),
        imported.root,
        imported.tip,
        imported.robot,
        imported.check_m,
        if imported.snapped.is_empty() {
            String::new()
        } else {
            format!(
                " ({} axis pair(s) snapped: see the file's notes)",
                imported.snapped.len()
            )
        }
    ))
}
