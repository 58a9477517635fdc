//! `robopt`: parse the arguments, run the command, map the result to an exit
//! code (0 success, 1 run failed, 2 bad input). Errors are printed with
//! their causes; a closed stdout (`robopt … | head -1`) is a quiet success.

use std::io::Write;
use std::process::ExitCode;

use clap::Parser;
use robopt_coordinator::cli::{Cli, Command};
use robopt_coordinator::commands;
use robopt_protocol::error::cause_chain;

fn main() -> ExitCode {
    let cli = Cli::parse();
    // Checked before any work, in every command (a worker started by `run`
    // inherits the variable, and checks it too).
    if let Err(message) = robopt_worker::planar::lanes::Isa::chosen() {
        eprintln!("robopt: {message}");
        return ExitCode::from(robopt_coordinator::error::EXIT_BAD_INPUT);
    }
    if !matches!(cli.command, Command::Worker(_)) {
        if let Err(error) = robopt_coordinator::interrupt::install() {
            eprintln!("robopt: {}", cause_chain(&error));
            return ExitCode::from(error.exit_code());
        }
    }
    let result = match &cli.command {
        Command::Init(args) => commands::init(args),
        Command::Run(args) => commands::run(args),
        Command::Simulate(args) => commands::simulate(args),
        Command::Cost(args) => commands::cost(args),
        Command::Bench(args) => robopt_coordinator::bench::bench(args),
        Command::Study(args) => robopt_coordinator::study::study(args),
        Command::Verify(args) => commands::verify(args),
        Command::Plot(args) => commands::plot(args),
        Command::Certs(args) => commands::certs(args),
        Command::Import(args) => commands::import(args),
        Command::Worker(args) => return ExitCode::from(robopt_worker::serve::run_cli(args)),
    };
    match result {
        Ok(output) => {
            let mut stdout = std::io::stdout().lock();
            let newline = if output.ends_with('\n') { "" } else { "\n" };
            match write!(stdout, "{output}{newline}").and_then(|()| stdout.flush()) {
                Ok(()) => ExitCode::SUCCESS,
                // Whoever reads our output stopped reading: nothing is lost
                // that they wanted.
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("robopt: cannot write the output: {e}");
                    ExitCode::from(robopt_coordinator::error::EXIT_FAILED)
                }
            }
        }
        Err(error) => {
            eprintln!("robopt: {}", cause_chain(&error));
            ExitCode::from(error.exit_code())
        }
    }
}
