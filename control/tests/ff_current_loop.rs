//! The FF on the stance solution with the drive's current loop (docs/model.md §5): the currents
//! it chooses are pinned against those of the solve before it was made faster (to 1e-9 A), over
//! touchdowns, a carriage off its stop and the receding re-solve from mid-stance states; and a
//! lagged plan reaches its apex under an independent RK4 integration of its stance.

#![allow(clippy::unwrap_used)] // tests may unwrap (COMMON.md)

use control::ff::{FfPlan, FfPlanner, Reach, SearchMethod};
use control::flight::apex_after_liftoff;
use control::stance::{CarriageMode, LegMode, PieceEnd, StanceState};
use control::{HopperConfig, ModelParams};

const P: ModelParams = ModelParams::HOPPER_C;
const N: usize = 18;

mod support;
use support::rhs;

/// Planning states [La, L, La', L'] and targets (m): touchdowns from apexes 0.58–0.80 m with
/// targets 3 cm below to 4 cm above (the first unreachable), two touchdowns with the carriage
/// off its home stop, and the receding re-solve's states: the 1000 rad/s plan from 0.65 m to
/// 0.67 m at 20, 40 and 60 ms, and at 30 ms with L 1 mm short and L' 0.05 m/s fast.
const STARTS: [([f64; 4], f64); N] = [
    (
        [0e0, 5.34e-1, 0e0, -9.500105262574718e-1],
        5.499999999999999e-1,
    ),
    ([0e0, 5.34e-1, 0e0, -9.500105262574718e-1], 5.8e-1),
    ([0e0, 5.34e-1, 0e0, -9.500105262574718e-1], 6.2e-1),
    ([0e0, 5.34e-1, 0e0, -1.5086152591035265e0], 6.2e-1),
    ([0e0, 5.34e-1, 0e0, -1.5086152591035265e0], 6.5e-1),
    (
        [0e0, 5.34e-1, 0e0, -1.5086152591035265e0],
        6.900000000000001e-1,
    ),
    ([0e0, 5.34e-1, 0e0, -1.9103193450310865e0], 6.9e-1),
    ([0e0, 5.34e-1, 0e0, -1.9103193450310865e0], 7.2e-1),
    ([0e0, 5.34e-1, 0e0, -1.9103193450310865e0], 7.6e-1),
    ([0e0, 5.34e-1, 0e0, -2.2844955679536785e0], 7.7e-1),
    ([0e0, 5.34e-1, 0e0, -2.2844955679536785e0], 8e-1),
    (
        [0e0, 5.34e-1, 0e0, -2.2844955679536785e0],
        8.400000000000001e-1,
    ),
    ([2e-2, 5.34e-1, 3e-1, -1.8046938798588525e0], 7e-1),
    ([5e-2, 5.34e-1, -2e-1, -1.8046938798588525e0], 7.2e-1),
    (
        [
            4.287426526919652e-3,
            5.037246315226563e-1,
            4.205373179655072e-1,
            -1.4863441116756642e0,
        ],
        6.7e-1,
    ),
    (
        [
            1.5148957084885745e-2,
            4.7595962098138556e-1,
            6.218591479467651e-1,
            -1.2538195926343572e0,
        ],
        6.7e-1,
    ),
    (
        [
            2.7497224496549268e-2,
            4.5495818886390604e-1,
            5.755353055511874e-1,
            -8.1506210431291e-1,
        ],
        6.7e-1,
    ),
    (
        [
            9.215236016606102e-3,
            4.882605984311367e-1,
            5.540493918044525e-1,
            -1.3473631719424801e0,
        ],
        6.6e-1,
    ),
];

