//! What the test crates share besides [`crate::child`]: names no other test (or test run) uses,
//! a child without any real-time right, and a fake systemd to receive a child's notifications.

use std::os::unix::net::UnixDatagram;
use std::path::PathBuf;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// `tag-<pid>-<n>`: a shm bus, an IPC prefix or a file name of this test alone (the pid keeps
/// test binaries apart, `n` the calls within one).
pub fn unique_name(tag: &str) -> String {
    static NEXT: AtomicU32 = AtomicU32::new(0);
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    format!("{tag}-{}-{n}", std::process::id())
}

/// Makes `cmd`'s child user `nobody` (uid/gid 65534, no groups, no capabilities: uid 0 is left for
/// good) with RLIMIT_RTPRIO = 0 and RLIMIT_MEMLOCK = 0: a process without any real-time right.
/// Only root can drop to another user; callers skip otherwise.
pub fn as_nobody_without_rt_rights(cmd: &mut Command) {
    use std::os::unix::process::CommandExt;
    const NOBODY: u32 = 65534;
    // SAFETY: only async-signal-safe system calls between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let zero = libc::rlimit {
                rlim_cur: 0,
                rlim_max: 0,
            };
            let ok = libc::setrlimit(libc::RLIMIT_RTPRIO, &zero) == 0
                && libc::setrlimit(libc::RLIMIT_MEMLOCK, &zero) == 0
                && libc::setgroups(0, std::ptr::null()) == 0
                && libc::setresgid(NOBODY, NOBODY, NOBODY) == 0
                // Leaving uid 0 for good clears the permitted and effective capabilities.
                && libc::setresuid(NOBODY, NOBODY, NOBODY) == 0;
            if ok {
                Ok(())
            } else {
                Err(std::io::Error::last_os_error())
            }
        });
    }
}

/// The service manager's end of `NOTIFY_SOCKET`: a unix datagram socket a child started with
/// [`FakeSystemd::env`] sends READY=1, WATCHDOG=1 and STOPPING=1 to. Removed when dropped.
pub struct FakeSystemd {
    sock: UnixDatagram,
    path: PathBuf,
}

impl FakeSystemd {
    /// A socket of this test's own, named after `tag`.
    pub fn bind(tag: &str) -> std::io::Result<Self> {
        let path = std::env::temp_dir().join(format!("{}.notify", unique_name(tag)));
        let _ = std::fs::remove_file(&path);
        let sock = UnixDatagram::bind(&path)?;
        Ok(Self { sock, path })
    }

    /// The child's environment: `NOTIFY_SOCKET` and a `WATCHDOG_USEC` of `watchdog_us`.
    pub fn env(&self, watchdog_us: u64) -> Vec<(String, String)> {
        vec![
            ("NOTIFY_SOCKET".into(), self.path.display().to_string()),
            ("WATCHDOG_USEC".into(), watchdog_us.to_string()),
        ]
    }

    /// The messages received within `d`, one string each.
    pub fn collect(&self, d: Duration) -> Vec<String> {
        self.collect_until(d, |_| false)
    }

    /// The messages received within `d`, stopping early once `enough` holds for them.
    pub fn collect_until(
        &self,
        d: Duration,
        mut enough: impl FnMut(&[String]) -> bool,
    ) -> Vec<String> {
        let mut v = Vec::new();
        let deadline = Instant::now() + d;
        let mut buf = [0u8; 256];
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            if enough(&v) {
                break;
            }
            let _ = self
                .sock
                .set_read_timeout(Some(left.max(Duration::from_millis(1))));
            if let Ok(n) = self.sock.recv(&mut buf) {
                v.push(String::from_utf8_lossy(&buf[..n]).trim().to_string());
            }
        }
        v
    }
}

impl Drop for FakeSystemd {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

/// How many of `msgs` are `what` (e.g. "WATCHDOG=1").
pub fn count(msgs: &[String], what: &str) -> usize {
    msgs.iter().filter(|m| m.as_str() == what).count()
}

#[cfg(test)]
mod tests {
    #[test]
    fn names_differ_between_calls_and_carry_the_pid() {
        let (a, b) = (super::unique_name("bus"), super::unique_name("bus"));
        assert_ne!(a, b);
        assert!(
            a.starts_with(&format!("bus-{}-", std::process::id())),
            "{a}"
        );
    }
}
