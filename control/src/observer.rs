//! A model-based state observer for the 1D robot: La, L, their rates and the hip's height and
//! rate from the positions the encoders report and the current the controller commanded.
//!
//! Why: the drives report velocities from their encoder PLLs, which lag an accelerating axis by
//! 2a/bandwidth and the rod's compression rate at touchdown, where it jumps from 0 to the fall
//! speed, by milliseconds. The FF plans from that rate and the EFL feeds it back, so on a robot
//! that reads its state as the drives do both are far off (docs/realism.md). The observer
//! predicts each sample with the controller's own model — ballistic flight, the smoothed stance
//! model of the EFL ([`SmoothedModel`]) driven by a first-order model of the drive's current —
//! and corrects the prediction with the reported positions only (an α–β correction per encoder:
//! the position by `position_gain` of the residual, the rate by `rate_gain_per_s` of it; the
//! gains fixed, or derived from the sensors' noise by [`crate::observer_noise`]). At
//! touchdown the leg's rate is taken over from the hip's fall (the foot stops, the sprung mass
//! keeps its speed); at lift-off the hip's from the leg's, with the momentum map.
//!
//! Pure and allocation-free: one `update` per control sample.

use crate::efl::{EflState, SmoothedModel};
use crate::stance_state::StanceState;
use thiserror::Error;

/// One position channel's α–β correction: how much of a residual (reading − prediction) goes
/// to the position and to the rate each sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChannelGains {
    /// Fraction of a position residual added to the position each sample, in (0, 1].
    pub position_gain: f64,
    /// Rate correction per metre of position residual, 1/s (≥ 0).
    pub rate_gain_per_s: f64,
}

impl ChannelGains {
    /// The swept gains of [`ObserverParams::DEFAULT`] (docs/realism.md: the FF+EFL on
    /// config/realism/robot.toml wants the positions followed closely).
    pub const SWEPT: ChannelGains = ChannelGains {
        position_gain: 0.8,
        rate_gain_per_s: 400.0,
    };
}

/// How the observer weighs its prediction against the reported positions, channel by channel
/// (each encoder has its own resolution and noise: [`crate::observer_noise`] derives the gains
/// from them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverParams {
    /// The carriage La (the actuator's motor encoder through the screw).
    pub carriage: ChannelGains,
    /// The leg length L in stance (the rod's linear encoder).
    pub leg: ChannelGains,
    /// The hip's height in flight (the boom's height encoder).
    pub hip: ChannelGains,
    /// Bandwidth of the drive's current loop the prediction assumes, rad/s (> 0; infinite: the
    /// command acts at once).
    pub current_bandwidth_rad_per_s: f64,
    /// Latency compensation: [`Observer::update`] returns the state predicted this far ahead
    /// (the command's latency), s, in [0, [`PREDICT_AHEAD_MAX_S`]]; 0: the state at the
    /// reading. hopperd.toml and the studies ship [`SHIPPED_PREDICT_AHEAD_S`].
    pub predict_ahead_s: f64,
}

/// The look-ahead config/hopperd.toml and the studies run with on a realistic robot: none.
/// With the apex trim (and the sink off beside it) 0.5 ms, robot.toml's command latency, is
/// better in process for every controller (nominal FF 0.281 → 0.257 %, EFL 0.199 → 0.173 %,
/// FF+EFL 0.1875 → 0.183 %; 200 Monte Carlo robots FF+EFL 0.294/1.04/1.94 → 0.294/0.994/1.95 %
/// median/p95/worst), and the lock-step stack agrees with it since the prediction moves the hip
/// with the leg in stance; but beside online identification it predicts on the belief being
/// corrected, and FF+EFL learning with the trim then misses apexes by 5–9 % on the stack (AE
/// from hop 6 1.60 % against 0.863 % in process, 0.777 % without it), so it is not shipped
/// (docs/realism.md "Latency compensation").
pub const SHIPPED_PREDICT_AHEAD_S: f64 = 0.0;

/// The longest look-ahead [`ObserverParams::predict_ahead_s`] may ask for: ten control periods.
pub const PREDICT_AHEAD_MAX_S: f64 = 0.01;

impl ObserverParams {
    /// The swept gains ([`ChannelGains::SWEPT`]) on every channel, for ODrive's default current
    /// bandwidth: what every study ran before the gains were derived from the sensors
    /// (docs/realism.md, "The observer's gains from the sensors").
    pub const DEFAULT: ObserverParams = ObserverParams::uniform(ChannelGains::SWEPT, 1000.0);

