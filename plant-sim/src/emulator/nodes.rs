//! The robot's CAN nodes around the plant and what they receive: the actuator drive, the leg
//! encoder and the body encoder. Around the planar robot also the leg-angle drive (its torque
//! through the gear is the hip torque; its encoder the leg angle) and the boom encoder (forward
//! hip travel). What the nodes send is [`super::send`]'s.
//!
//! No I/O and no clock: [`Emulator::handle`] takes one received bus event at the current
//! simulated time, [`Emulator::step`] advances the plant one tick and writes the frames the nodes
//! send into an [`Outbox`]. The binary decides when to call them (real time or lock-step).

use can_driver::BusEvent;
use can_driver::cansimple::{Decoder, Message, NodeRole};
use can_driver::layout::{CanLayout, RotaryAxisSection};
use can_driver::units::AxisUnits;
use control::{CurrentLimits, ModelParams};

use crate::emulator::drive::{Drive, DriveRefusal, ERROR_DRV_FAULT};
use crate::emulator::inject::{InjectKind, Injected, Injection};
use crate::emulator::send::Outbox;
use crate::emulator::stats::EmulatorStats;
use crate::realism::{RealRobot, Realism};
use crate::{Plant, PlantState};

/// What became of one received event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Handled {
    /// A command the emulated drive acted on.
    Applied,
    /// Not acted on (counted by reason in the stats).
    Rejected,
}

/// What the emulator needs besides the plant.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    pub layout: CanLayout,
    /// The plant's true parameters (L0 for the leg encoder).
    pub params: ModelParams,
    /// The drive's current limits: a commanded current outside is clamped (the hardware cannot
    /// remove energy actively: u_min = 0 A for Hopper C).
    pub limits: CurrentLimits,
}

/// Why an emulator could not be built (the layout was not validated, or does not fit the codec).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EmulatorError {
    #[error("CAN layout: {0}")]
    Layout(String),
}

/// Node id and units of one emulated node.
#[derive(Debug, Clone, Copy)]
pub(super) struct Node {
    pub id: u8,
    pub units: AxisUnits,
}

/// The planar robot's extra nodes: the leg-angle drive and the boom encoder.
#[derive(Debug, Clone, Copy)]
pub(super) struct PlanarNodes {
    pub angle: Node,
    pub angle_axis: RotaryAxisSection,
    pub angle_drive: Drive,
    pub boom: Node,
}

/// What one tick of the plant did (the binary only counts it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Ticked {
    /// The plant refused the inputs (a non-finite current or torque).
    pub rejected: bool,
    /// The planar plant's stance leg fell over: it stopped.
    pub fallen: bool,
}

/// The emulated nodes and the plant they sit on.
#[derive(Debug, Clone)]
pub struct Emulator {
    /// The plant with a realism profile's effects around it (none: the plant itself): the nodes
    /// report its measured state and drive it through its current loop.
    robot: RealRobot,
    decoder: Decoder,
    pub(super) actuator: Node,
    pub(super) leg: Node,
    pub(super) body: Node,
    pub(super) drive: Drive,
    pub(super) planar: Option<PlanarNodes>,
    pub(super) kt_nm_per_a: f64,
    limits: CurrentLimits,
    pub(super) l0_m: f64,
    dt_s: f64,
    ticks_per_heartbeat: u64,
    ticks_per_iq: u64,
    pub(super) stats: EmulatorStats,
    /// Faults to inject, by time ([`Emulator::inject`]); `next_injection` is the first not yet
    /// in effect.
    injections: Vec<Injection>,
    next_injection: usize,
    pub(super) injected: Injected,
    /// Get_Error requests to answer in the next tick: the actuator's, the leg-angle drive's.
    pub(super) error_requests: [bool; 2],
}

impl Emulator {
    /// Around the plant. Around the 1D robot a leg-angle or boom node in the layout is not
    /// emulated; the planar robot needs both (`leg_angle` and `boom_encoder`).
    pub fn new(plant: Plant, cfg: &EmulatorConfig) -> Result<Emulator, EmulatorError> {
        let robot = RealRobot::around(plant, &Realism::IDEAL, cfg.params.l0_m);
        Emulator::with_robot(robot, cfg)
    }

