//! The payload of every channel, with the checks a reader makes before using a sample.

use crate::codes::{
    BeliefSource, CommandKind, CommandStatus, EventKind, FaultReason, ModelResetReason, NodeCode,
    Phase, PlanValidity, UnknownCode,
};
use crate::layout::{Header, LayoutMismatch, PayloadKind, check_layout};
#[cfg(feature = "serde")]
use crate::serde_fields::header;
#[cfg(feature = "iceoryx2")]
use iceoryx2::prelude::ZeroCopySend;
use thiserror::Error;

/// Why a received sample must not be used.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum PayloadError {
    #[error(transparent)]
    Layout(#[from] LayoutMismatch),
    #[error(transparent)]
    UnknownCode(#[from] UnknownCode),
    #[error("{payload}: {field} must be finite, got {value}")]
    NonFinite {
        payload: &'static str,
        field: &'static str,
        value: f64,
    },
    #[error("{payload}: {field} = {value} breaks the rule {rule}")]
    OutOfRange {
        payload: &'static str,
        field: &'static str,
        value: f64,
        rule: &'static str,
    },
}

fn finite(payload: &'static str, fields: &[(&'static str, f64)]) -> Result<(), PayloadError> {
    match fields.iter().find(|(_, v)| !v.is_finite()) {
        Some(&(field, value)) => Err(PayloadError::NonFinite {
            payload,
            field,
            value,
        }),
        None => Ok(()),
    }
}

/// Bits of [`StateSample::flags`].
pub mod state_flags {
    /// The current was clamped to the limits.
    pub const SATURATED: u32 = 1 << 0;
    /// A plan made for this stance is being followed.
    pub const PLAN_ACTIVE: u32 = 1 << 1;
    /// No valid plan arrived in time for this stance: the fallback current is in effect.
    pub const PLAN_FALLBACK: u32 = 1 << 2;
    /// Every encoder has reported at least once (before that the estimate is zero).
    pub const ESTIMATE_VALID: u32 = 1 << 3;
    /// The previous cycle ended after this cycle's release time.
    pub const DEADLINE_MISSED: u32 = 1 << 4;
    /// La, L, the hip's height and their rates are the state observer's (hopperd.toml's
    /// `[observer]`), not the drives' estimates as they came.
    pub const OBSERVED: u32 = 1 << 5;
    /// The receding FF (hopperd.toml's `controller.ff_horizon`) asks hopper-planner to solve
    /// the stance's FF again from this sample; its answer is a plan with `from_cycle` = this
    /// sample's cycle (an `Invalid` one when the solve fails: the plan in force stays).
    pub const REPLAN_DUE: u32 = 1 << 6;
    /// `iq_a` is this cycle's measurement of the actuator's current (a Get_Iq frame came in
    /// the cycle); without it `iq_a` is 0 and means nothing.
    pub const IQ_MEASURED: u32 = 1 << 7;
    /// Every defined bit.
    pub const ALL: u32 = (1 << 8) - 1;
}

