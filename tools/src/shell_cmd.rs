//! `hopper completions SHELL` (clap_complete: the completion script on stdout) and `hopper man
//! --out DIR` (clap_mangen: one roff page per command and subcommand, `hopper.1`,
//! `hopper-run.1`, …), both generated from the command's own clap definition so they cannot
//! drift from it.

use crate::cli_error::CliError;
use clap::Args;
use clap_complete::Shell;
use std::path::PathBuf;

#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell: bash, zsh, fish, elvish or powershell. Install e.g. with
    /// `hopper completions bash > ~/.local/share/bash-completion/completions/hopper`.
    pub shell: Shell,
}

#[derive(Debug, Args)]
pub struct ManArgs {
    /// Directory for the pages (created if missing); e.g. /usr/local/share/man/man1.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Into a buffer first: clap_complete panics when its writer fails (`| head` closing the pipe);
/// a closed stdout here ends the command quietly, another write error is reported.
pub fn completions(args: &CompletionsArgs, mut cmd: clap::Command) -> Result<(), CliError> {
    let mut script = Vec::new();
    clap_complete::generate(args.shell, &mut cmd, "hopper", &mut script);
    match std::io::Write::write_all(&mut std::io::stdout(), &script) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(CliError::Runtime(format!("cannot write the script: {e}")))
        }
        _ => Ok(()),
    }
}

pub fn man(args: &ManArgs, cmd: clap::Command) -> Result<(), CliError> {
    let dir = &args.out;
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Runtime(format!("cannot create {}: {e}", dir.display())))?;
    clap_mangen::generate_to(cmd, dir).map_err(|e| {
        CliError::Runtime(format!("cannot write the pages to {}: {e}", dir.display()))
    })?;
    println!("wrote the man pages to {}", dir.display());
    Ok(())
}
