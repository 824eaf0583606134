//! Reading a config file in three passes, so that every mistake gets ONE error that says what to
//! fix:
//! 1. TOML syntax (the toml crate's span becomes `file:line`);
//! 2. structure against the type's [`Schema`]: unknown sections and keys (with the closest known
//!    one), a key in the wrong section, a known quantity with a non-SI unit suffix, missing keys,
//!    wrong types;
//! 3. serde into the type (`deny_unknown_fields` behind the structure check).
//!
//! 4. the values, by the caller's rules ([`crate::rules`]); [`parse_valid`] runs all four, and
//!    [`Lines`] gives a rule's error its key's line.

use crate::error::{ConfigError, ConfigErrorKind as K};
use crate::names::{closest, stem, unit_of_same_quantity, unit_text};
use crate::rules::Broken;
use crate::schema::{Field, Schema, ValueKind};
use serde::de::DeserializeOwned;
use std::borrow::Cow;
use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Dotted key (or section) → the line it is on, for every one found in the file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Lines {
    source: String,
    lines: Vec<(String, usize)>,
}

impl Lines {
    /// The line of `dotted`, if the file has it.
    pub fn line(&self, dotted: &str) -> Option<usize> {
        self.lines
            .iter()
            .find(|(k, _)| k == dotted)
            .map(|(_, l)| *l)
    }

    /// Whether the file has `dotted`.
    pub fn has(&self, dotted: &str) -> bool {
        self.line(dotted).is_some()
    }

    /// `e` with the line of its key (a value error is found after parsing).
    pub fn locate(&self, e: ConfigError) -> ConfigError {
        let line = self.line(&e.key);
        e.or_at(line)
    }

    /// The error for a broken rule: at its key's line, with the key's unit and meaning.
    pub fn broken(&self, schema: &Schema, broken: Broken) -> ConfigError {
        self.locate(rule_error(schema, &self.source, broken))
    }

    /// The name of the file, for errors.
    pub fn source(&self) -> &str {
        &self.source
    }
}

/// Passes 1–4 for a type whose values `rules` checks: the first rule broken is named at its key's
/// line, with the key's unit and meaning from `schema`.
pub fn parse_valid<T: DeserializeOwned>(
    text: &str,
    source: &str,
    schema: &Schema,
    rules: impl FnOnce(&T) -> Result<(), Broken>,
) -> Result<T, ConfigError> {
    let (cfg, lines) = parse(text, source, schema)?;
    rules(&cfg).map_err(|b| lines.broken(schema, b))?;
    Ok(cfg)
}

/// [`parse_valid`] on the file at `path` (an unreadable file is an error naming it).
pub fn load_valid<T: DeserializeOwned>(
    path: &std::path::Path,
    schema: &Schema,
    rules: impl FnOnce(&T) -> Result<(), Broken>,
) -> Result<T, ConfigError> {
    let (text, name) = read(path)?;
    parse_valid(&text, &name, schema, rules)
}

/// Passes 1–3: `text` as a `T`, and where each key is. `source` names the text in errors.
pub fn parse<T: DeserializeOwned>(
    text: &str,
    source: &str,
    schema: &Schema,
) -> Result<(T, Lines), ConfigError> {
    let lines = structure(text, source, schema)?;
    Ok((deserialize(text, source)?, lines))
}

/// Pass 3: serde, behind [`structure`] (`deny_unknown_fields` and the types as a backstop).
pub fn deserialize<T: DeserializeOwned>(text: &str, source: &str) -> Result<T, ConfigError> {
    // After the structure check this cannot fail on any input we know of; if it does, say so plainly.
    toml::from_str(text).map_err(|e| toml_error(&e, text, source, false))
}

/// Passes 1 and 2: the syntax, and the keys against `schema`; where each key is.
pub fn structure(text: &str, source: &str, schema: &Schema) -> Result<Lines, ConfigError> {
    let doc = DeTable::parse(text).map_err(|e| toml_error(&e, text, source, true))?;
    let mut check = Check {
        text,
        source,
        schema,
        lines: Lines {
            source: source.to_string(),
            lines: Vec::new(),
        },
    };
    check.table(&[], doc.get_ref())?;
    check.missing()?;
    Ok(check.lines)
}

/// The text of the file at `path` and its name for errors; an error naming it if unreadable.
pub fn read(path: &std::path::Path) -> Result<(String, String), ConfigError> {
    let name = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(text) => Ok((text, name)),
        Err(e) => Err(ConfigError::new(
            &name,
            None,
            "",
            K::Io {
                detail: e.to_string(),
            },
        )),
    }
}

/// 1-based line of a byte offset.
pub fn line_of(text: &str, offset: usize) -> usize {
    let end = offset.min(text.len());
    text.as_bytes()[..end]
        .iter()
        .filter(|&&b| b == b'\n')
        .count()
        + 1
}

