//! The frames hopperd sends the drives: Set_Input_Torque every cycle (it is lock-step's clock
//! and feeds the drive's watchdog), Set_Axis_State when the drives are enabled or disabled (and
//! CLOSED_LOOP again while a drive has not confirmed it), Get_Error requests at the poll rate,
//! Clear_Errors to every node after an accepted reset. Built without allocation.
//!
//! The planar robot's leg-angle axis ([`Drives::new`] with `planar`) gets the same: its axis state with
//! the actuator's, and its hip torque every cycle, sent *before* the actuator's torque (lock-step
//! hopper-sim advances on the actuator's, so the hip torque of the cycle is in place by then).

use crate::estimator::{MissingPlanarNode, planar_nodes};
use can_driver::CanFrame;
use can_driver::cansimple::{Message, axis_state};
use can_driver::layout::{CanLayout, RotaryAxisSection};
use can_driver::units::{AxisUnits, UnitsError};

/// Frames of one cycle, in sending order (at most: 5 × Clear_Errors, 2 × Get_Error, 2 × axis
/// state, 2 × torque).
pub type Outgoing = can_driver::FrameBatch<12>;

/// What one cycle tells the drives (from [`crate::cycle::CycleOutput`]).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct DriveCommand {
    pub u_a: f64,
    pub tau_n_m: f64,
    pub enabled: bool,
    /// Set_Axis_State CLOSED_LOOP again (the drives have not confirmed it).
    pub closed_loop_again: bool,
    /// Get_Error requests to the drives.
    pub ask_errors: bool,
    /// Clear_Errors to every node (an accepted reset).
    pub clear_errors: bool,
}

impl DriveCommand {
    pub fn of(out: &crate::cycle::CycleOutput) -> Self {
        Self {
            u_a: out.u_a,
            tau_n_m: out.tau_n_m,
            enabled: out.drives_enabled,
            closed_loop_again: out.closed_loop_again,
            ask_errors: out.ask_errors,
            clear_errors: out.clear_errors,
        }
    }
}

/// Appends a frame that was built (a frame that could not be encoded, or the hip axis of the 1D
/// robot, is `None` and skipped). Eleven frames are the most a cycle sends, so it always fits.
fn push(out: &mut Outgoing, f: Option<CanFrame>) {
    if let Some(f) = f {
        out.push(f);
    }
}

/// Set_Input_Torque of the motor torque `torque_nm` to `node_id`; one that is not finite (as an
/// f32) is sent as 0.
fn torque_frame(node_id: u8, torque_nm: f64) -> Option<CanFrame> {
    let torque_nm = torque_nm as f32;
    let torque_nm = if torque_nm.is_finite() {
        torque_nm
    } else {
        0.0
    };
    Message::SetInputTorque { torque_nm }.encode(node_id).ok()
}

/// What the drives were last told.
#[derive(Debug, Clone, Copy)]
pub struct Drives {
    actuator_id: u8,
    all_ids: [u8; 5],
    /// Nodes in `all_ids`: 3 (1D) or 5 (planar).
    n_ids: usize,
    units: AxisUnits,
    /// The planar robot's leg-angle axis.
    leg_angle: Option<RotaryAxisSection>,
    enabled: bool,
}

