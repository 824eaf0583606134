//! Encoder estimates → the model state in SI units, and how many cycles each node has been silent.
//!
//! The actuator reports the carriage (La, La'), the leg encoder the rod compression L0 − L, the
//! body encoder the hip height y; each converts through its `AxisUnits` from `config/can.toml`.
//! The planar robot ([`Estimator::new_planar`], `config/can-2d.toml`) adds the leg-angle axis
//! (θ, θ̇ through the gear) and the boom encoder (hip x, ẋ); the 1D estimator ignores them.
//!
//! **Plausibility.** An estimate that is not finite (the codec refuses the frame), outside its
//! axis's range or faster than its speed limit ([`Plausibility`], from the geometry) is
//! *rejected*: the node keeps its last value, the frame still counts as the node's answer for
//! the cycle (lock-step goes on), and the rejections in a row are counted per node; the safety
//! checks make K of them in a row a fault. (Distances between consecutive estimates are not
//! checked: the loop counts cycles, not time, and a stall of the machine would make a
//! plausible motion look like a jump.)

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

/// What one axis's estimates may be: a position range and a speed limit (SI: m and m/s, or
/// rad and rad/s for the leg angle).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisBounds {
    pub min: f64,
    pub max: f64,
    pub speed_max: f64,
}

impl AxisBounds {
    /// Anything finite.
    pub const ANY: AxisBounds = AxisBounds {
        min: f64::MIN,
        max: f64::MAX,
        speed_max: f64::MAX,
    };

    fn holds(&self, pos: f64, vel: f64) -> bool {
        (self.min..=self.max).contains(&pos) && vel.abs() <= self.speed_max
    }
}

/// The bounds of every slot: actuator La, leg compression, hip y, leg angle θ, boom x.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plausibility {
    pub axes: [AxisBounds; 5],
}

impl Plausibility {
    /// Anything finite is plausible (tests of other things).
    pub const ANY: Plausibility = Plausibility {
        axes: [AxisBounds::ANY; 5],
    };

    /// From the robot's geometry: the carriage between −la_max and 2·la_max (its stops are at
    /// 0 and la_max), the rod compression between −0.1·L0 and L0 (its stop is 0, and it cannot
    /// be shorter than nothing), the hip within `y_range_m` (its rail), the leg within ±90° of
    /// the vertical, the boom within ±1 km; every linear speed under twice the speed of a fall
    /// over the whole rail, 2·√(2 g Δy), the leg's angular speed under that over L0/4.
    pub fn from_geometry(
        l0_m: f64,
        la_max_m: f64,
        g_m_per_s2: f64,
        y_range_m: (f64, f64),
    ) -> Plausibility {
        let (y_min, y_max) = y_range_m;
        let v = 2.0 * (2.0 * g_m_per_s2 * (y_max - y_min)).sqrt();
        let linear = |min: f64, max: f64| AxisBounds {
            min,
            max,
            speed_max: v,
        };
        let half_pi = std::f64::consts::FRAC_PI_2;
        Plausibility {
            axes: [
                linear(-la_max_m, 2.0 * la_max_m),
                linear(-0.1 * l0_m, l0_m),
                linear(y_min, y_max),
                AxisBounds {
                    min: -half_pi,
                    max: half_pi,
                    speed_max: v / (0.25 * l0_m),
                },
                linear(-1e3, 1e3),
            ],
        }
    }
}