fn toml_error(e: &toml::de::Error, text: &str, source: &str, syntax: bool) -> ConfigError {
    let line = e.span().map(|s| line_of(text, s.start));
    let mut message = e.message().trim().to_string();
    // Quote the offending line: the toml crate's message alone ("invalid float") lacks context.
    let quoted = line.and_then(|l| text.lines().nth(l - 1)).map(str::trim);
    if let Some(q) = quoted.filter(|q| !q.is_empty()) {
        message = format!("{message} (in `{q}`)");
    }
    let kind = if syntax {
        K::Syntax { message }
    } else {
        K::Invalid { message }
    };
    ConfigError::new(source, line, "", kind)
}

type Entry<'a, 'i> = (&'a Spanned<Cow<'i, str>>, &'a Spanned<DeValue<'i>>);

/// Entries of a table in file order, so the first error reported is the first in the file.
fn in_file_order<'a, 'i>(table: &'a DeTable<'i>) -> Vec<Entry<'a, 'i>> {
    let mut entries: Vec<Entry> = table.iter().collect();
    entries.sort_by_key(|(k, _)| k.span().start);
    entries
}

struct Check<'a> {
    text: &'a str,
    source: &'a str,
    schema: &'a Schema,
    lines: Lines,
}

impl Check<'_> {
    fn error(&self, line: Option<usize>, key: impl Into<String>, kind: K) -> ConfigError {
        ConfigError::new(self.source, line, key, kind)
    }

    /// Every entry of the table at `prefix`: known, of the right type; sub-tables recursively.
    fn table(&mut self, prefix: &[&str], table: &DeTable) -> Result<(), ConfigError> {
        for (name, value) in in_file_order(table) {
            let line = line_of(self.text, name.span().start);
            let name = name.get_ref().as_ref();
            let mut path: Vec<&str> = prefix.to_vec();
            path.push(name);
            let dotted = path.join(".");
            let Some(field) = self.schema.field(&path) else {
                return Err(self.unknown(prefix, name, line));
            };
            self.value_type(field, value.get_ref())
                .map_err(|e| e.at(line))?;
            self.lines.lines.push((dotted, line));
            if let (DeValue::Table(t), ValueKind::Table) = (value.get_ref(), field.kind) {
                self.table(&path, t)?;
            }
        }
        Ok(())
    }

    /// An unknown name at `prefix`: a known quantity in another unit, a known key of another
    /// section, or a typo of a known name (or none near enough: then the names are listed).
    fn unknown(&self, prefix: &[&str], name: &str, line: usize) -> ConfigError {
        let dotted = if prefix.is_empty() {
            name.to_string()
        } else {
            format!("{}.{name}", prefix.join("."))
        };
        let siblings: Vec<&Field> = self.schema.children(prefix).collect();
        let same = siblings
            .iter()
            .filter(|f| !f.si_suffix.is_empty())
            .filter_map(|f| {
                let s = stem(f.name(), f.si_suffix);
                unit_of_same_quantity(name, s).map(|u| (f, s.len(), u))
            })
            .max_by_key(|(_, len, _)| *len);
        if let Some((f, _, found)) = same {
            let kind = K::WrongUnit {
                found_unit: (!found.is_empty()).then(|| found.to_string()),
                si_key: f.dotted(),
            };
            return self
                .error(Some(line), dotted, kind)
                .about(unit_text(f.si_suffix));
        }
        // A key of exactly one other section (a name several sections have says nothing).
        let elsewhere: Vec<&Field> = self
            .schema
            .fields
            .iter()
            .filter(|f| {
                f.path.len() >= 2 && f.name() == name && f.path[..f.path.len() - 1] != *prefix
            })
            .collect();
        if let [f] = elsewhere[..] {
            let kind = K::WrongSection {
                belongs_in: f.path[f.path.len() - 2],
            };
            return self.error(Some(line), dotted, kind);
        }
        let names = siblings.iter().map(|f| f.name());
        let near = closest(name, names.clone());
        let about = names.collect::<Vec<_>>().join(", ");
        let kind = if prefix.is_empty() {
            K::UnknownSection {
                suggestion: near.map(str::to_string),
            }
        } else {
            K::UnknownKey {
                suggestion: near.map(|n| format!("{}.{n}", prefix.join("."))),
            }
        };
        self.error(Some(line), dotted, kind).about(about)
    }

    fn value_type(&self, field: &Field, value: &DeValue) -> Result<(), ConfigError> {
        let wrong = |expected: &'static str| {
            Err(self.error(
                None,
                field.dotted(),
                K::WrongType {
                    expected,
                    found: type_name(value),
                },
            ))
        };
        match (field.kind, value) {
            (ValueKind::Float, DeValue::Float(_) | DeValue::Integer(_)) => Ok(()),
            (ValueKind::Float, _) if field.si_suffix.is_empty() => wrong("a number"),
            (ValueKind::Float, _) => wrong("a number (in the key's SI unit)"),
            (ValueKind::Integer { unsigned }, DeValue::Integer(i)) => {
                match i64::from_str_radix(i.as_str(), i.radix()) {
                    Ok(v) if unsigned && v < 0 => Err(self
                        .error(None, field.dotted(), K::Negative { value: v as f64 })
                        .about(describe(field))),
                    Ok(_) => Ok(()),
                    Err(_) => Err(self.error(
                        None,
                        field.dotted(),
                        K::WrongType {
                            expected: integer(unsigned),
                            found: "an integer out of range",
                        },
                    )),
                }
            }
            (ValueKind::Integer { unsigned }, _) => wrong(integer(unsigned)),
            (ValueKind::String, DeValue::String(_)) | (ValueKind::Bool, DeValue::Boolean(_)) => {
                Ok(())
            }
            (ValueKind::String, _) => wrong("a string"),
            (ValueKind::Bool, _) => wrong("a boolean"),
            (ValueKind::Choice(names), DeValue::String(s)) if names.contains(&s.as_ref()) => Ok(()),
            (ValueKind::Choice(names), DeValue::String(s)) => Err(self
                .error(
                    None,
                    field.dotted(),
                    K::UnknownChoice {
                        found: s.to_string(),
                        suggestion: closest(s, names.iter().copied()),
                    },
                )
                .about(names.join(", "))),
            (ValueKind::Choice(_), _) => wrong("a string"),
            (ValueKind::Table, DeValue::Table(_)) => Ok(()),
            (ValueKind::Table, _) => wrong("a table"),
            (ValueKind::Ranged, DeValue::Float(_) | DeValue::Integer(_)) => Ok(()),
            (ValueKind::Ranged, DeValue::Table(t)) if ranged_table(t) => Ok(()),
            (ValueKind::Ranged, _) => wrong(crate::ranged::RANGED_FORM),
        }
    }

    /// Every key the schema requires that the file lacks, in the schema's order: a missing
    /// section, or a missing key named at its section's line.
    fn missing(&self) -> Result<(), ConfigError> {
        for f in &self.schema.fields {
            let parent = f.path[..f.path.len() - 1].join(".");
            let parent_there = parent.is_empty() || self.lines.has(&parent);
            if f.optional || !parent_there || self.lines.has(&f.dotted()) {
                continue;
            }
            return Err(self.missing_error(f));
        }
        Ok(())
    }

    /// The error for `f` missing from the file.
    fn missing_error(&self, f: &Field) -> ConfigError {
        let parent = f.path[..f.path.len() - 1].join(".");
        if f.kind == ValueKind::Table {
            let keys: Vec<&str> = self.schema.children(&f.path).map(|c| c.name()).collect();
            return self
                .error(None, f.dotted(), K::MissingSection)
                .about(keys.join(", "));
        }
        self.error(self.lines.line(&parent), f.dotted(), K::MissingKey)
            .about(describe(f))
    }
}

