//! Starts the stack (hopper-sim, hopper-planner, hopperd) as child processes that cannot outlive
//! their parent, and collects the hops they make over iceoryx2. Used by `hopper run` and by the
//! multi-process tests in `tests/`.
