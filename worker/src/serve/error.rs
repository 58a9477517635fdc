//! Why a worker could not serve: what it was doing, and the cause.

use robopt_protocol::remote::RemoteError;
use robopt_protocol::services::PoolError;

type Cause = Box<dyn std::error::Error + Send + Sync>;

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Bad input on the command line: exit code 2.
    #[error("{0}")]
    Usage(String),
    #[error(transparent)]
    Pool(#[from] PoolError),
    #[error(transparent)]
    Remote(#[from] RemoteError),
    /// An iceoryx2 port or wait set could not be made or used.
    #[error("cannot {action}")]
    Port {
        action: &'static str,
        #[source]
        source: Cause,
    },
    /// A zenoh declaration or put failed.
    #[error("cannot {action}")]
    Zenoh {
        action: &'static str,
        #[source]
        source: zenoh::Error,
    },
    #[error("cannot handle signal {signal}")]
    Signal {
        signal: i32,
        #[source]
        source: std::io::Error,
    },
    #[error("the costing threads are gone")]
    ThreadsGone,
}

impl ServeError {
    /// Wraps an iceoryx2 error with what the worker was doing.
    pub fn port<E: std::error::Error + Send + Sync + 'static>(action: &'static str) -> impl FnOnce(E) -> ServeError {
        move |source| ServeError::Port {
            action,
            source: Box::new(source),
        }
    }

    /// Wraps a zenoh error with what the worker was doing.
    pub fn zenoh(action: &'static str) -> impl FnOnce(zenoh::Error) -> ServeError {
        move |source| ServeError::Zenoh { action, source }
    }

    /// 2 for bad input, 1 for a failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            ServeError::Usage(_) | ServeError::Remote(RemoteError::Endpoint { .. }) => 2,
            ServeError::Remote(RemoteError::Credentials { .. } | RemoteError::CredentialsUnreadable { .. }) => 2,
            ServeError::Pool(PoolError::BadName { .. }) => 2,
            _ => 1,
        }
    }
}
