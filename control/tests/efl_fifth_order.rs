//! The fifth-order EFL (docs/model.md §5): L⁽⁵⁾ = β₅·u + ε₅ is the derivative of L'''' along the
//! smoothed model with the current loop, and the law makes the tracking error obey the chosen
//! fifth-order polynomial; with an infinite bandwidth it is the fourth-order law.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::HopperConfig;
use control::efl::{Efl, EflError, EflOrder, EflState, LegReference, SmoothedModel};

const CFG: HopperConfig = HopperConfig::HOPPER_C;
const OMEGA_C: f64 = 1000.0;

/// The smoothed model's state with the actuator's current.
#[derive(Debug, Clone, Copy)]
struct Full {
    x: EflState,
    i_a: f64,
}

fn axpy(a: &Full, h: f64, d: &Full) -> Full {
    Full {
        x: EflState {
            la_m: a.x.la_m + h * d.x.la_m,
            l_m: a.x.l_m + h * d.x.l_m,
            dla_m_per_s: a.x.dla_m_per_s + h * d.x.dla_m_per_s,
            dl_m_per_s: a.x.dl_m_per_s + h * d.x.dl_m_per_s,
        },
        i_a: a.i_a + h * d.i_a,
    }
}

/// d/dt of (X, i) under the command `u(state)`.
fn flow(m: &SmoothedModel, s: &Full, u: f64) -> Full {
    Full {
        x: m.state_derivative(&s.x, s.i_a),
        i_a: OMEGA_C * (u - s.i_a),
    }
}

/// One RK4 step with the command re-evaluated at every stage (a continuous-time law).
fn rk4(m: &SmoothedModel, s: &Full, h: f64, u: &dyn Fn(&Full) -> f64) -> Full {
    let f = |y: &Full| flow(m, y, u(y));
    let k1 = f(s);
    let k2 = f(&axpy(s, h / 2.0, &k1));
    let k3 = f(&axpy(s, h / 2.0, &k2));
    let k4 = f(&axpy(s, h, &k3));
    let mut y = *s;
    for (k, w) in [(k1, 1.0), (k2, 2.0), (k3, 2.0), (k4, 1.0)] {
        y = axpy(&y, h * w / 6.0, &k);
    }
    y
}

fn model() -> SmoothedModel {
    SmoothedModel::new(&CFG.model, CFG.efl.mu_m_per_s).unwrap()
}

/// Mid-stance states, one with the leg velocity inside the friction's smoothing band.
fn states() -> [Full; 3] {
    let l0 = CFG.model.l0_m;
    let x = |la_m, comp: f64, dla_m_per_s, dl_m_per_s| EflState {
        la_m,
        l_m: l0 - comp,
        dla_m_per_s,
        dl_m_per_s,
    };
    [
        Full {
            x: x(0.0, 0.0, 0.0, -1.5),
            i_a: 0.0,
        },
        Full {
            x: x(0.03, 0.08, 0.2, 0.01),
            i_a: 9.0,
        },
        Full {
            x: x(0.05, 0.06, -0.03, 0.8),
            i_a: 14.0,
        },
    ]
}

#[test]
fn the_fifth_derivative_is_the_flow_derivative_of_the_jounce() {
    let m = model();
    for s in states() {
        for u in [0.0, 6.0, 20.0] {
            let d = m.derivatives_with_current(&s.x, s.i_a, OMEGA_C);
            let jounce = |y: &Full| {
                m.derivatives_with_current(&y.x, y.i_a, OMEGA_C)
                    .ddddl_m_per_s4
            };
            // Richardson-extrapolated central differences along the flow at constant u.
            let central = |h: f64| {
                let fwd = rk4(&m, &s, h, &|_| u);
                let back = rk4(&m, &s, -h, &|_| u);
                (jounce(&fwd) - jounce(&back)) / (2.0 * h)
            };
            let h = 2e-6;
            let fd = (4.0 * central(h / 2.0) - central(h)) / 3.0;
            let exact = d.beta_m_per_s5_per_a * u + d.epsilon_m_per_s5;
            let rel = (exact - fd).abs() / exact.abs().max(1.0);
            assert!(
                rel < 1e-6,
                "{s:?} u {u}: L⁽⁵⁾ {exact} vs {fd} (rel {rel:e})"
            );
            assert_eq!(d.ddddl_m_per_s4, d.leg.jounce_m_per_s4(s.i_a));
            assert_eq!(d.beta_m_per_s5_per_a, d.leg.beta_m_per_s4_per_a * OMEGA_C);
        }
    }
}

fn efl5() -> Efl {
    Efl::new(&CFG.model, &CFG.efl, false)
        .unwrap()
        .with_order(&CFG.efl, EflOrder::Five, OMEGA_C)
        .unwrap()
}

fn pack(s: &Full) -> [f64; 5] {
    [s.x.la_m, s.x.l_m, s.x.dla_m_per_s, s.x.dl_m_per_s, s.i_a]
}

