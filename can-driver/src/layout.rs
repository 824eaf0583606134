//! The CAN layout: what both ends of the bus must agree on (`config/can.toml`).
//!
//! hopper-sim (emulating the drives) and hopperd (commanding them) read the same file: which bus,
//! which node id plays which role, how each node's revolutions and newton-metres convert to the
//! model's metres and amperes, and the drives' timing (watchdog, cyclic message periods).
//!
//! Read by [`config_check`]: the structure from these types' serde impls (unknown keys with a
//! did-you-mean, a wrong unit suffix, missing keys), then every value's rule; each error is one
//! [`ConfigError`] naming file:line, the dotted key and the rule.

use crate::cansimple::{NodeMap, NodeMapError, NodeRole};
use crate::spec::BusSpec;
use crate::units::{AxisUnits, UnitsError};
use config_check::rules::{
    Broken, CONTROL_PERIOD_RANGE_S, PHYSICAL_CURRENT_MAX_A, broken, number, require, within,
};
use config_check::{ConfigError, Rule, Schema, check};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// ODrive CANSimple node ids are 6 bits (id = node_id << 5 | cmd_id).
pub const NODE_ID_LIMIT: u8 = 64;
/// ODrive reserves node id 0x3F as the broadcast address.
pub const BROADCAST_NODE_ID: u8 = 0x3F;

/// The embedded copy of `config/can.toml`, the default when no file is given.
pub const DEFAULT_CAN_TOML: &str = include_str!("../../config/can.toml");
/// How the embedded default names itself in errors.
pub const DEFAULT_ORIGIN: &str = "<embedded config/can.toml>";

/// Everything in `config/can.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CanLayout {
    pub bus: BusSection,
    pub timing: TimingSection,
    /// The series-elastic actuator's drive: carriage position L_a, current commands.
    pub actuator: AxisSection,
    /// The leg encoder: rod compression L0 − L.
    pub leg_encoder: EncoderSection,
    /// The body encoder: hip height above the world's zero (rail or boom).
    pub body_encoder: EncoderSection,
    /// The hip motor of the 2D robot; absent in 1D.
    #[serde(default)]
    pub leg_angle: Option<RotaryAxisSection>,
    /// The 2D robot's boom encoder: forward hip travel x (the boom's yaw times its radius);
    /// absent in 1D.
    #[serde(default)]
    pub boom_encoder: Option<EncoderSection>,
}

/// Which bus the nodes share.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BusSection {
    /// `shm:hopper`, `vcan0`, `can0`; a command-line `--bus` overrides it.
    pub spec: String,
}

/// The drives' timing.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingSection {
    /// A drive that hears no command for this long stops (zero torque, watchdog error, idle).
    pub watchdog_s: f64,
    /// Period of the cyclic Get_Encoder_Estimates message of every node (the emulator's tick).
    pub encoder_period_s: f64,
    /// Period of every node's Heartbeat.
    pub heartbeat_period_s: f64,
    /// Period of the actuator's cyclic Get_Iq message (current setpoint and measurement).
    pub iq_period_s: f64,
}

/// A linear axis driven through a screw: motor revolutions ↔ metres, newton-metres ↔ amperes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSection {
    pub node_id: u8,
    /// Screw lead: metres of travel per motor revolution.
    pub lead_m_per_rev: f64,
    /// Motor torque per ampere of (q-axis) current.
    pub torque_constant_nm_per_a: f64,
    /// The current the drive is configured to deliver at most (ODrive `motor.config.current_lim`):
    /// hopperd's and the model's current limits must lie within it.
    pub current_limit_a: f64,
    /// The model position at encoder zero.
    pub offset_m: f64,
    /// +1 when positive revolutions are positive model motion, −1 otherwise.
    pub sign: i8,
}

/// A position-only node (no torque): encoder revolutions ↔ metres.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderSection {
    pub node_id: u8,
    /// Metres of measured motion per encoder revolution.
    pub lead_m_per_rev: f64,
    /// The model position at encoder zero.
    pub offset_m: f64,
    /// +1 when positive revolutions are positive model motion, −1 otherwise.
    pub sign: i8,
}

