//! The robot's calibration: the encoder offsets and signs `hopper calibrate` measured, in a small
//! TOML file that hopperd applies to its CAN layout (`files.calibration` in hopperd.toml).
//!
//! The CAN layout (`config/can.toml`) says what the nodes are (ids, leads, torque constant,
//! timing); the calibration says where this robot's encoders read zero and which way they count:
//! `model = sign · lead · rev + offset`, as in the layout, with `offset_m` and `sign` of the
//! actuator, the leg encoder and the body encoder replaced by the measured ones. The file records
//! when it was taken, on which bus and for which node ids; a calibration whose node ids differ
//! from the layout's is refused (it is another robot's, or the layout changed).
//!
//! Read like every config (`config_check`): unknown keys with a did-you-mean, units in the key
//! names, missing keys, one error naming file:line, the key and the rule.

use crate::layout::{CanLayout, node_id_rule, sign_rule};
use crate::spec::BusSpec;
use config_check::rules::{Broken, PHYSICAL_CURRENT_MAX_A, broken, number, require, within};
use config_check::{ConfigError, Rule, Schema, check};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Everything in a calibration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// When, where and how it was taken.
    pub taken: TakenSection,
    /// The carriage: La = 0 on its home stop, growing away from it.
    pub actuator: NodeCalibration,
    /// The leg: compression L0 − L = 0 at full extension (the rod on its stop).
    pub leg_encoder: NodeCalibration,
    /// The hip height, world frame: ground_m + L0 with the leg fully extended on the ground.
    pub body_encoder: NodeCalibration,
}

/// When, where and how the calibration was taken.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TakenSection {
    /// UTC, `YYYY-MM-DDTHH:MM:SSZ`.
    pub date_utc: String,
    /// The bus it was taken on (`can0`, `shm:NAME`).
    pub bus: String,
    /// The actuator current of the direction move.
    pub current_a: f64,
    /// The floor's height in the world frame (the body encoder's reference).
    pub ground_m: f64,
}

/// One node's measured zero and direction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NodeCalibration {
    /// The node id it was measured on; must be the layout's.
    pub node_id: u8,
    /// The model position at encoder zero.
    pub offset_m: f64,
    /// +1 when positive revolutions are positive model motion, −1 otherwise.
    pub sign: i8,
}

/// A calibration that does not fit the layout it is applied to.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "{origin}: `{section}.node_id` = {calibrated}, but the CAN layout's {section} is node \
     {layout}: this calibration was taken on other node ids (run `hopper calibrate` again)"
)]
pub struct NodeMismatch {
    pub origin: String,
    pub section: &'static str,
    pub calibrated: u8,
    pub layout: u8,
}

