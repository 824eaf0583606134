//! A scripted bus for the planar cycle tests: the frames the five encoder nodes of
//! config/can-2d.toml would send for a planar state.
#![allow(dead_code, clippy::unwrap_used)] // shared by two test binaries; tests may unwrap

use can_driver::CanFrame;
use can_driver::cansimple::Message;
use can_driver::layout::CanLayout;
use can_driver::units::AxisUnits;
use control::HopperConfig;
use daemon::cycle::{Cycle, CycleInputs, CycleOutput};
use ipc_types::{CommandKind, CommandRequest};
use stack_config::{DEFAULT_HOPPERD_TOML, DaemonConfig};

const CAN_2D: &str = include_str!("../../../config/can-2d.toml");

/// The measured planar state.
#[derive(Debug, Clone, Copy, Default)]
pub struct Truth2d {
    pub la_m: f64,
    pub compression_m: f64,
    pub dcompression_m_per_s: f64,
    pub y_m: f64,
    pub dy_m_per_s: f64,
    pub theta_rad: f64,
    pub dtheta_rad_per_s: f64,
    pub x_m: f64,
    pub dx_m_per_s: f64,
}

pub struct Rig2d {
    pub layout: CanLayout,
    pub cfg: DaemonConfig,
    pub cycle: Cycle,
    pub cycles: u64,
    /// Whether the leg-angle axis and the boom send.
    pub planar_nodes_send: bool,
}

fn frame(units: AxisUnits, node: u8, x: f64, v: f64) -> CanFrame {
    Message::EncoderEstimates {
        pos_rev: units.rev_from_m(x) as f32,
        vel_rev_s: units.rev_per_s_from_m_per_s(v) as f32,
    }
    .encode(node)
    .unwrap()
}

impl Rig2d {
    pub fn new() -> Self {
        let layout = CanLayout::from_toml_str(CAN_2D, "can-2d").unwrap();
        let cfg = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "test").unwrap();
        let cycle = Cycle::new_planar(&cfg, &HopperConfig::HOPPER_2D, &layout).unwrap();
        Self {
            layout,
            cfg,
            cycle,
            cycles: 0,
            planar_nodes_send: true,
        }
    }

    pub fn step(&mut self, x: &Truth2d, inputs: CycleInputs<'_>) -> CycleOutput {
        let l = &self.layout;
        let (a, b) = (l.leg_angle.unwrap(), l.boom_encoder.unwrap());
        let mut frames = [
            frame(l.actuator.units().unwrap(), l.actuator.node_id, x.la_m, 0.0),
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
            frame(
                a.units().unwrap(),
                a.node_id,
                x.theta_rad,
                x.dtheta_rad_per_s,
            ),
            frame(b.units().unwrap(), b.node_id, x.x_m, x.dx_m_per_s),
        ]
        .into_iter();
        let n = if self.planar_nodes_send { 5 } else { 3 };
        for f in frames.by_ref().take(n) {
            self.cycle.on_frame(&f).unwrap();
        }
        self.cycles += 1;
        self.cycle.step(&CycleInputs {
            t_s: self.cycles as f64 * self.cfg.rt.period_s,
            ..inputs
        })
    }
}

pub fn flight(theta_rad: f64, dx_m_per_s: f64) -> Truth2d {
    Truth2d {
        y_m: 0.634,
        dy_m_per_s: -0.5,
        theta_rad,
        dtheta_rad_per_s: 0.3,
        x_m: 1.25,
        dx_m_per_s,
        ..Truth2d::default()
    }
}

pub fn arm() -> CommandRequest {
    CommandRequest::new(1, CommandKind::Arm, 0.0)
}

pub fn with_command(c: &CommandRequest) -> CycleInputs<'_> {
    CycleInputs {
        command: Some(c),
        ..CycleInputs::default()
    }
}
