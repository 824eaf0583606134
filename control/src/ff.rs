//! The feed-forward planner: the constant current for a desired apex, and the stance reference.
