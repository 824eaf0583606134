//! The hopper plant, integrated numerically.