    /// `gains` on every channel, the drive's current loop at `current_bandwidth_rad_per_s`, no
    /// look-ahead.
    pub const fn uniform(gains: ChannelGains, current_bandwidth_rad_per_s: f64) -> ObserverParams {
        ObserverParams {
            carriage: gains,
            leg: gains,
            hip: gains,
            current_bandwidth_rad_per_s,
            predict_ahead_s: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Error)]
pub enum ObserverError {
    #[error("observer: {name} must be {rule}, got {value}")]
    Param {
        name: &'static str,
        value: f64,
        rule: &'static str,
    },
}

/// The encoders' positions at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    pub la_m: f64,
    /// The leg length L0 − compression (L0 in flight).
    pub l_m: f64,
    pub hip_y_m: f64,
}

/// Which positions of a [`Reading`] are new this sample (a drive whose estimate did not come
/// leaves its last one in the reading).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Fresh {
    pub la: bool,
    pub l: bool,
    pub hip_y: bool,
}

impl Fresh {
    pub const ALL: Fresh = Fresh {
        la: true,
        l: true,
        hip_y: true,
    };
}

/// What the observer believes at one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observed {
    /// La, L, L̇a, L̇ (in flight L = L0, L̇ = 0).
    pub leg: StanceState,
    pub hip_y_m: f64,
    pub hip_dy_m_per_s: f64,
}

/// The observer's state between samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observer {
    model: SmoothedModel,
    params: ObserverParams,
    dt_s: f64,
    stance: bool,
    x: EflState,
    hip_y_m: f64,
    hip_dy_m_per_s: f64,
    /// The drive's current as the prediction models it.
    current_a: f64,
    /// The largest position residual (reading − prediction) of the last correction, m: how far
    /// the readings are from what the model predicted one sample ahead.
    residual_m: f64,
}

/// RK4 substeps of a prediction over one sample (the stance model's fastest mode, the carriage
/// on the spring, has a period of ≈ 10 ms: a quarter-millisecond step resolves it).
pub const PREDICTION_SUBSTEPS: usize = 4;

/// The most sample periods one [`Observer::update_after`] predicts over: 100 ms, far beyond any
/// stall a running robot survives (the drives' watchdog), at ≈ 1 µs a period.
pub const MAX_PREDICTED_PERIODS: u32 = 100;

