//! `hopper can dump|play` over a shared-memory bus: a played capture comes out of a running dump
//! frame for frame; bad captures and bad bus names are input errors (exit 2) naming the problem.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use can_driver::candump::{LogLine, format_line, parse_log};
use can_driver::frame::CanFrame;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};

const HOPPER: &str = env!("CARGO_BIN_EXE_hopper");

fn unique(tag: &str) -> String {
    format!("cli{}-{tag}", std::process::id())
}

/// A capture holding every kind of frame, 1 ms apart.
fn capture(n: usize) -> Vec<LogLine> {
    let kinds = |i: usize| -> CanFrame {
        let b = (i as u32).to_le_bytes();
        match i % 5 {
            0 => CanFrame::new((i % 0x800) as u32, &b).unwrap(),
            1 => CanFrame::new_extended(0x1000_0000 | i as u32, &b[..2]).unwrap(),
            2 => CanFrame::new_remote(0x29, false, 8).unwrap(),
            3 => CanFrame::new(0x021, &[0, 0, 0, 0, 8, 0, 0, 0]).unwrap(),
            _ => CanFrame::new_error(0x004, &[0, 0x10, 0, 0, 0, 0, 0, 0]).unwrap(),
        }
    };
    (0..n)
        .map(|i| LogLine {
            t_us: 1_700_000_000_000_000 + 1000 * i as u64,
            iface: "vcan0".into(),
            frame: kinds(i),
        })
        .collect()
}

fn write_capture(tag: &str, lines: &[LogLine]) -> PathBuf {
    let path = std::env::temp_dir().join(format!("{}.log", unique(tag)));
    let text: String = lines.iter().map(|l| format_line(l) + "\n").collect();
    std::fs::write(&path, text).unwrap();
    path
}

/// Starts `hopper can dump` and returns once it is listening (its first stderr line).
fn start_dump(bus: &str, count: usize, extra: &[&str]) -> Child {
    let mut child = Command::new(HOPPER)
        .args(["can", "dump", "--bus", bus, "--count", &count.to_string()])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = String::new();
    BufReader::new(child.stderr.as_mut().unwrap())
        .read_line(&mut first)
        .unwrap();
    assert!(first.contains("listening on"), "dump said {first:?}");
    child
}

fn play(path: &PathBuf, bus: &str, extra: &[&str]) -> std::process::Output {
    Command::new(HOPPER)
        .args(["can", "play"])
        .arg(path)
        .args(["--bus", bus])
        .args(extra)
        .output()
        .unwrap()
}

fn dumped_frames(child: Child) -> Vec<CanFrame> {
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "dump failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    parse_log(&text)
        .unwrap()
        .into_iter()
        .map(|l| l.frame)
        .collect()
}

#[test]
fn a_played_capture_comes_out_of_dump_unchanged() {
    let lines = capture(200);
    let path = write_capture("timed", &lines);
    let bus = format!("shm:{}", unique("timed"));
    let dump = start_dump(&bus, lines.len(), &[]);
    let played = play(&path, &bus, &[]);
    assert!(
        played.status.success(),
        "{}",
        String::from_utf8_lossy(&played.stderr)
    );
    let expected: Vec<CanFrame> = lines.iter().map(|l| l.frame).collect();
    assert_eq!(dumped_frames(dump), expected);
}

#[test]
fn fast_play_with_decode_keeps_frames_and_adds_comments() {
    let lines = capture(50);
    let path = write_capture("fast", &lines);
    let bus = format!("shm:{}", unique("fast"));
    let dump = start_dump(&bus, lines.len(), &["--decode", "--iface", "can0"]);
    assert!(play(&path, &bus, &["--fast"]).status.success());
    let out = dump.wait_with_output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let parsed = parse_log(&text).unwrap();
    assert_eq!(parsed.len(), lines.len());
    assert!(
        parsed
            .iter()
            .zip(&lines)
            .all(|(a, b)| a.frame == b.frame && a.iface == "can0")
    );
    let heartbeat = text.lines().nth(3).unwrap();
    assert!(heartbeat.ends_with("; node 1 Heartbeat axis_error=0x00000000 axis_state=8 procedure_result=0 trajectory_done=0"), "{heartbeat}");
    assert!(
        text.lines()
            .nth(4)
            .unwrap()
            .contains("; error frame: Controller(16)")
    );
}

#[test]
fn a_bad_line_is_an_input_error_naming_the_line() {
    let mut text: String = capture(3).iter().map(|l| format_line(l) + "\n").collect();
    text.push_str("(1700000000.500000) vcan0 123#ABC\n");
    let path = std::env::temp_dir().join(format!("{}.log", unique("bad")));
    std::fs::write(&path, text).unwrap();
    let out = play(&path, &format!("shm:{}", unique("bad")), &["--fast"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("line 4") && err.contains("odd number of hex digits"),
        "{err}"
    );
}

#[test]
fn timestamps_going_backwards_are_refused() {
    let mut lines = capture(3);
    lines[2].t_us = lines[0].t_us - 1;
    let path = write_capture("back", &lines);
    let out = play(&path, &format!("shm:{}", unique("back")), &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("line 3: timestamp goes back"));
}

#[test]
fn bad_bus_names_are_input_errors() {
    let out = Command::new(HOPPER)
        .args(["can", "dump", "--bus", "shm:"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs a name"));
}
