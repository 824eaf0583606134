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
use support::{Recorder, binaries, hopper, last_json, start_stack, text, wait_hops};

fn config_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../config")
}

/// config/hopperd-2d.toml and its two files in `dir`, the simulated drive watchdog at 1 s of
/// wall time instead of 50 ms (a debug stack and a recorder on 2 busy cores stall that long).
fn planar_configs(dir: &Path) -> PathBuf {
    let src = config_dir();
    for f in ["hopperd-2d.toml", "hopper-2d.toml"] {
        std::fs::copy(src.join(f), dir.join(f)).unwrap();
    }
    let can = std::fs::read_to_string(src.join("can-2d.toml")).unwrap();
    let slow = launcher::config::relaxed_can(&can, 1.0).unwrap();
    std::fs::write(dir.join("can-2d.toml"), slow).unwrap();
    dir.join("hopperd-2d.toml")
}

#[test]
fn a_planar_recording_replays_identical_and_not_as_1d() {
    let pid = std::process::id();
    let bus = format!("shm:replay2d{pid}");
    // SAFETY: the only test of this binary; no thread of ours runs yet, and every later reader
    // (this process's iceoryx2 helpers and the child processes) sees the same value.
    unsafe { std::env::set_var(ipc_types::services::PREFIX_ENV, format!("replay2d{pid}")) };
    launcher::quiet_ipc_logs();
    let dir = std::env::temp_dir().join(format!("hopper-replay-2d-{pid}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let rec = dir.join("planar.mcap");
    let config = planar_configs(&dir);
    let bins = binaries();

    let recorder = Recorder::start(&rec, &["--config", config.to_str().unwrap()]);
    let mut stack = start_stack(&bus, &config, &bins);
    wait_hops(&mut stack, 4);
    recorder.stop();
    let _ = stack.stop();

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
