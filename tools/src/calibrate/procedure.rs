//! The calibration procedure on the robot standing at rest on its foot, and the arithmetic that
//! turns what it saw into offsets and signs (docs/hardware.md §4 says it for a person).
//!
//! 1. **At rest, healthy** (listen, drive idle): every node heard, no axis error, the actuator
//!    idle, every encoder still (speed below [`REST_SPEED_M_PER_S`], spread below
//!    [`REST_SPREAD_M`]); otherwise refused before anything is armed.
//! 2. **Home.** Armed at 0 A the spring's pre-load (k·c ≈ 50 N on Hopper C) holds the carriage on
//!    its home stop, La = 0 (the stack never drives it backwards: u ≥ 0).
//! 3. **Direction move.** The current ramps to `current_a` (bounded: ≤ [`MAX_CURRENT_A`] and the
//!    configs' limits) and holds: the carriage leaves its stop, the leg extends until the rod sits
//!    on its extension stop (L = L0, compression 0) and the hip rises by the static compression.
//!    Which way each encoder counted gives its sign; the leg at its most extended gives its zero
//!    (compression 0), and the hip at rest its own (ground + L0 − the compression at rest).
//!    A motor that turns the other way
//!    pushes into the stop and nothing moves: the move is tried with the torque reversed.
//! 4. **Back home** at 0 A: the carriage must come back to where it started (a stop, not a
//!    place friction held it): its zero.
//! 5. **Idle**, confirmed by the heartbeat.
//!
//! Consistency checks refuse a result that does not describe the robot: the leg's extension and
//! the hip's rise are the same motion (a wrong lead otherwise), and the carriage must travel
//! beyond the leg's extension (otherwise the leg may not have reached its stop).

use crate::calibrate_cmd::link::{ACTUATOR, BODY, LEG, Link};
use can_driver::layout::CanLayout;

/// An encoder faster than this (model m/s) is not at rest.
pub const REST_SPEED_M_PER_S: f64 = 0.005;
/// ... nor one whose readings spread more than this over the window.
pub const REST_SPREAD_M: f64 = 0.001;
/// The most current `--current-a` may ask for: a direction move, not a hop.
pub const MAX_CURRENT_A: f64 = 5.0;
/// Smaller moves than this say nothing about a direction.
pub const MIN_MOVE_M: f64 = 0.003;
/// The carriage back home within this of where it started.
pub const HOME_REPEAT_M: f64 = 0.001;
/// The leg's extension and the hip's rise may differ by this much (or 20 % of the rise).
pub const RISE_TOLERANCE_M: f64 = 0.002;
/// The damper on the carriage while armed, N·s/m: about critical for the carriage on its spring
/// (2·√(k·m_e) ≈ 260 N·s/m on Hopper C).
pub const CARRIAGE_DAMPING_N_S_PER_M: f64 = 250.0;
/// At the hold the leg must be this still (its spread over the averaging window).
pub const HOLD_SPREAD_M: f64 = 0.002;

/// Phase lengths, in cycles of 1 ms.
const LISTEN_CYCLES: u64 = 500;
const SETTLE_CYCLES: u64 = 400;
const RAMP_CYCLES: u64 = 1200;
const HOLD_CYCLES: u64 = 800;
/// The last cycles of a phase its readings are averaged over.
const AVERAGE_CYCLES: u64 = 100;

/// One node's readings over a window (encoder revolutions).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    pub mean_rev: f64,
    pub min_rev: f64,
    pub max_rev: f64,
    pub max_speed_rev_s: f64,
}

/// The leads of the three nodes (m per rev), the model's L0 and the floor's height, and the
/// carriage damper in the motor's units.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub lead_m_per_rev: [f64; 3],
    pub l0_m: f64,
    pub ground_m: f64,
    /// [`CARRIAGE_DAMPING_N_S_PER_M`] as N·m per rev/s of the motor: b·lead·kt/γ (the sign of
    /// the axis cancels: it turns both the speed and the torque).
    pub damping_nm_per_rev_s: f64,
}

impl Geometry {
    pub fn of(layout: &CanLayout, l0_m: f64, ground_m: f64, gamma_n_per_a: f64) -> Self {
        let a = &layout.actuator;
        Self {
            lead_m_per_rev: [
                a.lead_m_per_rev,
                layout.leg_encoder.lead_m_per_rev,
                layout.body_encoder.lead_m_per_rev,
            ],
            l0_m,
            ground_m,
            damping_nm_per_rev_s: CARRIAGE_DAMPING_N_S_PER_M
                * a.lead_m_per_rev
                * a.torque_constant_nm_per_a
                / gamma_n_per_a,
        }
    }
}