    /// Around a plant with a realism profile's effects (`RealRobot::new` from the believed model,
    /// whose L0 `cfg.params` must hold): the estimates sent are the drives' PLL estimates of the
    /// counted positions, the torque goes through the current loop and the bus's latency.
    pub fn with_robot(robot: RealRobot, cfg: &EmulatorConfig) -> Result<Emulator, EmulatorError> {
        let planar = robot.plant().is_planar();
        let mut emu = Emulator::build(robot, cfg)?;
        if planar {
            emu.planar = Some(planar_nodes(&cfg.layout)?);
        }
        Ok(emu)
    }

    fn build(robot: RealRobot, cfg: &EmulatorConfig) -> Result<Emulator, EmulatorError> {
        let layout = &cfg.layout;
        layout
            .validate("CAN layout")
            .map_err(|e| EmulatorError::Layout(e.to_string()))?;
        let bad =
            |what: &str, e: &dyn std::fmt::Display| EmulatorError::Layout(format!("{what}: {e}"));
        let map = layout.node_map().map_err(|e| bad("node ids", &e))?;
        let node = |id, units: Result<AxisUnits, _>| -> Result<Node, EmulatorError> {
            let units = units.map_err(|e| bad("units", &e))?;
            Ok(Node { id, units })
        };
        let t = &layout.timing;
        Ok(Emulator {
            robot,
            decoder: Decoder::new(map),
            actuator: node(layout.actuator.node_id, layout.actuator.units())?,
            leg: node(layout.leg_encoder.node_id, layout.leg_encoder.units())?,
            body: node(layout.body_encoder.node_id, layout.body_encoder.units())?,
            drive: Drive::new(t.watchdog_s),
            planar: None,
            kt_nm_per_a: layout.actuator.torque_constant_nm_per_a,
            limits: cfg.limits,
            l0_m: cfg.params.l0_m,
            dt_s: t.encoder_period_s,
            ticks_per_heartbeat: t.ticks(t.heartbeat_period_s),
            ticks_per_iq: t.ticks(t.iq_period_s),
            stats: EmulatorStats::default(),
            injections: Vec::new(),
            next_injection: 0,
            injected: Injected::default(),
            error_requests: [false; 2],
        })
    }

    /// Faults to inject at their simulated times (see [`crate::emulator::inject`]); replaces
    /// any given before. Allocates: call before the loop.
    pub fn inject(&mut self, injections: &[Injection]) {
        self.injections = injections.to_vec();
        self.injections.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        self.next_injection = 0;
    }

    /// Puts every injection due at `t_s` into effect.
    fn apply_injections(&mut self, t_s: f64) {
        while let Some(i) = self.injections.get(self.next_injection).copied() {
            if i.at_s > t_s {
                return;
            }
            self.next_injection += 1;
            self.stats.injections += 1;
            let f = &mut self.injected;
            match i.kind {
                InjectKind::AxisError => self.drive.fail(ERROR_DRV_FAULT),
                InjectKind::AxisIdle => self.drive.go_idle(),
                InjectKind::ForeignIdle => {
                    f.foreign_idle_pending = true;
                    self.drive.go_idle();
                }
                InjectKind::MotorLost => self.drive.lose_motor(),
                InjectKind::HeartbeatStop => f.heartbeat_stopped = true,
                InjectKind::EstimatesStop => f.estimates_stopped = true,
                InjectKind::NanEstimate => f.nan_leg = true,
                InjectKind::AbsurdEstimate => f.absurd_body = true,
                InjectKind::BusOff => f.bus_off_pending = true,
                InjectKind::BusRestart => f.restart_pending = true,
                InjectKind::ErrorFrames => f.error_frames = true,
            }
        }
    }

    /// Whether the plant is the planar robot (with the leg-angle drive and the boom encoder).
    pub fn is_planar(&self) -> bool {
        self.planar.is_some()
    }

    /// The leg-angle drive of the planar robot.
    pub fn leg_angle_drive(&self) -> Option<&Drive> {
        self.planar.as_ref().map(|p| &p.angle_drive)
    }

    fn t_s(&self) -> f64 {
        self.robot.state().t_s
    }

    /// The tick: one encoder period.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The true state.
    pub fn plant_state(&self) -> PlantState {
        self.robot.state()
    }

    /// The state as the drives measure it (the true one without a realism profile).
    pub fn measured_state(&self) -> PlantState {
        self.robot.measured()
    }