/// The error for a broken rule, without a line (a value built in code, not read from a file):
/// with the key's unit and meaning from `schema`.
pub fn rule_error(schema: &Schema, source: &str, (key, kind): Broken) -> ConfigError {
    let about = schema
        .fields
        .iter()
        .find(|f| f.dotted() == key)
        .map(describe)
        .unwrap_or_default();
    ConfigError::new(source, None, key, kind).about(about)
}

/// A missing section's error, for a caller whose own rule requires it (`[flight]` with `[leg]`).
pub fn missing_section(schema: &Schema, source: &str, section: &str) -> ConfigError {
    let keys: Vec<&str> = schema.children(&[section]).map(|c| c.name()).collect();
    ConfigError::new(source, None, section, K::MissingSection).about(keys.join(", "))
}

/// `{ nominal = <number>, range = [<number>, <number>] }`, the range optional.
fn ranged_table(t: &DeTable) -> bool {
    let number = |v: &DeValue| matches!(v, DeValue::Float(_) | DeValue::Integer(_));
    t.iter()
        .all(|(k, v)| match (k.get_ref().as_ref(), v.get_ref()) {
            ("nominal", v) => number(v),
            ("range", DeValue::Array(a)) => a.len() == 2 && a.iter().all(|x| number(x.get_ref())),
            _ => false,
        })
        && t.iter().any(|(k, _)| k.get_ref().as_ref() == "nominal")
}

fn integer(unsigned: bool) -> &'static str {
    if unsigned {
        "a non-negative integer"
    } else {
        "an integer"
    }
}

/// What a key's errors add about it: `spring constant, N/m`; without a meaning its unit alone,
/// or nothing for a dimensionless one.
pub fn about(meaning: &str, si_suffix: &str) -> String {
    match (meaning.is_empty(), si_suffix.is_empty()) {
        (false, true) => format!("{meaning}, dimensionless"),
        (false, false) => format!("{meaning}, {}", unit_text(si_suffix)),
        (true, true) => String::new(),
        (true, false) => unit_text(si_suffix),
    }
}

fn describe(f: &Field) -> String {
    about(f.meaning, f.si_suffix)
}

fn type_name(value: &DeValue) -> &'static str {
    match value {
        DeValue::String(_) => "a string",
        DeValue::Integer(_) => "an integer",
        DeValue::Float(_) => "a float",
        DeValue::Boolean(_) => "a boolean",
        DeValue::Datetime(_) => "a date-time",
        DeValue::Array(_) => "an array",
        DeValue::Table(_) => "a table",
    }
}
