//! The paper's simulation studies (Section IV and V, Figs. 3, 5–11, 13–14), their plots and
//! outputs. Each study module takes its own options (plain data) and writes its CSV and PNG files
//! and a JSON summary; the `hopper study` command (the tools crate) maps its arguments onto them.
//!
//! - [`reach`]: the reachability map of Fig. 3;
//! - [`apex`]: one controller tracking the base apex schedule on seeded terrain (Figs. 7–8);
//! - [`robustness`]: the SSE surface over the friction the controller assumes (Figs. 9–11);
//! - [`identify`]: the controller learning its actuator online from a wrong belief (issue 14);
//! - [`tracking`]: EFL tracking a friction-free 6 A reference (Figs. 5–6);
//! - [`twod`]: the planar hopper over the apex schedule, naive or corrected (Figs. 13–14).
//!
//! [`closed_loop`] and [`schedule`] are what the 1D closed-loop studies share; [`plot`] draws
//! every figure (also `hopper log plot`'s); [`output`] writes the files.

pub mod apex;
pub mod closed_loop;
pub mod identify;
pub mod montecarlo;
pub mod output;
pub mod plot;
pub mod progress;
pub mod reach;
pub mod robustness;
pub mod schedule;
pub mod tracking;
pub mod twod;

use control::HopperConfig;
use std::fmt;
use std::path::PathBuf;

/// A study's failure: `Input` for anything the user can fix in what they passed (the CLI exits 2),
/// `Runtime` for a failure while running (exit 1).
#[derive(Debug)]
pub enum StudyError {
    Input(String),
    Runtime(String),
}

impl fmt::Display for StudyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            StudyError::Input(m) | StudyError::Runtime(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for StudyError {}

/// What every 1D study shares: the model config, where to write, whether to print JSON.
#[derive(Debug, Clone, Default)]
pub struct Common {
    /// Model/controller config (TOML like config/hopper-c.toml); `None`: the built-in Hopper C values.
    pub config: Option<PathBuf>,
    /// Output directory for CSV and PNG files; `None`: out/study-<name>/.
    pub out: Option<PathBuf>,
    /// Print a JSON summary as the last line of stdout.
    pub json: bool,
}

/// The config a study runs with: `config` (parsed and validated by `control::config`) or
/// the built-in Hopper C values.
pub fn load_config(common: &Common) -> Result<HopperConfig, StudyError> {
    let Some(path) = &common.config else {
        return Ok(HopperConfig::HOPPER_C);
    };
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| StudyError::Input(format!("cannot read config file {name}: {e}")))?;
    control::config::parse_1d_config(&text, &name).map_err(|e| StudyError::Input(e.to_string()))
}
