//! `robopt-worker`: joins a robopt pool and costs designs for its
//! coordinator. Exit codes: 0 orderly end, 1 failure, 2 bad input or refused.

use std::process::ExitCode;

use clap::Parser;
use robopt_worker::serve::{run_cli, WorkerArgs};

#[derive(Debug, Parser)]
#[command(
    name = "robopt-worker",
    version,
    about = "Costs robot designs for a robopt coordinator over shared memory"
)]
struct Cli {
    #[command(flatten)]
    args: WorkerArgs,
}

fn main() -> ExitCode {
    ExitCode::from(run_cli(&Cli::parse().args))
}
