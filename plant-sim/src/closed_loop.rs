//! The in-process closed loop: the plant at its own fine step, the controller sampled every control period with zero-order hold.
