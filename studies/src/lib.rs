//! The paper's simulation studies. Each module runs one study and writes its CSV and PNG files;
//! `crate::study_cmd` parses the arguments.

pub mod apex;
pub mod closed_loop;
pub mod output;
pub mod progress;
pub mod reach;
pub mod robustness;
pub mod schedule;
pub mod tracking;
pub mod twod;

use crate::CliError;
use crate::study_cmd::CommonArgs;
use control::HopperConfig;

/// The config a study runs with: `--config FILE` (parsed and validated by `control::config`) or
/// the built-in Hopper C values.
pub fn load_config(common: &CommonArgs) -> Result<HopperConfig, CliError> {
    let Some(path) = &common.config else {
        return Ok(HopperConfig::HOPPER_C);
    };
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("cannot read config file {name}: {e}")))?;
    control::config::parse_1d_config(&text, &name).map_err(|e| CliError::Input(e.to_string()))
}