/// hopper/state: one sample per control cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_StateSample")
)]
#[repr(C)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct StateSample {
    #[cfg_attr(feature = "serde", serde(skip, default = "header::<StateSample>"))]
    pub header: Header,
    /// Cycles since hopperd started.
    pub cycle: u64,
    /// Release time of this cycle, CLOCK_MONOTONIC.
    pub t_s: f64,
    /// A [`Phase`] code.
    pub phase: u32,
    /// [`state_flags`] bits.
    pub flags: u32,
    /// Touchdowns since start; the stance in progress (or the last one, in flight).
    pub stance_id: u64,
    pub la_m: f64,
    pub l_m: f64,
    /// Hip height, world frame.
    pub y_m: f64,
    pub dla_m_per_s: f64,
    pub dl_m_per_s: f64,
    pub dy_m_per_s: f64,
    /// The current sent, after clamping.
    pub u_a: f64,
    pub u_ff_a: f64,
    pub u_efl_a: f64,
    /// How late this cycle woke after its release time.
    pub wakeup_latency_s: f64,
    /// The desired apex (world frame) hopperd holds now: the planner plans the stance to it.
    pub apex_target_m: f64,
    /// The planar (2D) robot's leg angle θ from the vertical (positive: hip ahead of the foot)
    /// and its rate; 0 on the 1D robot.
    pub theta_rad: f64,
    pub dtheta_rad_per_s: f64,
    /// The planar robot's forward hip position (boom) and speed; 0 on the 1D robot.
    pub x_m: f64,
    pub dx_m_per_s: f64,
    /// The hip torque sent to the leg-angle axis; 0 on the 1D robot and in stance.
    pub tau_n_m: f64,
    /// The cycle the reference in force starts at (its time 0): the touchdown's for the stance's
    /// first plan, a receding re-solve's `from_cycle` after it; 0 with no plan in force. What
    /// `hopper replay` needs to know which recorded plan hopperd followed. (Recordings made
    /// before it read as 0.)
    #[cfg_attr(feature = "serde", serde(default))]
    pub plan_from_cycle: u64,
    /// The actuator's current as hopperd models it this cycle (the state observer's prediction,
    /// else the lag of the currents sent): what its fifth-order EFL read. Recorded because in
    /// lock-step a sample goes out before a plan taken in its cycle replaces its command, so the
    /// lag of the recorded `u_a` is not the lag of what the drive was sent. (Recordings made
    /// before it read as 0.)
    #[cfg_attr(feature = "serde", serde(default))]
    pub i_est_a: f64,
    /// The carriage and the leg as the drives read them this cycle, before the state observer
    /// (`la_m`, `l_m` are the observer's, predicted ahead by its look-ahead): what
    /// hopper-planner's estimator regresses, so that it learns from measurements and never
    /// from the controller's own prediction. (Recordings made before them read as 0.)
    #[cfg_attr(feature = "serde", serde(default))]
    pub la_read_m: f64,
    #[cfg_attr(feature = "serde", serde(default))]
    pub l_read_m: f64,
    /// The current sent in the previous cycle as it was finally sent: in lock-step a plan
    /// taken inside that cycle replaced the command after its sample went out, so that
    /// sample's `u_a` is not what the drive got (a touchdown's plan, each receding re-solve).
    /// hopper-planner's estimator models the drive's current from this. (Recordings made
    /// before it read as 0.)
    #[cfg_attr(feature = "serde", serde(default))]
    pub u_prev_a: f64,
    /// The actuator's current as its drive measured it this cycle (Get_Iq's Iq_measured, in
    /// the model's amperes), where `flags` has [`state_flags::IQ_MEASURED`]: hopper-planner's
    /// estimator places each command's arrival in time from it. (Recordings made before it
    /// read as 0, without the flag.)
    #[cfg_attr(feature = "serde", serde(default))]
    pub iq_a: f64,
}

impl StateSample {
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(PayloadKind::State),
            cycle: 0,
            t_s: 0.0,
            phase: Phase::Idle.code(),
            flags: 0,
            stance_id: 0,
            la_m: 0.0,
            l_m: 0.0,
            y_m: 0.0,
            dla_m_per_s: 0.0,
            dl_m_per_s: 0.0,
            dy_m_per_s: 0.0,
            u_a: 0.0,
            u_ff_a: 0.0,
            u_efl_a: 0.0,
            wakeup_latency_s: 0.0,
            apex_target_m: 0.0,
            theta_rad: 0.0,
            dtheta_rad_per_s: 0.0,
            x_m: 0.0,
            dx_m_per_s: 0.0,
            tau_n_m: 0.0,
            plan_from_cycle: 0,
            i_est_a: 0.0,
            la_read_m: 0.0,
            u_prev_a: 0.0,
            l_read_m: 0.0,
            iq_a: 0.0,
        }
    }

    /// Layout, phase code, flag bits and finiteness; returns the phase.
    pub fn validate(&self) -> Result<Phase, PayloadError> {
        const P: &str = "state sample";
        check_layout(&self.header, PayloadKind::State)?;
        let phase = Phase::from_code(self.phase)?;
        if self.flags & !state_flags::ALL != 0 {
            return Err(PayloadError::OutOfRange {
                payload: P,
                field: "flags",
                value: f64::from(self.flags),
                rule: "only the bits of state_flags::ALL",
            });
        }
        finite(
            P,
            &[
                ("t_s", self.t_s),
                ("la_m", self.la_m),
                ("l_m", self.l_m),
                ("y_m", self.y_m),
                ("dla_m_per_s", self.dla_m_per_s),
                ("dl_m_per_s", self.dl_m_per_s),
                ("dy_m_per_s", self.dy_m_per_s),
                ("u_a", self.u_a),
                ("u_ff_a", self.u_ff_a),
                ("u_efl_a", self.u_efl_a),
                ("wakeup_latency_s", self.wakeup_latency_s),
                ("apex_target_m", self.apex_target_m),
                ("theta_rad", self.theta_rad),
                ("dtheta_rad_per_s", self.dtheta_rad_per_s),
                ("x_m", self.x_m),
                ("dx_m_per_s", self.dx_m_per_s),
                ("tau_n_m", self.tau_n_m),
                ("i_est_a", self.i_est_a),
                ("la_read_m", self.la_read_m),
                ("l_read_m", self.l_read_m),
                ("u_prev_a", self.u_prev_a),
                ("iq_a", self.iq_a),
            ],
        )?;
        Ok(phase)
    }
}

