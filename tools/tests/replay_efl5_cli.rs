//! `hopper log record` and `hopper replay` with the fifth-order EFL (`controller.efl_order = 5`):
//! a short lock-step run of the stack on the simulated robot (config/realism/robot.toml, the state
//! observer on), recorded, then replayed bit-identical from the recording alone, every stance
//! cycle on its plan checked.
//!
//! The fifth-order law reads the actuator current hopperd models, which follows the currents
//! *sent*; in lock-step the touchdown sample goes out with the flight command before the plan's
//! current replaces it, so a replay that re-ran the lag of the recorded commands differed from
//! the first cycle after touchdown (8.45 A recorded, 9.07 A replayed). The sample now carries
//! the modelled current (`i_est_a`), and replay feeds the law that.
#![allow(clippy::unwrap_used)]

mod support;

use std::path::{Path, PathBuf};
use support::{
    config_dir, hopper, last_json, private_namespace, record_hops, text, write_slow_can,
};

/// config/hopperd.toml with `efl_order = 5` and its two files in `dir`, the simulated drive
/// watchdog at 1 s of wall time instead of 50 ms (a debug stack and a recorder on 2 busy cores
/// stall that long).
fn fifth_order_configs(dir: &Path) -> PathBuf {
    let src = config_dir();
    std::fs::copy(src.join("hopper-c.toml"), dir.join("hopper-c.toml")).unwrap();
    let daemon = std::fs::read_to_string(src.join("hopperd.toml")).unwrap();
    let lines: Vec<String> = daemon
        .lines()
        .map(|l| {
            if l.starts_with("efl_order") {
                "efl_order = 5".to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(
        lines.iter().any(|l| l == "efl_order = 5"),
        "config/hopperd.toml has no `efl_order` line any more"
    );
    std::fs::write(dir.join("hopperd.toml"), lines.join("\n") + "\n").unwrap();
    write_slow_can("can.toml", dir);
    dir.join("hopperd.toml")
}

#[test]
fn a_fifth_order_recording_replays_identical() {
    let (bus, dir) = private_namespace("replayefl5");
    let rec = dir.join("efl5.mcap");
    let config = fifth_order_configs(&dir);
    let log = record_hops(&bus, &config, &rec, 4);
    assert!(log.contains("state samples lost 0"), "{log}");

    // From the recording alone: its copy of the hopperd.toml with efl_order = 5.
    let rep = hopper(&["replay", "--json", rec.to_str().unwrap()]);
    assert_eq!(rep.status.code(), Some(0), "{}", text(&rep.stderr));
    let r = last_json(&rep);
    assert_eq!(r["identical"], true, "{r}");
    assert!(r["on_plan"].as_u64().unwrap() > 200, "{r}");
    assert_eq!(r["unknown_plan"], 0, "{r}");

    // The paper's fourth-order law does not make this recording.
    let rep = hopper(&["replay", "--efl-order", "4", rec.to_str().unwrap()]);
    assert_eq!(rep.status.code(), Some(1), "{}", text(&rep.stderr));
    assert!(
        text(&rep.stderr).contains("DIFFERENT"),
        "{}",
        text(&rep.stderr)
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
