//! The errors of the plant simulator: bad parameters or inputs, and stances that never lift off.

/// Everything that can go wrong in `plant-sim`. Each variant names the offending quantity and the rule.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum PlantError {
    /// A model parameter breaks a physical rule (e.g. a non-positive mass).
    #[error("model parameter `{name}` = {value}: {rule}")]
    InvalidParam {
        name: &'static str,
        value: f64,
        rule: &'static str,
    },
    /// An input of a simulation call (state, current, time step, height) is out of range.
    #[error("input `{name}` = {value}: {rule}")]
    InvalidInput {
        name: &'static str,
        value: f64,
        rule: &'static str,
    },
    /// The stance came to rest (carriage and leg both held by friction or a stop) at constant
    /// current: it will never lift off.
    #[error("no lift-off: the stance came to rest at t = {t_s} s with L = {l_m} m")]
    StanceAtRest { t_s: f64, l_m: f64 },
    /// The stance did not lift off within the simulated time limit.
    #[error("no lift-off within {limit_s} s of stance")]
    StanceTimeout { limit_s: f64 },
}

/// Checks a finite value against a rule; `ok` says whether the rule holds.
pub(crate) fn check_input(
    name: &'static str,
    value: f64,
    ok: bool,
    rule: &'static str,
) -> Result<(), PlantError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(PlantError::InvalidInput { name, value, rule })
    }
}
