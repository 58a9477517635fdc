//! The worker's command line, shared by `robopt-worker` and `robopt worker`:
//! parse, serve on the chosen transport, report how it ended, exit code.

use std::time::Duration;

use robopt_protocol::error::cause_chain;
use robopt_protocol::remote::{Credentials, Endpoint, Scheme, TlsFiles};
use robopt_protocol::services::PoolName;

use super::session::{Identity, Joining, ServeEnd};
use super::shm::{remove_pool_files_if_last, serve, ServeOptions};
use super::zenoh::{serve_remote, RemoteOptions};
use super::ServeError;

#[derive(Debug, Clone, clap::Args)]
#[command(group(clap::ArgGroup::new("coordinator").required(true).args(["pool", "connect"])))]
pub struct WorkerArgs {
    /// The shared-memory pool to join on this host (the coordinator's --pool).
    #[arg(long, conflicts_with = "connect")]
    pub pool: Option<String>,
    /// The zenoh endpoint of a coordinator on another host (its --listen), e.g. tls/10.0.0.1:7447.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Option<String>,
    /// With --connect: a file holding one line user:password, as the coordinator's.
    #[arg(long, value_name = "FILE", requires = "connect")]
    pub credentials: Option<std::path::PathBuf>,
    /// With a tls/ endpoint: a folder holding ca.pem (the coordinator's CA), cert.pem and
    /// key.pem (this worker's, from `robopt certs issue`).
    #[arg(long, value_name = "DIR", requires = "connect")]
    pub tls: Option<std::path::PathBuf>,
    /// With --connect: costing threads (default: one per available core).
    #[arg(long, requires = "connect")]
    pub threads: Option<usize>,
    /// Give up when no coordinator admits this worker within this many seconds
    /// (after a run: when no next run comes in that time).
    #[arg(long, default_value_t = 600.0)]
    pub join_timeout_s: f64,
    /// Serve one run and leave (without it, a worker waits for the next run on its
    /// pool after each, until stopped or idle for --join-timeout-s).
    #[arg(long)]
    pub once: bool,
    /// Report joining and leaving on stderr.
    #[arg(long)]
    pub verbose: bool,
    /// Announce another protocol version (for testing the refusal).
    #[arg(long, hide = true)]
    pub announce_protocol_version: Option<u32>,
    /// Announce another model build, 16 hex digits (for testing the refusal).
    #[arg(long, hide = true, value_parser = parse_build)]
    pub announce_model_build: Option<u64>,
    /// Spawned by a coordinator: open the pool only once stdin has a byte or
    /// ends (the coordinator has created the pool's services).
    #[arg(long, hide = true, requires = "pool")]
    pub start_on_stdin: bool,
}

/// Runs a worker to its end and returns the process exit code.
pub fn run_cli(args: &WorkerArgs) -> u8 {
    match serve_from_args(args) {
        Ok((end, peer)) => {
            match &end {
                ServeEnd::Refused(message) => eprintln!("robopt-worker: refused: {message}"),
                ServeEnd::NoCoordinator => eprintln!(
                    "robopt-worker: no coordinator admitted this worker to {peer} in {} s",
                    args.join_timeout_s
                ),
                _ => {}
            }
            end.exit_code()
        }
        Err(error) => {
            eprintln!("robopt-worker: {}", cause_chain(&error));
            error.exit_code()
        }
    }
}

/// Serves on the transport the arguments name; returns how it ended and
/// whom it served ("pool NAME", "the coordinator at ENDPOINT").
fn serve_from_args(args: &WorkerArgs) -> Result<(ServeEnd, String), ServeError> {
    crate::planar::lanes::Isa::chosen().map_err(ServeError::Usage)?;
    if !(args.join_timeout_s.is_finite() && args.join_timeout_s > 0.0) {
        return Err(ServeError::Usage(format!(
            "--join-timeout-s {}: must be a positive number of seconds",
            args.join_timeout_s
        )));
    }
    let join_timeout = Duration::from_secs_f64(args.join_timeout_s);
    let defaults = Identity::default();
    let identity = Identity {
        protocol_version: args.announce_protocol_version.unwrap_or(defaults.protocol_version),
        model_build: args.announce_model_build.unwrap_or(defaults.model_build),
    };
    if let Some(connect) = &args.connect {
        let endpoint = Endpoint::parse(connect, "--connect")?;
        let tls = match (endpoint.scheme(), &args.tls) {
            // A worker without a certificate of its own may still try: the
            // coordinator refuses it, and says so.
            (Scheme::Tls, Some(dir)) => Some(TlsFiles::load(dir, "--tls", false)?),
            (Scheme::Tls, None) => {
                return Err(ServeError::Usage(format!(
                    "--connect {endpoint}: a tls/ endpoint needs --tls DIR (ca.pem, cert.pem, key.pem from the coordinator's robopt certs issue)"
                )))
            }
            (Scheme::Tcp, Some(dir)) => {
                return Err(ServeError::Usage(format!(
                    "--tls {}: takes a tls/ endpoint, not --connect {endpoint}",
                    dir.display()
                )))
            }
            (Scheme::Tcp, None) => None,
        };
        let options = RemoteOptions {
            endpoint,
            tls,
            credentials: args
                .credentials
                .as_deref()
                .map(|path| Credentials::load(path, "--credentials"))
                .transpose()?,
            joining: Joining {
                identity,
                cores: match args.threads {
                    Some(0) => {
                        return Err(ServeError::Usage(
                            "--threads 0: a worker needs at least one costing thread".to_string(),
                        ))
                    }
                    Some(n) if n > 1024 => return Err(ServeError::Usage(format!("--threads {n}: at most 1024"))),
                    Some(n) => n as u32,
                    None => std::thread::available_parallelism().map_or(1, |n| n.get() as u32),
                },
                join_timeout,
                verbose: args.verbose,
            },
            once: args.once,
        };
        let (end, _) = serve_remote(&options)?;
        return Ok((end, format!("the coordinator at {connect}")));
    }
    let Some(pool) = args.pool.as_deref() else {
        return Err(ServeError::Usage(
            "give --pool NAME (this host) or --connect ENDPOINT (another host)".to_string(),
        ));
    };
    let pool = PoolName::parse(pool)?;
    let options = ServeOptions {
        pool: pool.clone(),
        joining: Joining {
            identity,
            cores: 1,
            join_timeout,
            verbose: args.verbose,
        },
        start_on_stdin: args.start_on_stdin,
        // A worker its coordinator started serves that run only.
        once: args.once || args.start_on_stdin,
    };
    let outcome = serve(&options);
    remove_pool_files_if_last(&pool);
    let (end, _) = outcome?;
    Ok((end, format!("pool {}", pool.as_str())))
}

fn parse_build(text: &str) -> Result<u64, String> {
    u64::from_str_radix(text, 16).map_err(|e| format!("{text:?}: not 16 hex digits ({e})"))
}
