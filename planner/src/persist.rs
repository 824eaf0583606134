//! The saved estimate: `identified.toml` (control::identified) in the planner's state directory
//! (`--state-dir`, else systemd's `$STATE_DIRECTORY`): the starting belief at the next start,
//! with the config's values as the fallback, and where the estimate is saved.
//!
//! Saving writes a temporary file beside it and renames it over the old one, so a crash while
//! saving leaves the last complete file, never half of one.

use control::ModelParams;
use control::identified::{FILE_NAME, Identified, starting_belief};
use control::identify::Estimate;
use ipc_types::BeliefSource;
use std::path::{Path, PathBuf};

use crate::online_model::Belief;

/// The environment variable systemd sets to the unit's `StateDirectory=`.
pub const STATE_DIRECTORY_ENV: &str = "STATE_DIRECTORY";

/// `--state-dir`, else `$STATE_DIRECTORY` (systemd may list several, colon-separated: the first).
pub fn state_dir(flag: Option<&Path>) -> Option<PathBuf> {
    if let Some(d) = flag {
        return Some(d.to_path_buf());
    }
    let env = std::env::var_os(STATE_DIRECTORY_ENV)?;
    let first = env.to_string_lossy().split(':').next()?.to_string();
    (!first.is_empty()).then(|| PathBuf::from(first))
}

/// The starting belief from `dir`'s file over `config`, and a sentence saying which it is and why.
pub fn load_belief(config: &ModelParams, dir: Option<&Path>) -> (Belief, String) {
    let from_config = |why: String| {
        let b = Belief {
            params: *config,
            source: BeliefSource::Config,
        };
        (
            b,
            format!("starting from the model config's γ, b1, f1: {why}"),
        )
    };
    let Some(dir) = dir else {
        return from_config("no state directory (--state-dir or $STATE_DIRECTORY)".into());
    };
    let path = dir.join(FILE_NAME);
    let shown = path.display().to_string();
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return from_config(format!("{shown} does not exist yet"));
        }
        Err(e) => return from_config(format!("{shown} cannot be read: {e}")),
    };
    match starting_belief(config, Some(&text), &shown) {
        (_, Some(e)) => from_config(format!("refusing the saved estimate: {e}")),
        (params, None) => {
            let b = Belief {
                params,
                source: BeliefSource::SavedFile,
            };
            let msg = format!(
                "starting from the saved estimate {shown}: γ {:.3} N/A, b1 {:.3} N·s/m, f1 {:.3} N, \
                 k {:.1} N/m",
                params.gamma_n_per_a, params.b1_n_s_per_m, params.f1_n, params.k_n_per_m
            );
            (b, msg)
        }
    }
}

/// Writes `est` as `dir`'s `identified.toml`, saved at `now_unix_s`.
pub fn save(dir: &Path, est: &Estimate, now_unix_s: f64) -> Result<PathBuf, String> {
    let path = dir.join(FILE_NAME);
    let tmp = dir.join(format!(".{FILE_NAME}.tmp"));
    let text = Identified::from_estimate(est, now_unix_s).to_toml();
    std::fs::create_dir_all(dir)
        .and_then(|_| std::fs::write(&tmp, text))
        .and_then(|_| std::fs::rename(&tmp, &path))
        .map_err(|e| format!("saving the estimate to {}: {e}", path.display()))?;
    Ok(path)
}

/// Seconds since the Unix epoch, now.
pub fn now_unix_s() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use control::HopperConfig;
    use control::identify::{Estimator, EstimatorParams};

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("planner-persist-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn a_saved_estimate_is_the_next_start_and_a_missing_one_falls_back_saying_why() {
        let config = HopperConfig::HOPPER_C.model;
        let d = dir("roundtrip");
        let (b, msg) = load_belief(&config, Some(&d));
        assert_eq!(b.source, BeliefSource::Config);
        assert!(msg.contains("does not exist"), "{msg}");
        let wrong = ModelParams {
            f1_n: 1.75,
            b1_n_s_per_m: 30.0,
            ..config
        };
        let est = *Estimator::new(&config, EstimatorParams::DEFAULT, 0.001)
            .unwrap()
            .starting_at(&wrong)
            .unwrap()
            .estimate();
        let path = save(&d, &est, 1.0e9).unwrap();
        assert!(path.ends_with(FILE_NAME));
        let (b, msg) = load_belief(&config, Some(&d));
        assert_eq!(b.source, BeliefSource::SavedFile, "{msg}");
        assert_eq!((b.params.f1_n, b.params.b1_n_s_per_m), (1.75, 30.0));
        assert_eq!(
            b.params.k_n_per_m, config.k_n_per_m,
            "the rest is the config's"
        );
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_corrupt_file_is_refused_naming_it_and_the_config_is_used() {
        let config = HopperConfig::HOPPER_C.model;
        let d = dir("corrupt");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join(FILE_NAME), "format_version = 1\nf1_n = nan\n").unwrap();
        let (b, msg) = load_belief(&config, Some(&d));
        assert_eq!(b.source, BeliefSource::Config);
        assert_eq!(b.params, config);
        assert!(msg.contains("refusing") && msg.contains(FILE_NAME), "{msg}");
        let (b, msg) = load_belief(&config, None);
        assert_eq!(b.params, config);
        assert!(msg.contains("no state directory"), "{msg}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