/// (u_FF A, predicted apex m, reached) of each state, as the solve made them before the
/// bracket narrowing for the current's term and the in-place solves (commit ec5c871).
const TABLE_1000: [(f64, f64, bool); N] = [
    (2.907733665934522e0, 5.624080659144846e-1, false),
    (3.524709682059015e0, 5.800000002825315e-1, true),
    (4.27672583940665e0, 6.200000000071478e-1, true),
    (4.4060235516437425e0, 6.199999897014851e-1, true),
    (4.73678602766743e0, 6.500000040694595e-1, true),
    (5.2185990473501285e0, 6.900000126776393e-1, true),
    (5.346315212568588e0, 6.899999093908813e-1, true),
    (5.6136995679100306e0, 7.200000242770443e-1, true),
    (6.000804027488527e0, 7.60000002966548e-1, true),
    (6.200229885774675e0, 7.700000075823176e-1, true),
    (6.432280287910219e0, 7.999999912736431e-1, true),
    (6.760438607655746e0, 8.399999976878856e-1, true),
    (5.464403793453507e0, 6.999999989741325e-1, true),
    (7.25004747896022e0, 7.200000000000026e-1, true),
    (5.017717584525684e0, 6.699999995890821e-1, true),
    (5.04078510925749e0, 6.700000026069449e-1, true),
    (5.069520680441431e0, 6.700000000000552e-1, true),
    (4.883457997287612e0, 6.599999968562895e-1, true),
];
const ILLINOIS_1000: [(f64, f64, bool); N] = [
    (2.907733665934522e0, 5.624080659144846e-1, false),
    (3.5247096777015243e0, 5.800000000061583e-1, true),
    (4.276725839254978e0, 6.200000000002809e-1, true),
    (4.406023764467037e0, 6.199999999956082e-1, true),
    (4.736785982169596e0, 6.500000000001138e-1, true),
    (5.2185988829626e0, 6.90000000000034e-1, true),
    (5.346315992690402e0, 6.900000000014318e-1, true),
    (5.613699344710996e0, 7.200000000859943e-1, true),
    (6.000803992879068e0, 7.59999999555967e-1, true),
    (6.200229828568657e0, 7.700000000000042e-1, true),
    (6.432280357109524e0, 8.000000000000038e-1, true),
    (6.760438627276796e0, 8.400000000000045e-1, true),
    (5.464403807800951e0, 7.000000000000007e-1, true),
    (7.25004747896022e0, 7.200000000000026e-1, true),
    (5.017717590295446e0, 6.700000000000202e-1, true),
    (5.0407850624060115e0, 6.700000000000652e-1, true),
    (5.069520680441431e0, 6.700000000000552e-1, true),
    (4.883458047746944e0, 6.600000000000015e-1, true),
];
const TABLE_150: [(f64, f64, bool); N] = [
    (3.0894777799720394e0, 5.650720238875111e-1, false),
    (3.656180264773269e0, 5.799999999872019e-1, true),
    (4.392278600689247e0, 6.200000000708995e-1, true),
    (4.510091983578567e0, 6.199999978505712e-1, true),
    (4.921782273950697e0, 6.499999999085149e-1, true),
    (5.402892818143869e0, 6.899999557896035e-1, true),
    (5.566495686506123e0, 6.900000132321181e-1, true),
    (5.837088766528425e0, 7.199999845421221e-1, true),
    (6.225436452995211e0, 7.600000031540857e-1, true),
    (6.456545826346022e0, 7.699999966328424e-1, true),
    (6.69133405944662e0, 8.000000050685871e-1, true),
    (7.021382795912926e0, 8.400000019383194e-1, true),
    (5.744788278582044e0, 6.999999503084475e-1, true),
    (7.544537243906632e0, 7.200000000018562e-1, true),
    (5.31535831367689e0, 6.699999388326499e-1, true),
    (5.478117477549971e0, 6.699999999307906e-1, true),
    (5.682325218403444e0, 6.700000000072444e-1, true),
    (5.243531994285415e0, 6.599999999918662e-1, true),
];
const TABLE_NO_LOOP: [(f64, f64, bool); N] = [
    (2.876536140105091e0, 5.61900330394304e-1, false),
    (3.502778196087747e0, 5.800000002481529e-1, true),
    (4.260759691632631e0, 6.200000000016604e-1, true),
    (4.378974410975407e0, 6.199999920219913e-1, true),
    (4.706459420903738e0, 6.500000249608402e-1, true),
    (5.190054128501031e0, 6.900000310265002e-1, true),
    (5.30977419214149e0, 6.899999698723575e-1, true),
    (5.577336965217666e0, 7.200000219816161e-1, true),
    (5.965447389148435e0, 7.599999908996192e-1, true),
    (6.1580990755893765e0, 7.70000013696815e-1, true),
    (6.390304882772301e0, 7.99999986460683e-1, true),
    (6.719120697476039e0, 8.400000032400965e-1, true),
    (5.419462695970034e0, 6.999999968796624e-1, true),
    (7.206068413433133e0, 7.2000000000001e-1, true),
    (4.968764585378601e0, 6.699999999788608e-1, true),
    (4.968765190879438e0, 6.700000322133961e-1, true),
    (4.968764684166771e0, 6.700000000168227e-1, true),
    (4.823980091806884e0, 6.600000007959895e-1, true),
];