fn unpack(z: &[f64]) -> Full {
    Full {
        x: EflState {
            la_m: z[0],
            l_m: z[1],
            dla_m_per_s: z[2],
            dl_m_per_s: z[3],
        },
        i_a: z[4],
    }
}

/// The exact linearisation: a robot (the smoothed model with the current loop) tracking a
/// reference trajectory of the same model under the continuous fifth-order law has the error
/// e = L_ref − L of the linear ODE e⁽⁵⁾ = L_ref⁽⁵⁾ − Σ k_i e⁽ⁱ⁾. Reference, robot and that ODE are
/// integrated as one system (RK4, 10 µs), the law evaluated at every stage.
#[test]
fn the_fifth_order_law_gives_the_chosen_error_dynamics() {
    let m = model();
    let efl = efl5();
    let k = efl.fifth().unwrap().gains.k;
    let u_ref = 8.0;
    let derivs = |s: &Full| m.derivatives_with_current(&s.x, s.i_a, OMEGA_C);
    let f = |z: &[f64; 15]| -> [f64; 15] {
        let (r, y) = (unpack(&z[..5]), unpack(&z[5..10]));
        let dr = derivs(&r);
        let reference = LegReference {
            derivatives: dr.values(),
        };
        let u = efl.command_with_current(&y.x, y.i_a, &reference);
        let e = &z[10..];
        let l5_ref = dr.beta_m_per_s5_per_a * u_ref + dr.epsilon_m_per_s5;
        let fb: f64 = (0..5).map(|i| k[i] * e[i]).sum();
        let mut out = [0.0; 15];
        out[..5].copy_from_slice(&pack(&flow(&m, &r, u_ref)));
        out[5..10].copy_from_slice(&pack(&flow(&m, &y, u)));
        out[10..].copy_from_slice(&[e[1], e[2], e[3], e[4], l5_ref - fb]);
        out
    };
    let reference = states()[0];
    let robot = Full {
        x: EflState {
            l_m: reference.x.l_m - 0.002,
            dl_m_per_s: reference.x.dl_m_per_s + 0.05,
            ..reference.x
        },
        i_a: 1.0,
    };
    let e0: [f64; 5] = {
        let (a, b) = (derivs(&reference).values(), derivs(&robot).values());
        std::array::from_fn(|i| a[i] - b[i])
    };
    let mut z = [0.0; 15];
    z[..5].copy_from_slice(&pack(&reference));
    z[5..10].copy_from_slice(&pack(&robot));
    z[10..].copy_from_slice(&e0);
    let h = 1e-5;
    let add = |a: &[f64; 15], s: f64, d: &[f64; 15]| std::array::from_fn(|i| a[i] + s * d[i]);
    let mut worst: f64 = 0.0;
    for step in 1..=10_000 {
        let k1 = f(&z);
        let k2 = f(&add(&z, h / 2.0, &k1));
        let k3 = f(&add(&z, h / 2.0, &k2));
        let k4 = f(&add(&z, h, &k3));
        z = std::array::from_fn(|i| z[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        let e_sim = z[1] - z[6];
        let gap = (e_sim - z[10]).abs();
        worst = worst.max(gap);
        if step == 10_000 {
            // The error has decayed as the chosen poles make it: the dominant pair at ω_n = 10
            // rad/s, ζ = 0.8, gives e^{−8·0.1} ≈ 0.45 of the 2 mm after 0.1 s at most.
            assert!(e_sim.abs() < 0.002, "error {e_sim} after 0.1 s");
        }
    }
    assert!(
        worst < 1e-9,
        "simulated and linear error differ by {worst} m"
    );
}

#[test]
fn infinite_bandwidth_or_fourth_order_is_the_paper_law() {
    let four = Efl::new(&CFG.model, &CFG.efl, false).unwrap();
    let r = LegReference {
        derivatives: [0.5, -0.3, 10.0, 100.0, 2000.0],
    };
    for s in states() {
        for (order, w) in [(EflOrder::Five, f64::INFINITY), (EflOrder::Four, OMEGA_C)] {
            let e = four.with_order(&CFG.efl, order, w).unwrap();
            assert!(e.fifth().is_none());
            assert_eq!(
                e.command_with_current(&s.x, s.i_a, &r),
                four.command(&s.x, &r)
            );
        }
        // Without a current the fifth-order law falls back to the fourth order too.
        assert_eq!(
            efl5().command_with_current(&s.x, f64::NAN, &r),
            four.command(&s.x, &r)
        );
    }
    assert_eq!(
        Efl::new(&CFG.model, &CFG.efl, true)
            .unwrap()
            .with_order(&CFG.efl, EflOrder::Five, OMEGA_C),
        Err(EflError::JounceFifthOrder)
    );
    assert!(four.with_order(&CFG.efl, EflOrder::Five, 0.0).is_err());
}
