//! `robopt`: parse the arguments, run the command, map the result to an exit
//! code (0 success, 1 run failed, 2 bad input).

use std::process::ExitCode;

use clap::Parser;
use robopt_coordinator::cli::{Cli, Command};
use robopt_coordinator::commands;

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Run(args) => commands::run(args),
        Command::Simulate(args) => commands::simulate(args),
        Command::Cost(args) => commands::cost(args),
        Command::Bench(args) => robopt_coordinator::bench::bench(args),
        Command::Study(args) => robopt_coordinator::study::study(args),
        Command::Verify(args) => commands::verify(args),
        Command::Worker(args) => return ExitCode::from(robopt_worker::serve::run_cli(args)),
    };
    match result {
        Ok(output) => {
            print!("{output}");
            if !output.ends_with('\n') {
                println!();
            }
            ExitCode::SUCCESS
        }
        Err(error) => {
            eprintln!("robopt: {error}");
            ExitCode::from(error.exit_code())
        }
    }
}
