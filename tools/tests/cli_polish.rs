//! The command line as people expect it: `tap --json` says on stderr that it is waiting when no
//! stack answers (stdout stays JSON only); `run --no-schedule` holds hopperd's configured apex
//! and conflicts with `--schedule`; lock-step summaries give null / "n/a" for the figures
//! lock-step cannot have (in run_cli.rs); `run --from-rest` launches the standing robot into the
//! schedule; `foxglove` refuses a port it cannot have with exit 2 and what to do.
#![allow(clippy::unwrap_used)]

mod support;

use std::process::Command;
use support::{HOPPER, last_json, text};

#[test]
fn tap_json_says_on_stderr_that_it_waits_for_a_stack() {
    let prefix = format!("cli-polish-tap-{}", std::process::id());
    let out = Command::new(HOPPER)
        .args(["tap", "--json", "--duration-s", "1.5"])
        .env("HOPPER_IPC_PREFIX", &prefix)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(out.stdout.is_empty(), "stdout: {}", text(&out.stdout));
    let err = text(&out.stderr);
    assert!(
        err.contains(&format!(
            "waiting for hopperd: no sample on {prefix}/hopper/state"
        )),
        "{err}"
    );
}

/// `hopper run --json --realism ideal --hops <hops> <args>` on a bus and IPC namespace of its
/// own, which must succeed; its output.
fn run_ideal(tag: &str, hops: &str, args: &[&str]) -> std::process::Output {
    let id = format!("cli-polish-{tag}-{}", std::process::id());
    let out = Command::new(HOPPER)
        .args(["run", "--json", "--realism", "ideal", "--hops", hops])
        .args(args)
        .args(["--bus", &format!("shm:{id}")])
        .env("HOPPER_IPC_PREFIX", &id)
        .output()
        .unwrap();
    let (stdout, stderr) = (text(&out.stdout), text(&out.stderr));
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert_eq!(last_json(&out)["hops"].to_string(), hops, "{stdout}");
    out
}

#[test]
fn run_without_a_schedule_holds_the_configured_apex() {
    let out = run_ideal("run", "3", &["--no-schedule"]);
    let stdout = text(&out.stdout);
    // config/hopperd.toml: controller.initial_apex_m = 0.634, held for every hop.
    let desired: Vec<&str> = stdout
        .lines()
        .filter(|l| l.split_whitespace().last() == Some("yes"))
        .map(|l| l.split_whitespace().nth(3).unwrap())
        .collect();
    assert_eq!(desired, ["0.6340"; 3], "{stdout}");
    let both = Command::new(HOPPER)
        .args([
            "run",
            "--no-schedule",
            "--schedule",
            "config/study-apex.toml",
        ])
        .output()
        .unwrap();
    assert_eq!(both.status.code(), Some(2));
}

#[test]
fn completions_and_man_pages_come_from_the_command_itself() {
    let bash = support::hopper(&["completions", "bash"]);
    assert!(bash.status.success());
    let bash = text(&bash.stdout);
    assert!(
        bash.contains("hopper__subcmd__hw__subcmd__check"),
        "no hw check in the script"
    );
    assert!(
        bash.contains("--no-schedule"),
        "no run --no-schedule in the script"
    );
    let zsh = text(&support::hopper(&["completions", "zsh"]).stdout);
    assert!(
        zsh.starts_with("#compdef hopper"),
        "{}",
        &zsh[..40.min(zsh.len())]
    );
    assert_eq!(
        support::hopper(&["completions", "tcsh"]).status.code(),
        Some(2)
    );

    let dir = std::env::temp_dir().join(format!("cli-polish-man-{}", std::process::id()));
    let out = support::hopper(&["man", "--out", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let run = std::fs::read_to_string(dir.join("hopper-run.1")).unwrap();
    assert!(
        run.starts_with(".ie") && run.contains(".TH hopper-run 1"),
        "not roff"
    );
    assert!(run.contains(r"[\fB\-\-arm\fR]"), "hopper-run.1 lacks --arm");
    for page in ["hopper.1", "hopper-hw-check.1", "hopper-config-check.1"] {
        assert!(dir.join(page).is_file(), "{page}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn log_record_can_warns_when_its_bus_is_silent() {
    let id = format!("cli-polish-rec-{}", std::process::id());
    let out_file = std::env::temp_dir().join(format!("{id}.mcap"));
    let out = Command::new(HOPPER)
        .args([
            "log",
            "record",
            "--out",
            out_file.to_str().unwrap(),
            "--can",
        ])
        .args(["--bus", &format!("shm:{id}"), "--duration-s", "3"])
        .env("HOPPER_IPC_PREFIX", &id)
        .output()
        .unwrap();
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains(&format!("warning: no CAN frame on shm:{id} in 2 s")),
        "{err}"
    );
    let _ = std::fs::remove_file(&out_file);
}

#[test]
fn a_study_names_its_inputs_and_ignores_a_schedule_in_the_current_directory() {
    let dir = std::env::temp_dir().join(format!("cli-polish-study-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("config")).unwrap();
    // A schedule a careless run would pick up from here: two hops instead of the study's 37.
    std::fs::write(
        dir.join("config/study-apex.toml"),
        "initial_apex_m = 0.634\napex_m = [0.65, 0.66]\n",
    )
    .unwrap();
    let out = Command::new(HOPPER)
        .args([
            "study",
            "apex",
            "--controller",
            "ff",
            "--json",
            "--out",
            "out",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains(
            "config: the built-in config/hopper-c.toml, schedule: the built-in config/study-apex.toml"
        ),
        "{err}"
    );
    assert_eq!(last_json(&out)["hops"], 37);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn run_from_rest_pumps_up_into_the_schedule() {
    let out = run_ideal("rest", "6", &["--from-rest"]);
    let err = text(&out.stderr);
    assert!(
        err.contains("from rest: a launch and a pump-up over 3 stance(s)"),
        "{err}"
    );
    let v = last_json(&out);
    assert!(v["ae_pct"].as_f64().unwrap() < 1.0, "{v}");
    assert_eq!(v["plan_fallbacks"], 0, "{v}");
}

/// `hopper foxglove` with a port out of range, not a number, or taken: exit 2, naming the port,
/// before it attaches to anything.
#[test]
fn foxglove_refuses_a_bad_port_with_exit_2() {
    let prefix = format!("cli-polish-foxglove-{}", std::process::id());
    let foxglove = |args: &[&str]| {
        Command::new(HOPPER)
            .arg("foxglove")
            .args(args)
            .env("HOPPER_IPC_PREFIX", &prefix)
            .output()
            .unwrap()
    };
    for (port, says) in [("70000", "70000"), ("http", "http"), ("-1", "-1")] {
        let out = foxglove(&["--port", port]);
        let err = text(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "--port {port}: {err}");
        assert!(err.contains("--port") && err.contains(says), "{err}");
    }
    let out = foxglove(&["--host", "robot.local"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("--host"));
    // Taken (on every interface, where hopper foxglove listens by default).
    let taken = std::net::TcpListener::bind("0.0.0.0:0").unwrap();
    let port = taken.local_addr().unwrap().port().to_string();
    let out = foxglove(&["--port", &port, "--duration-s", "5"]);
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!("--port {port}: cannot listen on 0.0.0.0:{port}"))
            && err.contains("choose another --port"),
        "{err}"
    );
    assert!(!err.contains("serving"), "nothing served: {err}");
}