/// hopper/events: touchdown, lift-off, apex, fault.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_Event")
)]
#[repr(C)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Event {
    #[cfg_attr(feature = "serde", serde(skip, default = "header::<Event>"))]
    pub header: Header,
    pub cycle: u64,
    pub t_s: f64,
    /// The stance that began (touchdown), ended (lift-off), preceded the apex, or was in progress.
    pub stance_id: u64,
    /// An [`EventKind`] code.
    pub kind: u32,
    /// A [`FaultReason`] code for faults, 0 otherwise.
    pub reason: u32,
    /// A [`NodeCode`]: the node a fault is about.
    pub node: u32,
    #[cfg_attr(feature = "serde", serde(skip))]
    pub _pad: u32,
    /// Apex: hip height (m). Fault: the offending value (La in m, the axis error code, …).
    pub value: f64,
}

impl Event {
    pub const fn new(kind: EventKind, cycle: u64, t_s: f64, stance_id: u64, value: f64) -> Self {
        Self {
            header: Header::new(PayloadKind::Event),
            cycle,
            t_s,
            stance_id,
            kind: kind.code(),
            reason: 0,
            node: NodeCode::None.code(),
            _pad: 0,
            value,
        }
    }

    /// Layout, codes, finiteness; a fault must carry a reason, other events must not.
    pub fn validate(&self) -> Result<(EventKind, Option<FaultReason>), PayloadError> {
        const P: &str = "event";
        check_layout(&self.header, PayloadKind::Event)?;
        let kind = EventKind::from_code(self.kind)?;
        NodeCode::from_code(self.node)?;
        let reason = match (kind, self.reason) {
            (EventKind::Fault, code) => Some(FaultReason::from_code(code)?),
            (_, 0) => None,
            (_, code) => {
                return Err(PayloadError::OutOfRange {
                    payload: P,
                    field: "reason",
                    value: f64::from(code),
                    rule: "0 unless the event is a fault",
                });
            }
        };
        finite(P, &[("t_s", self.t_s), ("value", self.value)])?;
        Ok((kind, reason))
    }
}

/// Reference samples a plan carries: at a 1 ms period, 0.512 s of stance. Hopper C's stances over
/// the study schedule last 0.156–0.197 s (158–199 samples), so this leaves a factor 2.5 for
/// softer believed parameters; `control::plan_table` tests that the schedule's extremes fit.
pub const PLAN_SAMPLES: usize = 512;

/// The planned stance state and leg derivatives at one instant (time from the planning state).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_RefSample")
)]
#[repr(C)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct RefSample {
    pub la_m: f64,
    pub l_m: f64,
    pub dla_m_per_s: f64,
    pub dl_m_per_s: f64,
    pub ddl_m_per_s2: f64,
    pub dddl_m_per_s3: f64,
    pub ddddl_m_per_s4: f64,
}

impl RefSample {
    pub const ZERO: RefSample = RefSample {
        la_m: 0.0,
        l_m: 0.0,
        dla_m_per_s: 0.0,
        dl_m_per_s: 0.0,
        ddl_m_per_s2: 0.0,
        dddl_m_per_s3: 0.0,
        ddddl_m_per_s4: 0.0,
    };