/// A rotary axis through a gear (the 2D leg-angle motor): motor revolutions ↔ joint radians.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RotaryAxisSection {
    pub node_id: u8,
    /// Motor revolutions per joint revolution.
    pub gear_ratio: f64,
    pub torque_constant_nm_per_a: f64,
    /// The joint angle at encoder zero.
    pub offset_rad: f64,
    pub sign: i8,
}

/// Torque constant handed to [`AxisUnits`] for position-only nodes, which never convert torque.
const ENCODER_UNUSED_KT_NM_PER_A: f64 = 1.0;

impl AxisSection {
    /// The codec's conversion for this axis (validated: fails only on an unvalidated layout).
    pub fn units(&self) -> Result<AxisUnits, UnitsError> {
        AxisUnits::new(
            self.lead_m_per_rev,
            self.torque_constant_nm_per_a,
            self.offset_m,
            f64::from(self.sign),
        )
    }
}

impl RotaryAxisSection {
    /// The codec's conversion, in joint radians per motor revolution (2π / gear ratio) as the
    /// "lead": positions in rad, rates in rad/s, and a joint torque τ is the motor torque
    /// τ_m · 2π / lead = τ_m · gear ratio (an ideal gear), so
    /// [`Self::motor_torque_nm_from_joint_n_m`] is exact.
    pub fn units(&self) -> Result<AxisUnits, UnitsError> {
        AxisUnits::new(
            std::f64::consts::TAU / self.gear_ratio,
            self.torque_constant_nm_per_a,
            self.offset_rad,
            f64::from(self.sign),
        )
    }

    /// The motor torque that gives the joint torque `tau_n_m` (in the joint angle's sense).
    pub fn motor_torque_nm_from_joint_n_m(&self, tau_n_m: f64) -> f64 {
        f64::from(self.sign) * tau_n_m / self.gear_ratio
    }

    /// The joint torque of a motor torque (the emulator's side of the same gear).
    pub fn joint_torque_n_m_from_motor_nm(&self, torque_nm: f64) -> f64 {
        f64::from(self.sign) * torque_nm * self.gear_ratio
    }
}

impl EncoderSection {
    /// The codec's conversion for this encoder (its torque constant is a placeholder, unused).
    pub fn units(&self) -> Result<AxisUnits, UnitsError> {
        AxisUnits::new(
            self.lead_m_per_rev,
            ENCODER_UNUSED_KT_NM_PER_A,
            self.offset_m,
            f64::from(self.sign),
        )
    }
}

