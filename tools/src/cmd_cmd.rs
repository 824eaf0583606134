//! `hopper cmd`: Commands to hopperd: arm, disarm, reset, apex H.

use crate::cli_error::CliError;
use clap::Args;

#[derive(Debug, Args)]
pub struct CmdArgs {}

pub fn run(_args: CmdArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("hopper cmd: not built yet".into()))
}
