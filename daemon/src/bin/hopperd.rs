//! hopperd: the hopper's real-time control daemon (see daemon/README.md).
use clap::Parser;

fn main() -> std::process::ExitCode {
    daemon::service::run::main(daemon::service::options::Options::parse())
}
