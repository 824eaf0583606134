//! hopper-planner: listens to hopper/state and hopper/events, solves the feed-forward for each
//! stance with the analytic stance solution and publishes the plan on hopper/plan.
