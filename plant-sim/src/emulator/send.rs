//! What the emulated nodes send each tick: the encoder estimates of every node, the actuator's
//! Get_Iq, a Heartbeat from every node (the drives' states and errors; the encoders are idle
//! axes), the drives' answers to Get_Error, and the error frames of injected bus faults. Written
//! into an [`Outbox`], a fixed array: the loop allocates nothing.

use can_driver::CanFrame;
use can_driver::cansimple::Message;

use crate::emulator::drive::AxisState;
use crate::emulator::inject::ABSURD_HEIGHT_M;
use crate::emulator::nodes::Emulator;

/// Most frames the nodes send in one tick: 5 estimates, 5 heartbeats, 1 Iq, 2 Get_Error answers,
/// 3 error frames, 1 foreign command.
pub const OUTBOX_CAPACITY: usize = 17;

/// Linux error classes of the error frames an injected bus fault sends (linux/can/error.h).
const CAN_ERR_PROT: u32 = 0x008;
const CAN_ERR_BUSOFF: u32 = 0x040;
const CAN_ERR_RESTARTED: u32 = 0x100;
/// CAN_ERR_PROT_FORM in data[2]: a form error.
const CAN_ERR_PROT_FORM: u8 = 0x02;

/// The frames of one tick, in a fixed array (the loop allocates nothing).
pub type Outbox = can_driver::FrameBatch<OUTBOX_CAPACITY>;

impl Emulator {
    /// The current encoder estimates of every node.
    pub fn write_estimates(&mut self, out: &mut Outbox) {
        let s = self.measured_state();
        let body_y_m = if self.injected.absurd_body {
            ABSURD_HEIGHT_M
        } else {
            s.hip_y_m
        };
        let estimates = [
            (self.actuator, s.la_m, s.dla_m_per_s),
            (self.leg, self.l0_m - s.l_m, -s.dl_m_per_s),
            (self.body, body_y_m, s.hip_dy_m_per_s),
        ];
        let planar = self.planar.map(|n| {
            [
                (n.angle, s.theta_rad, s.dtheta_rad_per_s),
                (n.boom, s.hip_x_m, s.hip_dx_m_per_s),
            ]
        });
        for (node, x_m, v_m_per_s) in estimates.into_iter().chain(planar.into_iter().flatten()) {
            let msg = Message::EncoderEstimates {
                pos_rev: node.units.rev_from_m(x_m) as f32,
                vel_rev_s: node.units.rev_per_s_from_m_per_s(v_m_per_s) as f32,
            };
            if node.id == self.leg.id && self.injected.nan_leg {
                self.send_nan_position(out, node.id, msg);
            } else {
                self.send(out, node.id, msg);
            }
        }
    }

    /// `msg` (an estimate) with its position replaced by a NaN, which the codec refuses to encode.
    fn send_nan_position(&mut self, out: &mut Outbox, node_id: u8, msg: Message) {
        let Ok(f) = msg.encode(node_id) else {
            self.stats.encode_errors += 1;
            return;
        };
        let mut data = *f.raw_data();
        data[..4].copy_from_slice(&f32::NAN.to_le_bytes());
        match CanFrame::new(f.id(), &data[..f.len()]) {
            Ok(f) if out.push(f) => {}
            _ => self.stats.encode_errors += 1,
        }
    }

    /// The drives' answers to the Get_Error requests of the last tick.
    pub(super) fn write_error_answers(&mut self, out: &mut Outbox) {
        let requests = std::mem::take(&mut self.error_requests);
        if requests[0] {
            let (active_errors, disarm_reason) = self.drive.get_error();
            let msg = Message::Error {
                active_errors,
                disarm_reason,
            };
            self.send(out, self.actuator.id, msg);
        }
        if let (true, Some(p)) = (requests[1], self.planar) {
            let (active_errors, disarm_reason) = p.angle_drive.get_error();
            let msg = Message::Error {
                active_errors,
                disarm_reason,
            };
            self.send(out, p.angle.id, msg);
        }
    }

