//! A child process that cannot outlive its parent, with its output collected.
//!
//! Each child runs in its own process group (so a terminal's Ctrl-C reaches only the parent, which
//! then stops the children in order) and has `PR_SET_PDEATHSIG = SIGKILL`, set between fork and
//! exec: the kernel kills it when the thread that spawned it exits, so no child is left behind
//! even when the parent is killed with SIGKILL. Spawn children from a thread that lives as long as
//! they should (the main thread, or the test's thread).
//!
//! stdout and stderr are read by one thread each into memory (stderr keeps its last
//! [`STDERR_KEEP`] bytes), and stderr lines can be watched for a readiness message. A child is
//! stopped with SIGTERM and a grace time ([`ChildProcess::stop`]), waited for with a timeout
//! ([`ChildProcess::wait`]) or killed ([`ChildProcess::kill`]); dropped, it is killed.
//!
//! The launcher starts the stack's processes with it, and the test crates their binaries under
//! test (hopperd, hopper-planner, hopper-sim, a test binary re-run as a child).

use std::io::{BufRead, BufReader, Read};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Bytes of a child's stderr kept for error reports.
pub const STDERR_KEEP: usize = 64 * 1024;

/// Why a child could not be started or waited for.
#[derive(Debug, thiserror::Error)]
pub enum ChildError {
    #[error("{name}: cannot start {path}: {source}")]
    Spawn {
        name: String,
        path: String,
        source: std::io::Error,
    },
    #[error("{name}: {what}")]
    Wait {
        name: String,
        what: String,
        /// The child's exit code, if it exited (2: it refused its input).
        exit_code: Option<i32>,
    },
}

impl ChildError {
    /// The child refused its input (exit code 2: arguments, config files).
    pub fn is_input(&self) -> bool {
        matches!(
            self,
            ChildError::Wait {
                exit_code: Some(2),
                ..
            }
        )
    }
}

/// A running child.
pub struct ChildProcess {
    name: String,
    child: Child,
    stdout: Option<JoinHandle<String>>,
    stderr_tail: Arc<Mutex<String>>,
    stderr_lines: Receiver<String>,
    stderr_thread: Option<JoinHandle<()>>,
    status: Option<ExitStatus>,
}

/// What a stopped child left.
#[derive(Debug, Clone)]
pub struct ChildOutput {
    pub name: String,
    pub status: Option<ExitStatus>,
    /// Whether it had to be killed (it did not stop on SIGTERM in time).
    pub killed: bool,
    pub stdout: String,
    pub stderr_tail: String,
}

impl ChildOutput {
    /// The exit code; `None` when a signal ended it (or it could not be waited for).
    pub fn code(&self) -> Option<i32> {
        self.status.and_then(|s| s.code())
    }

    /// The last stdout line that parses as a JSON object (a `--stats-json` line).
    pub fn stats_json(&self) -> Option<serde_json::Value> {
        self.stdout.lines().rev().find_map(|l| {
            serde_json::from_str::<serde_json::Value>(l.trim())
                .ok()
                .filter(|v| v.is_object())
        })
    }
}

fn pre_exec_setup(parent_pid: libc::pid_t) -> std::io::Result<()> {
    // SAFETY: prctl and getppid are async-signal-safe system calls with plain integer arguments.
    unsafe {
        if libc::prctl(
            libc::PR_SET_PDEATHSIG,
            libc::SIGKILL as libc::c_ulong,
            0,
            0,
            0,
        ) != 0
        {
            return Err(std::io::Error::last_os_error());
        }
        // The parent may have died between fork and prctl: then nobody would kill us.
        if libc::getppid() != parent_pid {
            libc::_exit(1);
        }
    }
    Ok(())
}

impl ChildProcess {
    /// Starts `path` with `args` and extra environment `env`, as described in the module docs.
    pub fn spawn(
        name: &str,
        path: &Path,
        args: &[String],
        env: &[(String, String)],
    ) -> Result<Self, ChildError> {
        let mut cmd = Command::new(path);
        cmd.args(args).envs(env.iter().map(|(k, v)| (k, v)));
        Self::spawn_command(name, cmd)
    }

