//! `hopper log record` and `hopper replay` on the planar robot: a short lock-step run of the
//! planar stack (config/hopperd-2d.toml: hopper-sim's planar plant, the corrected planner,
//! hopperd's leg-angle law) recorded, then replayed bit-identical from the recording alone —
//! the stance currents through the planar controller's leg state, the flight hip torque. Replayed
//! against the 1D config instead, the same recording is refused as different: the planar laws are
//! what made it. (Before one stack-config loader, `log record` and `replay` read the model with
//! the 1D-only parser and could not take a planar recording at all.)
#![allow(clippy::unwrap_used)]

mod support;

use std::path::{Path, PathBuf};
use support::{
    config_dir, hopper, last_json, private_namespace, record_hops, text, write_slow_can,
};

/// config/hopperd-2d.toml and its two files in `dir`, the simulated drive watchdog at 1 s of
/// wall time instead of 50 ms (a debug stack and a recorder on 2 busy cores stall that long).
fn planar_configs(dir: &Path) -> PathBuf {
    let src = config_dir();
    for f in ["hopperd-2d.toml", "hopper-2d.toml"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    write_slow_can("can-2d.toml", dir);
    dir.join("hopperd-2d.toml")
}

#[test]
fn a_planar_recording_replays_identical_and_not_as_1d() {
    let (bus, dir) = private_namespace("replay2d");
    let rec = dir.join("planar.mcap");
    let config = planar_configs(&dir);
    record_hops(&bus, &config, &rec, 4);

    // From the recording alone: its copies of hopperd-2d.toml and hopper-2d.toml.
    let rep = hopper(&["replay", "--json", rec.to_str().unwrap()]);
    assert_eq!(rep.status.code(), Some(0), "{}", text(&rep.stderr));
    let r = last_json(&rep);
    assert_eq!(r["identical"], true, "{r}");
    assert!(r["on_plan"].as_u64().unwrap() > 50, "{r}");
    assert!(r["checked"].as_u64().unwrap() > 500, "{r}");

    // The 1D robot's laws do not make this recording.
    let one_d = config_dir().join("hopperd.toml");
    let rep = hopper(&[
        "replay",
        "--config",
        one_d.to_str().unwrap(),
        rec.to_str().unwrap(),
    ]);
    assert_eq!(rep.status.code(), Some(1), "{}", text(&rep.stderr));
    assert!(
        text(&rep.stderr).contains("DIFFERENT"),
        "{}",
        text(&rep.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
