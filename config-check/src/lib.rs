//! The config checking every config file of the project shares (`config/hopper-c.toml`,
//! `config/hopperd.toml`, `config/can.toml`): the key tables read from the types' own serde
//! impls, the structure check with "did you mean" (strsim) and the unit-suffix hint, the value
//! rules, and the one error type naming file:line, the dotted key and the rule. [`Ranged`] is a
//! number that may also give the range it is drawn from (the realism profiles).

pub mod check;
pub mod error;
pub mod names;
pub mod ranged;
pub mod rules;
pub mod schema;

pub use check::{Lines, parse};
pub use error::{ConfigError, ConfigErrorKind, Details};
pub use ranged::Ranged;
pub use rules::{Broken, Rule};
pub use schema::{Field, Schema, ValueKind};
