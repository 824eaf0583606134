//! `hopper log`: record the stack's channels to MCAP (`record`), write a recording's channels as
//! CSV (`export`), and plot a recording like the paper's Figs. 5–7 (`plot`).

use crate::cli_error::CliError;
use clap::{Args, Subcommand};
use std::path::PathBuf;

#[path = "log/export.rs"]
mod export;
#[path = "log/plot.rs"]
mod plot;
#[path = "log/record.rs"]
mod record;

#[derive(Debug, Args)]
pub struct LogArgs {
    #[command(subcommand)]
    command: LogCommand,
}

#[derive(Debug, Subcommand)]
enum LogCommand {
    /// Record hopper/state, events, plan, stats (and raw CAN frames with --can) to an MCAP file.
    Record(record::RecordArgs),
    /// Write each channel of a recording as a CSV file (arrays go to files of their own).
    Export {
        /// The recording.
        file: PathBuf,
        /// Directory for the CSV files (created if missing).
        #[arg(long, value_name = "DIR")]
        csv: PathBuf,
    },
    /// Plot a recording: apexes against their targets, L against L_ref, La, the current.
    Plot {
        /// The recording.
        file: PathBuf,
        /// The PNG to write.
        #[arg(long, value_name = "PNG")]
        out: PathBuf,
    },
}

pub fn run(args: LogArgs) -> Result<(), CliError> {
    match args.command {
        LogCommand::Record(a) => record::run(&a),
        LogCommand::Export { file, csv } => export::run(&file, &csv),
        LogCommand::Plot { file, out } => plot::run(&file, &out),
    }
}
