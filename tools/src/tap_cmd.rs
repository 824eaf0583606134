//! `hopper tap`: Live view of hopperd's state stream.

use crate::cli_error::CliError;
use clap::Args;

#[derive(Debug, Args)]
pub struct TapArgs {}

pub fn run(_args: TapArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("hopper tap: not built yet".into()))
}
