//! The stack config a recording was made with: what `log record` notes in the recording and
//! what `replay` builds the controller from.
//!
//! As hopperd and hopper-planner read it, with the same loader (`stack_config`): a
//! `hopperd.toml` and the model and CAN configs it names, or the embedded configs when no file is
//! given. The texts travel in the recording's metadata (`hopperd_config`, `model_config`,
//! `can_config`), so a recording replays on another machine without the files, the planar
//! robot's as the 1D one's.

use control::HopperConfig;
use stack_config::{DaemonConfig, Source, Sources};
use std::collections::BTreeMap;
use std::path::Path;

/// Metadata keys of the three config texts.
pub const META_DAEMON: &str = "hopperd_config";
pub const META_MODEL: &str = "model_config";
pub const META_CAN: &str = "can_config";

/// The texts (None: the embedded configs).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConfigTexts {
    pub sources: Option<Sources>,
}

impl ConfigTexts {
    /// From a hopperd.toml path (its model and CAN configs resolved against it), or the defaults.
    pub fn from_file(path: Option<&Path>) -> Result<Self, String> {
        let Some(path) = path else {
            return Ok(Self::default());
        };
        let sources = Sources::read(path).map_err(|e| e.to_string())?;
        Ok(Self {
            sources: Some(sources),
        })
    }

    /// From a recording's metadata (the embedded configs for what it does not hold).
    pub fn from_metadata(meta: &BTreeMap<String, String>) -> Self {
        if !meta.contains_key(META_DAEMON) {
            return Self::default();
        }
        let mut sources = Sources::embedded();
        for (key, source) in [
            (META_DAEMON, &mut sources.daemon),
            (META_MODEL, &mut sources.model),
            (META_CAN, &mut sources.can),
        ] {
            if let Some(text) = meta.get(key) {
                *source = Source {
                    name: format!("the recording's {key}"),
                    text: text.clone(),
                };
            }
        }
        Self {
            sources: Some(sources),
        }
    }

    /// The metadata entries for these texts.
    pub fn to_metadata(&self, meta: &mut BTreeMap<String, String>) {
        let Some(s) = &self.sources else {
            return;
        };
        for (key, source) in [
            (META_DAEMON, &s.daemon),
            (META_MODEL, &s.model),
            (META_CAN, &s.can),
        ] {
            meta.insert(key.into(), source.text.clone());
        }
    }

    /// Parsed and validated.
    pub fn parse(&self) -> Result<(DaemonConfig, HopperConfig), String> {
        let stack = match &self.sources {
            Some(s) => s.parse(),
            None => Sources::embedded().parse(),
        }
        .map_err(|e| e.to_string())?;
        Ok((stack.daemon, stack.model))
    }
}
