//! The one config error of the project: the file, the line where known, the dotted key, and
//! what is wrong, in one sentence that says what to fix.

use std::fmt;

/// What is wrong, for code that wants to match on it; [`ConfigError`]'s Display says it in words.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigErrorKind {
    /// The file could not be read.
    Io {
        detail: String,
    },
    Syntax {
        message: String,
    },
    UnknownSection {
        suggestion: Option<String>,
    },
    UnknownKey {
        suggestion: Option<String>,
    },
    /// A known key placed under another section.
    WrongSection {
        belongs_in: &'static str,
    },
    /// A known quantity written with a non-SI unit suffix (`l0_mm`) or none (`l0`);
    /// `si_key` is the dotted key to use.
    WrongUnit {
        found_unit: Option<String>,
        si_key: String,
    },
    MissingSection,
    MissingKey,
    WrongType {
        expected: &'static str,
        found: &'static str,
    },
    /// A name that is not one of the key's choices.
    UnknownChoice {
        found: String,
        suggestion: Option<&'static str>,
    },
    NotFinite {
        value: f64,
    },
    NotPositive {
        value: f64,
    },
    Negative {
        value: f64,
    },
    /// `key` > `other` where key <= other is required.
    OutOfOrder {
        value: f64,
        other: &'static str,
        other_value: f64,
    },
    /// Any other rule a value breaks, in words (`must be 1 or -1, got 2`).
    Rule {
        rule: String,
    },
    /// Any other refusal by the deserializer (should not occur after the structure check).
    Invalid {
        message: String,
    },
}

/// One config error: the file, the line where known, the dotted key, and what is wrong. Boxed
/// (one pointer in a `Result`); its fields are read through `Deref` ([`Details`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError(Box<Details>);

/// What a [`ConfigError`] says.
#[derive(Debug, Clone, PartialEq)]
pub struct Details {
    pub source: String,
    pub line: Option<usize>,
    /// The dotted key (`model.k_n_per_m`), a section name, or empty for a syntax error.
    pub key: String,
    pub kind: ConfigErrorKind,
    /// What the message adds about the key: its meaning and unit (`spring constant, N/m`), or the
    /// names it could have been (`model, limits, efl`), or the unit of `WrongUnit`'s key.
    pub about: String,
}

impl std::ops::Deref for ConfigError {
    type Target = Details;

    fn deref(&self) -> &Details {
        &self.0
    }
}

impl std::error::Error for ConfigError {}

impl ConfigError {
    pub fn new(
        source: &str,
        line: Option<usize>,
        key: impl Into<String>,
        kind: ConfigErrorKind,
    ) -> Self {
        ConfigError(Box::new(Details {
            source: source.to_string(),
            line,
            key: key.into(),
            kind,
            about: String::new(),
        }))
    }

    pub fn about(mut self, about: impl Into<String>) -> Self {
        self.0.about = about.into();
        self
    }

    /// The error at `line`.
    pub fn at(mut self, line: usize) -> Self {
        self.0.line = Some(line);
        self
    }

    /// The error at `line` unless it already has one.
    pub fn or_at(mut self, line: Option<usize>) -> Self {
        self.0.line = self.0.line.or(line);
        self
    }

    /// ` (about)`, or nothing.
    fn paren(&self) -> String {
        if self.about.is_empty() {
            String::new()
        } else {
            format!(" ({})", self.about)
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.line {
            Some(line) => write!(f, "{}:{}: ", self.source, line)?,
            None => write!(f, "{}: ", self.source)?,
        }
        self.describe(f)
    }
}

impl ConfigError {
    fn describe(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        use ConfigErrorKind as K;
        let key = &self.key;
        let about = &self.about;
        match &self.kind {
            K::Io { detail } => write!(f, "cannot read it: {detail}"),
            K::Syntax { message } => write!(f, "TOML syntax error: {message}"),
            K::UnknownSection { suggestion } => {
                write!(f, "unknown section `[{key}]`")?;
                match suggestion {
                    Some(s) => write!(f, "; did you mean `[{s}]`?"),
                    None => write!(f, "; the sections are {about}"),
                }
            }
            K::UnknownKey { suggestion } => {
                write!(f, "unknown key `{key}`")?;
                match suggestion {
                    Some(s) => write!(f, "; did you mean `{s}`?"),
                    None => write!(f, "; the keys of its section are {about}"),
                }
            }
            K::WrongSection { belongs_in } => write!(
                f,
                "key `{key}` is in the wrong section; it belongs in `[{belongs_in}]`"
            ),
            K::WrongUnit {
                found_unit: Some(u),
                si_key,
            } => write!(
                f,
                "wrong unit in `{key}` (`{u}`): this project takes SI; use `{si_key}` ({about})"
            ),
            K::WrongUnit {
                found_unit: None,
                si_key,
            } => write!(
                f,
                "no unit in `{key}`: this project takes SI with the unit in the key; use `{si_key}` ({about})"
            ),
            K::MissingSection => write!(f, "missing section `[{key}]` (keys: {about})"),
            K::MissingKey => write!(f, "missing key `{key}`{}", self.paren()),
            K::WrongType { expected, found } => {
                write!(f, "`{key}` must be {expected}, found {found}")
            }
            K::UnknownChoice { found, suggestion } => {
                write!(f, "`{key}` = {found:?}: must be one of {about}")?;
                match suggestion {
                    Some(s) => write!(f, "; did you mean {s:?}?"),
                    None => Ok(()),
                }
            }
            K::NotFinite { value } => write!(f, "`{key}` = {value}: must be a finite number"),
            K::NotPositive { value } => write!(f, "`{key}` = {value}: must be > 0{}", self.paren()),
            K::Negative { value } => write!(f, "`{key}` = {value}: must be >= 0{}", self.paren()),
            K::OutOfOrder {
                value,
                other,
                other_value,
            } => write!(
                f,
                "`{key}` = {value} is greater than `{other}` = {other_value}: must be `{key}` <= `{other}`"
            ),
            K::Rule { rule } => write!(f, "`{key}`: {rule}"),
            K::Invalid { message } => write!(f, "invalid config: {message}"),
        }
    }
}
