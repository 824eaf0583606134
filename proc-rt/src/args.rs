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
