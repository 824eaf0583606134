//! The discrete modes of the hybrid plant and their labels (shared wording with the analytic
//! solution in `control::stance`, so that the two can be compared piece by piece).

/// Flight (foot off the ground, leg at its extension stop) or stance (foot on the ground).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phase {
    Flight,
    Stance,
}

/// What the carriage L_a does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CarriageMode {
    /// Moving towards the travel stop (L̇a > 0), friction −f1.
    SlidePos,
    /// Moving towards the home stop (L̇a < 0), friction +f1.
    SlideNeg,
    /// At rest between the stops, held by static friction (|net force| ≤ f1).
    Stuck,
    /// At rest on the home stop L_a = 0.
    Home,
    /// At rest on the travel stop L_a = la_max.
    Travel,
}

/// What the leg L does in stance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LegMode {
    /// L̇ < 0, friction +f2.
    Compress,
    /// L̇ > 0, friction −f2.
    Extend,
    /// L̇ = 0 held by static friction (|net force| ≤ f2).
    Stuck,
    /// L = L0, L̇ = 0: the rod rests on its extension stop with the foot on the ground, held there
    /// while the net leg force does not compress the leg past static friction (≥ −f2). Reached
    /// when a lift-off would be too slow to leave the ground (see `ROD_STOP_REST_RISE_M`).
    AtStop,
}

/// The discrete state both robots share: which smooth mode holds, and the ground under the foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Mode {
    pub phase: Phase,
    pub carriage: CarriageMode,
    /// Meaningful in stance only (in flight the rod is at its extension stop).
    pub leg: LegMode,
    pub ground_m: f64,
    /// In flight: the apex is still ahead (guards the apex event, and keeps the touchdown guard off
    /// while the hopper rises).
    pub apex_pending: bool,
}

impl Mode {
    /// In flight with the carriage at its home stop (a start at an apex; the caller then lets
    /// the carriage rule pick its real mode).
    pub fn flight(ground_m: f64) -> Mode {
        Mode {
            phase: Phase::Flight,
            carriage: CarriageMode::Home,
            leg: LegMode::Extend,
            ground_m,
            apex_pending: false,
        }
    }
}

impl CarriageMode {
    pub const ALL: [CarriageMode; 5] = [
        CarriageMode::SlidePos,
        CarriageMode::SlideNeg,
        CarriageMode::Stuck,
        CarriageMode::Home,
        CarriageMode::Travel,
    ];

    pub fn label(self) -> &'static str {
        match self {
            CarriageMode::SlidePos => "slide+",
            CarriageMode::SlideNeg => "slide-",
            CarriageMode::Stuck => "stuck",
            CarriageMode::Home => "home",
            CarriageMode::Travel => "travel",
        }
    }

    /// True when the carriage velocity is held at zero (friction or a stop).
    pub fn at_rest(self) -> bool {
        !matches!(self, CarriageMode::SlidePos | CarriageMode::SlideNeg)
    }

    fn index(self) -> usize {
        match self {
            CarriageMode::SlidePos => 0,
            CarriageMode::SlideNeg => 1,
            CarriageMode::Stuck => 2,
            CarriageMode::Home => 3,
            CarriageMode::Travel => 4,
        }
    }
}

impl LegMode {
    /// The direction the leg slides in (+1 extending, −1 compressing), 0 while it is held
    /// (stuck, or on its stop).
    pub(crate) fn sliding_sign(self) -> f64 {
        match self {
            LegMode::Extend => 1.0,
            LegMode::Compress => -1.0,
            LegMode::Stuck | LegMode::AtStop => 0.0,
        }
    }

    pub const ALL: [LegMode; 4] = [
        LegMode::Compress,
        LegMode::Extend,
        LegMode::Stuck,
        LegMode::AtStop,
    ];

    pub fn label(self) -> &'static str {
        match self {
            LegMode::Compress => "compress",
            LegMode::Extend => "extend",
            LegMode::Stuck => "stuck",
            LegMode::AtStop => "stop",
        }
    }

    fn index(self) -> usize {
        match self {
            LegMode::Compress => 0,
            LegMode::Extend => 1,
            LegMode::Stuck => 2,
            LegMode::AtStop => 3,
        }
    }
}

