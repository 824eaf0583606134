fn main() {
    eprintln!("hopper-planner: not built yet");
    std::process::exit(1);
}