    /// The actuator's actual current: the drive's current loop's (the clamped command in effect,
    /// without a realism profile's drive).
    pub fn actual_current_a(&self) -> f64 {
        self.robot.actual_current_a()
    }

    pub fn drive(&self) -> &Drive {
        &self.drive
    }

    pub fn stats(&self) -> EmulatorStats {
        let mut s = self.stats;
        s.rejected.codec = self.decoder.stats();
        s.watchdog_trips =
            self.drive.watchdog_trips() + self.planar.map_or(0, |p| p.angle_drive.watchdog_trips());
        s.sim_time_s = self.t_s();
        s
    }

    /// The binary adds what only it knows (sends, deadlines, bus losses).
    pub fn stats_mut(&mut self) -> &mut EmulatorStats {
        &mut self.stats
    }

    /// One received bus event at the current simulated time. Never fails: whatever is wrong
    /// with the frame is counted and the frame dropped.
    pub fn handle(&mut self, event: &BusEvent) -> Handled {
        self.stats.rx_frames += 1;
        if matches!(event, BusEvent::BusOff { .. }) {
            self.stats.bus_off_events += 1;
        }
        let handled = match self.decoder.decode(event.frame()) {
            Err(_) => Handled::Rejected, // counted by the decoder, by reason
            Ok(d) => self.apply(d.role, d.message),
        };
        if handled == Handled::Applied {
            self.stats.applied += 1;
        }
        handled
    }

    /// Whether `event` is a torque command to the actuator (lock-step advances on each one,
    /// acted on or not). Decodes without counting: `handle` counts.
    pub fn is_torque_command(&self, event: &BusEvent) -> bool {
        let BusEvent::Frame(f) = event else {
            return false;
        };
        matches!(
            can_driver::cansimple::decode(f),
            Ok((id, Message::SetInputTorque { .. })) if id == self.actuator.id
        )
    }

    fn apply(&mut self, role: NodeRole, message: Message) -> Handled {
        let t_s = self.t_s();
        let r = &mut self.stats.rejected;
        let outcome = match (role, message) {
            (
                _,
                Message::Heartbeat { .. }
                | Message::EncoderEstimates { .. }
                | Message::Iq { .. }
                | Message::Error { .. },
            ) => {
                r.node_to_host_messages += 1;
                return Handled::Rejected;
            }
            // A drive answers Get_Error in the next tick.
            (NodeRole::Actuator, Message::GetError) => {
                self.error_requests[0] = true;
                Ok(())
            }
            (NodeRole::LegAngle, Message::GetError) if self.planar.is_some() => {
                self.error_requests[1] = true;
                Ok(())
            }
            (NodeRole::LegAngle, m) => match self.planar.as_mut() {
                Some(p) => apply_to_drive(&mut p.angle_drive, m, t_s),
                None => {
                    r.not_emulated += 1;
                    return Handled::Rejected;
                }
            },
            (NodeRole::BoomEncoder, _) if self.planar.is_none() => {
                r.not_emulated += 1;
                return Handled::Rejected;
            }
            (
                NodeRole::LegEncoder | NodeRole::BodyEncoder | NodeRole::BoomEncoder,
                Message::ClearErrors { .. },
            ) => Ok(()),
            (NodeRole::LegEncoder | NodeRole::BodyEncoder | NodeRole::BoomEncoder, _) => {
                r.not_an_axis += 1;
                return Handled::Rejected;
            }
            (NodeRole::Actuator, m) => apply_to_drive(&mut self.drive, m, t_s),
        };
        match outcome {
            Ok(()) => Handled::Applied,
            Err(refusal) => {
                let r = &mut self.stats.rejected;
                match refusal {
                    DriveRefusal::UnsupportedState(_) => r.unsupported_state += 1,
                    DriveRefusal::ErrorLatched => r.error_latched += 1,
                    DriveRefusal::NotInClosedLoop => r.not_in_closed_loop += 1,
                }
                Handled::Rejected
            }
        }
    }

    /// The current the plant gets from the drive's torque, clamped to the current limits.
    fn plant_current_a(&mut self) -> f64 {
        let u_a = self
            .actuator
            .units
            .current_a_from_torque_nm(self.drive.torque_nm());
        let clamped = u_a.clamp(self.limits.u_min_a, self.limits.u_max_a);
        if clamped != u_a {
            self.stats.clamped_ticks += 1;
        }
        clamped
    }

