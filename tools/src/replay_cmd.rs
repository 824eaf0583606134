//! `hopper replay`: Re-run the controller on a recording and check every current is bit-identical.

use crate::cli_error::CliError;
use clap::Args;

#[derive(Debug, Args)]
pub struct ReplayArgs {}

pub fn run(_args: ReplayArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("hopper replay: not built yet".into()))
}