impl CanLayout {
    /// Read, parse and validate a layout file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        check::load_valid(path, &Schema::of::<CanLayout>(), Self::rules)
    }

    /// The embedded `config/can.toml`.
    pub fn embedded() -> Result<Self, ConfigError> {
        Self::from_toml_str(DEFAULT_CAN_TOML, DEFAULT_ORIGIN)
    }

    /// Parse and validate TOML text; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, ConfigError> {
        check::parse_valid(text, origin, &Schema::of::<CanLayout>(), Self::rules)
    }

    /// Every (key prefix, node id) pair, in file order.
    pub fn node_ids(&self) -> Vec<(&'static str, u8)> {
        let mut ids = vec![
            ("actuator", self.actuator.node_id),
            ("leg_encoder", self.leg_encoder.node_id),
            ("body_encoder", self.body_encoder.node_id),
        ];
        if let Some(axis) = &self.leg_angle {
            ids.push(("leg_angle", axis.node_id));
        }
        if let Some(boom) = &self.boom_encoder {
            ids.push(("boom_encoder", boom.node_id));
        }
        ids
    }

    /// The codec's node map for this layout.
    pub fn node_map(&self) -> Result<NodeMap, NodeMapError> {
        let mut entries = vec![
            (self.actuator.node_id, NodeRole::Actuator),
            (self.leg_encoder.node_id, NodeRole::LegEncoder),
            (self.body_encoder.node_id, NodeRole::BodyEncoder),
        ];
        if let Some(axis) = &self.leg_angle {
            entries.push((axis.node_id, NodeRole::LegAngle));
        }
        if let Some(boom) = &self.boom_encoder {
            entries.push((boom.node_id, NodeRole::BoomEncoder));
        }
        NodeMap::new(&entries)
    }

    /// Check every value of a layout built in code (a file's are checked as it is read); the
    /// first broken rule, naming `origin`.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        self.rules()
            .map_err(|b| check::rule_error(&Schema::of::<CanLayout>(), origin, b))
    }

    /// Every value rule; the first broken one.
    fn rules(&self) -> Result<(), Broken> {
        if let Err(e) = self.bus.spec.parse::<BusSpec>() {
            return Err(broken("bus.spec", e.to_string()));
        }
        self.timing.rules()?;
        self.actuator.rules("actuator")?;
        self.leg_encoder.rules("leg_encoder")?;
        self.body_encoder.rules("body_encoder")?;
        if let Some(axis) = &self.leg_angle {
            axis.rules("leg_angle")?;
        }
        if let Some(boom) = &self.boom_encoder {
            boom.rules("boom_encoder")?;
        }
        self.unique_ids()
    }

    fn unique_ids(&self) -> Result<(), Broken> {
        let ids = self.node_ids();
        for (i, (name, id)) in ids.iter().enumerate() {
            if let Some((other, _)) = ids[..i].iter().find(|(_, o)| o == id) {
                return Err(broken(
                    &format!("{name}.node_id"),
                    format!("node ids must be unique; {id} is already {other}.node_id"),
                ));
            }
        }
        Ok(())
    }
}

/// `section.node_id` fits the CAN id and is not the broadcast address.
pub(crate) fn node_id_rule(section: &str, id: u8) -> Result<(), Broken> {
    let key = format!("{section}.node_id");
    require(&key, id < NODE_ID_LIMIT, || {
        format!("must be < {NODE_ID_LIMIT} (6 bits of the CAN id), got {id}")
    })?;
    require(&key, id != BROADCAST_NODE_ID, || {
        format!("{id} (0x3F) is ODrive's broadcast address, choose 0..=62")
    })
}

/// `section.sign` is 1 or -1.
pub(crate) fn sign_rule(section: &str, sign: i8) -> Result<(), Broken> {
    require(&format!("{section}.sign"), sign == 1 || sign == -1, || {
        format!("must be 1 or -1, got {sign}")
    })
}

/// `section.name` obeys `rule`.
fn value(section: &str, name: &str, v: f64, rule: Rule) -> Result<(), Broken> {
    number(&format!("{section}.{name}"), v, rule)
}

/// Periods are whole numbers of encoder periods (the emulator's tick); this is how close is whole.
const TICK_RATIO_TOLERANCE: f64 = 1e-9;

impl TimingSection {
    /// How many encoder periods make `period_s` (validated to be a whole number ≥ 1).
    pub fn ticks(&self, period_s: f64) -> u64 {
        (period_s / self.encoder_period_s).round().max(1.0) as u64
    }

    fn rules(&self) -> Result<(), Broken> {
        let encoder_s = self.encoder_period_s;
        for (name, v) in [
            ("encoder_period_s", encoder_s),
            ("heartbeat_period_s", self.heartbeat_period_s),
            ("iq_period_s", self.iq_period_s),
            ("watchdog_s", self.watchdog_s),
        ] {
            value("timing", name, v, Rule::Positive)?;
        }
        within(
            "timing.encoder_period_s",
            encoder_s,
            CONTROL_PERIOD_RANGE_S,
            "s",
        )?;
        for (key, period) in [
            ("timing.heartbeat_period_s", self.heartbeat_period_s),
            ("timing.iq_period_s", self.iq_period_s),
        ] {
            let ratio = period / encoder_s;
            let whole = ratio >= 1.0 - TICK_RATIO_TOLERANCE
                && (ratio - ratio.round()).abs() <= TICK_RATIO_TOLERANCE * ratio;
            require(key, whole, || {
                format!(
                    "must be a whole multiple (>= 1) of timing.encoder_period_s = {encoder_s} s, got {period} s"
                )
            })?;
        }
        require(
            "timing.watchdog_s",
            self.watchdog_s >= 2.0 * encoder_s,
            || {
                format!(
                    "must be at least two encoder periods ({} s) or every jitter trips it, got {} s",
                    2.0 * encoder_s,
                    self.watchdog_s
                )
            },
        )
    }
}

