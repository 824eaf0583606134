//! `hopper run`: Start hopper-sim, hopper-planner and hopperd, hop, and print a summary.

use crate::cli_error::CliError;
use clap::Args;

#[derive(Debug, Args)]
pub struct RunArgs {}

pub fn run(_args: RunArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("hopper run: not built yet".into()))
}
