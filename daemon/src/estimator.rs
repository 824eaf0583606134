//! Encoder estimates → the model state in SI units, and how many cycles each node has been silent.
//!
//! The actuator reports the carriage (La, La'), the leg encoder the rod compression L0 − L, the
//! body encoder the hip height y; each converts through its `AxisUnits` from `config/can.toml`.
//! The planar robot ([`Estimator::new_planar`], `config/can-2d.toml`) adds the leg-angle axis
//! (θ, θ̇ through the gear) and the boom encoder (hip x, ẋ); the 1D estimator ignores them.

use can_driver::CanFrame;
use can_driver::cansimple::{DecodeError, DecodeStats, Decoded, Decoder, Message, NodeRole};
use can_driver::layout::{CanLayout, EncoderSection, RotaryAxisSection};
use can_driver::units::AxisUnits;
use ipc_types::NodeCode;

/// The three encoder nodes of the 1D hopper, in [`Estimator`]'s slot order.
pub const ENCODER_ROLES: [NodeRole; 3] = [
    NodeRole::Actuator,
    NodeRole::LegEncoder,
    NodeRole::BodyEncoder,
];

/// The planar hopper's encoder nodes: the 1D ones, then the leg-angle axis and the boom.
pub const PLANAR_ENCODER_ROLES: [NodeRole; 5] = [
    NodeRole::Actuator,
    NodeRole::LegEncoder,
    NodeRole::BodyEncoder,
    NodeRole::LegAngle,
    NodeRole::BoomEncoder,
];

/// The estimated state, SI.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Estimate {
    pub la_m: f64,
    pub l_m: f64,
    pub y_m: f64,
    pub dla_m_per_s: f64,
    pub dl_m_per_s: f64,
    pub dy_m_per_s: f64,
    /// Rod compression L0 − L (what touchdown and lift-off are detected on).
    pub compression_m: f64,
    pub dcompression_m_per_s: f64,
    /// Planar robot: leg angle (rad), its rate, forward hip position and speed; 0 in 1D.
    pub theta_rad: f64,
    pub dtheta_rad_per_s: f64,
    pub x_m: f64,
    pub dx_m_per_s: f64,
}

/// What the estimator knows of one node.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct NodeSlot {
    pos_m: f64,
    vel_m_per_s: f64,
    heard: bool,
    /// Cycles since the last estimate (or since start if never heard).
    age_cycles: u32,
    /// The last heartbeat's axis error (0 = none).
    axis_error: u32,
}