impl AxisSection {
    fn rules(&self, section: &str) -> Result<(), Broken> {
        let (lead, offset) = (self.lead_m_per_rev, self.offset_m);
        linear_node_rules(section, self.node_id, lead, offset, self.sign)?;
        let kt = self.torque_constant_nm_per_a;
        value(section, "torque_constant_nm_per_a", kt, Rule::Positive)?;
        let key = format!("{section}.current_limit_a");
        number(&key, self.current_limit_a, Rule::Positive)?;
        within(
            &key,
            self.current_limit_a,
            (0.0, PHYSICAL_CURRENT_MAX_A),
            "A",
        )
    }
}

impl EncoderSection {
    fn rules(&self, section: &str) -> Result<(), Broken> {
        let (lead, offset) = (self.lead_m_per_rev, self.offset_m);
        linear_node_rules(section, self.node_id, lead, offset, self.sign)
    }
}

/// What every node on a linear axis (the actuator, the leg and body encoders) must hold: its
/// id, a positive lead, a finite zero offset and a unit sign.
fn linear_node_rules(
    section: &str,
    node_id: u8,
    lead_m_per_rev: f64,
    offset_m: f64,
    sign: i8,
) -> Result<(), Broken> {
    node_id_rule(section, node_id)?;
    value(section, "lead_m_per_rev", lead_m_per_rev, Rule::Positive)?;
    value(section, "offset_m", offset_m, Rule::Finite)?;
    sign_rule(section, sign)
}

impl RotaryAxisSection {
    fn rules(&self, section: &str) -> Result<(), Broken> {
        node_id_rule(section, self.node_id)?;
        value(section, "gear_ratio", self.gear_ratio, Rule::Positive)?;
        let kt = self.torque_constant_nm_per_a;
        value(section, "torque_constant_nm_per_a", kt, Rule::Positive)?;
        value(section, "offset_rad", self.offset_rad, Rule::Finite)?;
        sign_rule(section, self.sign)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;
    use config_check::ConfigErrorKind as K;

    fn with(edit: impl Fn(&mut String)) -> Result<CanLayout, ConfigError> {
        let mut text = DEFAULT_CAN_TOML.to_string();
        edit(&mut text);
        CanLayout::from_toml_str(&text, "test.toml")
    }

    fn replace(from: &'static str, to: &'static str) -> impl Fn(&mut String) {
        move |t: &mut String| {
            assert!(t.contains(from), "{from:?} not in the default layout");
            *t = t.replacen(from, to, 1);
        }
    }

    /// The key of a value rule's error, checking that the message names file:line and the key.
    fn invalid_key(r: Result<CanLayout, ConfigError>) -> String {
        let e = r.expect_err("a broken rule");
        let text = e.to_string();
        let line = e.line.expect("a line");
        assert!(
            text.starts_with(&format!("test.toml:{line}: `{}`", e.key)),
            "{text}"
        );
        let value_rule = matches!(
            e.kind,
            K::Rule { .. } | K::NotFinite { .. } | K::NotPositive { .. }
        );
        assert!(value_rule, "{e:?}");
        e.key.clone()
    }

    #[test]
    fn the_embedded_default_is_valid_and_its_ids_are_distinct() {
        let layout = CanLayout::embedded().unwrap();
        assert_eq!(layout.bus.spec, "shm:hopper");
        let mut ids: Vec<u8> = layout.node_ids().iter().map(|(_, id)| *id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), layout.node_ids().len());
        assert_eq!(layout.timing.ticks(layout.timing.heartbeat_period_s), 10);
    }

