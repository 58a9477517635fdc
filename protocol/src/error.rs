//! Why a problem definition was refused.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ProblemError {
    #[error("cannot read problem file {path}: {source}")]
    Unreadable { path: PathBuf, source: std::io::Error },
    #[error("problem file {path} is not a valid problem definition: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("unknown task {name:?}: the built-in tasks are {known}")]
    UnknownTask { name: String, known: String },
    #[error("{field} = {value}: {reason}")]
    Invalid {
        field: String,
        value: String,
        reason: String,
    },
}

impl ProblemError {
    pub fn invalid(field: impl Into<String>, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        ProblemError::Invalid {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// `error` and its causes, one per line after the first, as the binaries
/// print them.
pub fn cause_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        text.push_str("\n  caused by: ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}
