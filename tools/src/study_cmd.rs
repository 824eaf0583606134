//! `hopper study`. Not implemented yet.

use crate::CliError;
use clap::Args;

#[derive(Args)]
pub struct StudyArgs {}

pub fn run(_args: StudyArgs) -> Result<(), CliError> {
    Err(CliError::Runtime(
        "`hopper study` is not implemented yet".into(),
    ))
}