    /// The hip torque the leg-angle drive gives the planar plant (0 around the 1D plant).
    fn hip_torque_n_m(&self) -> f64 {
        self.planar.map_or(0.0, |p| {
            p.angle_axis
                .joint_torque_n_m_from_motor_nm(p.angle_drive.torque_nm())
        })
    }

    /// One tick: watchdogs, the plant over one period, then the frames the nodes send.
    pub fn step(&mut self, out: &mut Outbox) -> Ticked {
        out.clear();
        let t_s = self.t_s();
        self.apply_injections(t_s);
        self.drive.check_watchdog(t_s);
        if let Some(p) = self.planar.as_mut() {
            p.angle_drive.check_watchdog(t_s);
        }
        let u_a = self.plant_current_a();
        let tau_n_m = self.hip_torque_n_m();
        let report = self.robot.advance(u_a, tau_n_m, self.dt_s);
        let ticked = Ticked {
            rejected: report.rejected.is_some(),
            fallen: report.fallen,
        };
        if ticked.rejected {
            self.stats.plant_rejections += 1;
        }
        self.stats.ticks += 1;
        // Get_Iq before the estimates: hopperd's cycle starts once the estimates are in, and
        // hopper-planner's estimator takes the Iq of a cycle as measured with them (it places
        // each command's arrival from it), so it must never slip into the next cycle.
        if self.stats.ticks.is_multiple_of(self.ticks_per_iq) {
            self.write_iq(out);
        }
        if !self.injected.estimates_stopped {
            self.write_estimates(out);
        }
        if self.stats.ticks.is_multiple_of(self.ticks_per_heartbeat) {
            self.write_heartbeats(out);
        }
        self.write_error_answers(out);
        self.write_error_frames(out);
        ticked
    }

    /// Lock-step only: the controller has been silent for the watchdog time of wall-clock time
    /// while simulated time stood still. The drive trips as a real one would.
    pub fn trip_watchdog_now(&mut self) -> bool {
        let angle = self
            .planar
            .as_mut()
            .is_some_and(|p| p.angle_drive.trip_watchdog());
        self.drive.trip_watchdog() | angle
    }
}

/// The planar robot's nodes of `layout`: it must have the `leg_angle` and `boom_encoder` nodes.
fn planar_nodes(layout: &CanLayout) -> Result<PlanarNodes, EmulatorError> {
    let missing = |s: &str| {
        EmulatorError::Layout(format!(
            "the planar plant needs a [{s}] section (see config/can-2d.toml)"
        ))
    };
    let angle_axis = layout.leg_angle.ok_or_else(|| missing("leg_angle"))?;
    let boom = layout.boom_encoder.ok_or_else(|| missing("boom_encoder"))?;
    let node = |id, u: Result<AxisUnits, can_driver::units::UnitsError>| {
        let units = u.map_err(|e| EmulatorError::Layout(format!("units: {e}")))?;
        Ok(Node { id, units })
    };
    Ok(PlanarNodes {
        angle: node(angle_axis.node_id, angle_axis.units())?,
        angle_axis,
        angle_drive: Drive::new(layout.timing.watchdog_s),
        boom: node(boom.node_id, boom.units())?,
    })
}

