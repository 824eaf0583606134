//! The frames hopperd sends the drives: Set_Input_Torque every cycle (it is lock-step's clock
//! and feeds the drive's watchdog), Set_Axis_State when the drives are enabled or disabled,
//! Clear_Errors to every node after an accepted reset. Built without allocation.

use can_driver::CanFrame;
use can_driver::cansimple::{Message, axis_state};
use can_driver::layout::CanLayout;
use can_driver::units::{AxisUnits, UnitsError};

/// Frames of one cycle, in sending order (at most: axis state, torque, 3 × Clear_Errors).
#[derive(Debug, Clone, Copy, Default)]
pub struct Outgoing {
    frames: [Option<CanFrame>; 6],
    len: usize,
}

impl Outgoing {
    fn push(&mut self, f: Option<CanFrame>) {
        if let (Some(f), Some(slot)) = (f, self.frames.get_mut(self.len)) {
            *slot = Some(f);
            self.len += 1;
        }
    }

    pub fn frames(&self) -> impl Iterator<Item = &CanFrame> {
        self.frames[..self.len].iter().flatten()
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// What the drives were last told.
#[derive(Debug, Clone, Copy)]
pub struct Drives {
    actuator_id: u8,
    all_ids: [u8; 3],
    units: AxisUnits,
    enabled: bool,
}

impl Drives {
    pub fn new(layout: &CanLayout) -> Result<Self, UnitsError> {
        Ok(Self {
            actuator_id: layout.actuator.node_id,
            all_ids: [
                layout.actuator.node_id,
                layout.leg_encoder.node_id,
                layout.body_encoder.node_id,
            ],
            units: layout.actuator.units()?,
            enabled: false,
        })
    }

    pub fn enabled(&self) -> bool {
        self.enabled
    }

    fn torque(&self, u_a: f64) -> Option<CanFrame> {
        let torque_nm = self.units.torque_nm_from_current_a(u_a) as f32;
        let torque_nm = if torque_nm.is_finite() {
            torque_nm
        } else {
            0.0
        };
        Message::SetInputTorque { torque_nm }
            .encode(self.actuator_id)
            .ok()
    }

    fn axis_state(&self, enabled: bool) -> Option<CanFrame> {
        let state = if enabled {
            axis_state::CLOSED_LOOP_CONTROL
        } else {
            axis_state::IDLE
        };
        Message::SetAxisState { state }
            .encode(self.actuator_id)
            .ok()
    }

    /// This cycle's frames: enabling puts the axis in closed loop before the first torque;
    /// disabling sends zero torque, then idle. `clear_errors` after an accepted reset.
    pub fn cycle(&mut self, u_a: f64, enabled: bool, clear_errors: bool) -> Outgoing {
        let mut out = Outgoing::default();
        if clear_errors {
            for id in self.all_ids {
                out.push(Message::ClearErrors { identify: 0 }.encode(id).ok());
            }
        }
        let u_a = if enabled { u_a } else { 0.0 };
        if enabled && !self.enabled {
            out.push(self.axis_state(true));
        }
        out.push(self.torque(u_a));
        if !enabled && self.enabled {
            out.push(self.axis_state(false));
        }
        self.enabled = enabled;
        out
    }

    /// The safe state, unconditionally: zero torque, then idle (shutdown).
    pub fn safe(&mut self) -> Outgoing {
        let mut out = Outgoing::default();
        out.push(self.torque(0.0));
        out.push(self.axis_state(false));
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

    #[test]
    fn enabling_precedes_the_torque_and_disabling_follows_a_zero_torque() {
        let layout = CanLayout::embedded().unwrap();
        let mut d = Drives::new(&layout).unwrap();
        let closed = axis_state::CLOSED_LOOP_CONTROL;
        assert_eq!(
            msgs(&d.cycle(1.0, false, false)),
            vec![Message::SetInputTorque { torque_nm: 0.0 }]
        );
        let on = msgs(&d.cycle(2.0, true, false));
        assert_eq!(on[0], Message::SetAxisState { state: closed });
        let Message::SetInputTorque { torque_nm } = on[1] else {
            panic!("{on:?}")
        };
        let kt = layout.actuator.torque_constant_nm_per_a;
        let lead = layout.actuator.lead_m_per_rev;
        // The units give the model current's torque; it is proportional to the current.
        assert!(torque_nm > 0.0, "{torque_nm} (kt {kt}, lead {lead})");
        assert_eq!(msgs(&d.cycle(2.0, true, false)).len(), 1);
        let off = msgs(&d.cycle(2.0, false, true));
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
            .cycle(0.0, false, true)
            .frames()
            .take(3)
            .map(|f| decode(f).unwrap().0)
            .collect();
        assert_eq!(ids, vec![1, 2, 3]);
    }
}
