//! What the emulator's unit tests share: a plant, the embedded layouts, frames and decoding.

#![allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report

use can_driver::BusEvent;
use can_driver::cansimple::{Message, axis_state, decode};
use can_driver::layout::CanLayout;
use control::{HopperConfig, ModelParams};

use crate::emulator::{Emulator, EmulatorConfig, Handled, Outbox};
use crate::{PlanarStart, Plant, Terrain};

const APEX_M: f64 = 0.62;

pub(crate) fn plant() -> Plant {
    Plant::new(
        ModelParams::HOPPER_C,
        Terrain::new(7, 0.01).unwrap(),
        APEX_M,
    )
    .unwrap()
}

pub(crate) fn config() -> EmulatorConfig {
    EmulatorConfig {
        layout: CanLayout::embedded().unwrap(),
        params: ModelParams::HOPPER_C,
        limits: HopperConfig::HOPPER_C.limits,
    }
}

pub(crate) fn emulator() -> Emulator {
    Emulator::new(plant(), &config()).unwrap()
}

pub(crate) fn frame(node: u8, msg: Message) -> BusEvent {
    BusEvent::Frame(msg.encode(node).unwrap())
}

pub(crate) fn arm(emu: &mut Emulator) {
    let state = axis_state::CLOSED_LOOP_CONTROL;
    assert_eq!(
        emu.handle(&frame(1, Message::SetAxisState { state })),
        Handled::Applied
    );
}

/// (node, message) of every frame in the outbox.
pub(crate) fn decoded(out: &Outbox) -> Vec<(u8, Message)> {
    out.frames().map(|f| decode(f).unwrap()).collect()
}

pub(crate) fn planar_layout() -> CanLayout {
    CanLayout::from_toml_str(include_str!("../../../config/can-2d.toml"), "can-2d").unwrap()
}

pub(crate) fn planar_plant() -> Plant {
    let start = PlanarStart {
        apex_m: APEX_M,
        dx_m_per_s: 0.66,
        theta_rad: -0.08,
    };
    let params = control::planar::PlanarParams::HOPPER_2D;
    Plant::planar(params, Terrain::new(7, 0.01).unwrap(), start).unwrap()
}
