//! `hopper study 2d`: the JSON summary line parses with the documented keys, and the CSV and PNG
//! files are written; a bad config is refused with exit code 2.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use std::process::Command;

fn hopper() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hopper"))
}

fn out_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("hopper-study2d-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn naive_run_prints_its_summary_and_writes_its_files() {
    let dir = out_dir("naive");
    let out = hopper()
        .args(["study", "2d", "--naive", "--json", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    let last = stdout.lines().last().unwrap();
    let v: serde_json::Value = serde_json::from_str(last).unwrap();
    assert_eq!(v["mode"], "naive");
    assert!(v["hops"].as_u64().unwrap() >= 30);
    for key in ["ae_pct", "mean_current_a", "mean_forward_speed_m_s"] {
        assert!(v[key].as_f64().unwrap().is_finite(), "{key}");
    }
    // The naive run's offset shows in its AE (Fig. 13), far above the 1D yardstick.
    assert!(v["ae_pct"].as_f64().unwrap() > v["ae_1d_ffefl_pct"].as_f64().unwrap() + 2.0);
    for f in ["2d-naive.csv", "2d-naive.png"] {
        let len = std::fs::metadata(dir.join(f)).unwrap().len();
        assert!(len > 1000, "{f}: {len} bytes");
    }
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(stderr.contains("2d hops:"), "no progress line: {stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_config_is_refused_with_exit_code_2() {
    let dir = out_dir("bad");
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("bad.toml");
    let text = include_str!("../../config/hopper-2d.toml").replace("zeta = 1.0", "zeta = -1.0");
    std::fs::write(&cfg, text).unwrap();
    let out = hopper()
        .args(["study", "2d", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(stderr.contains("flight.zeta"), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--realism`: the idealised profile is the planar study itself; the robot profile is refused
/// while its compliant floor is on (the planar plant has the rigid contact only, and says so);
/// with the floor off the planar hopper does far worse (it nearly stops: the leg drive's lagged
/// velocity).
#[test]
fn the_planar_study_on_a_realism_profile() {
    let profile = |r: &str| format!("{}/../config/realism/{r}", env!("CARGO_MANIFEST_DIR"));
    let study = |name: &str, realism: Option<&str>| {
        let dir = out_dir(name);
        let mut c = hopper();
        c.args(["study", "2d", "--json", "--out"]).arg(&dir);
        if let Some(r) = realism {
            c.args(["--realism", r]);
        }
        let out = c.output().unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        out
    };
    let run = |name: &str, realism: Option<&str>| -> serde_json::Value {
        let out = study(name, realism);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let stdout = String::from_utf8(out.stdout).unwrap();
        serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
    };
    let refused = study("floor", Some(&profile("robot.toml")));
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success());
    assert!(stderr.contains("rigid ground contact only"), "{stderr}");
    let text = std::fs::read_to_string(profile("robot.toml")).unwrap();
    let floor_on = "[ground]\nenabled = true";
    assert!(text.contains(floor_on));
    let rigid = out_dir("rigid-floor.toml");
    std::fs::write(&rigid, text.replace(floor_on, "[ground]\nenabled = false")).unwrap();

    let plain = run("plain", None);
    let ideal = run("ideal", Some(&profile("ideal.toml")));
    assert_eq!(plain["ae_pct"], ideal["ae_pct"], "{plain} vs {ideal}");
    assert_eq!(
        plain["mean_forward_speed_m_s"],
        ideal["mean_forward_speed_m_s"]
    );
    let robot = run("robot", rigid.to_str());
    let _ = std::fs::remove_file(&rigid);
    assert!(
        robot["ae_pct"].as_f64().unwrap() > 10.0 * plain["ae_pct"].as_f64().unwrap(),
        "{robot}"
    );
}
