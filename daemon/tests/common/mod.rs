//! A scripted bus for the cycle tests: the frames the encoder nodes would send for a state (the
//! three of config/can.toml for the 1D robot, the five of config/can-2d.toml for the planar one).
#![allow(dead_code, clippy::unwrap_used)] // shared by several test binaries; tests may unwrap

use can_driver::CanFrame;
use can_driver::cansimple::Message;
use can_driver::layout::CanLayout;
use control::HopperConfig;
use control::controller::{Controller, controller_with_loop_for};
use control::plan_table::fill_plan;
use control::stance::StanceState;
use daemon::cycle::{Cycle, CycleInputs, CycleOutput};
use ipc_types::{CommandKind, CommandRequest, Plan};
use stack_config::{DEFAULT_HOPPERD_TOML, DaemonConfig};

const CAN_2D: &str = include_str!("../../../config/can-2d.toml");

/// The measured state in model units (the leg angle and the boom's x only on the planar robot).
#[derive(Debug, Clone, Copy, Default)]
pub struct Truth {
    pub la_m: f64,
    pub dla_m_per_s: f64,
    pub compression_m: f64,
    pub dcompression_m_per_s: f64,
    pub y_m: f64,
    pub dy_m_per_s: f64,
    pub theta_rad: f64,
    pub dtheta_rad_per_s: f64,
    pub x_m: f64,
    pub dx_m_per_s: f64,
}

pub struct Rig {
    pub layout: CanLayout,
    pub cfg: DaemonConfig,
    pub model: HopperConfig,
    pub cycle: Cycle,
    pub frames: [CanFrame; 5],
    /// How many nodes the robot has: 3 (1D) or 5 (planar: also the leg-angle axis and the boom).
    pub nodes: usize,
    /// Which of actuator, leg, body, leg-angle axis, boom send this cycle.
    pub sending: [bool; 5],
    /// The drives (the actuator, the planar robot's leg-angle axis) send a heartbeat every
    /// cycle, reporting closed loop when the last cycle enabled them and idle otherwise, and
    /// `heartbeat_error`.
    pub heartbeats: bool,
    pub heartbeat_error: u32,
    drives_on: bool,
    pub t_s: f64,
}

fn frame(units: can_driver::units::AxisUnits, node: u8, x_m: f64, v: f64) -> CanFrame {
    Message::EncoderEstimates {
        pos_rev: units.rev_from_m(x_m) as f32,
        vel_rev_s: units.rev_per_s_from_m_per_s(v) as f32,
    }
    .encode(node)
    .unwrap()
}

impl Rig {
    /// The 1D robot (config/can.toml, config/hopper-c.toml), with `edit` applied to the default
    /// hopperd config with its observer off.
    pub fn new(edit: impl Fn(&mut DaemonConfig)) -> Self {
        let layout = CanLayout::embedded().unwrap();
        Self::build(layout, HopperConfig::HOPPER_C, edit)
    }

    /// The planar robot (config/can-2d.toml, config/hopper-2d.toml) on the default hopperd config.
    pub fn planar() -> Self {
        let layout = CanLayout::from_toml_str(CAN_2D, "can-2d").unwrap();
        Self::build(layout, HopperConfig::HOPPER_2D, |_| {})
    }

