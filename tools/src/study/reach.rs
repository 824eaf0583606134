//! `hopper study reach`.

use crate::CliError;

pub fn run(_args: &crate::study_cmd::ReachArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("`hopper study reach` is not implemented yet".into()))
}
