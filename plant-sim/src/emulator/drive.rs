//! One ODrive axis as the emulator sees it: axis state, error bits, torque setpoint, watchdog.
//!
//! Pure state machine on simulated time: no bus, no plant. The emulator feeds it the decoded
//! commands for its node and asks it, once per tick, which current the plant gets.

/// ODrive `AxisState` values the emulator implements.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AxisState {
    Idle,
    ClosedLoopControl,
}

/// ODrive's numeric `AxisState` codes.
pub const AXIS_STATE_IDLE: u32 = 1;
pub const AXIS_STATE_CLOSED_LOOP_CONTROL: u32 = 8;
/// ODrive's `AXIS_ERROR_WATCHDOG_TIMER_EXPIRED`.
pub const AXIS_ERROR_WATCHDOG_TIMER_EXPIRED: u32 = 0x800;
/// ODrive 0.6's `ODRIVE_ERROR_DRV_FAULT`: the gate driver (or the motor behind it) failed. The
/// emulator's injected drive faults report it.
pub const ERROR_DRV_FAULT: u32 = 0x20;

impl AxisState {
    /// The code a Heartbeat carries.
    pub fn code(self) -> u32 {
        match self {
            AxisState::Idle => AXIS_STATE_IDLE,
            AxisState::ClosedLoopControl => AXIS_STATE_CLOSED_LOOP_CONTROL,
        }
    }
}

/// Why a command for this axis was not carried out (counted by the emulator, never fatal).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DriveRefusal {
    /// Set_Axis_State asked for a state this emulator does not implement (calibration, …).
    UnsupportedState(u32),
    /// Closed loop was requested while an error is latched: ODrive refuses until Clear_Errors.
    ErrorLatched,
    /// Set_Input_Torque while not in closed loop: accepted on the wire, but it does nothing.
    NotInClosedLoop,
}

/// One emulated drive axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    state: AxisState,
    axis_error: u32,
    torque_setpoint_nm: f64,
    /// Simulated time of the last command that fed the watchdog.
    last_fed_t_s: f64,
    watchdog_s: f64,
    watchdog_trips: u64,
    /// Why the axis last left closed loop by itself (Get_Error's disarm reason), 0 if never.
    disarm_reason: u32,
    /// The motor is disconnected (an injected fault): the axis believes it is in closed loop,
    /// its heartbeat says so without an error (as ODrive's has been seen doing), but it produces
    /// no torque and Get_Error reports [`ERROR_DRV_FAULT`].
    motor_lost: bool,
}

impl Drive {
    /// An idle axis without errors; `watchdog_s` is validated by the CAN layout (> 0, finite).
    pub fn new(watchdog_s: f64) -> Drive {
        Drive {
            state: AxisState::Idle,
            axis_error: 0,
            torque_setpoint_nm: 0.0,
            last_fed_t_s: 0.0,
            watchdog_s,
            watchdog_trips: 0,
            disarm_reason: 0,
            motor_lost: false,
        }
    }

    pub fn state(&self) -> AxisState {
        self.state
    }

    pub fn axis_error(&self) -> u32 {
        self.axis_error
    }

    pub fn watchdog_trips(&self) -> u64 {
        self.watchdog_trips
    }

    /// The torque the motor produces now: the setpoint in closed loop, zero otherwise (and zero
    /// with the motor lost).
    pub fn torque_nm(&self) -> f64 {
        match self.state {
            AxisState::ClosedLoopControl if !self.motor_lost => self.torque_setpoint_nm,
            _ => 0.0,
        }
    }

    /// The torque setpoint the axis holds (what Get_Iq's setpoint reports).
    pub fn setpoint_nm(&self) -> f64 {
        match self.state {
            AxisState::ClosedLoopControl => self.torque_setpoint_nm,
            AxisState::Idle => 0.0,
        }
    }

