//! The daemon config a recording was made with: what `log record` notes in the recording and
//! what `replay` builds the controller from.
//!
//! As hopperd and hopper-planner read it: a `hopperd.toml` whose `files.model_config` is relative
//! to it, or the embedded `config/hopperd.toml` with the embedded Hopper C model when no file is
//! given. The texts travel in the recording's metadata (`hopperd_config`, `model_config`), so a
//! recording replays on another machine without the files.

use control::HopperConfig;
use daemon::config::{DEFAULT_HOPPERD_TOML, DaemonConfig};
use std::collections::BTreeMap;
use std::path::Path;

/// Metadata keys of the two config texts.
pub const META_DAEMON: &str = "hopperd_config";
pub const META_MODEL: &str = "model_config";

/// The two texts (None: the embedded defaults) and the origin names used in errors.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConfigTexts {
    pub daemon: Option<(String, String)>,
    pub model: Option<(String, String)>,
}

impl ConfigTexts {
    /// From a hopperd.toml path (its model config resolved against it), or the defaults.
    pub fn from_file(path: Option<&Path>) -> Result<Self, String> {
        let Some(path) = path else {
            return Ok(Self::default());
        };
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read the daemon config {name}: {e}"))?;
        let daemon = DaemonConfig::from_toml_str(&text, &name).map_err(|e| e.to_string())?;
        let model_path = daemon.resolve(path, &daemon.files.model_config);
        let model_name = model_path.display().to_string();
        let model_text = std::fs::read_to_string(&model_path)
            .map_err(|e| format!("cannot read the model config {model_name}: {e}"))?;
        Ok(Self {
            daemon: Some((name, text)),
            model: Some((model_name, model_text)),
        })
    }

    /// From a recording's metadata (defaults for what it does not hold).
    pub fn from_metadata(meta: &BTreeMap<String, String>) -> Self {
        let take = |k: &str| {
            meta.get(k)
                .map(|t| (format!("the recording's {k}"), t.clone()))
        };
        Self {
            daemon: take(META_DAEMON),
            model: take(META_MODEL),
        }
    }

    /// The metadata entries for these texts.
    pub fn to_metadata(&self, meta: &mut BTreeMap<String, String>) {
        if let Some((_, t)) = &self.daemon {
            meta.insert(META_DAEMON.into(), t.clone());
        }
        if let Some((_, t)) = &self.model {
            meta.insert(META_MODEL.into(), t.clone());
        }
    }

    /// Parsed and validated.
    pub fn parse(&self) -> Result<(DaemonConfig, HopperConfig), String> {
        let daemon = match &self.daemon {
            Some((name, text)) => DaemonConfig::from_toml_str(text, name),
            None => DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "embedded hopperd.toml"),
        }
        .map_err(|e| e.to_string())?;
        let model = match &self.model {
            Some((name, text)) => {
                control::config::parse_config(text, name).map_err(|e| e.to_string())?
            }
            None => HopperConfig::HOPPER_C,
        };
        Ok((daemon, model))
    }
}