    /// The frames of the injected bus faults: one bus-off, one restart, a protocol error every
    /// tick, a foreign Set_Axis_State IDLE for the actuator.
    pub(super) fn write_error_frames(&mut self, out: &mut Outbox) {
        if std::mem::take(&mut self.injected.foreign_idle_pending) {
            let idle = Message::SetAxisState {
                state: crate::emulator::drive::AXIS_STATE_IDLE,
            };
            self.send(out, self.actuator.id, idle);
        }
        let f = &mut self.injected;
        let mut classes = [None; 3];
        if std::mem::take(&mut f.bus_off_pending) {
            classes[0] = Some((CAN_ERR_BUSOFF, 0));
        }
        if std::mem::take(&mut f.restart_pending) {
            classes[1] = Some((CAN_ERR_RESTARTED, 0));
        }
        if f.error_frames {
            classes[2] = Some((CAN_ERR_PROT, CAN_ERR_PROT_FORM));
        }
        for (class, prot) in classes.into_iter().flatten() {
            let data = [0, 0, prot, 0, 0, 0, 0, 0];
            match CanFrame::new_error(class, &data) {
                Ok(frame) if out.push(frame) => {}
                _ => self.stats.encode_errors += 1,
            }
        }
    }

    /// Get_Iq: the setpoint the torque asks for and the measured current after clamping (the
    /// realism profile's current loop's, or the ideal loop's: the clamped command), both in the
    /// motor's sense.
    pub(super) fn write_iq(&mut self, out: &mut Outbox) {
        let setpoint_a = self.drive.setpoint_nm() / self.kt_nm_per_a;
        let applied_torque_nm = self
            .actuator
            .units
            .torque_nm_from_current_a(self.actual_current_a());
        let msg = Message::Iq {
            setpoint_a: setpoint_a as f32,
            measured_a: (applied_torque_nm / self.kt_nm_per_a) as f32,
        };
        self.send(out, self.actuator.id, msg);
    }

    /// A Heartbeat from every node: the actuator's state and errors; the encoders are idle axes.
    pub fn write_heartbeats(&mut self, out: &mut Outbox) {
        if self.injected.heartbeat_stopped {
            return;
        }
        let beat = |state: AxisState, axis_error: u32| Message::Heartbeat {
            axis_error,
            axis_state: state.code() as u8,
            procedure_result: 0,
            trajectory_done: 0,
        };
        let act = beat(self.drive.state(), self.drive.axis_error());
        self.send(out, self.actuator.id, act);
        if let Some(p) = self.planar {
            let d = p.angle_drive;
            self.send(out, p.angle.id, beat(d.state(), d.axis_error()));
        }
        let boom = self.planar.map(|p| p.boom.id);
        for id in [Some(self.leg.id), Some(self.body.id), boom]
            .into_iter()
            .flatten()
        {
            self.send(out, id, beat(AxisState::Idle, 0));
        }
    }

