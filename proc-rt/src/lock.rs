//! A named, process-wide lock that says who holds it: `flock(2)` on a file in a shared directory,
//! the holder's description written into it. The kernel releases it when the holder exits, also
//! by SIGKILL, so a crashed holder never leaves it taken; a second taker is refused at once
//! (no waiting, no race between checking and taking) and told what the file says.
//!
//! hopperd takes one per bus and one per IPC namespace ([`HolderLock::acquire`]), so that two
//! controllers never drive the same drives or publish on the same channels.
//!
//! The directory is `$HOPPER_LOCK_DIR`, or `hopper-locks` in the system's temporary directory
//! (made world-writable with the sticky bit, like /tmp itself, so that users share it). The
//! holder removes its file when it lets go; a taker that opened a file just removed checks, once
//! it holds the lock, that the name still leads to its file, and tries again if not.

use std::fs::{File, OpenOptions};
use std::io::{Read, Seek, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Overrides the directory the lock files are in.
pub const LOCK_DIR_ENV: &str = "HOPPER_LOCK_DIR";

/// The lock directory: `$HOPPER_LOCK_DIR`, or `<temp dir>/hopper-locks`.
pub fn lock_dir() -> PathBuf {
    match std::env::var_os(LOCK_DIR_ENV) {
        Some(d) if !d.is_empty() => PathBuf::from(d),
        _ => std::env::temp_dir().join("hopper-locks"),
    }
}

/// A file name for `what` (a bus spec, an IPC prefix): letters, digits, `-`, `.` and `_` kept,
/// everything else `_`.
pub fn file_name(what: &str) -> String {
    what.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '-' | '.' | '_') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Why the lock was not taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{what} is held by another process: {holder} (lock file {path})")]
    Held {
        what: String,
        holder: String,
        path: String,
    },
    #[error("lock file {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// A lock held until dropped.
#[derive(Debug)]
pub struct HolderLock {
    file: File,
    path: PathBuf,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> LockError + '_ {
    move |source| LockError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl HolderLock {
    /// Takes the lock `name` in `dir` for `what` (named in the refusal), writing `holder` into
    /// its file; refused with the current holder's text if another process has it.
    pub fn acquire(dir: &Path, name: &str, what: &str, holder: &str) -> Result<Self, LockError> {
        if !dir.is_dir() {
            std::fs::create_dir_all(dir).map_err(io(dir))?;
            // Shared by every user, like /tmp (best effort: someone else may own it).
            let _ = std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o1777));
        }
        let path = dir.join(format!("{}.lock", file_name(name)));
        loop {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o666)
                .open(&path)
                .map_err(io(&path))?;
            // SAFETY: flock on a descriptor we own.
            let r = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
            if r != 0 {
                let e = std::io::Error::last_os_error();
                if e.raw_os_error() != Some(libc::EWOULDBLOCK) {
                    return Err(io(&path)(e));
                }
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                let holder = match text.trim() {
                    "" => "a process that has not said who it is yet".to_string(),
                    t => t.to_string(),
                };
                return Err(LockError::Held {
                    what: what.to_string(),
                    holder,
                    path: path.display().to_string(),
                });
            }
            // The holder before us may have removed the file after we opened it.
            let ours = file.metadata().map_err(io(&path))?.ino();
            match std::fs::metadata(&path) {
                Ok(m) if m.ino() == ours => {}
                _ => continue,
            }
            file.set_len(0).map_err(io(&path))?;
            file.rewind().map_err(io(&path))?;
            writeln!(file, "{holder}").map_err(io(&path))?;
            return Ok(Self { file, path });
        }
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for HolderLock {
    /// Removes the file, then lets go (closing the descriptor releases the flock).
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.flush();
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    #[test]
    fn a_second_taker_is_refused_with_the_holders_text_until_the_first_lets_go() {
        let dir = std::env::temp_dir().join(format!("proc-rt-lock-{}", std::process::id()));
        let a = HolderLock::acquire(&dir, "bus-shm:x", "bus shm:x", "hopperd pid 1").unwrap();
        assert!(a.path().ends_with("bus-shm_x.lock"));
        let e = HolderLock::acquire(&dir, "bus-shm:x", "bus shm:x", "hopperd pid 2").unwrap_err();
        let text = e.to_string();
        assert!(
            text.starts_with("bus shm:x is held by another process: hopperd pid 1"),
            "{text}"
        );
        // Another name is another lock.
        let _b = HolderLock::acquire(&dir, "bus-shm:y", "bus shm:y", "hopperd pid 2").unwrap();
        drop(a);
        assert!(!dir.join("bus-shm_x.lock").exists(), "removed on release");
        let c = HolderLock::acquire(&dir, "bus-shm:x", "bus shm:x", "hopperd pid 3").unwrap();
        let text = std::fs::read_to_string(c.path()).unwrap();
        assert_eq!(text, "hopperd pid 3\n");
        drop(c);
        drop(_b);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
