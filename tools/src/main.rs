//! `hopper`: the command a person uses with the robot and the simulator.
//!
//! Each subcommand lives in its own module; `main` only parses and dispatches, and maps errors to
//! exit codes: 0 success, 1 a failure at run time, 2 bad input (arguments, config files).

mod bench_cmd;
mod calibrate_cmd;
mod can_cmd;
mod cli_error;
mod cmd_cmd;
mod config_cmd;
mod config_load;
mod diag;
mod foxglove_cmd;
mod hw_cmd;
mod log_cmd;
mod model_cmd;
mod replay_cmd;
mod run_cmd;
mod shell_cmd;
mod study_cmd;
mod tap_cmd;

use clap::{CommandFactory, Parser, Subcommand};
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
    /// Start the stack (hopper-sim, hopper-planner, hopperd), hop N times, print a summary.
    ///
    /// `hopper cmd stop` during a run lands the robot: the drives stay armed on a brake that
    /// never pushes the carriage out, the apex decays over the next hops, and once it stands
    /// still on its foot hopperd idles the drives (fault Stopped; the run ends, exit 1 naming
    /// it). The landing's hops are not counted. A second stop, a fault or
    /// safety.landing_timeout_s (15 s) stop at once.
    Run(run_cmd::RunArgs),
    /// Live view of hopperd's state: phase, L, La, u, apexes, latency, faults.
    Tap(tap_cmd::TapArgs),
    /// Serve hopperd's channels live to Foxglove over its WebSocket protocol.
    Foxglove(foxglove_cmd::FoxgloveArgs),
    /// Record the stack's channels to MCAP; export or plot a recording.
    Log(log_cmd::LogArgs),
    /// Re-run the controller on a recording and check the currents are bit-identical.
    Replay(replay_cmd::ReplayArgs),
    /// Send hopperd a command (arm, disarm, reset, apex H) and print its answer.
    Cmd(cmd_cmd::CmdArgs),
    /// The drives on the bus: `hw check` lists each configured node, PASS or FAIL, before arming.
    Hw(hw_cmd::HwArgs),
    /// Find the encoders' zeros and directions (robot at rest on its foot) and write the
    /// calibration file hopperd loads; moves the robot at a low, bounded current.
    Calibrate(calibrate_cmd::CalibrateArgs),
    /// Config files: `config check FILE` names its kind and checks it.
    Config(config_cmd::ConfigArgs),
    /// Print the shell completion script for SHELL (bash, zsh, fish, elvish, powershell).
    Completions(shell_cmd::CompletionsArgs),
    /// Write the man pages (one per command and subcommand) into a directory.
    Man(shell_cmd::ManArgs),
}

fn main() -> ExitCode {
    let cli: Cli = proc_rt::args::parse_allowing_negative_numbers();
    let result = match cli.command {
        Command::Model(args) => model_cmd::run(args),
        Command::Can(args) => can_cmd::run(args),
        Command::Study(args) => study_cmd::run(args),
        Command::Bench(args) => bench_cmd::run(args),
        Command::Run(args) => run_cmd::run(args),
        Command::Tap(args) => tap_cmd::run(args),
        Command::Foxglove(args) => foxglove_cmd::run(args),
        Command::Log(args) => log_cmd::run(args),
        Command::Replay(args) => replay_cmd::run(args),
        Command::Cmd(args) => cmd_cmd::run(args),
        Command::Hw(args) => hw_cmd::run(args),
        Command::Calibrate(args) => calibrate_cmd::run(args),
        Command::Config(args) => config_cmd::run(args),
        Command::Completions(args) => shell_cmd::completions(&args, Cli::command()),
        Command::Man(args) => shell_cmd::man(&args, Cli::command()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("hopper: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
