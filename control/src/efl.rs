//! Extended Feedback Linearization: exact derivatives of L for the arctan-smoothed model, the law (13)-(14).