/// What the procedure saw: each node at rest, at the hold, and the carriage back home.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observed {
    pub rest: [Window; 3],
    pub hold: [Window; 3],
    pub home_rev: f64,
    /// The torque sense that moved the carriage: +1 or −1.
    pub torque_sense: f64,
}

/// The result per node: offset and sign, and what the move measured (model metres).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Result3 {
    pub offset_m: [f64; 3],
    pub sign: [i8; 3],
    pub carriage_travel_m: f64,
    pub leg_extension_m: f64,
    pub hip_rise_m: f64,
}

/// Progress lines go here (stderr for a person, nowhere in tests).
pub type Say<'a> = &'a mut dyn FnMut(&str);

/// Averages and spreads of the three nodes over `n` cycles (each node's cycles since its first
/// estimate; none yet: an error).
fn window(link: &mut Link, n: u64) -> Result<[Window; 3], String> {
    let mut w = [Window {
        mean_rev: 0.0,
        min_rev: f64::INFINITY,
        max_rev: f64::NEG_INFINITY,
        max_speed_rev_s: 0.0,
    }; 3];
    let mut sum = [0.0; 3];
    let mut count = [0u64; 3];
    for _ in 0..n {
        link.tick()?;
        for (i, seen) in link.nodes.iter().enumerate() {
            if seen.estimate_cycle.is_none() {
                continue;
            }
            let w = &mut w[i];
            (sum[i], count[i]) = (sum[i] + seen.pos_rev, count[i] + 1);
            w.min_rev = w.min_rev.min(seen.pos_rev);
            w.max_rev = w.max_rev.max(seen.pos_rev);
            w.max_speed_rev_s = w.max_speed_rev_s.max(seen.vel_rev_s.abs());
        }
    }
    for (i, seen) in link.nodes.iter().enumerate() {
        if count[i] == 0 {
            return Err(format!("no encoder estimate from node {}", seen.node_id));
        }
        w[i].mean_rev = sum[i] / count[i] as f64;
    }
    Ok(w)
}

/// Cycles to wait for every node's first estimate and heartbeat before looking at them.
const FIRST_HEARD_CYCLES: u64 = 200;

/// Runs until every node has sent an estimate and a heartbeat (at most `FIRST_HEARD_CYCLES`).
fn until_heard(link: &mut Link) -> Result<(), String> {
    for _ in 0..FIRST_HEARD_CYCLES {
        let heard = link
            .nodes
            .iter()
            .all(|n| n.estimate_cycle.is_some() && n.axis_state.is_some());
        if heard {
            return Ok(());
        }
        link.tick()?;
    }
    Ok(()) // check_at_rest names what is missing
}

/// Step 1: every node healthy and idle, every encoder still. Sends only zero torque.
pub fn check_at_rest(link: &mut Link, g: &Geometry, say: Say) -> Result<[Window; 3], String> {
    until_heard(link)?;
    let w = window(link, LISTEN_CYCLES)?;
    for (i, seen) in link.nodes.iter().enumerate() {
        if seen.axis_state.is_none() {
            return Err(format!(
                "no heartbeat from node {} in {LISTEN_CYCLES} ms (node id, power, wiring?)",
                seen.node_id
            ));
        }
        if seen.estimate_cycle.is_none() {
            return Err(format!("no encoder estimate from node {}", seen.node_id));
        }
        let lead = g.lead_m_per_rev[i];
        let (speed, spread) = (
            lead * w[i].max_speed_rev_s,
            lead * (w[i].max_rev - w[i].min_rev),
        );
        if speed > REST_SPEED_M_PER_S || spread > REST_SPREAD_M {
            return Err(format!(
                "the robot is not at rest: node {} moves ({:.1} mm/s, {:.2} mm over {LISTEN_CYCLES} ms); \
                 stand it on its foot, still, before calibrating",
                seen.node_id,
                speed * 1e3,
                spread * 1e3
            ));
        }
    }
    let a = link.nodes[ACTUATOR];
    if a.axis_state.map(u32::from) != Some(can_driver::cansimple::axis_state::IDLE) {
        return Err(format!(
            "the actuator (node {}) is in axis state {:?}, not idle: another controller has it \
             (stop hopperd first)",
            a.node_id, a.axis_state
        ));
    }
    say("1/5 at rest: every node heard, no axis error, the actuator idle, the encoders still");
    Ok(w)
}

