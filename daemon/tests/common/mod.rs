//! A scripted bus for the cycle tests: the frames the three encoder nodes would send for a state.
#![allow(dead_code, clippy::unwrap_used)] // shared by several test binaries; tests may unwrap

use can_driver::CanFrame;
use can_driver::cansimple::Message;
use can_driver::layout::CanLayout;
use control::HopperConfig;
use control::controller::{Controller, controller_for};
use control::plan_table::fill_plan;
use control::stance::StanceState;
use daemon::cycle::{Cycle, CycleInputs, CycleOutput};
use ipc_types::{CommandRequest, Plan, StateSample};
use stack_config::{DEFAULT_HOPPERD_TOML, DaemonConfig};

/// The measured state in model units.
#[derive(Debug, Clone, Copy, Default)]
pub struct Truth {
    pub la_m: f64,
    pub dla_m_per_s: f64,
    pub compression_m: f64,
    pub dcompression_m_per_s: f64,
    pub y_m: f64,
    pub dy_m_per_s: f64,
}

pub struct Rig {
    pub layout: CanLayout,
    pub cfg: DaemonConfig,
    pub model: HopperConfig,
    pub cycle: Cycle,
    pub frames: [CanFrame; 3],
    /// Which of actuator, leg, body send this cycle.
    pub sending: [bool; 3],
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
    pub fn new(edit: impl Fn(&mut DaemonConfig)) -> Self {
        let layout = CanLayout::embedded().unwrap();
        let mut cfg = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "test").unwrap();
        edit(&mut cfg);
        let model = HopperConfig::HOPPER_C;
        let cycle = Cycle::new(&cfg, &model, &layout).unwrap();
        let zero = CanFrame::new(0, &[]).unwrap();
        Self {
            layout,
            cfg,
            model,
            cycle,
            frames: [zero; 3],
            sending: [true; 3],
            t_s: 0.0,
        }
    }

    /// Writes the frames for `x` (no allocation).
    pub fn measure(&mut self, x: &Truth) {
        let l = &self.layout;
        self.frames = [
            frame(
                l.actuator.units().unwrap(),
                l.actuator.node_id,
                x.la_m,
                x.dla_m_per_s,
            ),
            frame(
                l.leg_encoder.units().unwrap(),
                l.leg_encoder.node_id,
                x.compression_m,
                x.dcompression_m_per_s,
            ),
            frame(
                l.body_encoder.units().unwrap(),
                l.body_encoder.node_id,
                x.y_m,
                x.dy_m_per_s,
            ),
        ];
    }

    /// One cycle: the frames of `x` (from the nodes that are sending), then the step.
    pub fn step_with(&mut self, x: &Truth, inputs: CycleInputs<'_>) -> CycleOutput {
        self.measure(x);
        for i in 0..3 {
            if self.sending[i] {
                let f = self.frames[i];
                self.cycle.on_frame(&f).unwrap();
            }
        }
        self.t_s += self.cfg.rt.period_s;
        self.cycle.step(&CycleInputs {
            t_s: self.t_s,
            ..inputs
        })
    }

    pub fn step(&mut self, x: &Truth) -> CycleOutput {
        self.step_with(x, CycleInputs::default())
    }

    /// One cycle with the command `c`.
    pub fn step_commanded(&mut self, x: &Truth, c: &CommandRequest) -> CycleOutput {
        self.step_with(
            x,
            CycleInputs {
                command: Some(c),
                ..CycleInputs::default()
            },
        )
    }

    /// One cycle with the plan `p`.
    pub fn step_planned(&mut self, x: &Truth, p: &Plan) -> CycleOutput {
        self.step_with(
            x,
            CycleInputs {
                plan: Some(p),
                ..CycleInputs::default()
            },
        )
    }

    /// The stance controller hopperd runs, and a plan for stance `stance_id` made with it: from
    /// a touchdown at L0 falling at 1.4 m/s, towards a 0.7 m apex.
    pub fn plan(&self, stance_id: u64) -> (Controller, Box<Plan>) {
        let ctl = controller_for(
            self.cfg.controller_kind(),
            &self.model,
            self.cfg.current_limits(),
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
        fill_plan(&ff, stance_id, self.cfg.rt.period_s, &mut p).unwrap();
        (ctl, p)
    }
}

/// The stance state a sample carries.
pub fn stance_state(s: &StateSample) -> StanceState {
    StanceState {
        la_m: s.la_m,
        l_m: s.l_m,
        dla_m_per_s: s.dla_m_per_s,
        dl_m_per_s: s.dl_m_per_s,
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
