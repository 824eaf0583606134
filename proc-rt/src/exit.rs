//! A program's failure and the exit code it maps to, the same for hopperd, hopper-planner and
//! hopper-sim: 0 for a clean end, 2 for bad input (arguments, config files, missing rights the user
//! must grant), 1 for a failure while starting or running.

use std::process::ExitCode;

/// A failure and its exit code.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Failure {
    /// Bad input: exit 2.
    Input(String),
    /// Failure while starting or running: exit 1.
    Runtime(String),
}

impl Failure {
    /// A runtime failure from any error (for `map_err`).
    pub fn runtime(e: impl std::fmt::Display) -> Self {
        Self::Runtime(e.to_string())
    }

    /// A runtime failure from an error that only has `Debug` (iceoryx2's port builders), said
    /// with what failed: `what: error`.
    pub fn runtime_debug<E: std::fmt::Debug>(what: &str) -> impl FnOnce(E) -> Self + '_ {
        move |e| Self::Runtime(format!("{what}: {e:?}"))
    }

    /// The exit code: 2 for [`Failure::Input`], 1 for [`Failure::Runtime`].
    pub fn code(&self) -> u8 {
        match self {
            Self::Input(_) => 2,
            Self::Runtime(_) => 1,
        }
    }

    pub fn message(&self) -> &str {
        match self {
            Self::Input(m) | Self::Runtime(m) => m,
        }
    }
}

/// The exit code of an outcome (0, or [`Failure::code`]), the failure printed as
/// `PROGRAM: error: ...`.
pub fn exit_code(program: &str, outcome: Result<(), Failure>) -> ExitCode {
    match outcome {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("{program}: error: {}", f.message());
            ExitCode::from(f.code())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn input_is_2_and_runtime_is_1() {
        assert_eq!(Failure::Input("x".into()).code(), 2);
        assert_eq!(Failure::runtime("clock").code(), 1);
        assert_eq!(Failure::runtime("clock").message(), "clock");
        let f = Failure::runtime_debug("hopper/plan publisher")("full");
        assert_eq!(
            f,
            Failure::Runtime("hopper/plan publisher: \"full\"".into())
        );
    }
}
