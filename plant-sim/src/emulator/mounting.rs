//! How the emulated robot's encoders are really mounted, when that is not what the CAN layout
//! says (`hopper-sim --offset-error-m ROLE=METRES`, `--flip-sign ROLE`): the robot a person
//! meets before calibrating it. hopperd and `hopper calibrate` read the layout as it is written;
//! the emulated nodes report through the mounted one, so a wrong offset or a flipped sign shows
//! on the bus as it would on the robot, and `hopper calibrate` must find it.
//!
//! A flipped actuator turns its motor the other way too (an ODrive's position and torque share
//! one sense): a positive torque then pushes the carriage into its home stop.

use can_driver::layout::CanLayout;
use std::fmt;
use std::str::FromStr;

/// The three linear nodes of the 1D robot that a calibration sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MountedNode {
    Actuator,
    LegEncoder,
    BodyEncoder,
}

impl MountedNode {
    pub const ALL: [MountedNode; 3] = [
        MountedNode::Actuator,
        MountedNode::LegEncoder,
        MountedNode::BodyEncoder,
    ];

    /// The CAN layout's section name.
    pub fn name(self) -> &'static str {
        match self {
            MountedNode::Actuator => "actuator",
            MountedNode::LegEncoder => "leg_encoder",
            MountedNode::BodyEncoder => "body_encoder",
        }
    }

    fn names() -> String {
        Self::ALL.map(Self::name).join(", ")
    }
}

impl fmt::Display for MountedNode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for MountedNode {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Self::ALL
            .into_iter()
            .find(|n| n.name() == s)
            .ok_or_else(|| format!("{s:?}: not a node; one of {}", Self::names()))
    }
}

/// `ROLE=METRES`: that node's encoder reads zero this far (model metres) from the layout's zero.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OffsetError {
    pub node: MountedNode,
    pub error_m: f64,
}

impl FromStr for OffsetError {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (node, m) = s.split_once('=').ok_or_else(|| {
            format!(
                "{s:?}: expected ROLE=METRES, ROLE one of {}",
                MountedNode::names()
            )
        })?;
        let node = node.parse()?;
        let error_m: f64 = m
            .parse()
            .map_err(|_| format!("{m:?}: the offset error must be a number of metres"))?;
        if !(error_m.is_finite() && error_m.abs() <= MAX_OFFSET_ERROR_M) {
            return Err(format!(
                "{error_m}: the offset error must be finite and within ±{MAX_OFFSET_ERROR_M} m"
            ));
        }
        Ok(OffsetError { node, error_m })
    }
}

/// Larger offset errors than this are a typo, not a mis-mounted encoder.
pub const MAX_OFFSET_ERROR_M: f64 = 10.0;

/// The layout the emulated nodes really report through: `layout` with each offset moved by its
/// error and each flipped node's sign reversed (a node named twice takes both errors' sum, and
/// a sign flipped twice is flipped back).
pub fn mounted(layout: &CanLayout, offsets: &[OffsetError], flips: &[MountedNode]) -> CanLayout {
    let mut out = layout.clone();
    for o in offsets {
        *offset_of(&mut out, o.node) += o.error_m;
    }
    for n in flips {
        let s = sign_of(&mut out, *n);
        *s = -*s;
    }
    out
}

fn offset_of(l: &mut CanLayout, n: MountedNode) -> &mut f64 {
    match n {
        MountedNode::Actuator => &mut l.actuator.offset_m,
        MountedNode::LegEncoder => &mut l.leg_encoder.offset_m,
        MountedNode::BodyEncoder => &mut l.body_encoder.offset_m,
    }
}

fn sign_of(l: &mut CanLayout, n: MountedNode) -> &mut i8 {
    match n {
        MountedNode::Actuator => &mut l.actuator.sign,
        MountedNode::LegEncoder => &mut l.leg_encoder.sign,
        MountedNode::BodyEncoder => &mut l.body_encoder.sign,
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    #[test]
    fn options_parse_and_bad_ones_name_what_is_wrong() {
        let o: OffsetError = "actuator=0.05".parse().unwrap();
        assert_eq!((o.node, o.error_m), (MountedNode::Actuator, 0.05));
        assert_eq!("leg_encoder".parse(), Ok(MountedNode::LegEncoder));
        let e = "leg=0.1".parse::<OffsetError>().unwrap_err();
        assert!(e.contains("body_encoder"), "{e}");
        assert!(
            "actuator"
                .parse::<OffsetError>()
                .unwrap_err()
                .contains("ROLE=METRES")
        );
        assert!("actuator=nan".parse::<OffsetError>().is_err());
        assert!("actuator=1e3".parse::<OffsetError>().is_err());
    }

    #[test]
    fn the_mounted_layout_moves_zeros_and_flips_signs() {
        let l = CanLayout::embedded().unwrap();
        let offsets =
            ["actuator=0.03", "body_encoder=-0.2", "actuator=0.01"].map(|s| s.parse().unwrap());
        let m = mounted(&l, &offsets, &[MountedNode::LegEncoder]);
        assert!((m.actuator.offset_m - (l.actuator.offset_m + 0.04)).abs() < 1e-12);
        assert!((m.body_encoder.offset_m - (l.body_encoder.offset_m - 0.2)).abs() < 1e-12);
        assert_eq!(m.leg_encoder.sign, -l.leg_encoder.sign);
        assert_eq!(m.actuator.sign, l.actuator.sign);
        let back = mounted(&l, &[], &[MountedNode::LegEncoder, MountedNode::LegEncoder]);
        assert_eq!(back, l);
    }
}
