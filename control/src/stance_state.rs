//! The stance state and the hybrid modes of a stance piece: the plain data that the stance
//! solution ([`crate::stance`]), the flight maps ([`crate::flight`]) and the energy ledger
//! ([`crate::energy`]) share. It sits below all three so that none of them imports another for
//! these types; `crate::stance` re-exports them.

/// The stance state x = [La, L, dLa, dL].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StanceState {
    /// Carriage position from its home stop.
    pub la_m: f64,
    /// Hip height above the ground under the foot (leg length).
    pub l_m: f64,
    /// Carriage velocity.
    pub dla_m_per_s: f64,
    /// Leg velocity.
    pub dl_m_per_s: f64,
}

/// The stance state hopperd publishes in a state sample (hopper/state), as the planner, replay
/// and the tests read it.
impl From<&ipc_types::StateSample> for StanceState {
    fn from(s: &ipc_types::StateSample) -> Self {
        StanceState {
            la_m: s.la_m,
            l_m: s.l_m,
            dla_m_per_s: s.dla_m_per_s,
            dl_m_per_s: s.dl_m_per_s,
        }
    }
}

/// What the carriage (actuator, La) is doing in a piece.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum CarriageMode {
    /// dLa > 0.
    SlidingPositive,
    /// dLa < 0.
    SlidingNegative,
    /// At rest between the stops, held by static friction (|net force| ≤ f1).
    Stuck,
    /// At rest against the home stop La = 0.
    AtHomeStop,
    /// At rest against the travel stop La = la_max.
    AtTravelStop,
}

/// What the leg (L) is doing in a piece.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LegMode {
    /// dL < 0.
    Compressing,
    /// dL > 0.
    Extending,
    /// At rest, held by static friction (|net force| ≤ f2).
    Stuck,
}

/// The hybrid mode of one piece of a stance.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Mode {
    pub carriage: CarriageMode,
    pub leg: LegMode,
}

impl CarriageMode {
    /// Whether the carriage moves (its coordinate is a state of the piece's ODE).
    pub fn is_moving(self) -> bool {
        matches!(
            self,
            CarriageMode::SlidingPositive | CarriageMode::SlidingNegative
        )
    }
}

impl LegMode {
    /// Whether the leg moves.
    pub fn is_moving(self) -> bool {
        !matches!(self, LegMode::Stuck)
    }
}

impl Mode {
    /// A short stable text for CSV files and logs: `"<carriage>/<leg>"` with carriage one of
    /// `slide+`, `slide-`, `stuck`, `home`, `travel` and leg one of `compress`, `extend`, `stuck`.
    pub fn label(&self) -> &'static str {
        use CarriageMode as C;
        use LegMode as L;
        match (self.carriage, self.leg) {
            (C::SlidingPositive, L::Compressing) => "slide+/compress",
            (C::SlidingPositive, L::Extending) => "slide+/extend",
            (C::SlidingPositive, L::Stuck) => "slide+/stuck",
            (C::SlidingNegative, L::Compressing) => "slide-/compress",
            (C::SlidingNegative, L::Extending) => "slide-/extend",
            (C::SlidingNegative, L::Stuck) => "slide-/stuck",
            (C::Stuck, L::Compressing) => "stuck/compress",
            (C::Stuck, L::Extending) => "stuck/extend",
            (C::Stuck, L::Stuck) => "stuck/stuck",
            (C::AtHomeStop, L::Compressing) => "home/compress",
            (C::AtHomeStop, L::Extending) => "home/extend",
            (C::AtHomeStop, L::Stuck) => "home/stuck",
            (C::AtTravelStop, L::Compressing) => "travel/compress",
            (C::AtTravelStop, L::Extending) => "travel/extend",
            (C::AtTravelStop, L::Stuck) => "travel/stuck",
        }
    }
}

impl std::fmt::Display for Mode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}
