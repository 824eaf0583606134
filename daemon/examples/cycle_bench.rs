//! Benchmark of one control cycle's compute (frames in → `Cycle::step` → output), FF+EFL with
//! the fourth- and the fifth-order EFL, over scripted hops, without and with the state observer (`[observer]`; its divergence bound out of
//! reach, the scripted hops jump as no robot does), in the same run. Prints the median and tail
//! percentiles; not a test (COMMON.md: no timed tests).
//!
//! `cargo run --release -p daemon --example cycle_bench [cycles]`

use can_driver::cansimple::Message;
use can_driver::layout::CanLayout;
use control::HopperConfig;
use control::controller::controller_for;
use control::plan_table::fill_plan;
use control::stance::StanceState;
use daemon::cycle::{Cycle, CycleInputs};
use ipc_types::{CommandKind, CommandRequest, Plan};
use stack_config::{DEFAULT_HOPPERD_TOML, DaemonConfig};
use std::time::Instant;

const HOP: u64 = 400;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cycles: u64 = match std::env::args().nth(1) {
        Some(a) => a
            .parse()
            .map_err(|e| format!("cycles must be a whole number, got {a:?}: {e}"))?,
        None => 200_000,
    };
    let layout = CanLayout::embedded()?;
    let mut cfg = DaemonConfig::from_toml_str(DEFAULT_HOPPERD_TOML, "embedded hopperd.toml")?;
    cfg.observer.innovation_max_m = 1e3;
    // The paper's fourth-order EFL and the fifth (the default) side by side in one run.
    for order in [4, 5] {
        cfg.controller.efl_order = Some(order);
        for on in [false, true] {
            cfg.observer.enabled = on;
            println!(
                "efl order {order}, observer {}:",
                if on { "on" } else { "off" }
            );
            bench(&cfg, &layout, cycles)?;
        }
    }
    Ok(())
}

fn bench(
    cfg: &DaemonConfig,
    layout: &CanLayout,
    cycles: u64,
) -> Result<(), Box<dyn std::error::Error>> {
    let model = HopperConfig::HOPPER_C;
    let mut cycle = Cycle::new(cfg, &model, layout)?;
    let ctl = controller_for(cfg.controller.kind, &model, cfg.current_limits())?;
    let td = StanceState {
        la_m: 0.0,
        l_m: model.model.l0_m,
        dla_m_per_s: 0.0,
        dl_m_per_s: -1.4,
    };
    let ff = ctl.on_touchdown(&td, 0.0, 0.7)?;
    let mut plan = Box::new(Plan::zeroed());
    let units = [
        layout.actuator.units()?,
        layout.leg_encoder.units()?,
        layout.body_encoder.units()?,
    ];
    let nodes = [
        layout.actuator.node_id,
        layout.leg_encoder.node_id,
        layout.body_encoder.node_id,
    ];
    let arm = CommandRequest::new(1, CommandKind::Arm, 0.0);
    // The actuator's heartbeat every cycle, closed loop once enabled (hopperd arms on it).
    let mut drives_on = false;
    let mut times_s = Vec::with_capacity(cycles as usize);
    let mut stance_s = Vec::with_capacity(cycles as usize);
    for k in 0..cycles {
        let i = k % HOP;
        // Stance for i in 100..300 (compression a half sine of 3 cm), flight otherwise.
        let (la, c, dy) = if (100..300).contains(&i) {
            let s = ff.reference_state_at((i - 100) as f64 * 1e-3);
            (
                s.la_m,
                0.03 * ((i - 100) as f64 * std::f64::consts::PI / 200.0).sin(),
                0.0,
            )
        } else {
            (
                0.0,
                0.0,
                if i >= 300 {
                    1.0 - (i - 300) as f64 * 0.02
                } else {
                    -(i as f64) * 0.01
                },
            )
        };
        let values = [(la, 0.0), (c, 0.0), (0.6, dy)];
        let mut frames = [None; 3];
        for j in 0..3 {
            let m = Message::EncoderEstimates {
                pos_rev: units[j].rev_from_m(values[j].0) as f32,
                vel_rev_s: units[j].rev_per_s_from_m_per_s(values[j].1) as f32,
            };
            frames[j] = Some(m.encode(nodes[j])?);
        }
        let stance_id = k / HOP + 1;
        let with_plan = i == 106;
        if with_plan {
            fill_plan(&ff, &model.model, stance_id, cfg.rt.period_s, &mut plan)?;
        }
        let inputs = CycleInputs {
            t_s: k as f64 * cfg.rt.period_s,
            command: (k == 0).then_some(&arm),
            plan: with_plan.then_some(&*plan),
            ..CycleInputs::default()
        };
        let heartbeat = Message::Heartbeat {
            axis_error: 0,
            axis_state: if drives_on { 8 } else { 1 },
            procedure_result: 0,
            trajectory_done: 0,
        }
        .encode(layout.actuator.node_id)?;
        let start = Instant::now();
        for f in frames.iter().flatten() {
            let _ = cycle.on_frame(f);
        }
        let _ = cycle.on_frame(&heartbeat);
        let out = cycle.step(&inputs);
        drives_on = out.drives_enabled;
        let dt_s = start.elapsed().as_secs_f64();
        times_s.push(dt_s);
        if out.state.phase == ipc_types::Phase::Stance.code() {
            stance_s.push(dt_s);
        }
        std::hint::black_box(out);
    }
    let c = cycle.counters();
    for (what, mut t) in [("all cycles", times_s), ("stance cycles", stance_s)] {
        if t.is_empty() {
            println!("  cycle compute, {what}: none");
            continue;
        }
        t.sort_by(f64::total_cmp);
        let q = |p: f64| t[((t.len() - 1) as f64 * p) as usize] * 1e6;
        println!(
            "  cycle compute, {what} ({}): p50 {:.2} µs, p99 {:.2} µs, p99.9 {:.2} µs, max {:.2} µs",
            t.len(),
            q(0.5),
            q(0.99),
            q(0.999),
            q(1.0)
        );
    }
    println!(
        "  {} cycles, {} plans applied, {} fallbacks",
        c.cycles, c.plans_applied, c.plan_fallbacks
    );
    Ok(())
}
