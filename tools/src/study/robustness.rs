//! `hopper study robustness`.

use crate::CliError;

pub fn run(_args: &crate::study_cmd::RobustnessArgs) -> Result<(), CliError> {
    Err(CliError::Runtime("`hopper study robustness` is not implemented yet".into()))
}
