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
        .args([
            "study",
            "2d",
            "--naive",
            "--realism",
            "ideal",
            "--json",
            "--out",
        ])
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

/// `--realism`: the embedded `ideal` is the file config/realism/ideal.toml; the default is the
/// robot profile, on which the planar hopper does far worse (it nearly stops: the leg drive's
/// lagged velocity), on the profile's compliant floor like the 1D robot (the summary no longer
/// says "ground": "rigid").
#[test]
fn the_planar_study_on_a_realism_profile() {
    let run = |name: &str, realism: Option<&str>| -> serde_json::Value {
        let dir = out_dir(name);
        let mut c = hopper();
        c.args(["study", "2d", "--json", "--out"]).arg(&dir);
        // A name with ".toml" is a file of config/realism/, any other a profile's name.
        if let Some(r) = realism {
            let arg = match r.ends_with(".toml") {
                true => format!("{}/../config/realism/{r}", env!("CARGO_MANIFEST_DIR")),
                false => r.to_string(),
            };
            c.args(["--realism", &arg]);
        }
        let out = c.output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let _ = std::fs::remove_dir_all(&dir);
        let stdout = String::from_utf8(out.stdout).unwrap();
        serde_json::from_str(stdout.lines().last().unwrap()).unwrap()
    };
    let embedded = run("embedded-ideal", Some("ideal"));
    let ideal = run("ideal", Some("ideal.toml"));
    assert_eq!(embedded["ae_pct"], ideal["ae_pct"], "{embedded} vs {ideal}");
    assert_eq!(
        embedded["mean_forward_speed_m_s"],
        ideal["mean_forward_speed_m_s"]
    );
    let robot = run("robot", None);
    assert_eq!(robot["realism"], "robot", "{robot}");
    assert!(robot.get("ground").is_none(), "{robot}");
    assert!(ideal.get("ground").is_none(), "{ideal}");
    assert!(
        robot["ae_pct"].as_f64().unwrap() > 10.0 * ideal["ae_pct"].as_f64().unwrap(),
        "{robot}"
    );
}
