//! Energy bookkeeping of the plant: the mechanical energy, every loss, and the actuator work.

/// A snapshot of the energy of the plant, in joules, potential energy measured from height 0.
///
/// `total_j()` = mechanical energy + all losses − actuator work is a constant of the motion:
/// the integrated flows are part of the numerical state and the impulsive losses are booked at
/// their events, so the numerical drift of `total_j()` measures the integration error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EnergyAccount {
    /// ½ms ẏ² + ½mf ẏf² + ½me L̇a² (the foot moves with the body in flight, rests in stance on a
    /// rigid ground and moves on a compliant one); for
    /// the planar robot with the leg's swing.
    pub kinetic_j: f64,
    /// ms g y + mf g y_foot.
    pub potential_j: f64,
    /// ½k (c + La + L0 − L)².
    pub spring_j: f64,
    /// The compliant floor's spring, ½kg p² (p its compression: the foot's penetration, or
    /// the surface's own while it recovers after the foot left it); 0 on a rigid ground.
    pub ground_spring_j: f64,
    /// ∫ b1 L̇a² dt.
    pub b1_j: f64,
    /// ∫ f1 |L̇a| dt.
    pub f1_j: f64,
    /// ∫ b2 L̇² dt.
    pub b2_j: f64,
    /// ∫ f2 |L̇| dt.
    pub f2_j: f64,
    /// Dissipated in the compliant floor's damper, ∫ cg ṗ² dt; 0 on a rigid ground.
    pub ground_damping_j: f64,
    /// Carriage velocity lost in inelastic stop contacts, ½me L̇a².
    pub stop_impacts_j: f64,
    /// Foot kinetic energy lost at touchdowns, ½mf ẏ².
    pub touchdown_j: f64,
    /// Lost when the rod drags the foot off the ground, ½ ms mf/(ms+mf) L̇².
    pub liftoff_j: f64,
    /// Lost when the rod reaches its stop too slowly to lift the foot and the sprung mass stops
    /// dead on it (inelastic), ½ ms L̇².
    pub rod_stop_j: f64,
    /// ∫ γ u L̇a dt.
    pub actuator_work_j: f64,
    /// ∫ τ θ̇ dt, the planar robot's leg-angle actuator (0 for the 1D robot).
    pub leg_actuator_work_j: f64,
}

impl EnergyAccount {
    pub fn mechanical_j(&self) -> f64 {
        self.kinetic_j + self.potential_j + self.spring_j + self.ground_spring_j
    }

    pub fn losses_j(&self) -> f64 {
        self.b1_j
            + self.f1_j
            + self.b2_j
            + self.f2_j
            + self.stop_impacts_j
            + self.touchdown_j
            + self.liftoff_j
            + self.rod_stop_j
            + self.ground_damping_j
    }

    /// Mechanical energy + losses − the work of both actuators: constant along a trajectory.
    pub fn total_j(&self) -> f64 {
        self.mechanical_j() + self.losses_j() - self.actuator_work_j - self.leg_actuator_work_j
    }
}
