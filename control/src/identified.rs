//! The identified actuator parameters kept between runs: a small TOML file
//! (`identified.toml`) in a state directory, the next start's belief, with the config's values
//! as the fallback. Parsing and validation only; the caller reads and writes the file.
//!
//! ```toml
//! format_version = 2
//! saved_unix_s = 1766259000.0
//! gamma_n_per_a = 45.99
//! b1_n_s_per_m = 3.40
//! f1_n = 1.45
//! k_n_per_m = 2270.0
//! gamma_std_n_per_a = 0.02
//! b1_std_n_s_per_m = 0.9
//! f1_std_n = 0.1
//! k_std_n_per_m = 4.0
//! windows = 12
//! ```
//!
//! Format 1 (before k was identified) has no `k_n_per_m`: it is still read, with the config's k.

use crate::identify::{Estimate, EstimatorParams, N_PARAMS, PARAM_NAMES, with_theta};
use crate::params::ModelParams;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The file's name in its state directory.
pub const FILE_NAME: &str = "identified.toml";
/// The layout this code writes; it reads this one and format 1 (no k).
pub const FORMAT_VERSION: u32 = 2;

/// What the file holds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Identified {
    pub format_version: u32,
    /// When it was saved, seconds since the Unix epoch.
    pub saved_unix_s: f64,
    pub gamma_n_per_a: f64,
    pub b1_n_s_per_m: f64,
    pub f1_n: f64,
    /// The spring rate (format 2 on; absent in format 1: the config's).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_n_per_m: Option<f64>,
    /// Their standard deviations when saved.
    pub gamma_std_n_per_a: f64,
    pub b1_std_n_s_per_m: f64,
    pub f1_std_n: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k_std_n_per_m: Option<f64>,
    /// Windows the estimate had folded in.
    pub windows: u64,
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum IdentifiedError {
    #[error("{file}: not a valid identified-parameters file: {reason}")]
    Syntax { file: String, reason: String },
    #[error("{file}: format_version {found}, this hopper reads 1 and {FORMAT_VERSION}")]
    Version { file: String, found: u32 },
    #[error("{file}: format_version {version} {rule} k_n_per_m and k_std_n_per_m")]
    KPresence {
        file: String,
        version: u32,
        rule: &'static str,
    },
    #[error("{file}: {key} = {value} is {rule}")]
    Value {
        file: String,
        key: &'static str,
        value: f64,
        rule: String,
    },
}

impl Identified {
    /// The estimate `e` as saved at `now_unix_s`.
    pub fn from_estimate(e: &Estimate, now_unix_s: f64) -> Self {
        Self {
            format_version: FORMAT_VERSION,
            saved_unix_s: now_unix_s,
            gamma_n_per_a: e.gamma_n_per_a,
            b1_n_s_per_m: e.b1_n_s_per_m,
            f1_n: e.f1_n,
            k_n_per_m: Some(e.k_n_per_m),
            gamma_std_n_per_a: e.std[0],
            b1_std_n_s_per_m: e.std[1],
            f1_std_n: e.std[2],
            k_std_n_per_m: Some(e.std[3]),
            windows: e.windows,
        }
    }

    /// The file's text.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# not serialisable: {e}\n"))
    }

    /// Parses and checks `text` (named `file` in errors): every value finite, the parameters
    /// within the estimator's `bounds` (γ, b1, f1, k: [`EstimatorParams::bounds_for`] the
    /// config), the deviations and the time non-negative.
    pub fn parse(
        text: &str,
        file: &str,
        bounds: &[[f64; 2]; N_PARAMS],
    ) -> Result<Identified, IdentifiedError> {
        let id: Identified = toml::from_str(text).map_err(|e| IdentifiedError::Syntax {
            file: file.to_string(),
            reason: e.message().to_string(),
        })?;
        if !(1..=FORMAT_VERSION).contains(&id.format_version) {
            return Err(IdentifiedError::Version {
                file: file.to_string(),
                found: id.format_version,
            });
        }
        let has_k = (id.k_n_per_m.is_some(), id.k_std_n_per_m.is_some());
        let k_rule = match (id.format_version, has_k) {
            (1, (false, false)) | (2, (true, true)) => None,
            (1, _) => Some("has no"),
            _ => Some("needs both"),
        };
        if let Some(rule) = k_rule {
            return Err(IdentifiedError::KPresence {
                file: file.to_string(),
                version: id.format_version,
                rule,
            });
        }
        let bad = |key, value, rule: String| IdentifiedError::Value {
            file: file.to_string(),
            key,
            value,
            rule,
        };
        let values = [id.gamma_n_per_a, id.b1_n_s_per_m, id.f1_n];
        let k = id.k_n_per_m.map(|k| (3, k));
        for (i, v) in values.into_iter().enumerate().chain(k) {
            let [lo, hi] = bounds[i];
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(bad(PARAM_NAMES[i], v, format!("outside [{lo}, {hi}]")));
            }
        }
        for (key, v) in [
            ("gamma_std_n_per_a", id.gamma_std_n_per_a),
            ("b1_std_n_s_per_m", id.b1_std_n_s_per_m),
            ("f1_std_n", id.f1_std_n),
            ("k_std_n_per_m", id.k_std_n_per_m.unwrap_or(0.0)),
            ("saved_unix_s", id.saved_unix_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(key, v, "not finite and >= 0".into()));
            }
        }
        Ok(id)
    }

    /// `config` with γ, b1, f1 and k (format 1: the config's) replaced by the saved ones.
    pub fn apply_to(&self, config: &ModelParams) -> ModelParams {
        let k = self.k_n_per_m.unwrap_or(config.k_n_per_m);
        with_theta(
            config,
            [self.gamma_n_per_a, self.b1_n_s_per_m, self.f1_n, k],
        )
    }

    /// Seconds since it was saved (negative if saved in the future of `now_unix_s`).
    pub fn age_s(&self, now_unix_s: f64) -> f64 {
        now_unix_s - self.saved_unix_s
    }
}

/// The next start's belief: the saved values if the file's `text` (None: no file) is valid,
/// else `config`'s, with the reason why the file was not used.
pub fn starting_belief(
    config: &ModelParams,
    text: Option<&str>,
    file: &str,
) -> (ModelParams, Option<IdentifiedError>) {
    let Some(text) = text else {
        return (*config, None);
    };
    match Identified::parse(text, file, &EstimatorParams::DEFAULT.bounds_for(config)) {
        Ok(id) => (id.apply_to(config), None),
        Err(e) => (*config, Some(e)),
    }
}
