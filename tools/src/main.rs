//! `hopper`: the command a person uses with the robot and the simulator.
//!
//! Each subcommand lives in its own module; `main` only parses and dispatches, and maps errors to
//! exit codes: 0 success, 1 a failure at run time, 2 bad input (arguments, config files).

mod bench_cmd;
mod can_cmd;
mod cli_error;
mod config_load;
mod model_cmd;
mod plot;
mod study;
mod study_cmd;

use clap::{Parser, Subcommand};
use cli_error::CliError;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "hopper",
    version,
    about = "Control, simulation and diagnostics for series-elastic hopping robots"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The model: one stance solved analytically or numerically, its trajectory.
    Model(model_cmd::ModelArgs),
    /// CAN capture tools: dump a bus in candump's log format, play a capture back.
    Can(can_cmd::CanArgs),
    /// The paper's simulation studies: apex tracking, robustness, reachability, tracking.
    Study(study_cmd::StudyArgs),
    /// Benchmarks: the FF solve, the CAN transports, the loop.
    Bench(bench_cmd::BenchArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Model(args) => model_cmd::run(args),
        Command::Can(args) => can_cmd::run(args),
        Command::Study(args) => study_cmd::run(args),
        Command::Bench(args) => bench_cmd::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hopper: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