/// Steps 2–4 on an armed link: home, the direction move (reversed if the carriage did not move),
/// back home. Leaves the link armed at zero torque; the caller disarms it.
pub fn measure(
    link: &mut Link,
    g: &Geometry,
    max_torque_nm: f64,
    rest: [Window; 3],
    say: Say,
) -> Result<Observed, String> {
    link.set_torque_nm(0.0);
    link.set_damping(g.damping_nm_per_rev_s, max_torque_nm);
    let home = window(link, SETTLE_CYCLES)?[ACTUATOR];
    say("2/5 armed at 0 A: the pre-load holds the carriage on its home stop");
    let lead = g.lead_m_per_rev[ACTUATOR];
    for sense in [1.0, -1.0] {
        let hold = direction_move(link, sense * max_torque_nm)?;
        let travel_m = lead * (hold[ACTUATOR].mean_rev - home.mean_rev);
        ramp(link, sense * max_torque_nm, 0.0)?;
        let back = window(link, SETTLE_CYCLES)?[ACTUATOR];
        if travel_m.abs() < MIN_MOVE_M {
            say(&format!(
                "3/5 the carriage did not move at {} torque ({:.1} mm){}",
                if sense > 0.0 { "positive" } else { "negative" },
                travel_m * 1e3,
                if sense > 0.0 {
                    ": the motor may turn the other way, trying negative"
                } else {
                    ""
                }
            ));
            continue;
        }
        say(&format!(
            "3/5 direction move: the carriage went {:.1} mm, the leg encoder {:.1} mm, the body encoder {:.1} mm",
            travel_m.abs() * 1e3,
            g.lead_m_per_rev[LEG] * (hold[LEG].mean_rev - rest[LEG].mean_rev).abs() * 1e3,
            g.lead_m_per_rev[BODY] * (hold[BODY].mean_rev - rest[BODY].mean_rev).abs() * 1e3,
        ));
        let leg_spread_m = g.lead_m_per_rev[LEG] * (hold[LEG].max_rev - hold[LEG].min_rev);
        if leg_spread_m > HOLD_SPREAD_M {
            return Err(format!(
                "the robot did not settle at {:.2} N·m: the leg moved {:.2} mm over the last {AVERAGE_CYCLES} ms \
                 of the hold (allowed {} mm); is the floor firm, the robot free on its rail?",
                sense * max_torque_nm,
                leg_spread_m * 1e3,
                HOLD_SPREAD_M * 1e3
            ));
        }
        let repeat_m = lead * (back.mean_rev - home.mean_rev);
        if repeat_m.abs() > HOME_REPEAT_M {
            return Err(format!(
                "the carriage came back {:.2} mm from where it started at 0 A (allowed {} mm): \
                 it was not on its home stop (friction held it?); check the stop and the spring's pre-load",
                repeat_m * 1e3,
                HOME_REPEAT_M * 1e3
            ));
        }
        say("4/5 back at 0 A: the carriage returned to its home stop");
        return Ok(Observed {
            rest,
            hold,
            home_rev: back.mean_rev,
            torque_sense: sense,
        });
    }
    Err(format!(
        "the carriage did not move at ±{max_torque_nm:.3} N·m: the current is too low for the \
         spring's pre-load and friction (raise --current-a), or the carriage is blocked"
    ))
}

/// Ramp to `torque_nm`, hold; the readings at the end of the hold.
fn direction_move(link: &mut Link, torque_nm: f64) -> Result<[Window; 3], String> {
    ramp(link, 0.0, torque_nm)?;
    link.run(HOLD_CYCLES - AVERAGE_CYCLES)?;
    window(link, AVERAGE_CYCLES)
}

fn ramp(link: &mut Link, from_nm: f64, to_nm: f64) -> Result<(), String> {
    for i in 1..=RAMP_CYCLES {
        let f = i as f64 / RAMP_CYCLES as f64;
        link.set_torque_nm(from_nm + f * (to_nm - from_nm));
        link.tick()?;
    }
    Ok(())
}

