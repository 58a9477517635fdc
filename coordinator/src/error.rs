//! How a command fails, with its cause, and the exit code that says so.

use robopt_protocol::remote::RemoteError;
use robopt_protocol::services::PoolError;

/// Exit code 2: the input was refused before any work started.
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code 1: the run itself failed.
pub const EXIT_FAILED: u8 = 1;

type Cause = Box<dyn std::error::Error + Send + Sync>;

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad input, refused before any work: names the field and the value.
    #[error("{0}")]
    BadInput(String),
    /// The work started and could not finish; `source` is why, when known.
    #[error("{message}")]
    Failed {
        message: String,
        #[source]
        source: Option<Cause>,
    },
    /// Joining or using the shared-memory pool.
    #[error(transparent)]
    Pool(#[from] PoolError),
    /// An endpoint, credentials file or zenoh configuration.
    #[error(transparent)]
    Remote(#[from] RemoteError),
    /// SIGINT or SIGTERM stopped the command; `continue_with` is the
    /// command that continues it, when there is one.
    #[error("interrupted by {}{}", crate::interrupt::signal_name(*signal), continue_with.as_ref().map(|c| format!("; continue with: {c}")).unwrap_or_default())]
    Interrupted { signal: i32, continue_with: Option<String> },
    /// A file could not be read or written; `context` names it.
    #[error("{context}")]
    Io {
        context: String,
        #[source]
        source: std::io::Error,
    },
}

impl RunError {
    pub fn bad_input(message: impl std::fmt::Display) -> RunError {
        RunError::BadInput(message.to_string())
    }

    pub fn failed(message: impl std::fmt::Display) -> RunError {
        RunError::Failed {
            message: message.to_string(),
            source: None,
        }
    }

    /// A failure with its cause kept for the error chain.
    pub fn failed_because(
        message: impl std::fmt::Display,
        source: impl std::error::Error + Send + Sync + 'static,
    ) -> RunError {
        RunError::Failed {
            message: message.to_string(),
            source: Some(Box::new(source)),
        }
    }

    /// `failed_because` as a closure, for `map_err`.
    pub fn because<E: std::error::Error + Send + Sync + 'static>(
        message: impl std::fmt::Display,
    ) -> impl FnOnce(E) -> RunError {
        let message = message.to_string();
        move |source| RunError::failed_because(message, source)
    }

    /// An I/O failure on what `context` names.
    pub fn io(context: impl std::fmt::Display) -> impl FnOnce(std::io::Error) -> RunError {
        let context = context.to_string();
        move |source| RunError::Io { context, source }
    }

    pub fn exit_code(&self) -> u8 {
        match self {
            RunError::BadInput(_)
            | RunError::Pool(PoolError::BadName { .. })
            | RunError::Remote(
                RemoteError::Endpoint { .. }
                | RemoteError::Credentials { .. }
                | RemoteError::CredentialsUnreadable { .. },
            ) => EXIT_BAD_INPUT,
            // As a shell reports a process a signal ended: 128 + signal.
            RunError::Interrupted { signal, .. } => u8::try_from(128 + signal).unwrap_or(EXIT_FAILED),
            _ => EXIT_FAILED,
        }
    }

    pub fn is_bad_input(&self) -> bool {
        self.exit_code() == EXIT_BAD_INPUT
    }
}
