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
