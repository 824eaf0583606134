//! A number that may also give the range it is drawn from: `k = 0.9`, or
//! `k = { nominal = 0.9, range = [0.85, 0.95] }`. Single runs use the nominal value; a Monte Carlo
//! study draws from the range. The schema knows it as [`crate::ValueKind::Ranged`], so the
//! structure check accepts either form and refuses any other at its line.

use crate::rules::{Broken, Rule, broken, number};
use serde::de::{self, Deserializer, MapAccess, Visitor};
use std::fmt;

/// The name the probe recognises a [`Ranged`] by.
pub const RANGED: &str = "config_check::Ranged";

/// What a ranged key's value looks like, for messages.
pub const RANGED_FORM: &str = "a number or { nominal = .., range = [lo, hi] }";

/// A nominal value and, optionally, the range `[lo, hi]` it may be drawn from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranged {
    pub nominal: f64,
    pub range: Option<[f64; 2]>,
}

impl Ranged {
    /// A value with no range.
    pub const fn fixed(nominal: f64) -> Ranged {
        Ranged {
            nominal,
            range: None,
        }
    }

    /// The nominal value, and both ends of the range, obey `rule`; the range holds the nominal
    /// value (lo <= nominal <= hi).
    pub fn check(&self, key: &str, rule: Rule) -> Result<(), Broken> {
        number(key, self.nominal, rule)?;
        let Some([lo, hi]) = self.range else {
            return Ok(());
        };
        number(key, lo, rule)?;
        number(key, hi, rule)?;
        if !(lo <= self.nominal && self.nominal <= hi) {
            return Err(broken(
                key,
                format!(
                    "range [{lo}, {hi}] must hold the nominal value {} (lo <= nominal <= hi)",
                    self.nominal
                ),
            ));
        }
        Ok(())
    }

    /// The lowest and the highest value it may take (the nominal one twice without a range).
    pub fn bounds(&self) -> (f64, f64) {
        self.range
            .map_or((self.nominal, self.nominal), |[lo, hi]| (lo, hi))
    }

    /// The value drawn by `uniform01` (a number in [0, 1)): lo + u·(hi − lo); the nominal value
    /// when there is no range.
    pub fn draw(&self, uniform01: f64) -> f64 {
        match self.range {
            Some([lo, hi]) => lo + uniform01 * (hi - lo),
            None => self.nominal,
        }
    }
}

impl<'de> serde::Deserialize<'de> for Ranged {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_newtype_struct(RANGED, RangedVisitor)
    }
}

struct RangedVisitor;

impl<'de> Visitor<'de> for RangedVisitor {
    type Value = Ranged;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(RANGED_FORM)
    }

    fn visit_newtype_struct<D: Deserializer<'de>>(self, d: D) -> Result<Ranged, D::Error> {
        d.deserialize_any(RangedVisitor)
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Ranged, E> {
        Ok(Ranged::fixed(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Ranged, E> {
        Ok(Ranged::fixed(v as f64))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Ranged, E> {
        Ok(Ranged::fixed(v as f64))
    }

    fn visit_map<M: MapAccess<'de>>(self, mut map: M) -> Result<Ranged, M::Error> {
        let (mut nominal, mut range) = (None, None);
        while let Some(key) = map.next_key::<String>()? {
            match key.as_str() {
                "nominal" => nominal = Some(map.next_value::<f64>()?),
                "range" => range = Some(map.next_value::<[f64; 2]>()?),
                other => return Err(de::Error::unknown_field(other, &["nominal", "range"])),
            }
        }
        let nominal = nominal.ok_or_else(|| de::Error::missing_field("nominal"))?;
        Ok(Ranged { nominal, range })
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn a_range_must_hold_its_nominal_value_and_obey_the_rule() {
        let r = |nominal, range| Ranged { nominal, range };
        assert!(
            r(0.9, Some([0.85, 0.95]))
                .check("k", Rule::Positive)
                .is_ok()
        );
        assert!(Ranged::fixed(0.9).check("k", Rule::Positive).is_ok());
        let (key, _) = r(0.9, Some([0.95, 0.85]))
            .check("d.k", Rule::Positive)
            .unwrap_err();
        assert_eq!(key, "d.k");
        assert!(
            r(0.9, Some([-0.1, 1.0]))
                .check("k", Rule::Positive)
                .is_err()
        );
        assert!(r(f64::NAN, None).check("k", Rule::Finite).is_err());
        assert_eq!(r(1.0, Some([0.0, 2.0])).draw(0.25), 0.5);
        assert_eq!(Ranged::fixed(3.0).draw(0.25), 3.0);
        assert_eq!(r(1.0, Some([0.5, 2.0])).bounds(), (0.5, 2.0));
        assert_eq!(Ranged::fixed(3.0).bounds(), (3.0, 3.0));
    }
}