/// Offsets and signs from what was seen, or why the observation does not describe the robot.
pub fn solve(o: &Observed, g: &Geometry) -> Result<Result3, String> {
    let [la, leg, body] = g.lead_m_per_rev;
    let d_act = o.hold[ACTUATOR].mean_rev - o.home_rev;
    let d_leg = o.hold[LEG].mean_rev - o.rest[LEG].mean_rev;
    let d_body = o.hold[BODY].mean_rev - o.rest[BODY].mean_rev;
    let (travel, extension, rise) = (
        (la * d_act).abs(),
        (leg * d_leg).abs(),
        (body * d_body).abs(),
    );
    if extension < MIN_MOVE_M {
        return Err(format!(
            "the leg encoder moved {:.1} mm: the leg did not extend; the robot must stand on its \
             foot (hanging, its leg is extended already) and the leg encoder be connected",
            extension * 1e3
        ));
    }
    if rise < MIN_MOVE_M {
        return Err(format!(
            "the body encoder moved {:.1} mm while the leg extended {:.1} mm: is the body encoder \
             connected, is the hip free on its rail?",
            rise * 1e3,
            extension * 1e3
        ));
    }
    if (extension - rise).abs() > RISE_TOLERANCE_M.max(0.2 * rise) {
        return Err(format!(
            "the leg extended {:.1} mm but the hip rose {:.1} mm: the same motion, so a lead_m_per_rev \
             in the CAN layout (leg_encoder or body_encoder) is wrong",
            extension * 1e3,
            rise * 1e3
        ));
    }
    if travel < extension + MIN_MOVE_M {
        return Err(format!(
            "the carriage went {:.1} mm, not beyond the leg's extension ({:.1} mm): the leg may not \
             have reached its extension stop; raise --current-a",
            travel * 1e3,
            extension * 1e3
        ));
    }
    // La grows away from the home stop; the compression falls as the leg extends; the hip rises.
    let s_act = d_act.signum();
    let s_leg = -d_leg.signum();
    let s_body = d_body.signum();
    // The leg's zero where it was most extended during the hold (the rod on its stop; a model
    // robot pushed past its weight there lifts off in micro-hops, whose mean is not the stop).
    let hold_leg_rev = if d_leg < 0.0 {
        o.hold[LEG].min_rev
    } else {
        o.hold[LEG].max_rev
    };
    let leg_offset_m = -s_leg * leg * hold_leg_rev;
    // The hip's zero from the rest, where the robot is still: y = ground + L0 − compression.
    let rest_compression_m = s_leg * leg * o.rest[LEG].mean_rev + leg_offset_m;
    let rest_y_m = g.ground_m + g.l0_m - rest_compression_m;
    Ok(Result3 {
        offset_m: [
            -s_act * la * o.home_rev,
            leg_offset_m,
            rest_y_m - s_body * body * o.rest[BODY].mean_rev,
        ],
        sign: [s_act as i8, s_leg as i8, s_body as i8],
        carriage_travel_m: travel,
        leg_extension_m: extension,
        hip_rise_m: rise,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const G: Geometry = Geometry {
        lead_m_per_rev: [0.01, 0.005, 0.05],
        l0_m: 0.534,
        ground_m: 0.0,
        damping_nm_per_rev_s: 0.004,
    };

    fn at(rev: f64) -> Window {
        Window {
            mean_rev: rev,
            min_rev: rev,
            max_rev: rev,
            max_speed_rev_s: 0.0,
        }
    }

    /// A robot whose true zeros and signs are known: rest at compression 13.8 mm, hold at 0.
    fn observed(sign: [f64; 3], offset: [f64; 3], travel_m: f64) -> Observed {
        let rev = |i: usize, x_m: f64| (x_m - offset[i]) / (sign[i] * G.lead_m_per_rev[i]);
        let (rest_y, hold_y) = (G.l0_m - 0.0138, G.l0_m);
        Observed {
            rest: [at(rev(0, 0.0)), at(rev(1, 0.0138)), at(rev(2, rest_y))],
            hold: [at(rev(0, travel_m)), at(rev(1, 0.0)), at(rev(2, hold_y))],
            home_rev: rev(0, 0.0),
            torque_sense: 1.0,
        }
    }

    #[test]
    fn the_true_offsets_and_signs_come_back_whatever_they_are() {
        for sign in [[1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]] {
            let offset = [0.031, -0.2, 1.3];
            let r = solve(&observed(sign, offset, 0.032), &G).unwrap();
            for i in 0..3 {
                assert_eq!(f64::from(r.sign[i]), sign[i], "node {i}");
                assert!((r.offset_m[i] - offset[i]).abs() < 1e-9, "node {i}: {r:?}");
            }
            assert!((r.leg_extension_m - 0.0138).abs() < 1e-9);
        }
    }

    #[test]
    fn observations_that_do_not_describe_the_robot_are_refused() {
        let mut o = observed([1.0; 3], [0.0; 3], 0.032);
        o.hold[LEG] = o.rest[LEG]; // hanging: the leg does not extend
        assert!(solve(&o, &G).unwrap_err().contains("stand on its"));
        let mut o = observed([1.0; 3], [0.0; 3], 0.032);
        o.hold[BODY].mean_rev = o.rest[BODY].mean_rev + 0.0276 / 0.05; // twice the rise
        assert!(solve(&o, &G).unwrap_err().contains("lead_m_per_rev"));
        let o = observed([1.0; 3], [0.0; 3], 0.015);
        assert!(solve(&o, &G).unwrap_err().contains("--current-a"));
    }
}