    fn fields(&self) -> [(&'static str, f64); 7] {
        [
            ("samples.la_m", self.la_m),
            ("samples.l_m", self.l_m),
            ("samples.dla_m_per_s", self.dla_m_per_s),
            ("samples.dl_m_per_s", self.dl_m_per_s),
            ("samples.ddl_m_per_s2", self.ddl_m_per_s2),
            ("samples.dddl_m_per_s3", self.dddl_m_per_s3),
            ("samples.ddddl_m_per_s4", self.ddddl_m_per_s4),
        ]
    }
}

/// hopper/plan: the FF current and the reference for one stance.
///
/// The reference travels as a table sampled at `dt_s` (the daemon's control period), not as the
/// analytic solution's coefficients: those are the stance solver's private modal form (complex
/// exponentials per piece, up to dozens of pieces), which would tie this wire layout to the
/// solver's internals and make every reader re-implement its evaluation; the table is exactly
/// what the 1 kHz loop consumes (one lookup per cycle, no transcendental functions), is fixed in
/// size (≈ 28 KB, nothing for iceoryx2) and is checked for finiteness once on receipt.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_Plan")
)]
#[repr(C)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Plan {
    #[cfg_attr(feature = "serde", serde(skip, default = "header::<Plan>"))]
    pub header: Header,
    /// The stance this plan was made for (hopperd applies it to no other).
    pub stance_id: u64,
    pub u_ff_a: f64,
    /// The believed model's next apex at `u_ff_a`, world frame.
    pub predicted_apex_m: f64,
    pub h_des_m: f64,
    pub ground_m: f64,
    /// Period of `samples`; sample i is at i·dt_s after the planning state.
    pub dt_s: f64,
    /// Samples in use (≤ [`PLAN_SAMPLES`]); after the last, the reference holds the last one.
    pub n_samples: u32,
    /// A [`PlanValidity`] code.
    pub validity: u32,
    /// The `cycle` of the hopper/state sample the plan was solved from: the touchdown sample,
    /// or for a receding FF's re-solve the sample marked `REPLAN_DUE`. hopperd follows a
    /// re-solved plan from that cycle on (its sample 0 is that cycle's state) and discards one no
    /// newer than the plan in force.
    pub from_cycle: u64,
    /// The actuator and spring parameters the plan was solved with (the planner's belief: the
    /// config's, or its online estimate). hopperd's EFL and observer follow this stance on them;
    /// hopperd refuses a plan whose parameters are not finite or outside the physical bounds.
    pub gamma_n_per_a: f64,
    pub b1_n_s_per_m: f64,
    pub f1_n: f64,
    /// The leg spring's rate (layout 7 on).
    pub k_n_per_m: f64,
    /// Left out of the derived serde form (see `serde_fields`): a writer adds the used samples.
    #[cfg_attr(
        feature = "serde",
        serde(skip, default = "crate::serde_fields::zero_samples")
    )]
    pub samples: [RefSample; PLAN_SAMPLES],
}

impl Plan {
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(PayloadKind::Plan),
            stance_id: 0,
            u_ff_a: 0.0,
            predicted_apex_m: 0.0,
            h_des_m: 0.0,
            ground_m: 0.0,
            dt_s: 0.0,
            n_samples: 0,
            validity: PlanValidity::Invalid.code(),
            from_cycle: 0,
            gamma_n_per_a: 0.0,
            b1_n_s_per_m: 0.0,
            f1_n: 0.0,
            k_n_per_m: 0.0,
            samples: [RefSample::ZERO; PLAN_SAMPLES],
        }
    }

    /// Layout, codes, sizes and finiteness of every used value. An `Invalid` plan needs no
    /// samples (it only says the planner failed); a usable one needs at least one.
    pub fn validate(&self) -> Result<PlanValidity, PayloadError> {
        const P: &str = "plan";
        check_layout(&self.header, PayloadKind::Plan)?;
        let validity = PlanValidity::from_code(self.validity)?;
        if validity == PlanValidity::Invalid {
            return Ok(validity);
        }
        let n = self.n_samples as usize;
        if n == 0 || n > PLAN_SAMPLES {
            return Err(PayloadError::OutOfRange {
                payload: P,
                field: "n_samples",
                value: n as f64,
                rule: "1 ..= PLAN_SAMPLES (512) for a usable plan",
            });
        }
        finite(
            P,
            &[
                ("u_ff_a", self.u_ff_a),
                ("predicted_apex_m", self.predicted_apex_m),
                ("h_des_m", self.h_des_m),
                ("ground_m", self.ground_m),
                ("dt_s", self.dt_s),
                ("gamma_n_per_a", self.gamma_n_per_a),
                ("b1_n_s_per_m", self.b1_n_s_per_m),
                ("f1_n", self.f1_n),
                ("k_n_per_m", self.k_n_per_m),
            ],
        )?;
        if self.dt_s <= 0.0 {
            return Err(PayloadError::OutOfRange {
                payload: P,
                field: "dt_s",
                value: self.dt_s,
                rule: "> 0",
            });
        }
        for s in &self.samples[..n] {
            finite(P, &s.fields())?;
        }
        Ok(validity)
    }
}

