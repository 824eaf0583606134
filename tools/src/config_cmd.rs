//! `hopper config check FILE`: says which kind of hopper config a file is and checks it with
//! the loader that kind's users call, so that a file is known good before a run or an install.
//! Exit 0 when it is valid, 2 (with the loader's error: file, line, key, rule) when not.

use crate::cli_error::CliError;
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Debug, Args)]
pub struct ConfigArgs {
    #[command(subcommand)]
    command: ConfigCommand,
}

#[derive(Debug, Subcommand)]
enum ConfigCommand {
    /// Name the kind of config FILE is (hopperd, model, CAN layout, realism profile, apex
    /// schedule) and check it; a hopperd config is checked with the model and CAN files it names.
    Check {
        /// The config file.
        file: PathBuf,
    },
}

/// The kinds of config file, told apart by their top-level tables and keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// `[rt]`: config/hopperd.toml.
    Daemon,
    /// `[model]`: config/hopper-c.toml, config/hopper-2d.toml.
    Model,
    /// `[actuator]`: config/can.toml.
    CanLayout,
    /// `[drive]` or `[sensing]`: config/realism/*.toml.
    Realism,
    /// `apex_m = [...]`: config/study-apex.toml.
    Schedule,
    /// `[taken]`: a calibration file (`hopper calibrate`).
    Calibration,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Daemon => "a hopperd config",
            Kind::Model => "a model config",
            Kind::CanLayout => "a CAN layout",
            Kind::Realism => "a realism profile",
            Kind::Schedule => "an apex schedule",
            Kind::Calibration => "a calibration",
        }
    }
}

/// Which kind `text` is; an error naming what was found when it is none (or not TOML).
pub fn kind_of(text: &str, origin: &str) -> Result<Kind, CliError> {
    let table: toml::Table = text
        .parse()
        .map_err(|e| CliError::Input(format!("{origin}: not TOML: {e}")))?;
    let has = |k: &str| table.contains_key(k);
    let kind = [
        (has("rt"), Kind::Daemon),
        (has("model"), Kind::Model),
        // Before the CAN layout: a calibration has an [actuator] too.
        (has("taken"), Kind::Calibration),
        (has("actuator"), Kind::CanLayout),
        (has("drive") || has("sensing"), Kind::Realism),
        (has("apex_m"), Kind::Schedule),
    ]
    .into_iter()
    .find_map(|(yes, k)| yes.then_some(k));
    kind.ok_or_else(|| {
        let keys: Vec<&str> = table.keys().map(String::as_str).collect();
        CliError::Input(format!(
            "{origin}: not a hopper config: a hopperd config has [rt], a model [model], a CAN \
             layout [actuator], a realism profile [drive]/[sensing], a schedule apex_m, a \
             calibration [taken]; this file \
             has [{}]",
            keys.join(", ")
        ))
    })
}

/// Checks `path` as `kind` with that kind's loader; returns what else was checked with it.
fn check(path: &Path, kind: Kind, text: &str) -> Result<String, CliError> {
    let origin = path.display().to_string();
    let input = |e: &dyn std::fmt::Display| CliError::Input(e.to_string());
    match kind {
        Kind::Daemon => {
            let s = stack_config::load(Some(path)).map_err(|e| input(&e))?;
            Ok(s.paths.map_or(String::new(), |p| {
                format!(
                    " (with its model {} and CAN layout {})",
                    p.model.display(),
                    p.can.display()
                )
            }))
        }
        Kind::Model => {
            let m = control::config::parse_config(text, &origin).map_err(|e| input(&e))?;
            Ok(if m.planar.is_some() {
                " (planar robot)"
            } else {
                " (1D robot)"
            }
            .to_string())
        }
        Kind::CanLayout => {
            can_driver::layout::CanLayout::load(path).map_err(|e| input(&e))?;
            Ok(String::new())
        }
        Kind::Realism => {
            plant_sim::realism::Profile::load(path).map_err(|e| input(&e))?;
            Ok(String::new())
        }
        Kind::Calibration => {
            let c = can_driver::calibration::Calibration::load(path).map_err(|e| input(&e))?;
            Ok(format!(" (taken {} on {})", c.taken.date_utc, c.taken.bus))
        }
        Kind::Schedule => {
            // Checked against the embedded Hopper C (every apex must clear L0 + terrain).
            let m = control::HopperConfig::HOPPER_C;
            studies::schedule::Schedule::parse(
                text,
                &origin,
                m.model.l0_m,
                m.sim.terrain_amplitude_m,
            )?;
            Ok(" (against Hopper C's L0 and terrain)".to_string())
        }
    }
}

