//! `hopper hw check` against hopper-sim (real time) on an shm bus: the three emulated drives
//! pass, and their positions; a layout that names a node id nobody answers on fails that node
//! (and notes the one it does not name); a layout whose actuator zero is 5 cm off fails on La,
//! one with the leg encoder's sign flipped on L (the robot resting on its foot);
//! an actuator whose watchdog tripped fails with its axis error. One simulator, one test (the
//! checks share it, in order).
#![allow(clippy::unwrap_used)]

mod support;

use can_driver::cansimple::{Message, axis_state};
use serde_json::Value;
use std::process::{Command, Stdio};
use std::time::Duration;
use support::{HOPPER, KillOnDrop, binaries, text, wait_stderr};

fn hw_check(bus: &str, prefix: &str, config: Option<&std::path::Path>) -> (i32, Value, String) {
    let mut c = Command::new(HOPPER);
    c.args(["hw", "check", "--bus", bus, "--json", "--listen-s", "1.0"])
        .env("HOPPER_IPC_PREFIX", prefix);
    if let Some(cfg) = config {
        c.arg("--config").arg(cfg);
    }
    let out = c.output().unwrap();
    let stdout = text(&out.stdout);
    let v = serde_json::from_str(stdout.lines().last().unwrap_or_default())
        .unwrap_or_else(|e| panic!("not JSON: {stdout:?} ({e}); stderr {}", text(&out.stderr)));
    (out.status.code().unwrap(), v, text(&out.stderr))
}

fn node(v: &Value, id: u64) -> &Value {
    v["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["node_id"] == id)
        .unwrap_or_else(|| panic!("no node {id} in {v}"))
}

/// `hw check` on a hopperd config whose CAN layout has `to` in place of `from` (written to a
/// scratch directory, removed after): it must fail (exit 1); its JSON.
fn failing_check(bus: &str, prefix: &str, from: &str, to: &str) -> Value {
    let dir = std::env::temp_dir().join(format!("{prefix}-cfg"));
    let cfg = launcher::config::write_relaxed_config(&dir, 5, 0.05).unwrap();
    let can = dir.join("can.toml");
    let t = std::fs::read_to_string(&can).unwrap();
    let changed = t.replace(from, to);
    assert_ne!(changed, t, "config/can.toml changed shape");
    std::fs::write(&can, changed).unwrap();
    let (code, v, _) = hw_check(bus, prefix, Some(&cfg));
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["pass"], false, "{v}");
    v
}

#[test]
fn hw_check_passes_the_emulated_drives_and_fails_a_missing_node_and_a_node_in_error() {
    let prefix = format!("hw-cli-{}", std::process::id());
    let bus = format!("shm:{prefix}");
    let bins = binaries();
    let mut sim = KillOnDrop(
        Command::new(&bins.sim)
            // The model's robot (its static compression is the figure checked below).
            .args(["--bus", &bus, "--realtime", "--realism", "ideal"])
            .env("HOPPER_IPC_PREFIX", &prefix)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let _log = wait_stderr(&mut sim.0, "actuator node", Duration::from_secs(30));

    // Every emulated node is heard, idle, without error, at the configured rates.
    let (code, v, err) = hw_check(&bus, &prefix, None);
    assert_eq!(code, 0, "{v}\n{err}");
    assert_eq!(v["pass"], true);
    for id in [1, 2, 3] {
        let n = node(&v, id);
        assert_eq!(n["pass"], true, "{n}");
        assert_eq!(n["axis_state"], 1, "{n}");
        // config/can.toml: a heartbeat every 10 ms.
        let hb = n["heartbeat_hz"].as_f64().unwrap();
        assert!((50.0..=120.0).contains(&hb), "{n}");
        assert!(n["encoder_hz"].as_f64().unwrap() > 500.0, "{n}");
    }

    // A layout naming node 9: it fails with no heartbeat; node 3 is noted as unnamed.
    let v = failing_check(
        &bus,
        &prefix,
        "[body_encoder]              # hip height on the rail / boom\nnode_id = 3",
        "[body_encoder]\nnode_id = 9",
    );
    let n9 = node(&v, 9);
    assert_eq!(n9["pass"], false);
    assert!(
        n9["problems"][0]
            .as_str()
            .unwrap()
            .starts_with("no heartbeat"),
        "{n9}"
    );
    assert_eq!(node(&v, 1)["pass"], true);
    assert!(
        v["unknown_nodes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|u| u["node_id"] == 3),
        "{v}"
    );

    // The positions pass as the simulator sends them (the carriage home, the leg within L0)...
    let (_, v, _) = hw_check(&bus, &prefix, None);
    assert_eq!(v["positions"]["problems"], serde_json::json!([]), "{v}");
    let la = v["positions"]["la_m"].as_f64().unwrap();
    assert!(la.abs() < 0.001, "{v}");
    // ... and a layout whose actuator zero is 5 cm off reads La = -0.05 m: it fails, named.
    let v = failing_check(
        &bus,
        &prefix,
        "offset_m = 0.0              # encoder zero at the home stop (La = 0)",
        "offset_m = -0.05",
    );
    let p = v["positions"]["problems"][0].as_str().unwrap();
    assert!(
        p.starts_with("La reads -0.05") && p.contains("actuator offset_m or sign"),
        "{p}"
    );
    // A flipped leg-encoder sign: the simulated robot, dropped at the start, is on its foot (at
    // rest 13.8 mm of static compression; in real time the check may catch it still settling),
    // which the flipped sign reads as a leg longer than L0 by the compression.
    let v = failing_check(
        &bus,
        &prefix,
        "offset_m = 0.0              # zero at the extension stop (L = L0)\nsign = 1",
        "offset_m = 0.0\nsign = -1",
    );
    let p = v["positions"]["problems"][0].as_str().unwrap();
    assert!(p.contains("leg_encoder offset_m or sign"), "{p}");
    let l = v["positions"]["l_m"].as_f64().unwrap();
    assert!(l > 0.534 && l < 0.534 + 0.03, "{v}");

    // Arm the emulated actuator and go silent: its 50 ms watchdog trips and latches 0x800.
    let mut host = can_driver::open_bus(&bus).unwrap();
    let arm = Message::SetAxisState {
        state: axis_state::CLOSED_LOOP_CONTROL,
    };
    host.send(&arm.encode(1).unwrap()).unwrap();
    host.send(
        &Message::SetInputTorque { torque_nm: 0.0 }
            .encode(1)
            .unwrap(),
    )
    .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let (code, v, _) = hw_check(&bus, &prefix, None);
    assert_eq!(code, 1, "{v}");
    let a = node(&v, 1);
    assert_eq!(a["pass"], false, "{a}");
    assert_eq!(a["axis_error"], 0x800, "{a}");
    assert_eq!(node(&v, 2)["pass"], true);
}
