//! The command-line options the helper processes (hopper-planner, hopper-sim) share, flattened
//! into their own clap `Args`: the end-of-run counters as JSON, and SCHED_FIFO for the process.

use crate::exit::Failure;

/// `--stats-json` and `--rt-priority`.
#[derive(Debug, Clone, Default, clap::Args)]
pub struct HelperArgs {
    /// On exit, print the counters as one JSON object on stdout.
    #[arg(long)]
    pub stats_json: bool,
    /// Run SCHED_FIFO at this priority (1..=99, below hopperd's 80 and 79), so that a loaded
    /// machine does not delay this process; refused rights are an error (the user asked for it).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,
}

impl HelperArgs {
    /// SCHED_FIFO at `--rt-priority` for the calling thread (and the threads it starts later),
    /// if given; refused is a runtime failure naming the option.
    pub fn enter_fifo(&self) -> Result<(), Failure> {
        let Some(priority) = self.rt_priority else {
            return Ok(());
        };
        crate::rt::setup::set_fifo(priority)
            .map_err(|e| Failure::Runtime(format!("--rt-priority {priority}: {e}")))
    }
}

/// Parses the command line into `P` as `P::parse()` does, except that a negative number is taken
/// as a value wherever one is expected, in every subcommand (clap alone reads `-1` as an unknown
/// option: "unexpected argument '-1'"), so that the argument's own check names it and its range.
/// An unsigned argument given a negative number says so (clap's "invalid digit found in string"
/// names no range). Exits as clap does on a bad command line (code 2).
pub fn parse_allowing_negative_numbers<P: clap::Parser>() -> P {
    parse_from_allowing_negative_numbers(std::env::args_os())
}

/// [`parse_allowing_negative_numbers`] of `args` (the first is the program).
pub fn parse_from_allowing_negative_numbers<P, I, T>(args: I) -> P
where
    P: clap::Parser,
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    try_parse_allowing_negative_numbers(args).unwrap_or_else(|e| e.exit())
}

/// As [`parse_from_allowing_negative_numbers`], returning the error instead of exiting.
pub fn try_parse_allowing_negative_numbers<P, I, T>(args: I) -> Result<P, clap::Error>
where
    P: clap::Parser,
    I: IntoIterator<Item = T>,
    T: Into<std::ffi::OsString> + Clone,
{
    let mut cmd = negative_numbers_allowed(P::command());
    let matches = cmd
        .try_get_matches_from_mut(args)
        .map_err(|e| unsigned_given_negative(&mut cmd, e))?;
    P::from_arg_matches(&matches).map_err(|e| e.with_cmd(&cmd))
}

fn negative_numbers_allowed(cmd: clap::Command) -> clap::Command {
    #[allow(deprecated)] // the per-Arg setting, for every argument of the command at once
    let cmd = cmd.allow_negative_numbers(true);
    let names: Vec<String> = cmd
        .get_subcommands()
        .map(|s| s.get_name().to_string())
        .collect();
    names
        .into_iter()
        .fold(cmd, |c, n| c.mut_subcommand(n, negative_numbers_allowed))
}

/// clap's "invalid digit found in string" for a negative number given to an unsigned argument,
/// said as what it is.
fn unsigned_given_negative(cmd: &mut clap::Command, e: clap::Error) -> clap::Error {
    use clap::error::{ContextKind, ContextValue, ErrorKind};
    if e.kind() != ErrorKind::ValueValidation {
        return e;
    }
    let text = |k| match e.get(k) {
        Some(ContextValue::String(s)) => Some(s.clone()),
        _ => None,
    };
    let (Some(arg), Some(value)) = (
        text(ContextKind::InvalidArg),
        text(ContextKind::InvalidValue),
    ) else {
        return e;
    };
    let negative = value.starts_with('-') && value[1..].parse::<f64>().is_ok();
    if !(negative && e.to_string().contains("invalid digit")) {
        return e;
    }
    cmd.error(
        ErrorKind::ValueValidation,
        format!("invalid value '{value}' for '{arg}': must be a whole number >= 0"),
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Cli {
        #[arg(long)]
        height_m: Option<f64>,
        #[arg(long)]
        seed: Option<u64>,
        #[arg(long, value_parser = clap::value_parser!(u32).range(1..=10))]
        hops: Option<u32>,
        #[command(subcommand)]
        sub: Option<Sub>,
    }

    #[derive(Debug, clap::Subcommand)]
    enum Sub {
        Apex { height_m: f64 },
    }

    fn err(args: &[&str]) -> String {
        try_parse_allowing_negative_numbers::<Cli, _, _>(args)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn negative_numbers_are_values_and_bad_ones_name_the_argument_and_range() {
        let c: Cli =
            try_parse_allowing_negative_numbers(["p", "--height-m", "-1", "apex", "-2"]).unwrap();
        assert_eq!(c.height_m, Some(-1.0));
        assert!(matches!(c.sub, Some(Sub::Apex { height_m }) if height_m == -2.0));
        let e = err(&["p", "--seed", "-1"]);
        assert!(
            e.contains("'--seed <SEED>': must be a whole number >= 0"),
            "{e}"
        );
        let e = err(&["p", "--hops", "-1"]);
        assert!(e.contains("--hops") && e.contains("1..=10"), "{e}");
        let e = err(&["p", "--nope"]);
        assert!(e.contains("unexpected argument '--nope'"), "{e}");
    }
}