/// Why the drives could not be set up.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DrivesError {
    #[error("CAN layout: {0}")]
    Units(#[from] UnitsError),
    #[error(transparent)]
    MissingPlanarNode(#[from] MissingPlanarNode),
}

impl Drives {
    /// The actuator; for the planar robot (`planar`) also the leg-angle axis, and Clear_Errors
    /// goes to the boom encoder too. On the 1D robot a leg-angle axis in the layout is left alone.
    pub fn new(layout: &CanLayout, planar: bool) -> Result<Self, DrivesError> {
        let a = layout.actuator.node_id;
        let mut d = Self {
            actuator_id: a,
            all_ids: [
                a,
                layout.leg_encoder.node_id,
                layout.body_encoder.node_id,
                a,
                a,
            ],
            n_ids: 3,
            units: layout.actuator.units()?,
            leg_angle: None,
            enabled: false,
        };
        if planar {
            let (axis, boom) = planar_nodes(layout)?;
            axis.units()?;
            d.all_ids[3] = axis.node_id;
            d.all_ids[4] = boom.node_id;
            d.n_ids = 5;
            d.leg_angle = Some(axis);
        }
        Ok(d)
    }

    pub fn enabled(&self) -> bool {
        self.enabled
    }

    fn torque(&self, u_a: f64) -> Option<CanFrame> {
        torque_frame(self.actuator_id, self.units.torque_nm_from_current_a(u_a))
    }

    /// The leg-angle axis's Set_Input_Torque for hip torque `tau_n_m` (None on the 1D robot).
    fn hip_torque(&self, tau_n_m: f64) -> Option<CanFrame> {
        let axis = self.leg_angle?;
        torque_frame(axis.node_id, axis.motor_torque_nm_from_joint_n_m(tau_n_m))
    }

    fn axis_state_of(node_id: u8, enabled: bool) -> Option<CanFrame> {
        let state = if enabled {
            axis_state::CLOSED_LOOP_CONTROL
        } else {
            axis_state::IDLE
        };
        Message::SetAxisState { state }.encode(node_id).ok()
    }

    fn axis_state(&self, enabled: bool) -> Option<CanFrame> {
        Self::axis_state_of(self.actuator_id, enabled)
    }

    fn hip_axis_state(&self, enabled: bool) -> Option<CanFrame> {
        self.leg_angle
            .and_then(|a| Self::axis_state_of(a.node_id, enabled))
    }

    /// This cycle's frames: Clear_Errors after an accepted reset; the Get_Error requests;
    /// enabling (or `closed_loop_again`) puts the axes in closed loop before the torque;
    /// disabling sends zero torque, then idle. The hip torque goes to the planar robot's
    /// leg-angle axis (ignored on the 1D robot), before the actuator's torque.
    pub fn cycle(&mut self, c: &DriveCommand) -> Outgoing {
        let mut out = Outgoing::default();
        if c.clear_errors {
            for &id in &self.all_ids[..self.n_ids] {
                push(
                    &mut out,
                    Message::ClearErrors { identify: 0 }.encode(id).ok(),
                );
            }
        }
        if c.ask_errors {
            push(&mut out, Message::GetError.encode(self.actuator_id).ok());
            if let Some(axis) = self.leg_angle {
                push(&mut out, Message::GetError.encode(axis.node_id).ok());
            }
        }
        let enabled = c.enabled;
        let (u_a, tau_n_m) = if enabled {
            (c.u_a, c.tau_n_m)
        } else {
            (0.0, 0.0)
        };
        if enabled && (!self.enabled || c.closed_loop_again) {
            push(&mut out, self.hip_axis_state(true));
            push(&mut out, self.axis_state(true));
        }
        push(&mut out, self.hip_torque(tau_n_m));
        push(&mut out, self.torque(u_a));
        if !enabled && self.enabled {
            push(&mut out, self.hip_axis_state(false));
            push(&mut out, self.axis_state(false));
        }
        self.enabled = enabled;
        out
    }

    /// The safe state, unconditionally: zero torque, then idle (shutdown).
    pub fn safe(&mut self) -> Outgoing {
        let mut out = Outgoing::default();
        push(&mut out, self.hip_torque(0.0));
        push(&mut out, self.torque(0.0));
        push(&mut out, self.hip_axis_state(false));
        push(&mut out, self.axis_state(false));
        self.enabled = false;
        out
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)
mod tests {
    use super::*;
    use can_driver::cansimple::decode;

    fn msgs(o: &Outgoing) -> Vec<Message> {
        o.frames().map(|f| decode(f).unwrap().1).collect()
    }

    fn cmd(u_a: f64, tau_n_m: f64, enabled: bool, clear_errors: bool) -> DriveCommand {
        DriveCommand {
            u_a,
            tau_n_m,
            enabled,
            clear_errors,
            ..DriveCommand::default()
        }
    }

    #[test]
    fn get_error_goes_to_the_drives_and_closed_loop_is_asked_again_on_request() {
        let text = include_str!("../../../config/can-2d.toml");
        let layout = CanLayout::from_toml_str(text, "can-2d").unwrap();
        let mut d = Drives::new(&layout, true).unwrap();
        let ask = DriveCommand {
            ask_errors: true,
            ..cmd(0.0, 0.0, false, false)
        };
        let sent: Vec<(u8, Message)> = d.cycle(&ask).frames().map(|f| decode(f).unwrap()).collect();
        assert_eq!(sent[0], (1, Message::GetError));
        assert_eq!(sent[1], (4, Message::GetError));
        d.cycle(&cmd(1.0, 0.0, true, false));
        assert_eq!(
            d.cycle(&cmd(1.0, 0.0, true, false)).len(),
            2,
            "torques only"
        );
        let again = DriveCommand {
            closed_loop_again: true,
            ..cmd(1.0, 0.0, true, false)
        };
        let m = msgs(&d.cycle(&again));
        let closed = Message::SetAxisState {
            state: axis_state::CLOSED_LOOP_CONTROL,
        };
        assert_eq!((m[0], m[1], m.len()), (closed, closed, 4));
        let full = DriveCommand {
            ask_errors: true,
            closed_loop_again: true,
            ..cmd(1.0, 0.0, false, true)
        };
        assert!(d.cycle(&full).len() <= 11);
    }

    #[test]
    fn enabling_precedes_the_torque_and_disabling_follows_a_zero_torque() {
        let layout = CanLayout::embedded().unwrap();
        let mut d = Drives::new(&layout, false).unwrap();
        let closed = axis_state::CLOSED_LOOP_CONTROL;
        assert_eq!(
            msgs(&d.cycle(&cmd(1.0, 0.0, false, false))),
            vec![Message::SetInputTorque { torque_nm: 0.0 }]
        );
        let on = msgs(&d.cycle(&cmd(2.0, 0.0, true, false)));
        assert_eq!(on[0], Message::SetAxisState { state: closed });
        let Message::SetInputTorque { torque_nm } = on[1] else {
            panic!("{on:?}")
        };
        let kt = layout.actuator.torque_constant_nm_per_a;
        let lead = layout.actuator.lead_m_per_rev;
        // The units give the model current's torque; it is proportional to the current.
        assert!(torque_nm > 0.0, "{torque_nm} (kt {kt}, lead {lead})");
        assert_eq!(msgs(&d.cycle(&cmd(2.0, 0.0, true, false))).len(), 1);
        let off = msgs(&d.cycle(&cmd(2.0, 0.0, false, true)));
        assert_eq!(off.len(), 5);
        assert!(matches!(off[0], Message::ClearErrors { .. }));
        assert_eq!(off[3], Message::SetInputTorque { torque_nm: 0.0 });
        assert_eq!(
            off[4],
            Message::SetAxisState {
                state: axis_state::IDLE
            }
        );
        let ids: Vec<u8> = d
            .cycle(&cmd(0.0, 0.0, false, true))
            .frames()
            .take(3)
            .map(|f| decode(f).unwrap().0)
            .collect();
        assert_eq!(ids, vec![1, 2, 3]);
    }

    #[test]
    fn the_planar_robot_gets_the_hip_torque_first_and_its_axis_with_the_actuators() {
        let text = include_str!("../../../config/can-2d.toml");
        let layout = CanLayout::from_toml_str(text, "can-2d").unwrap();
        let axis = layout.leg_angle.unwrap();
        let mut d = Drives::new(&layout, true).unwrap();
        let closed = axis_state::CLOSED_LOOP_CONTROL;
        let on: Vec<(u8, Message)> = d
            .cycle(&cmd(2.0, 4.5, true, false))
            .frames()
            .map(|f| decode(f).unwrap())
            .collect();
        assert_eq!(on[0], (4, Message::SetAxisState { state: closed }));
        assert_eq!(on[1], (1, Message::SetAxisState { state: closed }));
        let want = (4.5 / axis.gear_ratio) as f32;
        assert_eq!(on[2], (4, Message::SetInputTorque { torque_nm: want }));
        assert!(matches!(on[3], (1, Message::SetInputTorque { .. })));
        assert_eq!(on.len(), 4);
        // Disabled: zero hip torque too; a reset clears all five nodes.
        let off: Vec<(u8, Message)> = d
            .cycle(&cmd(2.0, 4.5, false, true))
            .frames()
            .map(|f| decode(f).unwrap())
            .collect();
        let cleared: Vec<u8> = off[..5].iter().map(|(id, _)| *id).collect();
        assert_eq!(cleared, vec![1, 2, 3, 4, 5]);
        assert_eq!(off[5], (4, Message::SetInputTorque { torque_nm: 0.0 }));
        assert_eq!(off.len(), 5 + 2 + 2);
        let safe: Vec<(u8, Message)> = d.safe().frames().map(|f| decode(f).unwrap()).collect();
        assert_eq!(safe.len(), 4);
        // The 1D drives on the same layout never command the leg-angle axis.
        let mut one_d = Drives::new(&layout, false).unwrap();
        let ids: Vec<u8> = one_d
            .cycle(&cmd(1.0, 4.5, true, true))
            .frames()
            .map(|f| decode(f).unwrap().0)
            .collect();
        assert_eq!(ids, vec![1, 2, 3, 1, 1]);
        assert!(Drives::new(&CanLayout::embedded().unwrap(), true).is_err());
    }
}
