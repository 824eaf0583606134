//! `hopper log`: Record the stack's channels to MCAP, export and plot recordings.

use crate::cli_error::CliError;
use clap::Args;

#[derive(Debug, Args)]
pub struct LogArgs {}

pub fn run(_args: LogArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("hopper log: not built yet".into()))
}
