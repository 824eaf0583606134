//! `hopper can`. Not implemented yet.

use crate::CliError;
use clap::Args;

#[derive(Args)]
pub struct CanArgs {}

pub fn run(_args: CanArgs) -> Result<(), CliError> {
    Err(CliError::Runtime(
        "`hopper can` is not implemented yet".into(),
    ))
}
