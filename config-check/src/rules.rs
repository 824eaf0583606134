//! The rules a single number obeys, written once for every config.

use crate::error::ConfigErrorKind;

/// The rule a single value must obey (every float must also be finite).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    Positive,
    NonNegative,
    Finite,
}

impl Rule {
    pub fn describe(self) -> &'static str {
        match self {
            Rule::Positive => "> 0",
            Rule::NonNegative => ">= 0",
            Rule::Finite => "finite",
        }
    }

    /// Whether `value` obeys the rule (and is finite).
    pub fn check(self, value: f64) -> Result<(), ConfigErrorKind> {
        if !value.is_finite() {
            return Err(ConfigErrorKind::NotFinite { value });
        }
        match self {
            Rule::Positive if value <= 0.0 => Err(ConfigErrorKind::NotPositive { value }),
            Rule::NonNegative if value < 0.0 => Err(ConfigErrorKind::Negative { value }),
            _ => Ok(()),
        }
    }
}

/// The most current a drive of this project's robots may be configured for, in amperes (ODrive
/// Pro's peak is 120 A): a config asking for more is a typo (`u_max_a = 1e12`), not a robot.
pub const PHYSICAL_CURRENT_MAX_A: f64 = 120.0;

/// The control periods a config may give (10 kHz … 100 Hz, in seconds): hopperd's loop, the
/// in-process studies' sample period and the drives' encoder period. Slower than 10 ms, a
/// touchdown is seen too late to plan the stance.
pub const CONTROL_PERIOD_RANGE_S: (f64, f64) = (1e-4, 1e-2);

/// `(dotted key, what is wrong)`: a value check's verdict, before it is given a file and a line.
pub type Broken = (String, ConfigErrorKind);

/// `value` of `key` obeys `rule`.
pub fn number(key: &str, value: f64, rule: Rule) -> Result<(), Broken> {
    rule.check(value).map_err(|k| (key.to_string(), k))
}

/// `key` breaks the rule worded by `rule` (`must be 1 or -1, got 2`).
pub fn broken(key: &str, rule: String) -> Broken {
    (key.to_string(), ConfigErrorKind::Rule { rule })
}

/// `ok`, else `key` breaks the rule worded by `rule`.
pub fn require(key: &str, ok: bool, rule: impl FnOnce() -> String) -> Result<(), Broken> {
    if ok { Ok(()) } else { Err(broken(key, rule())) }
}

/// `value` of `key` lies in `[lo, hi]` (both ends included; `unit` for the message).
pub fn within(key: &str, value: f64, (lo, hi): (f64, f64), unit: &str) -> Result<(), Broken> {
    require(key, (lo..=hi).contains(&value), || {
        format!("must be in [{lo}, {hi}] {unit}, got {value}")
    })
}
