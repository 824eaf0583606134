//! `hopper calibrate` end to end against hopper-sim in lock-step on an shm bus: a robot whose
//! encoders are mounted otherwise than the CAN layout says (offsets off, the actuator's and the
//! leg encoder's signs flipped), on the idealised robot and on the robot profile, is calibrated
//! back to its true zeros and signs within 0.1 mm, and the file
//! loads into the stack config; a robot that is not at rest is refused before anything is
//! armed; a current too low to move the carriage and encoders that stop mid-move end the
//! procedure with the drive idle and without a watchdog error (it was disarmed, not abandoned).
#![allow(clippy::unwrap_used)]

mod support;

use can_driver::calibration::Calibration;
use can_driver::cansimple::{Message, decode};
use can_driver::layout::CanLayout;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};
use support::{HOPPER, KillOnDrop, binaries, text, wait_stderr};

/// The simulated drive's watchdog: lock-step hopper-sim measures a controller's silence on the
/// wall clock, which this loaded VM stretches by stalls (as the VM tests, 2 s).
const WATCHDOG_S: f64 = 2.0;

/// A scratch directory with the relaxed configs (the simulated drive's watchdog `WATCHDOG_S`).
fn configs(tag: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(format!("calibrate-cli-{}-{tag}", std::process::id()));
    let cfg = launcher::config::write_relaxed_config(&dir, 5, WATCHDOG_S).unwrap();
    (dir, cfg)
}

/// hopper-sim in lock-step on `bus` with the CAN layout of `dir` and `extra` arguments, on the
/// idealised robot.
fn sim(bus: &str, dir: &Path, extra: &[&str]) -> (KillOnDrop, std::thread::JoinHandle<String>) {
    sim_on("ideal", bus, dir, extra)
}