fn planner(method: SearchMethod, omega_c: f64) -> FfPlanner {
    let cfg = HopperConfig::HOPPER_C;
    FfPlanner::new(&cfg.model, cfg.limits, method)
        .unwrap()
        .with_current_loop(omega_c)
        .unwrap()
}

fn state(x: [f64; 4]) -> StanceState {
    StanceState {
        la_m: x[0],
        l_m: x[1],
        dla_m_per_s: x[2],
        dl_m_per_s: x[3],
    }
}

#[test]
fn the_chosen_currents_are_todays_to_1e_9_a() {
    let cases = [
        (planner(SearchMethod::Table, 1000.0), &TABLE_1000),
        (planner(SearchMethod::Illinois, 1000.0), &ILLINOIS_1000),
        (planner(SearchMethod::Table, 150.0), &TABLE_150),
        (planner(SearchMethod::Table, f64::INFINITY), &TABLE_NO_LOOP),
    ];
    for (planner, pinned) in cases {
        for ((x, h_des), &(u_a, apex_m, reached)) in STARTS.iter().zip(pinned.iter()) {
            let plan = planner.plan(&state(*x), 0.0, *h_des).unwrap();
            let what = format!(
                "ω_c {} {:?} from {x:?} to {h_des}",
                planner.omega_c_rad_per_s(),
                planner.method()
            );
            assert_eq!(
                plan.reach == Reach::Reached,
                reached,
                "{what}: {:?}",
                plan.reach
            );
            assert!(
                (plan.predicted_apex_m - apex_m).abs() < 1e-12,
                "{what}: apex {} vs {apex_m}",
                plan.predicted_apex_m
            );
            // An unreachable target's current is the golden section's flat extremum: only its
            // apex is well defined.
            let tol_a = if reached { 1e-9 } else { 1e-6 };
            assert!(
                (plan.u_ff_a - u_a).abs() < tol_a,
                "{what}: u {} vs {u_a}",
                plan.u_ff_a
            );
        }
    }
}

