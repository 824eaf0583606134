//! The hopper plant, integrated numerically: hybrid dynamics with stick-slip friction, stops,
//! touchdown and lift-off maps, flight, and terrain. It shares no solver code with
//! `control::stance`, so that the two check each other.

pub mod closed_loop;