    #[test]
    fn the_actuator_units_reproduce_the_models_force_per_ampere() {
        // An ideal screw turns torque τ into force 2π·τ/lead; with τ = kt·u the model's
        // γ = 2π·kt/lead must be Table I's 51.1 N/A (to the 4 digits kt is written with).
        let a = CanLayout::embedded().unwrap().actuator;
        let gamma = 2.0 * std::f64::consts::PI * a.torque_constant_nm_per_a / a.lead_m_per_rev;
        assert!((gamma - 51.1).abs() / 51.1 < 1e-3, "γ = {gamma}");
    }

    #[test]
    fn the_layout_gives_the_codec_its_node_map_and_units() {
        let layout = CanLayout::embedded().unwrap();
        let map = layout.node_map().unwrap();
        assert_eq!(
            map.node_of(NodeRole::Actuator),
            Some(layout.actuator.node_id)
        );
        assert_eq!(
            map.node_of(NodeRole::BodyEncoder),
            Some(layout.body_encoder.node_id)
        );
        assert_eq!(map.node_of(NodeRole::LegAngle), None);
        // The body encoder counts up as the hip goes down from its 1 m zero.
        let body = layout.body_encoder.units().unwrap();
        let b = layout.body_encoder;
        assert_eq!(body.m_from_rev(0.0), b.offset_m);
        let one_rev_m = body.m_from_rev(1.0) - body.m_from_rev(0.0);
        assert!((one_rev_m - f64::from(b.sign) * b.lead_m_per_rev).abs() < 1e-15);
        let act = layout.actuator.units().unwrap();
        let kt = layout.actuator.torque_constant_nm_per_a;
        assert!((act.torque_nm_from_current_a(1.0) - kt).abs() < 1e-15);
    }

    #[test]
    #[rustfmt::skip] // one rule a line
    fn each_value_rule_names_its_key() {
        for (from, to, key) in [
            // Node ids fit six bits, avoid the broadcast id and are unique.
            ("node_id = 1", "node_id = 64", "actuator.node_id"),
            ("node_id = 1", "node_id = 63", "actuator.node_id"),
            ("node_id = 3", "node_id = 1", "body_encoder.node_id"),
            // Leads and torque constants are positive, signs ±1.
            ("lead_m_per_rev = 0.01 ", "lead_m_per_rev = 0.0 ", "actuator.lead_m_per_rev"),
            ("torque_constant_nm_per_a = 0.0813", "torque_constant_nm_per_a = -1.0", "actuator.torque_constant_nm_per_a"),
            ("sign = -1", "sign = 2", "body_encoder.sign"),
            // No NaN or infinity.
            ("offset_m = 0.0 ", "offset_m = nan ", "actuator.offset_m"),
            ("watchdog_s = 0.05", "watchdog_s = inf", "timing.watchdog_s"),
            // Periods are whole multiples of the encoder period.
            ("heartbeat_period_s = 0.01 ", "heartbeat_period_s = 0.0105 ", "timing.heartbeat_period_s"),
            ("iq_period_s = 0.01", "iq_period_s = 0.0005", "timing.iq_period_s"),
            ("watchdog_s = 0.05", "watchdog_s = 0.001", "timing.watchdog_s"),
            // Issue 15: physical bounds.
            ("current_limit_a = 20.0", "current_limit_a = 1e12", "actuator.current_limit_a"),
            ("current_limit_a = 20.0", "current_limit_a = 0.0", "actuator.current_limit_a"),
            ("encoder_period_s = 0.001", "encoder_period_s = 0.05", "timing.encoder_period_s"),
        ] {
            assert_eq!(invalid_key(with(replace(from, to))), key, "{to}");
        }
    }

    #[test]
    fn a_bad_bus_spec_names_the_key() {
        let key = invalid_key(with(replace("spec = \"shm:hopper\"", "spec = \"tcp:x\"")));
        assert_eq!(key, "bus.spec");
    }