pub fn run(args: ConfigArgs) -> Result<(), CliError> {
    let ConfigCommand::Check { file } = args.command;
    let text = std::fs::read_to_string(&file)
        .map_err(|e| CliError::Input(format!("cannot read {}: {e}", file.display())))?;
    let kind = kind_of(&text, &file.display().to_string())?;
    let also = check(&file, kind, &text).map_err(|e| {
        CliError::Input(format!(
            "{e}
({} was read as {})",
            file.display(),
            kind.name()
        ))
    })?;
    println!("{}: {}{also}: valid", file.display(), kind.name());
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn repo(p: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(p)
    }

    #[test]
    fn every_shipped_config_is_named_and_valid() {
        for (file, kind) in [
            ("config/hopperd.toml", Kind::Daemon),
            ("config/hopperd-2d.toml", Kind::Daemon),
            ("config/hopper-c.toml", Kind::Model),
            ("config/hopper-2d.toml", Kind::Model),
            ("config/can.toml", Kind::CanLayout),
            ("config/can-2d.toml", Kind::CanLayout),
            ("config/realism/ideal.toml", Kind::Realism),
            ("config/realism/robot.toml", Kind::Realism),
            ("config/study-apex.toml", Kind::Schedule),
        ] {
            let path = repo(file);
            let text = std::fs::read_to_string(&path).unwrap();
            assert_eq!(kind_of(&text, file).unwrap(), kind, "{file}");
            check(&path, kind, &text).unwrap_or_else(|e| panic!("{file}: {e}"));
        }
    }

    #[test]
    fn an_unknown_kind_and_a_bad_value_are_input_errors_that_say_what() {
        let e = kind_of("[foo]\nx = 1\n", "f.toml").unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("this file has [foo]"), "{e}");
        assert!(
            kind_of("not = [toml", "f.toml")
                .unwrap_err()
                .to_string()
                .contains("not TOML")
        );
        let dir = std::env::temp_dir().join(format!("config-check-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let can = dir.join("can.toml");
        let text = std::fs::read_to_string(repo("config/can.toml"))
            .unwrap()
            .replace("watchdog_s = 0.05", "watchdog_s = -1.0");
        std::fs::write(&can, &text).unwrap();
        let e = check(&can, kind_of(&text, "can.toml").unwrap(), &text).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("watchdog_s"), "{e}");
        // A calibration is told from the CAN layout by its [taken] and checked by its loader.
        let cal = dir.join("calibration.toml");
        let text = "[taken]\ndate_utc = \"2026-12-20T18:40:53Z\"\nbus = \"can0\"\ncurrent_a = 2.5\n\
                    ground_m = 0.0\n[actuator]\nnode_id = 1\noffset_m = 0.0\nsign = 3\n\
                    [leg_encoder]\nnode_id = 2\noffset_m = 0.0\nsign = 1\n\
                    [body_encoder]\nnode_id = 3\noffset_m = 1.0\nsign = -1\n";
        std::fs::write(&cal, text).unwrap();
        assert_eq!(kind_of(text, "c").unwrap(), Kind::Calibration);
        let e = check(&cal, Kind::Calibration, text).unwrap_err();
        assert!(e.to_string().contains("actuator.sign"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