/// An axis command for a drive (the actuator, or the planar robot's leg-angle axis).
fn apply_to_drive(drive: &mut Drive, message: Message, t_s: f64) -> Result<(), DriveRefusal> {
    match message {
        Message::SetAxisState { state } => drive.set_axis_state(state, t_s),
        Message::SetInputTorque { torque_nm } => drive.set_input_torque(f64::from(torque_nm), t_s),
        Message::ClearErrors { .. } => {
            drive.clear_errors(t_s);
            Ok(())
        }
        // Node-to-host messages were refused before.
        _ => Ok(()),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;
    use crate::emulator::drive::AxisState;
    use crate::emulator::test_rig::{
        arm, config, decoded, emulator, frame, planar_layout, planar_plant, plant,
    };
    use can_driver::CanFrame;
    use can_driver::cansimple::axis_state;
    use control::HopperConfig;

    #[test]
    fn with_a_realism_profile_the_nodes_send_the_drives_estimates_and_currents() {
        use crate::realism::{Profile, RealRobot};
        let mut r = Profile::robot().nominal();
        r.timing.enabled = false; // every command acts from the tick it arrives in
        r.sensing.estimate_age_s = 0.0;
        let cfg = HopperConfig::HOPPER_C;
        let terrain = crate::Terrain::new(7, 0.01).unwrap();
        let robot = RealRobot::new(&cfg, &r, terrain, 0.62).unwrap();
        let mut emu = Emulator::with_robot(robot, &config()).unwrap();
        let layout = CanLayout::embedded().unwrap();
        let kt = layout.actuator.torque_constant_nm_per_a;
        let setpoint_a = layout
            .actuator
            .units()
            .unwrap()
            .current_a_from_torque_nm(0.45);
        arm(&mut emu);
        let mut out = Outbox::default();
        let torque = Message::SetInputTorque { torque_nm: 0.45 };
        emu.handle(&frame(1, torque));
        emu.step(&mut out);
        // One 1 ms tick at 1000 rad/s: 1 − 1/e of the step.
        let after_one = emu.actual_current_a() / setpoint_a;
        assert!(
            (after_one - (1.0 - (-1.0f64).exp())).abs() < 1e-6,
            "{after_one}"
        );
        let mut iq = None;
        for _ in 1..60 {
            emu.handle(&frame(1, torque));
            emu.step(&mut out);
            iq = decoded(&out).into_iter().find_map(|(_, m)| match m {
                Message::Iq {
                    setpoint_a,
                    measured_a,
                } => Some((setpoint_a, measured_a)),
                _ => iq,
            });
        }
        let (set, measured) = iq.expect("a Get_Iq frame");
        assert!((f64::from(set) * kt - 0.45).abs() < 1e-6);
        assert!(
            measured <= set && measured > 0.999 * set,
            "{measured} of {set}"
        );
        // The body encoder's frame carries the PLL's estimate, not the true velocity.
        let body = layout.body_encoder;
        let sent = decoded(&out).into_iter().find_map(|(node, m)| match m {
            Message::EncoderEstimates { vel_rev_s, .. } if node == body.node_id => Some(vel_rev_s),
            _ => None,
        });
        let units = body.units().unwrap();
        let sent = units.m_per_s_from_rev_per_s(f64::from(sent.expect("a body estimate")));
        let (measured, truth) = (emu.measured_state(), emu.plant_state());
        assert!((sent - measured.hip_dy_m_per_s).abs() < 1e-5);
        assert!((measured.hip_dy_m_per_s - truth.hip_dy_m_per_s).abs() > 1e-3);
    }

    #[test]
    fn the_plant_gets_torque_over_kt_in_closed_loop_only() {
        let layout = CanLayout::embedded().unwrap();
        let kt = layout.actuator.torque_constant_nm_per_a;
        let torque_nm = 0.45f32;
        let mut emu = emulator();
        let mut reference = plant();
        let mut out = Outbox::default();
        // Idle: the torque is refused and the plant runs with zero current.
        assert_eq!(
            emu.handle(&frame(1, Message::SetInputTorque { torque_nm })),
            Handled::Rejected
        );
        emu.step(&mut out);
        reference.advance(0.0, 0.001);
        arm(&mut emu);
        for _ in 0..300 {
            assert_eq!(
                emu.handle(&frame(1, Message::SetInputTorque { torque_nm })),
                Handled::Applied
            );
            emu.step(&mut out);
            reference.advance(f64::from(torque_nm) / kt, 0.001);
        }
        assert_eq!(emu.plant_state(), reference.state());
        assert!(
            emu.plant_state().la_m > 0.0,
            "the current moved the carriage"
        );
        assert_eq!(emu.stats().rejected.not_in_closed_loop, 1);
    }

    #[test]
    fn every_received_frame_is_applied_or_rejected_for_one_reason() {
        let mut emu = emulator();
        let raw = |id, d: &[u8]| BusEvent::Frame(CanFrame::new(id, d).unwrap());
        let events = [
            frame(1, Message::SetAxisState { state: 8 }), // applied
            frame(1, Message::SetAxisState { state: 3 }), // unsupported state
            frame(2, Message::SetInputTorque { torque_nm: 1.0 }), // not an axis
            frame(3, Message::ClearErrors { identify: 0 }), // applied
            frame(
                1,
                Message::EncoderEstimates {
                    pos_rev: 0.0,
                    vel_rev_s: 0.0,
                },
            ), // node to host
            frame(9, Message::SetInputTorque { torque_nm: 1.0 }), // unknown node
            raw(1 << 5 | 0x0E, &f32::NAN.to_le_bytes()),  // non-finite
            raw(1 << 5 | 0x0E, &[0; 3]),                  // wrong DLC
            raw(1 << 5 | 0x1F, &[]),                      // unknown command
            BusEvent::Frame(CanFrame::new_extended(0x2E, &[0; 4]).unwrap()), // extended id
            BusEvent::Frame(CanFrame::new_remote(0x29, false, 8).unwrap()), // remote request
            BusEvent::BusOff {
                frame: CanFrame::new_error(0x40, &[0; 8]).unwrap(),
            }, // error frame
        ];
        for e in &events {
            emu.handle(e);
        }
        let s = emu.stats();
        let r = s.rejected;
        assert_eq!(s.rx_frames, events.len() as u64);
        assert_eq!(s.applied, 2);
        assert_eq!(s.applied + r.total(), s.rx_frames);
        let each = [
            r.unsupported_state,
            r.not_an_axis,
            r.node_to_host_messages,
            r.codec.unknown_nodes,
            r.codec.non_finite,
            r.codec.wrong_lengths,
            r.codec.unknown_commands,
            r.codec.extended_ids,
            r.codec.remote_requests,
            r.codec.error_frames,
        ];
        assert_eq!(each, [1; 10]);
        assert_eq!(s.bus_off_events, 1);
    }

    #[test]
    fn get_error_is_answered_in_the_next_tick_and_injected_faults_come_at_their_time() {
        use crate::emulator::inject::{ABSURD_HEIGHT_M, InjectKind, Injection};
        let mut emu = emulator();
        let mut out = Outbox::default();
        arm(&mut emu);
        let at = |kind, at_s| Injection { kind, at_s };
        emu.inject(&[
            at(InjectKind::MotorLost, 0.0105),
            at(InjectKind::BusOff, 0.0205),
            at(InjectKind::AbsurdEstimate, 0.0205),
        ]);
        let torque = Message::SetInputTorque { torque_nm: 0.4 };
        let mut sent = Vec::new();
        for tick in 0..30 {
            emu.handle(&frame(1, torque));
            if tick % 10 == 5 {
                assert_eq!(emu.handle(&frame(1, Message::GetError)), Handled::Applied);
            }
            emu.step(&mut out);
            sent.push((tick, decoded_or_error(&out)));
        }
        let errors: Vec<(u32, Message)> = sent
            .iter()
            .flat_map(|(t, m)| {
                m.iter().filter_map(move |x| match x {
                    Ok((1, e @ Message::Error { .. })) => Some((*t, *e)),
                    _ => None,
                })
            })
            .collect();
        let e = |active_errors| Message::Error {
            active_errors,
            disarm_reason: 0,
        };
        // Ticks 5, 15, 25 asked; from 10.5 ms on the motor is lost (the heartbeat hides it).
        assert_eq!(errors, vec![(5, e(0)), (15, e(0x20)), (25, e(0x20))]);
        assert_eq!(
            emu.drive().state(),
            crate::emulator::AxisState::ClosedLoopControl
        );
        assert_eq!(emu.actual_current_a(), 0.0, "no torque without the motor");
        let bus_off = sent
            .iter()
            .filter(|(_, m)| m.iter().any(|x| x.is_err()))
            .map(|(t, _)| *t)
            .collect::<Vec<_>>();
        assert_eq!(bus_off, vec![21], "one bus-off error frame");
        let body = emu.body;
        let last_body = sent.last().unwrap().1.iter().find_map(|x| match x {
            Ok((id, Message::EncoderEstimates { pos_rev, .. })) if *id == body.id => {
                Some(body.units.m_from_rev(f64::from(*pos_rev)))
            }
            _ => None,
        });
        let y = last_body.unwrap();
        assert!((y / ABSURD_HEIGHT_M - 1.0).abs() < 1e-6, "{y}");
        assert_eq!(emu.stats().injections, 3);
    }

    /// (node, message) of each frame, or the error of one that is not a CANSimple message.
    fn decoded_or_error(
        out: &Outbox,
    ) -> Vec<Result<(u8, Message), can_driver::cansimple::DecodeError>> {
        out.frames().map(can_driver::cansimple::decode).collect()
    }

    #[test]
    fn currents_outside_the_limits_are_clamped() {
        let mut emu = emulator();
        let mut reference = plant();
        let mut out = Outbox::default();
        arm(&mut emu);
        for _ in 0..50 {
            // Negative torque asks for a negative current, which the hardware cannot give.
            emu.handle(&frame(1, Message::SetInputTorque { torque_nm: -0.5 }));
            emu.step(&mut out);
            reference.advance(0.0, 0.001);
        }
        assert_eq!(emu.plant_state(), reference.state());
        assert_eq!(emu.stats().clamped_ticks, 50);
    }

    #[test]
    fn only_actuator_torque_commands_are_lock_step_ticks() {
        let emu = emulator();
        assert!(emu.is_torque_command(&frame(1, Message::SetInputTorque { torque_nm: 0.0 })));
        assert!(!emu.is_torque_command(&frame(2, Message::SetInputTorque { torque_nm: 0.0 })));
        assert!(!emu.is_torque_command(&frame(1, Message::SetAxisState { state: 8 })));
        let nan = BusEvent::Frame(CanFrame::new(0x2E, &f32::NAN.to_le_bytes()).unwrap());
        assert!(!emu.is_torque_command(&nan));
    }

    #[test]
    fn the_planar_emulator_gives_the_leg_angle_torque_through_the_gear_and_reports_five_nodes() {
        let layout = planar_layout();
        let axis = layout.leg_angle.unwrap();
        let cfg = EmulatorConfig {
            layout: layout.clone(),
            ..config()
        };
        let mut emu = Emulator::new(planar_plant(), &cfg).unwrap();
        let mut reference = planar_plant();
        let mut out = Outbox::default();
        arm(&mut emu);
        let state = axis_state::CLOSED_LOOP_CONTROL;
        let angle = |m| frame(axis.node_id, m);
        assert_eq!(
            emu.handle(&angle(Message::SetAxisState { state })),
            Handled::Applied
        );
        let motor_nm = 0.05f32;
        let kt = layout.actuator.torque_constant_nm_per_a;
        let mut estimates = [0u32; 6];
        for _ in 0..400 {
            emu.handle(&angle(Message::SetInputTorque {
                torque_nm: motor_nm,
            }));
            emu.handle(&frame(1, Message::SetInputTorque { torque_nm: 0.3 }));
            emu.step(&mut out);
            let tau = f64::from(motor_nm) * axis.gear_ratio;
            reference.advance_with_hip_torque(0.3f32 as f64 / kt, tau, 0.001);
            for (node, msg) in decoded(&out) {
                if let Message::EncoderEstimates { pos_rev, .. } = msg {
                    estimates[usize::from(node)] += 1;
                    if node == axis.node_id {
                        let u = axis.units().unwrap();
                        let theta = u.m_from_rev(f64::from(pos_rev));
                        let want = emu.plant_state().theta_rad;
                        assert!((theta - want).abs() < 1e-6, "{theta} vs {want}");
                    }
                }
            }
        }
        assert_eq!(emu.plant_state(), reference.state());
        assert_eq!(estimates, [0, 400, 400, 400, 400, 400]);
        // The hip torque swung the leg: θ moved away from its start.
        assert!((emu.plant_state().theta_rad + 0.08).abs() > 0.01);
        // A 1D layout cannot carry the planar plant.
        assert!(Emulator::new(planar_plant(), &config()).is_err());
    }

    #[test]
    fn the_leg_angle_drive_has_its_own_watchdog() {
        let layout = planar_layout();
        let id = layout.leg_angle.unwrap().node_id;
        let cfg = EmulatorConfig { layout, ..config() };
        let mut emu = Emulator::new(planar_plant(), &cfg).unwrap();
        let mut out = Outbox::default();
        let state = axis_state::CLOSED_LOOP_CONTROL;
        emu.handle(&frame(id, Message::SetAxisState { state }));
        for _ in 0..100 {
            // Only the actuator is fed.
            emu.handle(&frame(1, Message::SetInputTorque { torque_nm: 0.0 }));
            emu.step(&mut out);
        }
        let d = emu.leg_angle_drive().unwrap();
        assert_eq!(d.state(), AxisState::Idle);
        assert_ne!(d.axis_error(), 0);
        assert_eq!(emu.stats().watchdog_trips, 1);
    }
}