    fn build(layout: CanLayout, model: HopperConfig, edit: impl Fn(&mut DaemonConfig)) -> Self {
        let mut cfg = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "test").unwrap();
        // The scripted states jump from one cycle to the next, as no robot moves: the state
        // observer would take them for divergence. Its own tests switch it on.
        cfg.observer.enabled = false;
        edit(&mut cfg);
        let cycle = Cycle::new(&cfg, &model, &layout).unwrap();
        let zero = CanFrame::new(0, &[]).unwrap();
        Self {
            layout,
            cfg,
            nodes: if model.planar.is_some() { 5 } else { 3 },
            model,
            cycle,
            frames: [zero; 5],
            sending: [true; 5],
            heartbeats: true,
            heartbeat_error: 0,
            drives_on: false,
            t_s: 0.0,
        }
    }

    /// The drives' heartbeats of this cycle (no allocation).
    fn feed_heartbeats(&mut self) {
        let state = if self.drives_on { 8 } else { 1 };
        let hb = Message::Heartbeat {
            axis_error: self.heartbeat_error,
            axis_state: state,
            procedure_result: 0,
            trajectory_done: 0,
        };
        let ids = [
            Some(self.layout.actuator.node_id),
            self.layout.leg_angle.map(|a| a.node_id),
        ];
        for id in ids
            .into_iter()
            .flatten()
            .take(if self.nodes == 5 { 2 } else { 1 })
        {
            self.cycle.on_frame(&hb.encode(id).unwrap()).unwrap();
        }
    }

    /// Whether the planar robot's leg-angle axis and boom send.
    pub fn planar_nodes_send(&mut self, send: bool) {
        self.sending[3] = send;
        self.sending[4] = send;
    }

    /// Writes the frames for `x` (no allocation).
    pub fn measure(&mut self, x: &Truth) {
        let l = &self.layout;
        let (act, leg, body) = (&l.actuator, &l.leg_encoder, &l.body_encoder);
        self.frames[0] = frame(act.units().unwrap(), act.node_id, x.la_m, x.dla_m_per_s);
        self.frames[1] = frame(
            leg.units().unwrap(),
            leg.node_id,
            x.compression_m,
            x.dcompression_m_per_s,
        );
        self.frames[2] = frame(body.units().unwrap(), body.node_id, x.y_m, x.dy_m_per_s);
        if let (Some(a), Some(b)) = (&l.leg_angle, &l.boom_encoder) {
            self.frames[3] = frame(
                a.units().unwrap(),
                a.node_id,
                x.theta_rad,
                x.dtheta_rad_per_s,
            );
            self.frames[4] = frame(b.units().unwrap(), b.node_id, x.x_m, x.dx_m_per_s);
        }
    }

    /// One cycle: the frames of `x` (from the nodes that are sending) and the heartbeats, then
    /// the step.
    pub fn step_with(&mut self, x: &Truth, inputs: CycleInputs<'_>) -> CycleOutput {
        self.measure(x);
        for i in 0..self.nodes {
            if self.sending[i] {
                let f = self.frames[i];
                self.cycle.on_frame(&f).unwrap();
            }
        }
        if self.heartbeats {
            self.feed_heartbeats();
        }
        self.t_s += self.cfg.rt.period_s;
        let out = self.cycle.step(&CycleInputs {
            t_s: self.t_s,
            ..inputs
        });
        self.drives_on = out.drives_enabled;
        out
    }

    /// Arms (the command in the first cycle) and steps in flight at `x` until the drives have
    /// confirmed closed loop and the phase is flight; the outputs of those cycles.
    pub fn arm_and_fly(&mut self, x: &Truth) -> Vec<CycleOutput> {
        let arm = arm();
        let mut outs = vec![self.step_with(x, with_command(&arm))];
        while outs.len() < 10 && outs.last().unwrap().state.phase != ipc_types::Phase::Flight.code()
        {
            outs.push(self.step(x));
        }
        outs
    }

    pub fn step(&mut self, x: &Truth) -> CycleOutput {
        self.step_with(x, CycleInputs::default())
    }

    /// The stance controller hopperd runs, and a plan for stance `stance_id` made with it: from
    /// a touchdown at L0 falling at 1.4 m/s, towards a 0.7 m apex.
    pub fn plan(&self, stance_id: u64) -> (Controller, Box<Plan>) {
        let ctl = controller_with_loop_for(
            self.cfg.controller.kind,
            &self.model,
            self.cfg.current_limits(),
            &self.cfg.current_loop(),
        )
        .unwrap();
        let td = StanceState {
            la_m: 0.0,
            l_m: self.model.model.l0_m,
            dla_m_per_s: 0.0,
            dl_m_per_s: -1.4,
        };
        let ff = ctl.on_touchdown(&td, 0.0, 0.7).unwrap();
        let mut p = Box::new(Plan::zeroed());
        fill_plan(
            &ff,
            &self.model.model,
            stance_id,
            self.cfg.rt.period_s,
            &mut p,
        )
        .unwrap();
        (ctl, p)
    }
}

/// In the air, 10 cm above the ground, falling at `dy`.
pub fn in_flight(dy_m_per_s: f64) -> Truth {
    Truth {
        y_m: 0.634,
        dy_m_per_s,
        ..Truth::default()
    }
}

/// On the ground with the leg compressed by `c`.
pub fn in_stance(c: f64) -> Truth {
    Truth {
        compression_m: c,
        y_m: 0.534 - c,
        la_m: 0.01,
        ..Truth::default()
    }
}

/// The planar robot in flight, 10 cm up and falling at 0.5 m/s, at leg angle `theta_rad` (turning
/// at 0.3 rad/s) and moving forward at `dx_m_per_s`.
pub fn planar_flight(theta_rad: f64, dx_m_per_s: f64) -> Truth {
    Truth {
        y_m: 0.634,
        dy_m_per_s: -0.5,
        theta_rad,
        dtheta_rad_per_s: 0.3,
        x_m: 1.25,
        dx_m_per_s,
        ..Truth::default()
    }
}

pub fn arm() -> CommandRequest {
    CommandRequest::new(1, CommandKind::Arm, 0.0)
}

/// A cycle's inputs with the command `c`.
pub fn with_command(c: &CommandRequest) -> CycleInputs<'_> {
    CycleInputs {
        command: Some(c),
        ..CycleInputs::default()
    }
}

/// A cycle's inputs with the plan `p`.
pub fn with_plan(p: &Plan) -> CycleInputs<'_> {
    CycleInputs {
        plan: Some(p),
        ..CycleInputs::default()
    }
}
