//! hopperd: the hopper's real-time control daemon (see daemon/README.md).

fn main() -> std::process::ExitCode {
    daemon::service::run::main(proc_rt::args::parse_allowing_negative_numbers())
}
