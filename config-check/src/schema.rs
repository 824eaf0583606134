//! The keys a config type accepts, read from its own `serde::Deserialize`: a probe deserializer
//! walks the type once, recording every field's dotted path, value kind and whether it may be
//! absent (`Option`). So the structure check below needs no hand-written key table that could
//! drift from the structs.

use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, MapAccess, Visitor};
use std::cell::RefCell;
use std::fmt;

/// What a key's value must be.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueKind {
    /// A number; a TOML integer is accepted too (`k_n_per_m = 2389`).
    Float,
    /// An integer; `unsigned` refuses a negative one.
    Integer {
        unsigned: bool,
    },
    String,
    Bool,
    /// One of these names (a unit-variant enum).
    Choice(&'static [&'static str]),
    /// A section (or sub-table) of keys.
    Table,
    /// A number, or `{ nominal = .., range = [lo, hi] }` ([`crate::Ranged`]).
    Ranged,
}

/// One key of a config type.
#[derive(Debug, Clone, PartialEq)]
pub struct Field {
    /// The path from the top: `["model", "k_n_per_m"]`.
    pub path: Vec<&'static str>,
    pub kind: ValueKind,
    /// An `Option`: the key (or section) may be left out.
    pub optional: bool,
    /// The SI unit suffix the name ends with (`n_per_m`), empty for a dimensionless key: read
    /// from the name ([`crate::names::si_suffix`]) unless [`Schema::describe`] says otherwise.
    pub si_suffix: &'static str,
    /// What the key is, for messages; empty unless [`Schema::describe`] gives it.
    pub meaning: &'static str,
}

impl Field {
    /// `model.k_n_per_m`.
    pub fn dotted(&self) -> String {
        self.path.join(".")
    }

    /// The last part of the path: the key's own name.
    pub fn name(&self) -> &'static str {
        self.path.last().copied().unwrap_or("")
    }
}

/// Every key of a config type, in declaration order (a table before its keys).
#[derive(Debug, Clone, PartialEq)]
pub struct Schema {
    pub fields: Vec<Field>,
}

impl Schema {
    /// The schema of `T`, read from its `Deserialize` impl.
    pub fn of<T: DeserializeOwned>() -> Schema {
        let out = RefCell::new(Vec::new());
        // The probe's made-up values may be refused by a `try_from`: the fields are known by then.
        let _ = T::deserialize(Probe {
            path: Vec::new(),
            out: &out,
            optional: false,
        });
        Schema {
            fields: out.into_inner(),
        }
    }

    /// Gives the key `dotted` its unit suffix and meaning (for a name whose suffix reading is
    /// ambiguous, `omega_n_rad_per_s`, and for messages); false when there is no such key.
    pub fn describe(
        &mut self,
        dotted: &str,
        si_suffix: &'static str,
        meaning: &'static str,
    ) -> bool {
        let Some(f) = self.fields.iter_mut().find(|f| f.dotted() == dotted) else {
            return false;
        };
        f.si_suffix = si_suffix;
        f.meaning = meaning;
        true
    }

    /// The schema without the fields under the sections `names` (a narrower file type).
    pub fn without(&self, names: &[&str]) -> Schema {
        let fields = self
            .fields
            .iter()
            .filter(|f| !names.contains(&f.path[0]))
            .cloned()
            .collect();
        Schema { fields }
    }

    /// The field at `path`.
    pub fn field(&self, path: &[&str]) -> Option<&Field> {
        self.fields.iter().find(|f| f.path == path)
    }

    /// The fields directly under the table at `prefix` (`[]`: the sections).
    pub fn children<'a>(&'a self, prefix: &'a [&str]) -> impl Iterator<Item = &'a Field> + 'a {
        self.fields
            .iter()
            .filter(move |f| f.path.len() == prefix.len() + 1 && f.path.starts_with(prefix))
    }
}

/// The probe's own error (never shown to a user).
#[derive(Debug)]
pub struct ProbeError(String);

impl fmt::Display for ProbeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ProbeError {}

