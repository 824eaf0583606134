//! `hopper model`. Not implemented yet.

use crate::CliError;
use clap::Args;

#[derive(Args)]
pub struct ModelArgs {}

pub fn run(_args: ModelArgs) -> Result<(), CliError> {
    Err(CliError::Runtime(
        "`hopper model` is not implemented yet".into(),
    ))
}