    #[test]
    fn unknown_and_missing_keys_and_wrong_units_name_the_file_line_and_key() {
        let e = with(replace(
            "watchdog_s = 0.05",
            "watchdog_s = 0.05\nwatchdog_ms = 50",
        ))
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "test.toml:12: wrong unit in `timing.watchdog_ms` (`ms`): this project takes SI; use `timing.watchdog_s` (s)"
        );
        let e = with(replace("watchdog_s = 0.05", "")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "test.toml:10: missing key `timing.watchdog_s` (s)"
        );
        let e = with(replace("sign = -1", "sgin = -1")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "test.toml:35: unknown key `body_encoder.sgin`; did you mean `body_encoder.sign`?"
        );
        let e = with(replace("[leg_encoder]", "[leg_encoders]")).unwrap_err();
        assert!(
            matches!(&e.kind, K::UnknownSection { suggestion: Some(s) } if s == "leg_encoder"),
            "{e:?}"
        );
    }

    #[test]
    fn a_layout_built_in_code_is_checked_by_the_same_rules() {
        let mut l = CanLayout::embedded().unwrap();
        l.timing.watchdog_s = -1.0;
        let e = l.validate("CAN layout").unwrap_err();
        assert_eq!(
            e.to_string(),
            "CAN layout: `timing.watchdog_s` = -1: must be > 0 (s)"
        );
    }

    #[test]
    fn an_optional_leg_angle_axis_is_validated_too() {
        let extra = "\n[leg_angle]\nnode_id = 4\ngear_ratio = 0.0\ntorque_constant_nm_per_a = 0.08\noffset_rad = 0.0\nsign = 1\n";
        let mut text = DEFAULT_CAN_TOML.to_string();
        text.push_str(extra);
        let key = invalid_key(CanLayout::from_toml_str(&text, "test.toml"));
        assert_eq!(key, "leg_angle.gear_ratio");
        let ok = text.replace("gear_ratio = 0.0", "gear_ratio = 9.0");
        assert_eq!(
            CanLayout::from_toml_str(&ok, "x").unwrap().node_ids().len(),
            4
        );
    }

    #[test]
    fn a_missing_file_is_an_io_error_naming_it() {
        let e = CanLayout::load(Path::new("/nonexistent/can.toml")).unwrap_err();
        assert!(matches!(e.kind, K::Io { .. }), "{e:?}");
        assert!(e.to_string().starts_with("/nonexistent/can.toml: "));
    }

    #[test]
    fn the_planar_layout_adds_the_leg_angle_axis_and_the_boom_to_the_1d_one() {
        let text = include_str!("../../config/can-2d.toml");
        let l = CanLayout::from_toml_str(text, "can-2d.toml").unwrap();
        let one_d = CanLayout::embedded().unwrap();
        assert_eq!(
            (l.actuator, l.leg_encoder, l.body_encoder, l.timing),
            (
                one_d.actuator,
                one_d.leg_encoder,
                one_d.body_encoder,
                one_d.timing
            )
        );
        let map = l.node_map().unwrap();
        let axis = l.leg_angle.unwrap();
        assert_eq!(map.node_of(NodeRole::LegAngle), Some(axis.node_id));
        let boom = l.boom_encoder.unwrap();
        assert_eq!(map.node_of(NodeRole::BoomEncoder), Some(boom.node_id));
        // gear_ratio motor revolutions make one leg revolution; torque goes the other way.
        let u = axis.units().unwrap();
        let turn = u.m_from_rev(axis.gear_ratio) - u.m_from_rev(0.0);
        assert!((turn - std::f64::consts::TAU).abs() < 1e-12, "{turn}");
        let tau = 3.0;
        let motor = axis.motor_torque_nm_from_joint_n_m(tau);
        assert!((motor - tau / axis.gear_ratio).abs() < 1e-15);
        assert!((axis.joint_torque_n_m_from_motor_nm(motor) - tau).abs() < 1e-12);
        // A bad boom section names its key.
        let bad = text.replace(
            "lead_m_per_rev = 12.566370614359172",
            "lead_m_per_rev = -1.0",
        );
        let key = invalid_key(CanLayout::from_toml_str(&bad, "test.toml"));
        assert_eq!(key, "boom_encoder.lead_m_per_rev");
    }
}