/// hopper/command request.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_CommandRequest")
)]
#[repr(C)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CommandRequest {
    #[cfg_attr(feature = "serde", serde(skip, default = "header::<CommandRequest>"))]
    pub header: Header,
    /// Chosen by the sender; echoed in the response.
    pub request_id: u64,
    /// A [`CommandKind`] code.
    pub kind: u32,
    #[cfg_attr(feature = "serde", serde(skip))]
    pub _pad: u32,
    /// The desired apex height (world frame) for [`CommandKind::SetApex`], else 0.
    pub apex_m: f64,
}

impl CommandRequest {
    pub const fn new(request_id: u64, kind: CommandKind, apex_m: f64) -> Self {
        Self {
            header: Header::new(PayloadKind::CommandRequest),
            request_id,
            kind: kind.code(),
            _pad: 0,
            apex_m,
        }
    }

    pub fn validate(&self) -> Result<CommandKind, PayloadError> {
        check_layout(&self.header, PayloadKind::CommandRequest)?;
        let kind = CommandKind::from_code(self.kind)?;
        finite("command request", &[("apex_m", self.apex_m)])?;
        Ok(kind)
    }
}

/// hopper/command response.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_CommandResponse")
)]
#[repr(C)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct CommandResponse {
    #[cfg_attr(feature = "serde", serde(skip, default = "header::<CommandResponse>"))]
    pub header: Header,
    pub request_id: u64,
    /// A [`CommandStatus`] code.
    pub status: u32,
    /// The [`Phase`] after the command.
    pub phase: u32,
    /// The latched [`FaultReason`] code, 0 if none; for `NotReady`, why the inputs are not ready.
    pub fault_reason: u32,
    #[cfg_attr(feature = "serde", serde(skip))]
    pub _pad: u32,
    /// `SetApex`: the band of apex heights (world frame) reachable from the current apex, which
    /// the target must lie in (a refusal names it); 0 and 0 for other commands.
    pub band_min_m: f64,
    pub band_max_m: f64,
}

impl CommandResponse {
    pub const fn new(
        request_id: u64,
        status: CommandStatus,
        phase: Phase,
        fault: Option<FaultReason>,
    ) -> Self {
        Self {
            header: Header::new(PayloadKind::CommandResponse),
            request_id,
            status: status.code(),
            phase: phase.code(),
            fault_reason: match fault {
                Some(r) => r.code(),
                None => 0,
            },
            _pad: 0,
            band_min_m: 0.0,
            band_max_m: 0.0,
        }
    }

    /// The response with the reachable band `[min, max]` (m) of a `SetApex`.
    pub const fn with_band(mut self, min_m: f64, max_m: f64) -> Self {
        self.band_min_m = min_m;
        self.band_max_m = max_m;
        self
    }

    pub fn validate(&self) -> Result<(CommandStatus, Phase, Option<FaultReason>), PayloadError> {
        check_layout(&self.header, PayloadKind::CommandResponse)?;
        finite(
            "command response",
            &[
                ("band_min_m", self.band_min_m),
                ("band_max_m", self.band_max_m),
            ],
        )?;
        let status = CommandStatus::from_code(self.status)?;
        let phase = Phase::from_code(self.phase)?;
        let fault = match self.fault_reason {
            0 => None,
            code => Some(FaultReason::from_code(code)?),
        };
        Ok((status, phase, fault))
    }
}