    /// Starts a command the caller prepared (arguments, environment, its own `pre_exec`), as
    /// described in the module docs: stdin empty, stdout and stderr collected.
    pub fn spawn_command(name: &str, mut cmd: Command) -> Result<Self, ChildError> {
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .process_group(0);
        // SAFETY: getpid before the fork; the closure only makes async-signal-safe calls.
        let parent_pid = unsafe { libc::getpid() };
        unsafe {
            cmd.pre_exec(move || pre_exec_setup(parent_pid));
        }
        let mut child = cmd.spawn().map_err(|source| ChildError::Spawn {
            name: name.to_string(),
            path: Path::new(cmd.get_program()).display().to_string(),
            source,
        })?;
        let stdout = child.stdout.take().map(|mut out| {
            std::thread::spawn(move || {
                let mut s = String::new();
                let _ = out.read_to_string(&mut s);
                s
            })
        });
        let stderr_tail = Arc::new(Mutex::new(String::new()));
        let (tx, stderr_lines) = channel();
        let stderr_thread = child.stderr.take().map(|err| {
            let tail = Arc::clone(&stderr_tail);
            std::thread::spawn(move || {
                for line in BufReader::new(err).lines() {
                    let Ok(line) = line else { break };
                    if let Ok(mut t) = tail.lock() {
                        t.push_str(&line);
                        t.push('\n');
                        if t.len() > STDERR_KEEP {
                            let cut = t.len() - STDERR_KEEP;
                            let cut = (cut..t.len()).find(|&i| t.is_char_boundary(i)).unwrap_or(0);
                            t.drain(..cut);
                        }
                    }
                    let _ = tx.send(line);
                }
            })
        });
        Ok(Self {
            name: name.to_string(),
            child,
            stdout,
            stderr_tail,
            stderr_lines,
            stderr_thread,
            status: None,
        })
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// The exit status if it has exited.
    pub fn exited(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    /// The stderr kept so far.
    pub fn stderr_tail(&self) -> String {
        self.stderr_tail
            .lock()
            .map(|t| t.clone())
            .unwrap_or_default()
    }

    /// The stderr lines that came since the last call (or since [`Self::wait_for_stderr`] last
    /// looked), without waiting.
    pub fn new_stderr_lines(&mut self) -> Vec<String> {
        self.stderr_lines.try_iter().collect()
    }

    /// Waits until a stderr line contains `needle`; fails if the child exits or `timeout` passes.
    pub fn wait_for_stderr(&mut self, needle: &str, timeout: Duration) -> Result<(), ChildError> {
        let end = Instant::now() + timeout;
        loop {
            let left = end.saturating_duration_since(Instant::now());
            match self
                .stderr_lines
                .recv_timeout(left.min(Duration::from_millis(50)))
            {
                Ok(line) if line.contains(needle) => return Ok(()),
                Ok(_) | Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(self.wait_error(&format!("exited before saying \"{needle}\"")));
                }
            }
            if let Some(status) = self.exited() {
                return Err(
                    self.wait_error(&format!("exited ({status}) before saying \"{needle}\""))
                );
            }
            if Instant::now() >= end {
                return Err(
                    self.wait_error(&format!("did not say \"{needle}\" within {timeout:?}"))
                );
            }
        }
    }

    fn wait_error(&self, what: &str) -> ChildError {
        ChildError::Wait {
            name: self.name.clone(),
            what: format!("{what}; its stderr:\n{}", self.stderr_tail()),
            exit_code: self.status.and_then(|s| s.code()),
        }
    }

    /// Sends `sig` to the child's process group.
    pub fn signal(&self, sig: libc::c_int) {
        // SAFETY: kill with a negative pid signals the child's own process group (pgid = its pid).
        unsafe {
            libc::kill(-(self.child.id() as libc::pid_t), sig);
        }
    }

    /// SIGTERM to its process group: asks it to stop, without waiting.
    pub fn terminate(&self) {
        self.signal(libc::SIGTERM);
    }

    /// SIGTERM, up to `grace` for it to exit, then SIGKILL; collects its output.
    pub fn stop(mut self, grace: Duration) -> ChildOutput {
        if self.exited().is_none() {
            self.terminate();
        }
        self.wait(grace)
    }

    /// Up to `timeout` for it to exit by itself, then SIGKILL; collects its output.
    pub fn wait(mut self, timeout: Duration) -> ChildOutput {
        let end = Instant::now() + timeout;
        while self.exited().is_none() && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(5));
        }
        let killed = self.exited().is_none();
        if killed {
            self.signal(libc::SIGKILL);
            self.status = self.child.wait().ok();
        }
        self.finish(killed)
    }

    /// SIGKILL at once (a crash, for tests); collects its output.
    pub fn kill(mut self) -> ChildOutput {
        if self.exited().is_none() {
            self.signal(libc::SIGKILL);
            self.status = self.child.wait().ok();
        }
        self.finish(true)
    }

    fn finish(mut self, killed: bool) -> ChildOutput {
        let stdout = self
            .stdout
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default();
        if let Some(h) = self.stderr_thread.take() {
            let _ = h.join();
        }
        ChildOutput {
            name: self.name.clone(),
            status: self.status,
            killed,
            stdout,
            stderr_tail: self.stderr_tail(),
        }
    }
}