impl Observer {
    /// An observer on `model` (the controller's belief) sampled every `dt_s`, started at
    /// `reading` at rest (in flight unless `stance`).
    pub fn new(
        model: SmoothedModel,
        params: ObserverParams,
        dt_s: f64,
        reading: &Reading,
        stance: bool,
    ) -> Result<Observer, ObserverError> {
        let bad = |name, value, rule| Err(ObserverError::Param { name, value, rule });
        let ObserverParams {
            carriage,
            leg,
            hip,
            current_bandwidth_rad_per_s: w,
            predict_ahead_s: ahead,
        } = params;
        for (names, g) in [
            (
                ("carriage.position_gain", "carriage.rate_gain_per_s"),
                carriage,
            ),
            (("leg.position_gain", "leg.rate_gain_per_s"), leg),
            (("hip.position_gain", "hip.rate_gain_per_s"), hip),
        ] {
            let (a, b) = (g.position_gain, g.rate_gain_per_s);
            if !(a > 0.0 && a <= 1.0) {
                return bad(names.0, a, "in (0, 1]");
            }
            if !(b.is_finite() && b >= 0.0) {
                return bad(names.1, b, "finite and >= 0");
            }
        }
        if w.is_nan() || w <= 0.0 {
            return bad("current_bandwidth_rad_per_s", w, "> 0");
        }
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return bad("dt_s", dt_s, "finite and > 0");
        }
        if !(0.0..=PREDICT_AHEAD_MAX_S).contains(&ahead) {
            return bad("predict_ahead_s", ahead, "in [0, 0.01] s");
        }
        let x = EflState {
            la_m: reading.la_m,
            l_m: reading.l_m,
            dla_m_per_s: 0.0,
            dl_m_per_s: 0.0,
        };
        Ok(Observer {
            model,
            params,
            dt_s,
            stance,
            x,
            hip_y_m: reading.hip_y_m,
            hip_dy_m_per_s: 0.0,
            current_a: 0.0,
            residual_m: 0.0,
        })
    }

    /// One sample: predicts from the last estimate over a period in which the drive followed
    /// `commanded_a` (the command sent at the last sample), hands the state over if the phase
    /// changed (`stance`: the controller's phase now), corrects with `reading`. Returns the
    /// corrected state, or with `predict_ahead_s` the state that far ahead of it.
    pub fn update(&mut self, reading: &Reading, commanded_a: f64, stance: bool) -> Observed {
        self.update_after(reading, Fresh::ALL, 1, commanded_a, stance)
    }

    /// [`Observer::update`] for a sample `periods` sample periods after the last one (more than
    /// one when the caller's cycles ran late: the robot moved on meanwhile, under the held
    /// command; 0 when its data did not move on), corrected only with the positions `fresh`
    /// says are new. A position the caller had no new estimate of is the last one again: taking
    /// it would pull the estimate back to where the robot was and make its next real reading
    /// look like a jump. At most [`MAX_PREDICTED_PERIODS`] are predicted, so the work stays
    /// bounded.
    pub fn update_after(
        &mut self,
        reading: &Reading,
        fresh: Fresh,
        periods: u32,
        commanded_a: f64,
        stance: bool,
    ) -> Observed {
        for _ in 0..periods.min(MAX_PREDICTED_PERIODS) {
            self.predict(commanded_a);
        }
        if stance != self.stance {
            self.hand_over(reading, stance);
        }
        self.correct(reading, fresh);
        self.ahead(self.params.predict_ahead_s, commanded_a)
    }

    /// The model the prediction runs on, replaced (an identified belief), the state kept.
    pub fn set_model(&mut self, model: SmoothedModel) {
        self.model = model;
    }

    pub fn observed(&self) -> Observed {
        Observed {
            leg: StanceState {
                la_m: self.x.la_m,
                l_m: self.x.l_m,
                dla_m_per_s: self.x.dla_m_per_s,
                dl_m_per_s: self.x.dl_m_per_s,
            },
            hip_y_m: self.hip_y_m,
            hip_dy_m_per_s: self.hip_dy_m_per_s,
        }
    }

    /// The state `horizon_s` ahead of the last update, the drive following `commanded_a` over
    /// it and no reading to correct with: latency compensation, the state at which a command
    /// computed now takes effect (the phase held: no touchdown or lift-off within it). The
    /// observer itself is not moved.
    pub fn ahead(&self, horizon_s: f64, commanded_a: f64) -> Observed {
        if !(horizon_s.is_finite() && horizon_s > 0.0) {
            return self.observed();
        }
        let mut o = *self;
        o.dt_s = horizon_s;
        o.predict(commanded_a);
        o.observed()
    }

    fn predict(&mut self, commanded_a: f64) {
        let h = self.dt_s / PREDICTION_SUBSTEPS as f64;
        let g = self.model.params().g_m_per_s2;
        let l_before_m = self.x.l_m;
        for _ in 0..PREDICTION_SUBSTEPS {
            self.current_a = self.next_current(commanded_a, h);
            self.x = self.rk4(self.x, self.current_a, h);
            self.hold_at_stops();
            if !self.stance {
                self.hip_y_m += h * self.hip_dy_m_per_s - 0.5 * g * h * h;
                self.hip_dy_m_per_s -= g * h;
            }
        }
        if self.stance {
            // The foot is on the ground: the hip moves with the leg, its height too, so that
            // a state predicted ahead (or over a lost frame) keeps the ground y − L it was
            // corrected on (held, the hip stood still while the leg shortened, and the
            // planner's ground read from a look-ahead state rose by its fall: 0.9 mm at 0.5 ms).
            self.hip_y_m += self.x.l_m - l_before_m;
            self.hip_dy_m_per_s = self.x.dl_m_per_s;
        }
    }

    /// The current after `h` of a first-order loop towards `commanded_a`, exact over the step.
    fn next_current(&self, commanded_a: f64, h: f64) -> f64 {
        let w = self.params.current_bandwidth_rad_per_s;
        crate::current_loop::lag_step_a(self.current_a, commanded_a, w, h)
    }

    /// The drive's current as the prediction models it, A: what the fifth-order EFL reads.
    pub fn current_a(&self) -> f64 {
        self.current_a
    }

    fn rk4(&self, x: EflState, u_a: f64, h: f64) -> EflState {
        let f = |x: &EflState| self.derivative(x, u_a);
        let k1 = f(&x);
        let k2 = f(&axpy(&x, 0.5 * h, &k1));
        let k3 = f(&axpy(&x, 0.5 * h, &k2));
        let k4 = f(&axpy(&x, h, &k3));
        let mut sum = axpy(&k1, 2.0, &k2);
        sum = axpy(&sum, 2.0, &k3);
        sum = axpy(&sum, 1.0, &k4);
        axpy(&x, h / 6.0, &sum)
    }

    /// dX/dt: the smoothed stance model; in flight the rod rests on its stop (L = L0).
    fn derivative(&self, x: &EflState, u_a: f64) -> EflState {
        let mut d = self.model.state_derivative(x, u_a);
        if !self.stance {
            d.l_m = 0.0;
            d.dl_m_per_s = 0.0;
        }
        d
    }

    /// The carriage stops at its home and travel stops.
    fn hold_at_stops(&mut self) {
        let la_max = self.model.params().la_max_m;
        let x = &mut self.x;
        if x.la_m <= 0.0 && x.dla_m_per_s <= 0.0 {
            x.la_m = 0.0;
            x.dla_m_per_s = 0.0;
        } else if x.la_m >= la_max && x.dla_m_per_s >= 0.0 {
            x.la_m = la_max;
            x.dla_m_per_s = 0.0;
        }
    }

    /// Touchdown: the foot stops and the sprung mass keeps its speed, so L̇ is the hip's rate.
    /// Lift-off: the rod's stop takes the foot along, the hip keeps ms/(ms+mf) of L̇.
    fn hand_over(&mut self, reading: &Reading, stance: bool) {
        let p = *self.model.params();
        if stance {
            self.x.l_m = reading.l_m;
            self.x.dl_m_per_s = self.hip_dy_m_per_s;
        } else {
            self.hip_y_m = reading.hip_y_m;
            self.hip_dy_m_per_s = p.ms_kg * self.x.dl_m_per_s / (p.ms_kg + p.mf_kg);
            self.x.l_m = p.l0_m;
            self.x.dl_m_per_s = 0.0;
        }
        self.stance = stance;
    }

    /// α–β correction with the reported positions that are `fresh`: the carriage always, the
    /// leg in stance, the hip in flight (in stance it is the leg's). The residual is the largest
    /// over the positions corrected (0 when none was new).
    fn correct(&mut self, r: &Reading, fresh: Fresh) {
        let p = self.params;
        let mut residual_m: f64 = 0.0;
        let mut fix = |new: bool, g: ChannelGains, pos: &mut f64, rate: &mut f64, meas: f64| {
            if !new {
                return;
            }
            let e = meas - *pos;
            // f64::max drops a NaN: keep it, so that a NaN reading is seen.
            residual_m = if e.is_nan() || residual_m.is_nan() {
                f64::NAN
            } else {
                residual_m.max(e.abs())
            };
            *pos += g.position_gain * e;
            *rate += g.rate_gain_per_s * e;
        };
        let x = &mut self.x;
        fix(
            fresh.la,
            p.carriage,
            &mut x.la_m,
            &mut x.dla_m_per_s,
            r.la_m,
        );
        if self.stance {
            fix(fresh.l, p.leg, &mut x.l_m, &mut x.dl_m_per_s, r.l_m);
            if fresh.hip_y {
                self.hip_y_m = r.hip_y_m;
            }
            self.hip_dy_m_per_s = self.x.dl_m_per_s;
        } else {
            fix(
                fresh.hip_y,
                p.hip,
                &mut self.hip_y_m,
                &mut self.hip_dy_m_per_s,
                r.hip_y_m,
            );
        }
        self.residual_m = residual_m;
    }

    /// The largest position residual of the last update, m (NaN if a reading or the state was
    /// not finite).
    pub fn residual_m(&self) -> f64 {
        self.residual_m
    }

    /// Whether the observer has lost the robot: a non-finite state, or a last residual above
    /// `bound_m` (a reading the model did not predict within it one sample ahead). Returns
    /// the residual then (NaN for a non-finite state).
    pub fn diverged(&self, bound_m: f64) -> Option<f64> {
        let o = self.observed();
        let finite = [
            o.leg.la_m,
            o.leg.l_m,
            o.leg.dla_m_per_s,
            o.leg.dl_m_per_s,
            o.hip_y_m,
            o.hip_dy_m_per_s,
        ]
        .iter()
        .all(|v| v.is_finite());
        match (finite, self.residual_m) {
            (false, _) => Some(f64::NAN),
            (true, r) if r.is_nan() || r > bound_m => Some(r),
            _ => None,
        }
    }
}

/// x + s·d, component by component.
fn axpy(x: &EflState, s: f64, d: &EflState) -> EflState {
    EflState {
        la_m: x.la_m + s * d.la_m,
        l_m: x.l_m + s * d.l_m,
        dla_m_per_s: x.dla_m_per_s + s * d.dla_m_per_s,
        dl_m_per_s: x.dl_m_per_s + s * d.dl_m_per_s,
    }
}