impl de::Error for ProbeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        ProbeError(msg.to_string())
    }
}

struct Probe<'a> {
    path: Vec<&'static str>,
    out: &'a RefCell<Vec<Field>>,
    optional: bool,
}

impl Probe<'_> {
    fn record(&self, kind: ValueKind) {
        let Some(name) = self.path.last() else {
            return;
        };
        self.out.borrow_mut().push(Field {
            path: self.path.clone(),
            kind,
            optional: self.optional,
            si_suffix: crate::names::si_suffix(name),
            meaning: "",
        });
    }

    fn unsupported<T>(&self, what: &str) -> Result<T, ProbeError> {
        Err(ProbeError(format!(
            "{}: {what} is not a config value",
            self.path.join(".")
        )))
    }
}

macro_rules! integer {
    ($($method:ident: $unsigned:expr),*) => {
        $(fn $method<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
            self.record(ValueKind::Integer { unsigned: $unsigned });
            v.visit_u64(1)
        })*
    };
}

impl<'de> de::Deserializer<'de> for Probe<'_> {
    type Error = ProbeError;

    fn deserialize_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, ProbeError> {
        self.unsupported("an untyped value")
    }

    integer!(deserialize_i8: false, deserialize_i16: false, deserialize_i32: false,
        deserialize_i64: false, deserialize_u8: true, deserialize_u16: true,
        deserialize_u32: true, deserialize_u64: true);

    fn deserialize_bool<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        self.record(ValueKind::Bool);
        v.visit_bool(false)
    }

    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        self.deserialize_f64(v)
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        self.record(ValueKind::Float);
        v.visit_f64(1.0)
    }

    fn deserialize_char<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        self.record(ValueKind::String);
        v.visit_char('x')
    }

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        self.record(ValueKind::String);
        v.visit_str("x")
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        self.deserialize_str(v)
    }

    fn deserialize_bytes<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, ProbeError> {
        self.unsupported("bytes")
    }

    fn deserialize_byte_buf<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, ProbeError> {
        self.unsupported("bytes")
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        v.visit_some(Probe {
            optional: true,
            ..self
        })
    }

    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        v.visit_unit()
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        v: V,
    ) -> Result<V::Value, ProbeError> {
        v.visit_unit()
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        v: V,
    ) -> Result<V::Value, ProbeError> {
        if name == crate::ranged::RANGED {
            self.record(ValueKind::Ranged);
            return v.visit_f64(1.0);
        }
        v.visit_newtype_struct(self)
    }

    fn deserialize_seq<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, ProbeError> {
        self.unsupported("an array")
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, _n: usize, _v: V) -> Result<V::Value, ProbeError> {
        self.unsupported("an array")
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _n: usize,
        _v: V,
    ) -> Result<V::Value, ProbeError> {
        self.unsupported("an array")
    }

    fn deserialize_map<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, ProbeError> {
        self.unsupported("a free-form table")
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, ProbeError> {
        self.record(ValueKind::Table);
        v.visit_map(Fields {
            fields,
            next: 0,
            path: self.path,
            out: self.out,
        })
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, ProbeError> {
        self.record(ValueKind::Choice(variants));
        let first = variants.first().copied().unwrap_or("");
        v.visit_enum(first.into_deserializer())
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        self.deserialize_str(v)
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, ProbeError> {
        v.visit_unit()
    }
}

/// The fields of one struct, each value probed one level down.
struct Fields<'a> {
    fields: &'static [&'static str],
    next: usize,
    path: Vec<&'static str>,
    out: &'a RefCell<Vec<Field>>,
}

impl<'de> MapAccess<'de> for Fields<'_> {
    type Error = ProbeError;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, ProbeError> {
        let Some(name) = self.fields.get(self.next) else {
            return Ok(None);
        };
        seed.deserialize(name.into_deserializer()).map(Some)
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, ProbeError> {
        let name = self.fields[self.next];
        self.next += 1;
        let mut path = self.path.clone();
        path.push(name);
        seed.deserialize(Probe {
            path,
            out: self.out,
            optional: false,
        })
    }
}