/// What the estimator knows of one node.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct NodeSlot {
    pos_m: f64,
    vel_m_per_s: f64,
    heard: bool,
    /// Cycles since the last accepted estimate (or since start if never heard).
    age_cycles: u32,
    /// An estimate frame came this cycle (accepted or rejected): the node answered.
    answered: bool,
    /// Estimates rejected in a row, and the last one's value (position, or 0 for a NaN).
    rejected_in_a_row: u32,
    rejected_value: f64,
    /// The last heartbeat's axis error (0 = none).
    axis_error: u32,
    /// Estimate frames received (accepted or rejected) since start.
    estimates: u64,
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
    plausibility: Plausibility,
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
            plausibility: Plausibility::ANY,
        })
    }

    /// Estimates outside `p` are rejected (see the module docs); the default takes any finite one.
    pub fn set_plausibility(&mut self, p: Plausibility) {
        self.plausibility = p;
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
        let d = self.decode(frame)?;
        self.on_decoded(&d);
        Ok(())
    }

    /// Decodes `frame` against the node map (counted); an estimate whose floats are not finite
    /// is a rejected estimate of its node besides the error.
    pub fn decode(&mut self, frame: &CanFrame) -> Result<Decoded, DecodeError> {
        let r = self.decoder.decode(frame);
        if let Err(DecodeError::NonFinite { node_id, cmd }) = r
            && cmd == can_driver::cansimple::cmd::GET_ENCODER_ESTIMATES
            && let Some(i) = self
                .decoder
                .node_map()
                .role_of(node_id)
                .and_then(|role| self.slot_of(role))
        {
            self.reject(i, 0.0);
        }
        r
    }

    fn reject(&mut self, i: usize, value: f64) {
        let slot = &mut self.slots[i];
        slot.answered = true;
        slot.rejected_in_a_row = slot.rejected_in_a_row.saturating_add(1);
        slot.rejected_value = value;
    }

    /// One decoded message.
    pub fn on_decoded(&mut self, d: &Decoded) {
        let Some(i) = self.slot_of(d.role) else {
            return;
        };
        match d.message {
            Message::EncoderEstimates { pos_rev, vel_rev_s } => {
                self.slots[i].estimates += 1;
                let u = &self.units[i];
                let pos = u.m_from_rev(f64::from(pos_rev));
                let vel = u.m_per_s_from_rev_per_s(f64::from(vel_rev_s));
                if !self.plausibility.axes[i].holds(pos, vel) {
                    self.reject(i, pos);
                    return;
                }
                let slot = &mut self.slots[i];
                slot.pos_m = pos;
                slot.vel_m_per_s = vel;
                slot.heard = true;
                slot.answered = true;
                slot.age_cycles = 0;
                slot.rejected_in_a_row = 0;
            }
            Message::Heartbeat { axis_error, .. } => self.slots[i].axis_error = axis_error,
            _ => {}
        }
    }

    /// Call once at the end of every cycle: every node's silence grows by one cycle.
    pub fn end_cycle(&mut self) {
        for s in &mut self.slots[..self.n] {
            s.age_cycles = s.age_cycles.saturating_add(1);
            s.answered = false;
        }
    }

    /// Every node has reported at least one estimate.
    pub fn all_heard(&self) -> bool {
        self.slots[..self.n].iter().all(|s| s.heard)
    }

    /// Every node has answered with an estimate since the last [`Self::end_cycle`], accepted or
    /// rejected (lock-step waits for this before the next cycle).
    pub fn all_fresh(&self) -> bool {
        self.slots[..self.n].iter().all(|s| s.heard && s.answered)
    }

    /// The drives' clock: the most estimate frames any node has sent since start. Each drive
    /// sends one a control period (`encoder_msg_rate_ms = 1`, docs/hardware.md), so its growth
    /// over a cycle is the robot's time that passed in the data read, whatever the wall clock
    /// did (a backlog after hopperd ran late; nothing while the robot's side was silent).
    pub fn estimate_ticks(&self) -> u64 {
        self.slots[..self.n]
            .iter()
            .map(|s| s.estimates)
            .max()
            .unwrap_or(0)
    }

    /// `role` gave an accepted estimate since the last [`Estimator::end_cycle`] (a missed,
    /// late or rejected one leaves the last value in the estimate).
    pub fn estimated_this_cycle(&self, role: NodeRole) -> bool {
        self.slot_of(role)
            .is_some_and(|i| self.slots[i].heard && self.slots[i].age_cycles == 0)
    }

    /// The first node whose last `k` estimates or more were all rejected: its role, and the
    /// last rejected value (0 for a NaN).
    pub fn implausible(&self, k: u32) -> Option<(NodeRole, f64)> {
        self.roles_slots()
            .find(|(_, s)| s.rejected_in_a_row >= k)
            .map(|(r, s)| (*r, s.rejected_value))
    }

    /// Estimates rejected in a row by node, the largest (for the state of the run).
    pub fn rejected_in_a_row(&self) -> u32 {
        self.slots[..self.n]
            .iter()
            .map(|s| s.rejected_in_a_row)
            .max()
            .unwrap_or(0)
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

    #[test]
    fn implausible_estimates_are_rejected_counted_in_a_row_and_keep_the_last_value() {
        let l = layout();
        let mut e = Estimator::new(&l, 0.534).unwrap();
        e.set_plausibility(Plausibility::from_geometry(0.534, 0.1, 9.81, (-0.5, 3.0)));
        let body = l.body_encoder.node_id;
        let all = |e: &mut Estimator, y: f64, dy: f64| {
            e.on_frame(&estimate_frame(1, 0.0, 0.0)).unwrap();
            e.on_frame(&estimate_frame(2, 0.0, 0.0)).unwrap();
            let u = l.body_encoder.units().unwrap();
            let f = estimate_frame(
                body,
                u.rev_from_m(y) as f32,
                u.rev_per_s_from_m_per_s(dy) as f32,
            );
            e.on_frame(&f).unwrap();
        };
        all(&mut e, 0.6, -1.0);
        assert!((e.estimate().y_m - 0.6).abs() < 1e-6);
        e.end_cycle();
        // The issue's −5e28 m, a hip above its rail, a speed no fall reaches: each rejected.
        for (k, (y, dy)) in [(-5e28, 0.0), (3.5, 0.0), (0.6, 40.0)]
            .into_iter()
            .enumerate()
        {
            all(&mut e, y, dy);
            assert!(
                e.all_fresh(),
                "a rejected estimate is still the node's answer"
            );
            assert!(
                (e.estimate().y_m - 0.6).abs() < 1e-6,
                "the last value is kept"
            );
            let got = e.implausible(k as u32 + 1).unwrap();
            assert_eq!(got.0, NodeRole::BodyEncoder);
            assert!(e.implausible(k as u32 + 2).is_none());
            e.end_cycle();
        }
        assert_eq!(e.rejected_in_a_row(), 3);
        all(&mut e, 0.59, -1.0);
        assert_eq!(e.implausible(1), None, "a good estimate ends the run");
        // A NaN: the codec refuses the frame, the estimator counts it against the node.
        let mut data = *estimate_frame(body, 0.0, 0.0).raw_data();
        data[..4].copy_from_slice(&f32::NAN.to_le_bytes());
        let nan = CanFrame::new(u32::from(body) << 5 | 0x09, &data).unwrap();
        assert!(e.on_frame(&nan).is_err());
        assert_eq!(e.implausible(1), Some((NodeRole::BodyEncoder, 0.0)));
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