/// [`sim`] on the realism profile `realism` (`ideal`, `robot`).
fn sim_on(
    realism: &str,
    bus: &str,
    dir: &Path,
    extra: &[&str],
) -> (KillOnDrop, std::thread::JoinHandle<String>) {
    let bins = binaries();
    let mut child = KillOnDrop(
        Command::new(&bins.sim)
            .args(["--bus", bus, "--lockstep", "--realism", realism])
            .args(["--terrain-amplitude-m", "0"])
            .arg("--can-config")
            .arg(dir.join("can.toml"))
            .args(extra)
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    let log = wait_stderr(&mut child.0, "actuator node", Duration::from_secs(60));
    (child, log)
}

fn calibrate(bus: &str, cfg: &Path, out: &Path, extra: &[&str]) -> Output {
    Command::new(HOPPER)
        .args(["calibrate", "--bus", bus, "--json", "--config"])
        .arg(cfg)
        .arg("--out")
        .arg(out)
        .args(extra)
        .output()
        .unwrap()
}

/// The actuator's heartbeats for `window` after `wait` (a drive left armed by a dead
/// controller trips its watchdog within `WATCHDOG_S`): (last axis state, every error bit seen).
fn actuator_after(bus: &str, wait: Duration, window: Duration) -> (Option<u8>, u32) {
    let mut node = can_driver::open_bus(bus).unwrap();
    std::thread::sleep(wait);
    let (mut state, mut errors) = (None, 0);
    let end = Instant::now() + window;
    while Instant::now() < end {
        if let Ok(Some(can_driver::BusEvent::Frame(f))) =
            node.recv_timeout(Duration::from_millis(20))
            && let Ok((
                1,
                Message::Heartbeat {
                    axis_state,
                    axis_error,
                    ..
                },
            )) = decode(&f)
        {
            state = Some(axis_state);
            errors |= axis_error;
        }
    }
    (state, errors)
}

#[test]
fn a_mis_mounted_robot_is_calibrated_back_to_its_true_zeros_and_signs() {
    // The idealised robot, and the robot as it is (its drive's current loop, its encoders' PLL,
    // its mechanics off the model's values).
    for realism in ["ideal", "robot"] {
        calibrated_back_on(realism);
    }
}

fn calibrated_back_on(realism: &str) {
    let (dir, cfg) = configs(realism);
    let bus = format!("shm:calibrate-{}-{realism}", std::process::id());
    let mounting = [
        "--from-rest",
        "--offset-error-m",
        "actuator=0.03",
        "--offset-error-m",
        "leg_encoder=-0.011",
        "--offset-error-m",
        "body_encoder=0.2",
        "--flip-sign",
        "actuator",
        "--flip-sign",
        "leg_encoder",
    ];
    let (_sim, _log) = sim_on(realism, &bus, &dir, &mounting);
    let out = dir.join("calibration.toml");
    let run = calibrate(&bus, &cfg, &out, &[]);
    let err = text(&run.stderr);
    assert!(run.status.success(), "{}\n{err}", text(&run.stdout));
    assert!(
        err.contains("1/5 at rest") && err.contains("2/5 armed"),
        "{err}"
    );
    let c = Calibration::load(&out).unwrap();
    assert_eq!(c.taken.bus, bus);
    // The truth: the layout's values moved by the mounting errors, the flipped signs reversed.
    let layout = CanLayout::load(&dir.join("can.toml")).unwrap();
    let truth = [
        (layout.actuator.offset_m + 0.03, -layout.actuator.sign),
        (
            layout.leg_encoder.offset_m - 0.011,
            -layout.leg_encoder.sign,
        ),
        (layout.body_encoder.offset_m + 0.2, layout.body_encoder.sign),
    ];
    for ((name, n), (offset_m, sign)) in c.nodes().into_iter().zip(truth) {
        assert_eq!(n.sign, sign, "{name}: {c:?}");
        assert!(
            (n.offset_m - offset_m).abs() < 5e-4,
            "{name}: {} vs {offset_m}",
            n.offset_m
        );
    }
    let v: serde_json::Value = serde_json::from_str(text(&run.stdout).trim()).unwrap();
    let extension = v["leg_extension_m"].as_f64().unwrap();
    assert!(
        (extension - 0.0138).abs() < 1e-3,
        "the static compression: {v}"
    );
    assert_eq!(
        v["motor_sense"], -1.0,
        "the flipped motor moved on negative torque: {v}"
    );
    // The stack reads it: a config naming the file gets its offsets and signs.
    let d = std::fs::read_to_string(&cfg).unwrap().replace(
        "can_config = \"can.toml\"",
        "can_config = \"can.toml\"\ncalibration = \"calibration.toml\"",
    );
    std::fs::write(&cfg, d).unwrap();
    let s = stack_config::load(Some(&cfg)).unwrap();
    assert_eq!(s.can.actuator.sign, truth[0].1);
    assert_eq!(s.calibration.unwrap(), c);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_robot_that_is_not_at_rest_is_refused_before_anything_is_armed() {
    let (dir, cfg) = configs("falling");
    let bus = format!("shm:calibrate-{}-falling", std::process::id());
    // Started at an apex: the robot falls, lands and bounces.
    let (_sim, _log) = sim(&bus, &dir, &["--start-apex-m", "0.6"]);
    let out = dir.join("calibration.toml");
    let run = calibrate(&bus, &cfg, &out, &[]);
    let err = text(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "{err}");
    assert!(err.contains("not at rest"), "{err}");
    assert!(!err.contains("armed"), "{err}");
    assert!(!out.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn every_failure_mid_procedure_leaves_the_drive_idle_without_a_watchdog_trip() {
    for (tag, sim_extra, cal_extra, reason) in [
        ("weak", vec![], vec!["--current-a", "0.3"], "did not move"),
        (
            "silent",
            vec!["--inject", "estimates-stop@1.2"],
            vec![],
            "no encoder estimate",
        ),
    ] {
        let (dir, cfg) = configs(tag);
        let bus = format!("shm:calibrate-{}-{tag}", std::process::id());
        let mut args = vec!["--from-rest"];
        args.extend(sim_extra);
        let (_sim, _log) = sim(&bus, &dir, &args);
        let out = dir.join("calibration.toml");
        let run = calibrate(&bus, &cfg, &out, &cal_extra);
        let err = text(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{tag}: {err}");
        assert!(
            err.contains(reason) && err.contains("2/5 armed"),
            "{tag}: {err}"
        );
        assert!(!out.exists(), "{tag}");
        let (state, errors) = actuator_after(
            &bus,
            Duration::from_secs_f64(WATCHDOG_S + 0.5),
            Duration::from_millis(300),
        );
        assert_eq!(state, Some(1), "{tag}: the actuator must be idle");
        assert_eq!(
            errors, 0,
            "{tag}: idle by a disarm, not by its watchdog (0x800)"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[test]
fn bad_arguments_exit_2_naming_them() {
    let (dir, cfg) = configs("args");
    for (args, needle) in [
        (vec!["--current-a", "12"], "--current-a"),
        (vec!["--current-a", "nan"], "--current-a"),
        (vec!["--ground-m", "inf"], "--ground-m"),
    ] {
        let out = Command::new(HOPPER)
            .args([
                "calibrate",
                "--bus",
                "shm:calibrate-args",
                "--out",
                "/tmp/x.toml",
                "--config",
            ])
            .arg(&cfg)
            .args(&args)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert!(text(&out.stderr).contains(needle), "{}", text(&out.stderr));
    }
    // No --out and a config naming no files.calibration.
    let out = Command::new(HOPPER)
        .args(["calibrate", "--bus", "shm:calibrate-args"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("--out"), "{}", text(&out.stderr));
    std::fs::remove_dir_all(&dir).unwrap();
}