/// The plan's stance by RK4 (`steps` per piece) through its pieces' modes, the state carried
/// from piece to piece (a held coordinate's velocity is 0, a carriage at a stop is on it); the
/// lift-off state.
fn rk4_liftoff(plan: &FfPlan, start: &StanceState, omega: f64, steps: usize) -> [f64; 5] {
    let sol = plan.solution();
    let u = plan.u_ff_a;
    let mut x = [
        start.la_m,
        start.l_m,
        start.dla_m_per_s,
        start.dl_m_per_s,
        sol.touchdown_current_a(),
    ];
    for piece in sol.pieces() {
        match piece.mode.carriage {
            CarriageMode::AtHomeStop => (x[0], x[2]) = (0.0, 0.0),
            CarriageMode::AtTravelStop => (x[0], x[2]) = (P.la_max_m, 0.0),
            CarriageMode::Stuck => x[2] = 0.0,
            _ => {}
        }
        if piece.mode.leg == LegMode::Stuck {
            x[3] = 0.0;
        }
        let h = (piece.t_end_s - piece.t_start_s) / steps as f64;
        let f = |x| rhs(&P, piece.mode, u, omega, x);
        let add = |x: [f64; 5], k: [f64; 5], s: f64| std::array::from_fn(|i| x[i] + s * k[i]);
        for _ in 0..steps {
            let k1 = f(x);
            let k2 = f(add(x, k1, h / 2.0));
            let k3 = f(add(x, k2, h / 2.0));
            let k4 = f(add(x, k3, h));
            x = std::array::from_fn(|i| {
                x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            });
        }
        if matches!(piece.end(), PieceEnd::HomeStop | PieceEnd::TravelStop) {
            x[2] = 0.0;
        }
    }
    x
}

#[test]
fn a_lagged_plan_reaches_its_apex_under_rk4() {
    let omega = 1000.0;
    let planner = planner(SearchMethod::Table, omega);
    let mut checked = 0;
    for (x, h_des) in &STARTS {
        let start = state(*x);
        let plan = planner.plan(&start, 0.0, *h_des).unwrap();
        if plan.reach != Reach::Reached {
            continue;
        }
        let end = rk4_liftoff(&plan, &start, omega, 20_000);
        let lo = plan.solution().liftoff();
        let closed = [lo.la_m, lo.l_m, lo.dla_m_per_s, lo.dl_m_per_s];
        for k in 0..4 {
            assert!(
                (end[k] - closed[k]).abs() < 1e-8,
                "from {x:?}: lift-off component {k}: RK4 {} vs closed form {}",
                end[k],
                closed[k]
            );
        }
        // The table search stops within ≈ 1e-6 A of the root: its apex within ≈ 1e-7 m.
        let apex = apex_after_liftoff(&P, 0.0, end[3]);
        assert!(
            (apex - h_des).abs() < 2e-7,
            "from {x:?}: RK4 apex {apex} vs target {h_des}"
        );
        assert!(plan.solution().pieces().len() >= 3);
        checked += 1;
    }
    assert!(checked >= 15, "only {checked} plans reached");
}

/// A carriage creeping forward (2 cm/s) when the command is given, the current still at 0 A:
/// the spring stops it within half a millisecond, it slides back while the current rises, and
/// turns forward again. The step that brackets the first reversal holds three roots of La'; the
/// refinement once converged to the third (one 24 ms piece sliding forward, La' < 0 inside it).
/// Every piece's mode must hold inside it.
#[test]
fn a_creeping_carriage_reverses_before_the_current_has_risen() {
    use control::stance::StanceModel;
    let model = StanceModel::with_current_loop(&P, 1000.0).unwrap();
    let x = state([
        0.07990406235682596,
        0.454529389927435,
        0.01985435480524078,
        -1.58406145193082,
    ]);
    let sol = model
        .solve_from_current(&x, 0.0, 9.425244901402372)
        .unwrap();
    let first = &sol.pieces()[0];
    assert_eq!(first.end(), PieceEnd::CarriageReversal);
    assert!(
        first.t_end_s < 1e-3,
        "first reversal at {} s",
        first.t_end_s
    );
    for (k, piece) in sol.pieces().iter().enumerate() {
        let sign = match piece.mode.carriage {
            CarriageMode::SlidingPositive => 1.0,
            CarriageMode::SlidingNegative => -1.0,
            _ => continue,
        };
        for j in 1..400 {
            let t = piece.t_start_s + (piece.t_end_s - piece.t_start_s) * f64::from(j) / 400.0;
            let dla = piece.state_at(t).dla_m_per_s;
            assert!(
                sign * dla > -1e-12,
                "piece {k} ({}) at {t} s: La' {dla}",
                piece.mode
            );
        }
    }
}