impl Drop for ChildProcess {
    /// A child not stopped explicitly (an early return, a panic) is killed, not left running.
    fn drop(&mut self) {
        if self.status.is_none() && self.child.try_wait().ok().flatten().is_none() {
            self.signal(libc::SIGKILL);
            let _ = self.child.wait();
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn sh(script: &str) -> ChildProcess {
        ChildProcess::spawn(
            "sh",
            Path::new("/bin/sh"),
            &["-c".to_string(), script.to_string()],
            &[("HOPPER_T".to_string(), "42".to_string())],
        )
        .unwrap()
    }

    #[test]
    fn output_is_collected_and_the_json_line_found() {
        let mut c = sh("echo \"x $HOPPER_T\"; echo '{\"a\":1}'; echo starting >&2; sleep 30");
        c.wait_for_stderr("starting", Duration::from_secs(5))
            .unwrap();
        let out = c.stop(Duration::from_secs(2));
        assert!(!out.killed, "sh exits on SIGTERM");
        assert!(out.stdout.starts_with("x 42\n"), "{}", out.stdout);
        assert_eq!(out.stats_json().unwrap()["a"], 1);
        assert_eq!(out.stderr_tail, "starting\n");
    }

    #[test]
    fn a_child_that_ignores_sigterm_is_killed_after_the_grace_time() {
        let mut c = sh("trap '' TERM; echo ready >&2; while :; do sleep 0.05; done");
        c.wait_for_stderr("ready", Duration::from_secs(5)).unwrap();
        let t = Instant::now();
        let out = c.stop(Duration::from_millis(300));
        assert!(out.killed);
        assert!(t.elapsed() >= Duration::from_millis(300));
        assert!(out.status.is_some());
    }

    #[test]
    fn wait_takes_the_exit_code_or_kills_at_the_timeout() {
        let out = sh("echo bye; exit 3").wait(Duration::from_secs(5));
        assert_eq!(
            (out.code(), out.killed, out.stdout.as_str()),
            (Some(3), false, "bye\n")
        );
        let t = Instant::now();
        let out = sh("sleep 30").wait(Duration::from_millis(200));
        assert!(out.killed && out.code().is_none(), "{out:?}");
        assert!(t.elapsed() < Duration::from_secs(10));
    }

    #[test]
    fn a_prepared_command_keeps_its_environment() {
        let mut cmd = Command::new("/bin/sh");
        cmd.args(["-c", "echo $HOPPER_U"]).env("HOPPER_U", "7");
        let out = ChildProcess::spawn_command("sh", cmd)
            .unwrap()
            .wait(Duration::from_secs(5));
        assert_eq!(out.stdout, "7\n");
    }

    #[test]
    fn waiting_for_a_message_fails_when_the_child_exits_first() {
        let mut c = sh("echo oops >&2; exit 3");
        let e = c
            .wait_for_stderr("never", Duration::from_secs(5))
            .unwrap_err();
        assert!(e.to_string().contains("oops"), "{e}");
    }

    #[test]
    fn the_child_has_its_own_process_group() {
        let mut c = sh("cut -d' ' -f5 /proc/$$/stat >&2; echo up >&2; sleep 30");
        c.wait_for_stderr("up", Duration::from_secs(5)).unwrap();
        let pid = c.pid();
        let out = c.stop(Duration::from_secs(2));
        let pgid: u32 = out
            .stderr_tail
            .lines()
            .next()
            .unwrap()
            .trim()
            .parse()
            .unwrap();
        assert_eq!(pgid, pid, "own process group");
    }

    /// The state letter of /proc/<pid>/stat (Z: dead, not yet reaped).
    fn proc_state(pid: u32) -> Option<char> {
        let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
        stat.rsplit(')').next()?.trim().chars().next()
    }

    #[test]
    fn the_child_dies_with_the_thread_that_started_it() {
        // Spawned from a thread that then ends without stopping it (as if the parent died).
        let pid = std::thread::spawn(|| {
            let mut c = sh("echo up >&2; exec sleep 30");
            c.wait_for_stderr("up", Duration::from_secs(5)).unwrap();
            let pid = c.pid();
            std::mem::forget(c);
            pid
        })
        .join()
        .unwrap();
        let end = Instant::now() + Duration::from_secs(5);
        while proc_state(pid).is_some_and(|s| s != 'Z') && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(10));
        }
        assert!(
            proc_state(pid).is_none_or(|s| s == 'Z'),
            "child {pid} still running: {:?}",
            proc_state(pid)
        );
        // Reap it.
        let mut status = 0;
        // SAFETY: waiting for our own child.
        unsafe { libc::waitpid(pid as libc::pid_t, &mut status, 0) };
    }
}
