//! `hopper study tracking`.

use crate::CliError;

pub fn run(_args: &crate::study_cmd::TrackingArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("`hopper study tracking` is not implemented yet".into()))
}