    /// Get_Error's answer: (active errors, disarm reason). The active errors are the latched
    /// axis error and, with the motor lost, [`ERROR_DRV_FAULT`], which the heartbeat does not show.
    pub fn get_error(&self) -> (u32, u32) {
        let lost = if self.motor_lost { ERROR_DRV_FAULT } else { 0 };
        (self.axis_error | lost, self.disarm_reason)
    }

    /// An injected fault: the drive latches `error` and goes idle, as ODrive does on an axis
    /// error (closed loop is refused until Clear_Errors).
    pub fn fail(&mut self, error: u32) {
        self.axis_error |= error;
        self.disarm_reason = error;
        self.enter_idle();
    }

    /// An injected fault: the axis goes idle by itself, with no error (as if another node had
    /// sent Set_Axis_State IDLE).
    pub fn go_idle(&mut self) {
        self.enter_idle();
    }

    /// An injected fault: the motor is disconnected (see the field's docs).
    pub fn lose_motor(&mut self) {
        self.motor_lost = true;
    }

    /// Set_Axis_State. Every command for the axis feeds the watchdog, as ODrive's CAN handler does.
    pub fn set_axis_state(&mut self, requested: u32, t_s: f64) -> Result<(), DriveRefusal> {
        self.last_fed_t_s = t_s;
        match requested {
            AXIS_STATE_IDLE => {
                self.enter_idle();
                Ok(())
            }
            AXIS_STATE_CLOSED_LOOP_CONTROL if self.axis_error != 0 => {
                Err(DriveRefusal::ErrorLatched)
            }
            AXIS_STATE_CLOSED_LOOP_CONTROL => {
                // Arming starts from zero torque: a stale setpoint from before must not jump in.
                self.torque_setpoint_nm = 0.0;
                self.state = AxisState::ClosedLoopControl;
                Ok(())
            }
            other => Err(DriveRefusal::UnsupportedState(other)),
        }
    }

    /// Set_Input_Torque: only acts in closed loop (the value is finite: the codec checked it).
    pub fn set_input_torque(&mut self, torque_nm: f64, t_s: f64) -> Result<(), DriveRefusal> {
        self.last_fed_t_s = t_s;
        if self.state != AxisState::ClosedLoopControl {
            return Err(DriveRefusal::NotInClosedLoop);
        }
        self.torque_setpoint_nm = torque_nm;
        Ok(())
    }

    /// Clear_Errors: unlatches the errors; the axis stays idle until asked to close the loop.
    pub fn clear_errors(&mut self, t_s: f64) {
        self.last_fed_t_s = t_s;
        self.axis_error = 0;
    }

    /// The watchdog check, once per tick. Armed in closed loop only: an idle axis has nothing to
    /// stop, and a controller starting up should not find a latched error it did not cause.
    /// Returns true when it fired on this call.
    pub fn check_watchdog(&mut self, t_s: f64) -> bool {
        if t_s - self.last_fed_t_s <= self.watchdog_s {
            return false;
        }
        self.trip_watchdog()
    }

    /// Expire the watchdog now (lock-step measures the silence on the wall clock). Acts only in
    /// closed loop; returns true when it fired.
    pub fn trip_watchdog(&mut self) -> bool {
        if self.state != AxisState::ClosedLoopControl {
            return false;
        }
        self.fail(AXIS_ERROR_WATCHDOG_TIMER_EXPIRED);
        self.watchdog_trips += 1;
        true
    }