    fn send(&mut self, out: &mut Outbox, node_id: u8, msg: Message) {
        match msg.encode(node_id) {
            Ok(f) if out.push(f) => {}
            _ => self.stats.encode_errors += 1,
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use crate::emulator::drive::AxisState;
    use crate::emulator::test_rig::{arm, decoded, emulator, frame};
    use crate::emulator::{Handled, Outbox};
    use can_driver::cansimple::{Message, axis_state};
    use can_driver::layout::CanLayout;
    use control::ModelParams;

    #[test]
    fn estimates_decode_to_the_plant_state_through_the_units() {
        let layout = CanLayout::embedded().unwrap();
        let (act, leg, body) = (
            layout.actuator.units().unwrap(),
            layout.leg_encoder.units().unwrap(),
            layout.body_encoder.units().unwrap(),
        );
        let mut emu = emulator();
        let mut out = Outbox::default();
        arm(&mut emu);
        let mut stance_ticks = 0;
        for _ in 0..600 {
            emu.handle(&frame(1, Message::SetInputTorque { torque_nm: 0.4 }));
            emu.step(&mut out);
            let s = emu.plant_state();
            stance_ticks += usize::from(s.l_m < ModelParams::HOPPER_C.l0_m);
            for (node, msg) in decoded(&out) {
                let Message::EncoderEstimates { pos_rev, vel_rev_s } = msg else {
                    continue;
                };
                let (units, x_m, v) = match node {
                    1 => (act, s.la_m, s.dla_m_per_s),
                    2 => (leg, ModelParams::HOPPER_C.l0_m - s.l_m, -s.dl_m_per_s),
                    3 => (body, s.hip_y_m, s.hip_dy_m_per_s),
                    other => panic!("estimate from node {other}"),
                };
                // f32 on the wire: relative 2^-24 of the revolutions, in metres.
                let tol = |x: f64| 1e-6 * (units.rev_from_m(x).abs() + 1.0) * 0.05;
                assert!((units.m_from_rev(f64::from(pos_rev)) - x_m).abs() <= tol(x_m));
                assert!((units.m_per_s_from_rev_per_s(f64::from(vel_rev_s)) - v).abs() <= tol(v));
            }
        }
        assert!(
            stance_ticks > 0,
            "the run must include stance so the leg encoder moves"
        );
    }

    #[test]
    fn each_tick_sends_three_estimates_iq_and_heartbeats_every_10() {
        let mut emu = emulator();
        let mut out = Outbox::default();
        let (mut estimates, mut iq, mut beats) = ([0u32; 4], 0, [0u32; 4]);
        for _ in 0..1000 {
            emu.step(&mut out);
            for (node, msg) in decoded(&out) {
                match msg {
                    Message::EncoderEstimates { .. } => estimates[usize::from(node)] += 1,
                    Message::Iq { .. } => iq += 1,
                    Message::Heartbeat { .. } => beats[usize::from(node)] += 1,
                    other => panic!("unexpected {other:?}"),
                }
            }
        }
        assert_eq!(estimates, [0, 1000, 1000, 1000]);
        assert_eq!(iq, 100);
        assert_eq!(beats, [0, 100, 100, 100]);
    }

    #[test]
    fn the_watchdog_idles_the_drive_and_heartbeats_carry_its_error() {
        let mut emu = emulator();
        let mut out = Outbox::default();
        arm(&mut emu);
        emu.handle(&frame(1, Message::SetInputTorque { torque_nm: 0.5 }));
        let watchdog_ticks = (0.05 / 0.001) as usize;
        for _ in 0..watchdog_ticks {
            emu.step(&mut out);
            assert_eq!(emu.drive().state(), AxisState::ClosedLoopControl);
        }
        let mut last_beat = None;
        let mut last_iq = None;
        for _ in 0..100 {
            emu.step(&mut out);
            for (node, msg) in decoded(&out) {
                match msg {
                    Message::Heartbeat { .. } if node == 1 => last_beat = Some(msg),
                    Message::Iq { .. } => last_iq = Some(msg),
                    _ => {}
                }
            }
        }
        assert_eq!(emu.drive().torque_nm(), 0.0);
        let Some(Message::Heartbeat {
            axis_error,
            axis_state,
            ..
        }) = last_beat
        else {
            panic!("no heartbeat");
        };
        assert_eq!(
            (axis_error, u32::from(axis_state)),
            (0x800, axis_state::IDLE)
        );
        assert_eq!(
            last_iq,
            Some(Message::Iq {
                setpoint_a: 0.0,
                measured_a: 0.0
            })
        );
        assert_eq!(emu.stats().watchdog_trips, 1);
        // Clear_Errors and re-arming bring it back.
        assert_eq!(
            emu.handle(&frame(1, Message::ClearErrors { identify: 0 })),
            Handled::Applied
        );
        arm(&mut emu);
        assert_eq!(emu.drive().axis_error(), 0);
    }
}
