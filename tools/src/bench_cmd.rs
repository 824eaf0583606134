//! `hopper bench`. Not implemented yet.

use crate::CliError;
use clap::Args;

#[derive(Args)]
pub struct BenchArgs {}

pub fn run(_args: BenchArgs) -> Result<(), CliError> {
    Err(CliError::Runtime(
        "`hopper bench` is not implemented yet".into(),
    ))
}