/// Width of one wake-up latency bin.
pub const LATENCY_BIN_S: f64 = 1e-6;
/// 1 µs bins covering [0, 1 ms); later wake-ups go to the overflow count.
pub const LATENCY_BINS: usize = 1000;

/// hopper/stats: cumulative counters since hopperd started, published every second.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_Stats")
)]
#[repr(C)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Stats {
    #[cfg_attr(feature = "serde", serde(skip, default = "header::<Stats>"))]
    pub header: Header,
    pub t_s: f64,
    pub cycles: u64,
    pub deadline_misses: u64,
    /// Bin i counts wake-ups late by [i, i+1) µs.
    #[cfg_attr(feature = "serde", serde(with = "crate::serde_fields::used_prefix"))]
    pub latency_bins: [u64; LATENCY_BINS],
    /// Wake-ups late by 1 ms or more.
    pub latency_overflow: u64,
    pub latency_max_s: f64,
    /// Time from wake-up to the end of the cycle's work.
    pub compute_last_s: f64,
    pub compute_max_s: f64,
    pub compute_sum_s: f64,
    pub can_rx_frames: u64,
    pub can_tx_frames: u64,
    pub can_error_frames: u64,
    pub can_lost_frames: u64,
    /// Frames the CANSimple decoder refused.
    pub can_rejected_frames: u64,
    pub plans_applied: u64,
    /// Stances that ran on the fallback current (no valid plan in time).
    pub plan_fallbacks: u64,
    /// Plans received that were not for the stance in progress (late, early, duplicate).
    pub plans_ignored: u64,
    /// Receding FF: plans re-solved during a stance and followed from their `from_cycle` on.
    pub replans_applied: u64,
    /// Receding FF: re-solved plans discarded because they were solved from a cycle no newer
    /// than the plan in force (late, reordered, duplicate).
    pub replans_stale: u64,
    /// Receding FF: re-solves the planner could not make (an `Invalid` answer): the plan in force
    /// was kept.
    pub replans_failed: u64,
    /// From touchdown to the cycle whose command first used the stance's plan (0 when the plan
    /// was in effect in the touchdown cycle itself, as in lock-step), largest and sum over the
    /// plans applied (mean = sum / plans_applied).
    pub plan_latency_max_s: f64,
    pub plan_latency_sum_s: f64,
    /// Faults raised (each reported once on hopper/events).
    pub faults: u64,
    /// Releases skipped after deadline misses (see proc_rt::rt::clock's catch-up policy).
    pub skipped_releases: u64,
    /// Samples hopperd could not hand to its publishing thread (its queue was full).
    pub publish_dropped: u64,
}

impl Stats {
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(PayloadKind::Stats),
            t_s: 0.0,
            cycles: 0,
            deadline_misses: 0,
            latency_bins: [0; LATENCY_BINS],
            latency_overflow: 0,
            latency_max_s: 0.0,
            compute_last_s: 0.0,
            compute_max_s: 0.0,
            compute_sum_s: 0.0,
            can_rx_frames: 0,
            can_tx_frames: 0,
            can_error_frames: 0,
            can_lost_frames: 0,
            can_rejected_frames: 0,
            plans_applied: 0,
            plan_fallbacks: 0,
            plans_ignored: 0,
            replans_applied: 0,
            replans_stale: 0,
            replans_failed: 0,
            plan_latency_max_s: 0.0,
            plan_latency_sum_s: 0.0,
            faults: 0,
            skipped_releases: 0,
            publish_dropped: 0,
        }
    }

    /// Counts one wake-up `latency_s` late (negative: early, counted in bin 0).
    pub fn record_latency(&mut self, latency_s: f64) {
        let bin = (latency_s.max(0.0) / LATENCY_BIN_S) as usize;
        match self.latency_bins.get_mut(bin) {
            Some(count) => *count += 1,
            None => self.latency_overflow += 1,
        }
        self.latency_max_s = self.latency_max_s.max(latency_s);
    }

    pub fn validate(&self) -> Result<(), PayloadError> {
        check_layout(&self.header, PayloadKind::Stats)?;
        finite(
            "stats",
            &[
                ("t_s", self.t_s),
                ("latency_max_s", self.latency_max_s),
                ("compute_last_s", self.compute_last_s),
                ("compute_max_s", self.compute_max_s),
                ("compute_sum_s", self.compute_sum_s),
                ("plan_latency_max_s", self.plan_latency_max_s),
                ("plan_latency_sum_s", self.plan_latency_sum_s),
            ],
        )
    }
}