impl Calibration {
    /// Read, parse and validate a calibration file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        check::load_valid(path, &Schema::of::<Calibration>(), Self::rules)
    }

    /// Parse and validate TOML text; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        check::parse_valid(text, origin, &Schema::of::<Calibration>(), Self::rules)
    }

    /// The three nodes, with their section names, in file order.
    pub fn nodes(&self) -> [(&'static str, NodeCalibration); 3] {
        [
            ("actuator", self.actuator),
            ("leg_encoder", self.leg_encoder),
            ("body_encoder", self.body_encoder),
        ]
    }

    /// `layout` with this calibration's offsets and signs; refused when a node id differs.
    pub fn apply(&self, layout: &CanLayout, origin: &str) -> Result<CanLayout, NodeMismatch> {
        let mut out = layout.clone();
        let ids = [
            layout.actuator.node_id,
            layout.leg_encoder.node_id,
            layout.body_encoder.node_id,
        ];
        for ((section, node), id) in self.nodes().into_iter().zip(ids) {
            if node.node_id != id {
                return Err(NodeMismatch {
                    origin: origin.to_string(),
                    section,
                    calibrated: node.node_id,
                    layout: id,
                });
            }
        }
        (out.actuator.offset_m, out.actuator.sign) = (self.actuator.offset_m, self.actuator.sign);
        let (leg, body) = (self.leg_encoder, self.body_encoder);
        (out.leg_encoder.offset_m, out.leg_encoder.sign) = (leg.offset_m, leg.sign);
        (out.body_encoder.offset_m, out.body_encoder.sign) = (body.offset_m, body.sign);
        Ok(out)
    }

    /// The file `hopper calibrate` writes: this calibration with a comment on every key. It reads
    /// back to the same values (the offsets at full precision).
    pub fn to_toml(&self) -> String {
        let t = &self.taken;
        let node = |name: &str, what: &str, n: NodeCalibration| {
            format!(
                "[{name}]{pad}# {what}\nnode_id = {}\noffset_m = {:?}\nsign = {}\n",
                n.node_id,
                n.offset_m,
                n.sign,
                pad = " ".repeat(16usize.saturating_sub(name.len() + 2)),
            )
        };
        format!(
            "# The robot's calibration, written by `hopper calibrate` (docs/hardware.md §4).\n\
             # hopperd applies these offsets and signs to its CAN layout (files.calibration in\n\
             # hopperd.toml) and arms a real bus only with one. Units SI; unknown keys are refused.\n\
             # model = sign * lead * rev + offset (the lead is the CAN layout's).\n\n\
             [taken]\n\
             date_utc = {:?}    # when (UTC)\n\
             bus = {:?}    # the bus it was taken on\n\
             current_a = {:?}    # the actuator current of the direction move\n\
             ground_m = {:?}    # the floor's height, world frame (the body encoder's reference)\n\n\
             {}\n{}\n{}",
            t.date_utc,
            t.bus,
            t.current_a,
            t.ground_m,
            node(
                "actuator",
                "La = 0 on the carriage's home stop",
                self.actuator
            ),
            node(
                "leg_encoder",
                "compression L0 - L = 0 at full extension",
                self.leg_encoder
            ),
            node(
                "body_encoder",
                "hip height, world frame: ground_m + L0 at full extension",
                self.body_encoder
            ),
        )
    }

    /// Check every value of a calibration built in code; the first broken rule, naming `origin`.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        self.rules()
            .map_err(|b| check::rule_error(&Schema::of::<Calibration>(), origin, b))
    }

    /// Every value rule; the first broken one.
    fn rules(&self) -> Result<(), Broken> {
        let t = &self.taken;
        require("taken.date_utc", is_utc_date(&t.date_utc), || {
            format!(
                "must be a UTC time like 2026-12-20T18:40:53Z, got {:?}",
                t.date_utc
            )
        })?;
        if let Err(e) = t.bus.parse::<BusSpec>() {
            return Err(broken("taken.bus", e.to_string()));
        }
        number("taken.current_a", t.current_a, Rule::Positive)?;
        within(
            "taken.current_a",
            t.current_a,
            (0.0, PHYSICAL_CURRENT_MAX_A),
            "A",
        )?;
        number("taken.ground_m", t.ground_m, Rule::Finite)?;
        for (section, n) in self.nodes() {
            node_id_rule(section, n.node_id)?;
            number(&format!("{section}.offset_m"), n.offset_m, Rule::Finite)?;
            sign_rule(section, n.sign)?;
        }
        let nodes = self.nodes();
        for (i, (section, n)) in nodes.iter().enumerate() {
            if let Some((other, _)) = nodes[..i].iter().find(|(_, o)| o.node_id == n.node_id) {
                return Err(broken(
                    &format!("{section}.node_id"),
                    format!(
                        "node ids must be unique; {} is already {other}.node_id",
                        n.node_id
                    ),
                ));
            }
        }
        Ok(())
    }
}

/// `YYYY-MM-DDTHH:MM:SSZ` with plausible fields (month 1–12, day 1–31, hour < 24, …).
pub fn is_utc_date(s: &str) -> bool {
    let b = s.as_bytes();
    if b.len() != 20 || b[19] != b'Z' || b[10] != b'T' {
        return false;
    }
    let seps = [(4, b'-'), (7, b'-'), (13, b':'), (16, b':')];
    if seps.iter().any(|&(i, c)| b[i] != c) {
        return false;
    }
    let num = |from: usize, to: usize| -> Option<u32> { s.get(from..to)?.parse().ok() };
    let fields = (
        num(0, 4),
        num(5, 7),
        num(8, 10),
        num(11, 13),
        num(14, 16),
        num(17, 19),
    );
    let (Some(_), Some(mo), Some(d), Some(h), Some(mi), Some(se)) = fields else {
        return false;
    };
    (1..=12).contains(&mo) && (1..=31).contains(&d) && h < 24 && mi < 60 && se < 61
}