    fn enter_idle(&mut self) {
        self.state = AxisState::Idle;
        self.torque_setpoint_nm = 0.0;
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;

    const WD_S: f64 = 0.05;

    fn armed() -> Drive {
        let mut d = Drive::new(WD_S);
        assert_eq!(
            d.set_axis_state(AXIS_STATE_CLOSED_LOOP_CONTROL, 0.0),
            Ok(())
        );
        d
    }

    #[test]
    fn torque_acts_only_in_closed_loop() {
        let mut d = Drive::new(WD_S);
        assert_eq!(
            d.set_input_torque(0.3, 0.0),
            Err(DriveRefusal::NotInClosedLoop)
        );
        assert_eq!(d.torque_nm(), 0.0);
        d.set_axis_state(AXIS_STATE_CLOSED_LOOP_CONTROL, 0.0)
            .unwrap();
        d.set_input_torque(0.3, 0.001).unwrap();
        assert_eq!((d.state().code(), d.torque_nm()), (8, 0.3));
        d.set_axis_state(AXIS_STATE_IDLE, 0.002).unwrap();
        assert_eq!((d.state().code(), d.torque_nm()), (1, 0.0));
    }

    #[test]
    fn unsupported_states_are_refused_and_change_nothing() {
        let mut d = armed();
        d.set_input_torque(0.2, 0.0).unwrap();
        assert_eq!(
            d.set_axis_state(3, 0.0),
            Err(DriveRefusal::UnsupportedState(3))
        );
        assert_eq!(
            (d.state(), d.torque_nm()),
            (AxisState::ClosedLoopControl, 0.2)
        );
    }

    #[test]
    fn the_watchdog_zeroes_torque_latches_the_error_and_idles_until_cleared() {
        let mut d = armed();
        d.set_input_torque(0.5, 0.010).unwrap();
        assert!(!d.check_watchdog(0.010 + WD_S));
        assert!(d.check_watchdog(0.011 + WD_S));
        assert_eq!(d.axis_error(), AXIS_ERROR_WATCHDOG_TIMER_EXPIRED);
        assert_eq!(
            (d.state(), d.torque_nm(), d.watchdog_trips()),
            (AxisState::Idle, 0.0, 1)
        );
        // Latched: closed loop is refused until Clear_Errors.
        let t = 0.1;
        assert_eq!(
            d.set_axis_state(AXIS_STATE_CLOSED_LOOP_CONTROL, t),
            Err(DriveRefusal::ErrorLatched)
        );
        d.clear_errors(t);
        assert_eq!(d.axis_error(), 0);
        assert_eq!(d.state(), AxisState::Idle);
        d.set_axis_state(AXIS_STATE_CLOSED_LOOP_CONTROL, t).unwrap();
        assert_eq!(d.state(), AxisState::ClosedLoopControl);
    }

    #[test]
    fn commands_feed_the_watchdog_and_an_idle_axis_never_trips() {
        let mut d = armed();
        for i in 1..200 {
            let t = f64::from(i) * 0.01;
            d.set_input_torque(0.1, t).unwrap();
            assert!(!d.check_watchdog(t + 0.5 * WD_S));
        }
        let mut idle = Drive::new(WD_S);
        assert!(!idle.check_watchdog(100.0));
        assert_eq!(idle.axis_error(), 0);
    }

    #[test]
    fn get_error_reports_what_the_heartbeat_hides_when_the_motor_is_lost() {
        let mut d = armed();
        d.set_input_torque(0.4, 0.0).unwrap();
        assert_eq!(d.get_error(), (0, 0));
        d.lose_motor();
        assert_eq!(
            (d.state(), d.axis_error()),
            (AxisState::ClosedLoopControl, 0)
        );
        assert_eq!((d.torque_nm(), d.setpoint_nm()), (0.0, 0.4));
        assert_eq!(d.get_error(), (ERROR_DRV_FAULT, 0));
        let mut d = armed();
        d.fail(ERROR_DRV_FAULT);
        assert_eq!(
            (d.state(), d.axis_error()),
            (AxisState::Idle, ERROR_DRV_FAULT)
        );
        assert_eq!(d.get_error(), (ERROR_DRV_FAULT, ERROR_DRV_FAULT));
    }

    #[test]
    fn arming_starts_from_zero_torque() {
        let mut d = armed();
        d.set_input_torque(0.4, 0.0).unwrap();
        d.set_axis_state(AXIS_STATE_IDLE, 0.0).unwrap();
        d.set_axis_state(AXIS_STATE_CLOSED_LOOP_CONTROL, 0.0)
            .unwrap();
        assert_eq!(d.torque_nm(), 0.0);
    }
}
