//! `hopper study apex`.

use crate::CliError;

pub fn run(_args: &crate::study_cmd::ApexArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("`hopper study apex` is not implemented yet".into()))
}
