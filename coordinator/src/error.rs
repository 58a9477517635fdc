//! How a command fails, and the exit code that says so.

/// Exit code 2: the input was refused before any work started.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code 1: the run itself failed.
pub const EXIT_FAILED: u8 = 1;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad input, refused before any work: names the field and the value.
    #[error("{0}")]
    BadInput(String),
    /// The work started and could not finish.
    #[error("{0}")]
    Failed(String),
}

impl RunError {
    pub fn bad_input(message: impl std::fmt::Display) -> RunError {
        RunError::BadInput(message.to_string())
    }

    pub fn failed(message: impl std::fmt::Display) -> RunError {
        RunError::Failed(message.to_string())
    }

    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::BadInput(_) => EXIT_BAD_INPUT,
            RunError::Failed(_) => EXIT_FAILED,
        }
    }
}
