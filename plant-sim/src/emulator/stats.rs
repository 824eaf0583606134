//! What the emulator counts: every received frame is either acted on or rejected for exactly one
//! reason, so `rx_frames == applied + rejected.total()` always holds.

use can_driver::cansimple::DecodeStats;
use serde::Serialize;

/// Frames not acted on, by reason: the codec's rejections ([`DecodeStats`], counted by the
/// decoder, the one place they are counted), then well-formed messages the emulated drives do
/// not act on.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Rejections {
    /// Malformed frames, or frames for a node not in the layout.
    #[serde(flatten)]
    pub codec: DecodeStats,
    /// A message only a node sends (Heartbeat, encoder estimates, Iq) arrived at the node.
    pub node_to_host_messages: u64,
    /// Set_Axis_State or Set_Input_Torque for an encoder, which has no motor.
    pub not_an_axis: u64,
    /// A command for a configured node this 1D plant does not emulate (the 2D leg-angle axis).
    pub not_emulated: u64,
    /// Set_Axis_State to a state other than idle or closed loop.
    pub unsupported_state: u64,
    /// Closed loop requested while an error is latched (Clear_Errors first).
    pub error_latched: u64,
    /// Set_Input_Torque while the axis is idle.
    pub not_in_closed_loop: u64,
}

impl Rejections {
    pub fn total(&self) -> u64 {
        self.codec.rejected()
            + self.node_to_host_messages
            + self.not_an_axis
            + self.not_emulated
            + self.unsupported_state
            + self.error_latched
            + self.not_in_closed_loop
    }
}

/// Counters of one emulator run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EmulatorStats {
    /// Frames and bus events received.
    pub rx_frames: u64,
    /// Received frames that were acted on.
    pub applied: u64,
    pub rejected: Rejections,
    /// Frames handed to the bus.
    pub tx_frames: u64,
    /// Sends the bus refused (the frame is lost; the loop goes on).
    pub tx_errors: u64,
    /// Outgoing messages that could not be encoded (a non-finite estimate): not sent.
    pub encode_errors: u64,
    /// 1 ms plant steps taken.
    pub ticks: u64,
    /// Simulated time at the end.
    pub sim_time_s: f64,
    /// Ticks whose current was clamped to the model's current limits.
    pub clamped_ticks: u64,
    pub watchdog_trips: u64,
    /// Plant steps that refused their input (should stay 0).
    pub plant_rejections: u64,
    /// Bus-off events seen.
    pub bus_off_events: u64,
    /// Faults injected (`--inject`) that came into effect.
    pub injections: u64,
    /// Real time only: ticks whose work ended after the next deadline.
    pub deadline_overruns: u64,
    /// Real time only: times the loop fell so far behind it restarted its deadlines from now.
    pub deadline_resyncs: u64,
    /// Frames the bus says this node missed (its receive queue overflowed).
    pub bus_lost_frames: u64,
}

impl EmulatorStats {
    /// One human-readable line for the end of a run.
    pub fn summary_line(&self) -> String {
        let r = &self.rejected;
        let c = &r.codec;
        format!(
            "hopper-sim: ticks {} (sim {:.3} s), rx {} (applied {}, rejected {}: error_frames {} extended {} remote {} \
             unknown_cmd {} wrong_dlc {} non_finite {} unknown_node {} node_to_host {} not_an_axis {} not_emulated {} \
             unsupported_state {} error_latched {} not_in_closed_loop {}), tx {} (errors {}, unencodable {}), \
             bus lost {}, bus-off {}, watchdog trips {}, clamped ticks {}, deadline overruns {}, resyncs {}",
            self.ticks,
            self.sim_time_s,
            self.rx_frames,
            self.applied,
            r.total(),
            c.error_frames,
            c.extended_ids,
            c.remote_requests,
            c.unknown_commands,
            c.wrong_lengths,
            c.non_finite,
            c.unknown_nodes,
            r.node_to_host_messages,
            r.not_an_axis,
            r.not_emulated,
            r.unsupported_state,
            r.error_latched,
            r.not_in_closed_loop,
            self.tx_frames,
            self.tx_errors,
            self.encode_errors,
            self.bus_lost_frames,
            self.bus_off_events,
            self.watchdog_trips,
            self.clamped_ticks,
            self.deadline_overruns,
            self.deadline_resyncs,
        )
    }
}
