//! Where the stack's executables are, and how to build them.
//!
//! [`Binaries::find`] looks for `hopper-sim`, `hopperd` and `hopper-planner`, taking the first
//! directory that holds all three, in this order:
//!
//! 1. `$HOPPER_BIN_DIR`, if set (an installed system, or binaries copied elsewhere);
//! 2. the directory of the running executable, and its parent when that is a `deps/` folder
//!    (`cargo run` puts `hopper` in `target/<profile>/`, `cargo test` puts test binaries in
//!    `target/<profile>/deps/`): binaries of the same build;
//! 3. `target/release` then `target/debug` of `$CARGO_TARGET_DIR`, or of this workspace's
//!    `target/` when that is not set.
//!
//! [`Binaries::build`] runs [`BUILD_COMMAND`] (with `--release` or not) in this workspace, then
//! looks in that profile's target directory.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The executables of the stack.
pub const NAMES: [&str; 3] = ["hopper-sim", "hopperd", "hopper-planner"];
/// Overrides where the executables are looked for first.
pub const BIN_DIR_ENV: &str = "HOPPER_BIN_DIR";
/// Builds the three executables (add `--release` for the optimised ones).
pub const BUILD_COMMAND: &str = "cargo build -p plant-sim -p daemon -p planner --bins";

/// The workspace this crate was built in (its parent directory).
fn workspace_dir() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().unwrap_or(here).to_path_buf()
}

fn target_dir() -> PathBuf {
    match std::env::var_os("CARGO_TARGET_DIR") {
        Some(d) if !d.is_empty() => {
            let d = PathBuf::from(d);
            if d.is_relative() {
                workspace_dir().join(d)
            } else {
                d
            }
        }
        _ => workspace_dir().join("target"),
    }
}

/// The stack's executables could not be found or built.
#[derive(Debug, thiserror::Error)]
pub enum BinariesError {
    #[error(
        "the hopper executables ({}) were not found in {searched}; build them with\n    {BUILD_COMMAND} --release\n(in {workspace}), or set {BIN_DIR_ENV} to the directory that holds them",
        NAMES.join(", "),
        workspace = workspace_dir().display()
    )]
    Missing { searched: String },
    #[error("`{command}` failed ({status}); see its output above")]
    BuildFailed { command: String, status: String },
    #[error("cannot run `{command}`: {source}")]
    BuildSpawn {
        command: String,
        source: std::io::Error,
    },
}

/// Paths of the three executables.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Binaries {
    pub sim: PathBuf,
    pub hopperd: PathBuf,
    pub planner: PathBuf,
}

impl Binaries {
    /// All three in `dir`, if they are there.
    pub fn in_dir(dir: &Path) -> Option<Self> {
        let path = |n: &str| {
            let p = dir.join(n);
            p.is_file().then_some(p)
        };
        Some(Self {
            sim: path(NAMES[0])?,
            hopperd: path(NAMES[1])?,
            planner: path(NAMES[2])?,
        })
    }

    /// The directories [`Binaries::find`] searches, in order.
    pub fn search_dirs() -> Vec<PathBuf> {
        let mut dirs = Vec::new();
        if let Some(d) = std::env::var_os(BIN_DIR_ENV).filter(|d| !d.is_empty()) {
            dirs.push(PathBuf::from(d));
        }
        if let Ok(exe) = std::env::current_exe()
            && let Some(dir) = exe.parent()
        {
            dirs.push(dir.to_path_buf());
            if dir.file_name().is_some_and(|n| n == "deps")
                && let Some(up) = dir.parent()
            {
                dirs.push(up.to_path_buf());
            }
        }
        let target = target_dir();
        dirs.push(target.join("release"));
        dirs.push(target.join("debug"));
        dirs
    }

    /// The first complete set (see the module docs).
    pub fn find() -> Result<Self, BinariesError> {
        let dirs = Self::search_dirs();
        dirs.iter()
            .find_map(|d| Self::in_dir(d))
            .ok_or_else(|| BinariesError::Missing {
                searched: dirs
                    .iter()
                    .map(|d| d.display().to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// Builds them with cargo (`release` or the dev profile) in this workspace, then returns that
    /// profile's set. cargo's output goes to this process's stderr.
    pub fn build(release: bool) -> Result<Self, BinariesError> {
        let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
        let mut cmd = Command::new(&cargo);
        cmd.args([
            "build",
            "-p",
            "plant-sim",
            "-p",
            "daemon",
            "-p",
            "planner",
            "--bins",
        ]);
        if release {
            cmd.arg("--release");
        }
        cmd.current_dir(workspace_dir());
        let command = format!("{BUILD_COMMAND}{}", if release { " --release" } else { "" });
        let status = cmd.status().map_err(|source| BinariesError::BuildSpawn {
            command: command.clone(),
            source,
        })?;
        if !status.success() {
            return Err(BinariesError::BuildFailed {
                command,
                status: status.to_string(),
            });
        }
        let dir = target_dir().join(if release { "release" } else { "debug" });
        Self::in_dir(&dir).ok_or_else(|| BinariesError::Missing {
            searched: dir.display().to_string(),
        })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn a_directory_needs_all_three_and_the_missing_error_says_how_to_build() {
        let dir = std::env::temp_dir().join(format!("launcher-bins-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for n in &NAMES[..2] {
            std::fs::write(dir.join(n), "").unwrap();
        }
        assert_eq!(Binaries::in_dir(&dir), None);
        std::fs::write(dir.join(NAMES[2]), "").unwrap();
        let b = Binaries::in_dir(&dir).unwrap();
        assert_eq!(b.hopperd, dir.join("hopperd"));
        std::fs::remove_dir_all(&dir).unwrap();

        let e = BinariesError::Missing {
            searched: "/x".into(),
        }
        .to_string();
        assert!(
            e.contains(BUILD_COMMAND) && e.contains("/x") && e.contains(BIN_DIR_ENV),
            "{e}"
        );
    }

    #[test]
    fn the_search_starts_next_to_the_running_executable() {
        let dirs = Binaries::search_dirs();
        let exe_dir = std::env::current_exe()
            .unwrap()
            .parent()
            .unwrap()
            .to_path_buf();
        assert!(dirs.contains(&exe_dir), "{dirs:?}");
        // A test binary lives in deps/: its profile directory is searched too.
        assert!(dirs.contains(&exe_dir.parent().unwrap().to_path_buf()));
        assert!(dirs.last().unwrap().ends_with("debug"));
    }
}