/// A Unix time in seconds as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian, UTC).
pub fn utc_date(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let rem = unix_s % 86_400;
    // Howard Hinnant's days-to-civil.
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!(
        "{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;
    use config_check::ConfigErrorKind as K;

    fn sample() -> Calibration {
        let node = |node_id, offset_m, sign| NodeCalibration {
            node_id,
            offset_m,
            sign,
        };
        Calibration {
            taken: TakenSection {
                date_utc: "2026-12-20T18:40:53Z".into(),
                bus: "can0".into(),
                current_a: 2.5,
                ground_m: 0.0,
            },
            actuator: node(1, -0.0312345678, -1),
            leg_encoder: node(2, 0.01, 1),
            body_encoder: node(3, 0.9, -1),
        }
    }

    #[test]
    fn the_written_file_reads_back_to_the_same_values() {
        let c = sample();
        let text = c.to_toml();
        assert_eq!(Calibration::from_toml_str(&text, "cal.toml").unwrap(), c);
    }

    #[test]
    fn it_replaces_the_layouts_offsets_and_signs_and_refuses_other_node_ids() {
        let layout = CanLayout::embedded().unwrap();
        let c = sample();
        let l = c.apply(&layout, "cal.toml").unwrap();
        assert_eq!((l.actuator.offset_m, l.actuator.sign), (-0.0312345678, -1));
        assert_eq!((l.body_encoder.offset_m, l.body_encoder.sign), (0.9, -1));
        assert_eq!(l.actuator.lead_m_per_rev, layout.actuator.lead_m_per_rev);
        let mut other = c.clone();
        other.leg_encoder.node_id = 7;
        let e = other.apply(&layout, "cal.toml").unwrap_err();
        assert_eq!(e.section, "leg_encoder");
        assert!(e.to_string().contains("node 2"), "{e}");
    }

    #[test]
    fn mistakes_name_the_file_line_and_key() {
        let text = sample().to_toml();
        let bad = |from: &str, to: &str| {
            assert!(text.contains(from), "{from}");
            Calibration::from_toml_str(&text.replacen(from, to, 1), "cal.toml").unwrap_err()
        };
        let e = bad("sign = -1", "sign = 2");
        assert!(e.to_string().starts_with("cal.toml:"), "{e}");
        assert_eq!(e.key, "actuator.sign");
        let e = bad("ground_m = 0.0", "ground_mm = 0.0");
        assert!(matches!(e.kind, K::WrongUnit { .. }), "{e:?}");
        assert_eq!(
            bad("2026-12-20T18:40:53Z", "yesterday").key,
            "taken.date_utc"
        );
        assert_eq!(bad("bus = \"can0\"", "bus = \"tcp:x\"").key, "taken.bus");
        assert_eq!(
            bad("node_id = 3", "node_id = 1").key,
            "body_encoder.node_id"
        );
        assert_eq!(
            bad("current_a = 2.5", "current_a = 1e9").key,
            "taken.current_a"
        );
        let e = bad("offset_m = 0.01", "offst_m = 0.01");
        assert!(e.to_string().contains("did you mean"), "{e}");
    }

    #[test]
    fn dates_are_written_and_checked_in_utc() {
        assert_eq!(utc_date(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_date(1_798_137_653), "2026-12-24T18:40:53Z");
        assert_eq!(utc_date(951_782_400), "2000-02-29T00:00:00Z");
        assert!(is_utc_date(&utc_date(1_798_137_653)));
        for bad in [
            "2026-13-01T00:00:00Z",
            "2026-12-20 18:40:53Z",
            "2026-12-20T18:40:53",
        ] {
            assert!(!is_utc_date(bad), "{bad}");
        }
    }
}
