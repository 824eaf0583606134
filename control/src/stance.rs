//! The analytic, piecewise-exponential stance solution (MODEL.md §3).