/// Why the estimator could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EstimatorError {
    #[error("CAN layout: {0}")]
    Units(#[from] can_driver::units::UnitsError),
    #[error("CAN layout: {0}")]
    NodeMap(#[from] can_driver::cansimple::NodeMapError),
    #[error(transparent)]
    MissingPlanarNode(#[from] MissingPlanarNode),
}

/// A CAN layout without a section the planar robot needs.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("CAN layout: the planar robot needs a [{0}] section (see config/can-2d.toml)")]
pub struct MissingPlanarNode(pub &'static str);

/// The planar robot's nodes beyond the 1D ones: the leg-angle axis and the boom encoder.
pub fn planar_nodes(
    layout: &CanLayout,
) -> Result<(RotaryAxisSection, EncoderSection), MissingPlanarNode> {
    let leg_angle = layout.leg_angle.ok_or(MissingPlanarNode("leg_angle"))?;
    let boom = layout
        .boom_encoder
        .ok_or(MissingPlanarNode("boom_encoder"))?;
    Ok((leg_angle, boom))
}

/// Decodes frames and keeps the latest estimate of every node. Allocation-free after `new`.
#[derive(Debug, Clone)]
pub struct Estimator {
    decoder: Decoder,
    units: [AxisUnits; 5],
    slots: [NodeSlot; 5],
    /// Slots in use: 3 (1D) or 5 (planar).
    n: usize,
    l0_m: f64,
}

pub fn node_code(role: NodeRole) -> NodeCode {
    match role {
        NodeRole::Actuator => NodeCode::Actuator,
        NodeRole::LegEncoder => NodeCode::LegEncoder,
        NodeRole::BodyEncoder => NodeCode::BodyEncoder,
        NodeRole::LegAngle => NodeCode::LegAngle,
        NodeRole::BoomEncoder => NodeCode::BoomEncoder,
    }
}

impl Estimator {
    /// The 1D robot: the layout's actuator, leg and body encoders, and the natural leg length
    /// L0 the compression is measured from. Other nodes (a leg-angle axis, a boom) are ignored.
    pub fn new(layout: &CanLayout, l0_m: f64) -> Result<Self, EstimatorError> {
        let a = layout.actuator.units()?;
        Ok(Self {
            decoder: Decoder::new(layout.node_map()?),
            units: [
                a,
                layout.leg_encoder.units()?,
                layout.body_encoder.units()?,
                a,
                a,
            ],
            slots: [NodeSlot::default(); 5],
            n: 3,
            l0_m,
        })
    }

    /// The planar robot: also the leg-angle axis and the boom encoder, which the layout must have.
    pub fn new_planar(layout: &CanLayout, l0_m: f64) -> Result<Self, EstimatorError> {
        let (leg_angle, boom) = planar_nodes(layout)?;
        let mut e = Self::new(layout, l0_m)?;
        e.units[3] = leg_angle.units()?;
        e.units[4] = boom.units()?;
        e.n = 5;
        Ok(e)
    }

    fn slot_of(&self, role: NodeRole) -> Option<usize> {
        PLANAR_ENCODER_ROLES[..self.n]
            .iter()
            .position(|r| *r == role)
    }

    fn roles_slots(&self) -> impl Iterator<Item = (&NodeRole, &NodeSlot)> {
        PLANAR_ENCODER_ROLES[..self.n]
            .iter()
            .zip(&self.slots[..self.n])
    }

    /// One received frame. Frames of no interest here (our own commands echoed, Get_Iq) are
    /// accepted and ignored; malformed ones are counted by the decoder and returned as errors.
    pub fn on_frame(&mut self, frame: &CanFrame) -> Result<(), DecodeError> {
        let d = self.decoder.decode(frame)?;
        self.on_decoded(&d);
        Ok(())
    }

    /// One decoded message.
    pub fn on_decoded(&mut self, d: &Decoded) {
        let Some(i) = self.slot_of(d.role) else {
            return;
        };
        match d.message {
            Message::EncoderEstimates { pos_rev, vel_rev_s } => {
                let u = &self.units[i];
                let slot = &mut self.slots[i];
                slot.pos_m = u.m_from_rev(f64::from(pos_rev));
                slot.vel_m_per_s = u.m_per_s_from_rev_per_s(f64::from(vel_rev_s));
                slot.heard = true;
                slot.age_cycles = 0;
            }
            Message::Heartbeat { axis_error, .. } => self.slots[i].axis_error = axis_error,
            _ => {}
        }
    }

    /// Call once at the end of every cycle: every node's silence grows by one cycle.
    pub fn end_cycle(&mut self) {
        for s in &mut self.slots[..self.n] {
            s.age_cycles = s.age_cycles.saturating_add(1);
        }
    }

    /// Every node has reported at least one estimate.
    pub fn all_heard(&self) -> bool {
        self.slots[..self.n].iter().all(|s| s.heard)
    }

    /// Every node has reported an estimate since the last [`Self::end_cycle`] (lock-step waits
    /// for this before the next cycle).
    pub fn all_fresh(&self) -> bool {
        self.slots[..self.n]
            .iter()
            .all(|s| s.heard && s.age_cycles == 0)
    }

    /// The first node silent for `stale_cycles` cycles or more, with its silence.
    pub fn stale(&self, stale_cycles: u32) -> Option<(NodeRole, u32)> {
        self.roles_slots()
            .find(|(_, s)| s.age_cycles >= stale_cycles)
            .map(|(r, s)| (*r, s.age_cycles))
    }

    /// The first node whose last heartbeat reported an axis error, with the error code.
    pub fn axis_error(&self) -> Option<(NodeRole, u32)> {
        self.roles_slots()
            .find(|(_, s)| s.axis_error != 0)
            .map(|(r, s)| (*r, s.axis_error))
    }

    /// Forget heartbeat errors (after the operator's reset, when Clear_Errors has been sent).
    pub fn clear_axis_errors(&mut self) {
        for s in &mut self.slots {
            s.axis_error = 0;
        }
    }

    pub fn decode_stats(&self) -> DecodeStats {
        self.decoder.stats()
    }

    /// The state from the latest estimates (zeros for nodes never heard; see [`Self::all_heard`]).
    pub fn estimate(&self) -> Estimate {
        let [act, leg, body, angle, boom] = self.slots;
        Estimate {
            theta_rad: angle.pos_m,
            dtheta_rad_per_s: angle.vel_m_per_s,
            x_m: boom.pos_m,
            dx_m_per_s: boom.vel_m_per_s,
            la_m: act.pos_m,
            dla_m_per_s: act.vel_m_per_s,
            l_m: self.l0_m - leg.pos_m,
            dl_m_per_s: -leg.vel_m_per_s,
            compression_m: leg.pos_m,
            dcompression_m_per_s: leg.vel_m_per_s,
            y_m: body.pos_m,
            dy_m_per_s: body.vel_m_per_s,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;

    fn layout() -> CanLayout {
        CanLayout::embedded().unwrap()
    }

    fn estimate_frame(node_id: u8, pos_rev: f32, vel_rev_s: f32) -> CanFrame {
        Message::EncoderEstimates { pos_rev, vel_rev_s }
            .encode(node_id)
            .unwrap()
    }

    #[test]
    fn estimates_convert_through_each_nodes_units() {
        let l = layout();
        let l0 = 0.534;
        let mut e = Estimator::new(&l, l0).unwrap();
        assert!(!e.all_heard());
        e.on_frame(&estimate_frame(l.actuator.node_id, 3.0, -2.0))
            .unwrap();
        e.on_frame(&estimate_frame(l.leg_encoder.node_id, 2.0, 4.0))
            .unwrap();
        e.on_frame(&estimate_frame(l.body_encoder.node_id, 1.0, 0.5))
            .unwrap();
        assert!(e.all_heard());
        let x = e.estimate();
        let (a, g, b) = (l.actuator, l.leg_encoder, l.body_encoder);
        let s = |v: i8| f64::from(v);
        assert!((x.la_m - (s(a.sign) * a.lead_m_per_rev * 3.0 + a.offset_m)).abs() < 1e-12);
        assert!((x.dla_m_per_s - s(a.sign) * a.lead_m_per_rev * -2.0).abs() < 1e-12);
        let comp = s(g.sign) * g.lead_m_per_rev * 2.0 + g.offset_m;
        assert!((x.compression_m - comp).abs() < 1e-12);
        assert!((x.l_m - (l0 - comp)).abs() < 1e-12);
        assert!((x.dl_m_per_s + s(g.sign) * g.lead_m_per_rev * 4.0).abs() < 1e-12);
        assert!((x.y_m - (s(b.sign) * b.lead_m_per_rev + b.offset_m)).abs() < 1e-12);
        assert!((x.dy_m_per_s - s(b.sign) * b.lead_m_per_rev * 0.5).abs() < 1e-12);
    }

    #[test]
    fn silence_is_counted_in_cycles_per_node() {
        let l = layout();
        let mut e = Estimator::new(&l, 0.534).unwrap();
        for _ in 0..3 {
            e.on_frame(&estimate_frame(l.actuator.node_id, 0.0, 0.0))
                .unwrap();
            e.on_frame(&estimate_frame(l.leg_encoder.node_id, 0.0, 0.0))
                .unwrap();
            e.on_frame(&estimate_frame(l.body_encoder.node_id, 0.0, 0.0))
                .unwrap();
            e.end_cycle();
        }
        assert_eq!(
            e.stale(2),
            None,
            "every node heard last cycle: silent for 1"
        );
        assert_eq!(e.stale(1), Some((NodeRole::Actuator, 1)));
        for _ in 0..4 {
            e.on_frame(&estimate_frame(l.actuator.node_id, 0.0, 0.0))
                .unwrap();
            e.on_frame(&estimate_frame(l.body_encoder.node_id, 0.0, 0.0))
                .unwrap();
            e.end_cycle();
        }
        assert_eq!(e.stale(5), Some((NodeRole::LegEncoder, 5)));
        assert_eq!(e.stale(6), None);
    }

    #[test]
    fn heartbeat_errors_are_kept_until_cleared_and_bad_frames_are_counted() {
        let l = layout();
        let mut e = Estimator::new(&l, 0.534).unwrap();
        let hb = |err| Message::Heartbeat {
            axis_error: err,
            axis_state: 8,
            procedure_result: 0,
            trajectory_done: 0,
        };
        e.on_frame(&hb(0x800).encode(l.actuator.node_id).unwrap())
            .unwrap();
        assert_eq!(e.axis_error(), Some((NodeRole::Actuator, 0x800)));
        e.clear_axis_errors();
        assert_eq!(e.axis_error(), None);
        let unknown_node = estimate_frame(20, 0.0, 0.0);
        // The 1D estimator ignores nodes it does not track (none in this layout).
        assert_eq!(e.on_frame(&unknown_node), Err(DecodeError::UnknownNode(20)));
        assert_eq!(e.decode_stats().unknown_nodes, 1);
    }

    fn planar_layout() -> CanLayout {
        let text = include_str!("../../config/can-2d.toml");
        CanLayout::from_toml_str(text, "can-2d.toml").unwrap()
    }

    #[test]
    fn the_planar_estimator_reads_the_leg_angle_through_the_gear_and_x_from_the_boom() {
        let l = planar_layout();
        let (angle, boom) = (l.leg_angle.unwrap(), l.boom_encoder.unwrap());
        let mut e = Estimator::new_planar(&l, 0.534).unwrap();
        for id in [1, 2, 3] {
            e.on_frame(&estimate_frame(id, 0.0, 0.0)).unwrap();
        }
        assert!(
            !e.all_heard(),
            "the leg angle and the boom are not heard yet"
        );
        // One leg revolution is gear_ratio motor revolutions.
        let rev = angle.gear_ratio as f32 / 8.0;
        e.on_frame(&estimate_frame(angle.node_id, rev, -2.0 * rev))
            .unwrap();
        e.on_frame(&estimate_frame(boom.node_id, 0.5, 0.25))
            .unwrap();
        assert!(e.all_fresh());
        let x = e.estimate();
        let eighth = std::f64::consts::TAU / 8.0;
        assert!((x.theta_rad - eighth).abs() < 1e-6, "{}", x.theta_rad);
        assert!((x.dtheta_rad_per_s + 2.0 * eighth).abs() < 1e-6);
        assert!((x.x_m - 0.5 * boom.lead_m_per_rev).abs() < 1e-9);
        assert!((x.dx_m_per_s - 0.25 * boom.lead_m_per_rev).abs() < 1e-9);
        e.end_cycle();
        for id in [1, 2, 3, angle.node_id] {
            e.on_frame(&estimate_frame(id, 0.0, 0.0)).unwrap();
        }
        assert_eq!(e.stale(1), Some((NodeRole::BoomEncoder, 1)));
        // The 1D estimator on the same layout ignores the two nodes.
        let mut one_d = Estimator::new(&l, 0.534).unwrap();
        for id in [1, 2, 3] {
            one_d.on_frame(&estimate_frame(id, 0.0, 0.0)).unwrap();
        }
        one_d
            .on_frame(&estimate_frame(angle.node_id, 1.0, 1.0))
            .unwrap();
        assert!(one_d.all_fresh());
        assert_eq!(one_d.estimate().theta_rad, 0.0);
        // Without the sections the planar estimator is refused, naming the missing one.
        let e = Estimator::new_planar(&layout(), 0.534).unwrap_err();
        assert!(e.to_string().contains("leg_angle"), "{e}");
    }
}