/// The label of a stance mode, e.g. "slide+/compress" (the analytic `Mode::label()` wording;
/// the leg's "stop" mode has no analytic counterpart: the analytic stance ends at lift-off).
pub fn stance_label(carriage: CarriageMode, leg: LegMode) -> &'static str {
    const LABELS: [[&str; 4]; 5] = [
        [
            "slide+/compress",
            "slide+/extend",
            "slide+/stuck",
            "slide+/stop",
        ],
        [
            "slide-/compress",
            "slide-/extend",
            "slide-/stuck",
            "slide-/stop",
        ],
        [
            "stuck/compress",
            "stuck/extend",
            "stuck/stuck",
            "stuck/stop",
        ],
        ["home/compress", "home/extend", "home/stuck", "home/stop"],
        [
            "travel/compress",
            "travel/extend",
            "travel/stuck",
            "travel/stop",
        ],
    ];
    LABELS[carriage.index()][leg.index()]
}

/// Which modes occurred during a stance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ModesSeen {
    carriage: [bool; 5],
    leg: [bool; 4],
}

impl ModesSeen {
    pub(crate) fn record(&mut self, carriage: CarriageMode, leg: LegMode) {
        self.carriage[carriage.index()] = true;
        self.leg[leg.index()] = true;
    }

    pub fn carriage(&self, mode: CarriageMode) -> bool {
        self.carriage[mode.index()]
    }

    pub fn leg(&self, mode: LegMode) -> bool {
        self.leg[mode.index()]
    }

    /// The labels of the carriage modes seen, in `CarriageMode::ALL` order.
    pub fn carriage_labels(&self) -> impl Iterator<Item = &'static str> + '_ {
        CarriageMode::ALL
            .into_iter()
            .filter(|m| self.carriage(*m))
            .map(CarriageMode::label)
    }

    /// The labels of the leg modes seen, in `LegMode::ALL` order.
    pub fn leg_labels(&self) -> impl Iterator<Item = &'static str> + '_ {
        LegMode::ALL
            .into_iter()
            .filter(|m| self.leg(*m))
            .map(LegMode::label)
    }
}

/// The carriage's friction beyond the model's symmetric Coulomb f1 (a realism profile's): static
/// (breakaway) friction above the kinetic one, a Stribeck curve between them, and a level of its
/// own in each direction. Sliding at L̇a towards ±La the friction is
/// f = f_k± + (f_s± − f_k±)·exp(−(L̇a/v_s)²); at rest the carriage breaks away above f_s±.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CarriageFriction {
    /// Kinetic friction moving towards +La (away from home) and towards −La, newtons.
    pub kinetic_pos_n: f64,
    pub kinetic_neg_n: f64,
    /// Static friction in each direction (at least the kinetic one), newtons.
    pub static_pos_n: f64,
    pub static_neg_n: f64,
    /// Stribeck velocity v_s (> 0), m/s.
    pub stribeck_velocity_m_per_s: f64,
}

impl CarriageFriction {
    /// The friction's magnitude sliding at `dla_m_per_s` in the direction `sign` (±1).
    pub fn sliding_n(&self, sign: f64, dla_m_per_s: f64) -> f64 {
        let (kinetic, stat) = self.levels(sign);
        let r = dla_m_per_s / self.stribeck_velocity_m_per_s;
        kinetic + (stat - kinetic) * (-(r * r)).exp()
    }

    /// The force a resting carriage must beat to slide in the direction `sign` (±1).
    pub fn breakaway_n(&self, sign: f64) -> f64 {
        self.levels(sign).1
    }

    fn levels(&self, sign: f64) -> (f64, f64) {
        if sign > 0.0 {
            (self.kinetic_pos_n, self.static_pos_n)
        } else {
            (self.kinetic_neg_n, self.static_neg_n)
        }
    }
}