/// hopper/model: hopper-planner's online estimate of the actuator and the leg spring (γ, b1, f1,
/// k), published after
/// every hop and whenever the estimate resets. The planner cannot publish on hopper/events
/// (hopperd's alone, and what its phase machine counts), so a reset's reason and count travel
/// here.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "iceoryx2",
    derive(ZeroCopySend),
    type_name("hopper_ipc_ModelEstimate")
)]
#[repr(C)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ModelEstimate {
    #[cfg_attr(feature = "serde", serde(skip, default = "header::<ModelEstimate>"))]
    pub header: Header,
    /// The newest hopper/state sample the estimate has read: its release time and cycle.
    pub t_s: f64,
    pub cycle: u64,
    /// Hops (apexes after a stance) seen since the planner started.
    pub hops: u64,
    pub gamma_n_per_a: f64,
    pub b1_n_s_per_m: f64,
    pub f1_n: f64,
    /// The leg spring's rate (layout 7 on).
    pub k_n_per_m: f64,
    /// Their standard deviations, from the estimate's covariance (the confidence).
    pub gamma_std_n_per_a: f64,
    pub b1_std_n_s_per_m: f64,
    pub f1_std_n: f64,
    pub k_std_n_per_m: f64,
    /// State samples regressed, and skipped as bad (refused by `validate`, NaN, out of range).
    pub samples_used: u64,
    pub samples_skipped: u64,
    /// Windows of samples folded into the estimate since the last reset, and not folded in:
    /// dropped unexcited or refused as inconsistent (their own solution far outside the
    /// bounds: control::identify's `windows_refused`).
    pub windows: u64,
    pub windows_dropped: u64,
    /// Times the estimate went back to the config's values, and why the last time.
    pub resets: u64,
    /// A [`ModelResetReason`] code.
    pub reset_reason: u32,
    /// For `OutOfBounds`: which parameter (0 γ, 1 b1, 2 f1, 3 k); else 0.
    pub reset_param: u32,
    /// For `OutOfBounds`: the unprojected estimate that left the bounds; else 0.
    pub reset_value: f64,
    /// A [`BeliefSource`] code: where the starting belief came from.
    pub source: u32,
    /// 1 when the estimator runs (`hopper-planner --identify on`), 0 when the belief is fixed.
    pub identifying: u32,
}

impl ModelEstimate {
    pub const fn zeroed() -> Self {
        Self {
            header: Header::new(PayloadKind::Model),
            t_s: 0.0,
            cycle: 0,
            hops: 0,
            gamma_n_per_a: 0.0,
            b1_n_s_per_m: 0.0,
            f1_n: 0.0,
            k_n_per_m: 0.0,
            gamma_std_n_per_a: 0.0,
            b1_std_n_s_per_m: 0.0,
            f1_std_n: 0.0,
            k_std_n_per_m: 0.0,
            samples_used: 0,
            samples_skipped: 0,
            windows: 0,
            windows_dropped: 0,
            resets: 0,
            reset_reason: ModelResetReason::None.code(),
            reset_param: 0,
            reset_value: 0.0,
            source: BeliefSource::Config.code(),
            identifying: 0,
        }
    }

