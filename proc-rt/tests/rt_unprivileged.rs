//! Without RT rights: this test re-runs itself as user `nobody` (uid 65534, no capabilities) with
//! RLIMIT_RTPRIO = 0 and RLIMIT_MEMLOCK = 0, and checks that check_rt_rights names every missing
//! right and that enter_rt fails at the step the kernel refuses, with the errno text.
#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use proc_rt::child::ChildProcess;
use proc_rt::testing::as_nobody_without_rt_rights;
use std::process::Command;
use std::time::Duration;

use proc_rt::rt::setup::{MissingRight, RtError, RtRequest, check_rt_rights, enter_rt};

const CHILD_ENV: &str = "HOPPER_RT_UNPRIVILEGED_CHILD";
const TEST_NAME: &str = "as_nobody_every_missing_right_is_named_and_enter_rt_refuses";

fn request(lock_memory: bool) -> RtRequest {
    RtRequest {
        core: 0,
        priority: 80,
        lock_memory,
        prefault_stack_bytes: 0,
    }
}

/// Runs in the unprivileged child: prints what it saw, one tagged line each.
fn child() {
    let rights = check_rt_rights(&request(true));
    println!("@MISSING={:?}", rights.missing);
    println!("@TEXT={}", rights.to_string().replace('\n', " | "));
    let lock = std::thread::spawn(|| enter_rt(&request(true)))
        .join()
        .unwrap();
    println!("@LOCK={lock:?}");
    let fifo = std::thread::spawn(|| enter_rt(&request(false)))
        .join()
        .unwrap();
    println!("@FIFO={fifo:?}");
}

fn line<'a>(out: &'a str, tag: &str) -> &'a str {
    // libtest may print its "test … … " prefix before the first line.
    out.lines()
        .find_map(|l| l.find(tag).map(|i| &l[i + tag.len()..]))
        .unwrap_or_else(|| panic!("no {tag} in {out}"))
}

#[test]
fn as_nobody_every_missing_right_is_named_and_enter_rt_refuses() {
    if std::env::var_os(CHILD_ENV).is_some() {
        return child();
    }
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: dropping to nobody needs root");
        return;
    }
    let mut cmd = Command::new(std::env::current_exe().unwrap());
    cmd.args(["--exact", TEST_NAME, "--nocapture", "--test-threads=1"])
        .env(CHILD_ENV, "1");
    as_nobody_without_rt_rights(&mut cmd);
    let out = ChildProcess::spawn_command("rt_unprivileged child", cmd)
        .unwrap()
        .wait(Duration::from_secs(60));
    let stdout = &out.stdout;
    assert_eq!(
        out.code(),
        Some(0),
        "child failed: {stdout}\n{}",
        out.stderr_tail
    );

    let allowed = proc_rt::rt::setup::allowed_cores().unwrap();
    let want_missing = vec![
        MissingRight::FifoPriority {
            priority: 80,
            rlimit_rtprio: 0,
        },
        MissingRight::MemoryLock {
            rlimit_memlock_bytes: 0,
        },
    ];
    assert!(allowed.contains(&0));
    assert_eq!(line(stdout, "@MISSING="), format!("{want_missing:?}"));
    let text = line(stdout, "@TEXT=");
    for needle in [
        "not root",
        "CAP_SYS_NICE",
        "RLIMIT_RTPRIO",
        "CAP_IPC_LOCK",
        "RLIMIT_MEMLOCK",
    ] {
        assert!(text.contains(needle), "{needle} missing from: {text}");
    }
    let eperm = std::io::Error::from_raw_os_error(libc::EPERM).to_string();
    let lock_err: Result<(), RtError> = Err(RtError::LockMemory {
        errno: eperm.clone(),
    });
    assert_eq!(line(stdout, "@LOCK="), format!("{lock_err:?}"));
    let fifo_err: Result<(), RtError> = Err(RtError::Schedule {
        priority: 80,
        reason: eperm,
    });
    assert_eq!(line(stdout, "@FIFO="), format!("{fifo_err:?}"));
}
