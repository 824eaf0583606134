//! The error every subcommand returns, and the exit code it maps to.

use std::fmt;

/// A subcommand's failure: `Input` for anything the user can fix in what they passed (exit 2),
/// `Runtime` for a failure while running (exit 1).
#[derive(Debug)]
pub enum CliError {
    Input(String),
    Runtime(String),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Input(_) => 2,
            CliError::Runtime(_) => 1,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(m) | CliError::Runtime(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for CliError {}

/// A study's input and run-time failures keep their exit codes.
impl From<studies::StudyError> for CliError {
    fn from(e: studies::StudyError) -> Self {
        match e {
            studies::StudyError::Input(m) => CliError::Input(m),
            studies::StudyError::Runtime(m) => CliError::Runtime(m),
        }
    }
}
