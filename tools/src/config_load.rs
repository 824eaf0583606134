//! Reading the hopper config: a file given with `--config`, or the embedded Hopper C default.
//!
//! Parsing and validation are `control::config` (pure); this module only does the I/O and turns
//! every failure into `CliError::Input` (exit 2), which names the file.

use crate::CliError;
use control::HopperConfig;
use control::config::parse_1d_config;
use std::path::Path;

/// The shipped config, compiled in so that `hopper model stance` works from any directory.
const DEFAULT_TEXT: &str = include_str!("../../config/hopper-c.toml");

/// How errors and summaries name the embedded default.
pub const DEFAULT_SOURCE: &str = "config/hopper-c.toml (embedded default)";

/// The config in `path`, or the embedded default with no path. Never panics on bad input.
pub fn load(path: Option<&Path>) -> Result<HopperConfig, CliError> {
    let Some(path) = path else {
        return parse_1d_config(DEFAULT_TEXT, DEFAULT_SOURCE)
            .map_err(|e| CliError::Input(e.to_string()));
    };
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::Input(format!("cannot read config file {name}: {e}")))?;
    parse_1d_config(&text, &name).map_err(|e| CliError::Input(e.to_string()))
}

/// How a summary names where the config came from.
pub fn source_name(path: Option<&Path>) -> String {
    path.map_or_else(|| DEFAULT_SOURCE.to_string(), |p| p.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_default_is_exactly_hopper_c() {
        assert!(matches!(load(None), Ok(cfg) if cfg == HopperConfig::HOPPER_C));
    }

    #[test]
    fn a_missing_file_is_an_input_error_naming_it() {
        let path = Path::new("/nonexistent/dir/hopper.toml");
        match load(Some(path)) {
            Err(CliError::Input(msg)) => {
                assert!(
                    msg.contains("cannot read config file /nonexistent/dir/hopper.toml"),
                    "{msg}"
                )
            }
            other => panic!("expected an input error, got {other:?}"),
        }
    }
}