    /// Layout, codes, finiteness; deviations non-negative. Returns the reset reason (None: no
    /// reset yet) and the belief's source.
    pub fn validate(&self) -> Result<(Option<ModelResetReason>, BeliefSource), PayloadError> {
        const P: &str = "model estimate";
        check_layout(&self.header, PayloadKind::Model)?;
        let reason = ModelResetReason::from_code(self.reset_reason)?;
        let source = BeliefSource::from_code(self.source)?;
        finite(
            P,
            &[
                ("t_s", self.t_s),
                ("gamma_n_per_a", self.gamma_n_per_a),
                ("b1_n_s_per_m", self.b1_n_s_per_m),
                ("f1_n", self.f1_n),
                ("k_n_per_m", self.k_n_per_m),
                ("gamma_std_n_per_a", self.gamma_std_n_per_a),
                ("b1_std_n_s_per_m", self.b1_std_n_s_per_m),
                ("f1_std_n", self.f1_std_n),
                ("k_std_n_per_m", self.k_std_n_per_m),
                ("reset_value", self.reset_value),
            ],
        )?;
        let stds = [
            ("gamma_std_n_per_a", self.gamma_std_n_per_a),
            ("b1_std_n_s_per_m", self.b1_std_n_s_per_m),
            ("f1_std_n", self.f1_std_n),
            ("k_std_n_per_m", self.k_std_n_per_m),
        ];
        if let Some(&(field, value)) = stds.iter().find(|(_, v)| *v < 0.0) {
            return Err(PayloadError::OutOfRange {
                payload: P,
                field,
                value,
                rule: ">= 0",
            });
        }
        if self.identifying > 1 || self.reset_param > 3 {
            return Err(PayloadError::OutOfRange {
                payload: P,
                field: if self.identifying > 1 {
                    "identifying"
                } else {
                    "reset_param"
                },
                value: f64::from(self.identifying.max(self.reset_param)),
                rule: "identifying 0 or 1, reset_param 0..=3",
            });
        }
        let reason = (reason != ModelResetReason::None).then_some(reason);
        Ok((reason, source))
    }
}

// The layout, fixed at compile time: a change here is a change of LAYOUT_VERSION. Each size is the
// sum of its fields (no padding: every field is placed at a multiple of its own alignment).
const _: () = {
    use core::mem::{align_of, size_of};
    // 2 × u32
    assert!(size_of::<Header>() == 8 && align_of::<Header>() == 4);
    // header 8 + cycle 8 + t 8 + phase,flags 2×4 + stance_id 8 + 6 state f64 + 3 currents + latency
    // + apex target + the planar θ, θ̇, x, ẋ and hip torque + the plan's start cycle + the
    // modelled actuator current + La and L as read + the last cycle's command as sent + Iq
    assert!(
        size_of::<StateSample>()
            == 8 + 8 + 8 + 8 + 8 + 6 * 8 + 3 * 8 + 8 + 8 + 5 * 8 + 8 + 8 + 2 * 8 + 8 + 8
    );
    // header + cycle + t + stance_id + 4 × u32 + value
    assert!(size_of::<Event>() == 8 + 8 + 8 + 8 + 4 * 4 + 8);
    assert!(size_of::<RefSample>() == 7 * 8);
    // header + stance_id + 5 f64 + 2 u32 + from_cycle + 4 parameters + the table
    assert!(size_of::<Plan>() == 8 + 8 + 5 * 8 + 2 * 4 + 8 + 4 * 8 + PLAN_SAMPLES * 7 * 8);
    // header + t, cycle, hops + 4 parameters + 4 deviations + 5 counters + 2 u32 + value + 2 u32
    assert!(size_of::<ModelEstimate>() == 8 + 3 * 8 + 4 * 8 + 4 * 8 + 5 * 8 + 2 * 4 + 8 + 2 * 4);
    assert!(align_of::<ModelEstimate>() == 8);
    assert!(size_of::<CommandRequest>() == 8 + 8 + 2 * 4 + 8);
    // header + request id + 4 × u32 + the band
    assert!(size_of::<CommandResponse>() == 8 + 8 + 4 * 4 + 2 * 8);
    // header + t,cycles,misses + bins + overflow + max + 3 compute + 7 counters + plans_ignored
    // + 3 replan counters + 2 plan latencies + faults, skipped releases, dropped
    assert!(
        size_of::<Stats>()
            == 8 + 3 * 8 + LATENCY_BINS * 8 + 8 + 8 + 3 * 8 + 7 * 8 + 8 + 3 * 8 + 2 * 8 + 3 * 8
    );
    assert!(align_of::<StateSample>() == 8 && align_of::<Plan>() == 8 && align_of::<Stats>() == 8);
    assert!(align_of::<Event>() == 8 && align_of::<CommandRequest>() == 8);
    assert!(align_of::<CommandResponse>() == 8);
};
