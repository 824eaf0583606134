//! [`RealRobot`]: the plant with the drives' current loop, their sensing and the bus's timing
//! around it, stepped at the drive's rate.

use super::Realism;
use super::drive::CurrentLoop;
use super::sensing::{AXES, AXES_1D, Estimates, Sensors};
use super::timing::{Command, CommandLine, TimingEffects};
use crate::error::PlantError;
use crate::plant::{Plant, PlantState, StepReport};
use crate::terrain::Terrain;
use control::HopperConfig;
use control::observer::Fresh;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The robot as it is: the plant of the true mechanics, commanded through the bus and the
/// drive's current loop, read through the encoders' PLLs. With [`Realism::IDEAL`] it is the
/// plant itself (one `advance` a period, the true state as the measured one).
#[derive(Debug, Clone)]
pub struct RealRobot {
    plant: Plant,
    realism: Realism,
    /// The rod length the controller believes: a compression reading becomes L = L0 − c.
    l0_believed_m: f64,
    drive: CurrentLoop,
    sensors: Sensors,
    commands: CommandLine,
    rng: ChaCha8Rng,
    /// What the controller last received from each encoder.
    received: Estimates,
    /// Whether each encoder's frame arrived in the last control period (not lost): hopperd's
    /// observer corrects only with the estimates that are new.
    fresh: [bool; AXES],
    /// Drive steps since the start.
    step: u64,
}

impl RealRobot {
    /// The robot `believed` describes, with `realism`'s effects, on `terrain`, started at the
    /// apex `start_apex_m`.
    pub fn new(
        believed: &HopperConfig,
        realism: &Realism,
        terrain: Terrain,
        start_apex_m: f64,
    ) -> Result<RealRobot, PlantError> {
        let truth = realism.true_config(believed);
        let mut plant = Plant::from_config(&truth, terrain, start_apex_m)?;
        plant.set_carriage_friction(realism.plant.carriage_friction(truth.model.f1_n));
        if let Some(floor) = realism.ground.contact() {
            plant.set_ground_contact(floor)?;
        }
        Ok(RealRobot::around(plant, realism, believed.model.l0_m))
    }

    /// As [`RealRobot::new`], standing at rest on its foot instead ([`Plant::at_rest`]); the
    /// 1D robot only.
    pub fn at_rest(
        believed: &HopperConfig,
        realism: &Realism,
        terrain: Terrain,
    ) -> Result<RealRobot, PlantError> {
        if believed.planar.is_some() {
            return Err(PlantError::InvalidInput {
                name: "from_rest",
                value: 1.0,
                rule: "a start from rest is built for the 1D robot only",
            });
        }
        let truth = realism.true_config(believed);
        let mut plant = Plant::at_rest(truth.model, terrain)?;
        plant.set_carriage_friction(realism.plant.carriage_friction(truth.model.f1_n));
        Ok(RealRobot::around(plant, realism, believed.model.l0_m))
    }

    /// `plant` (of the true mechanics already) with the drive, sensing and timing effects of
    /// `realism`; `l0_believed_m` is the rod length a compression reading is taken from.
    pub fn around(plant: Plant, realism: &Realism, l0_believed_m: f64) -> RealRobot {
        let x0 = readings(&plant.state(), plant.params().l0_m);
        let age_steps = (realism.sensing.estimate_age_s * realism.drive_rate_hz).round() as usize;
        let used = if plant.is_planar() { AXES } else { AXES_1D };
        let sensors = Sensors::new(&realism.sensing, x0, used, age_steps);
        let received = sensors.reported();
        RealRobot {
            plant,
            realism: *realism,
            l0_believed_m,
            drive: CurrentLoop::new(realism.drive),
            sensors,
            commands: CommandLine::default(),
            rng: ChaCha8Rng::seed_from_u64(realism.seed),
            received,
            fresh: [true; AXES],
            step: 0,
        }
    }

    /// Some effect is on (not the idealised robot).
    pub fn is_realistic(&self) -> bool {
        !self.realism.is_ideal()
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The true state.
    pub fn state(&self) -> PlantState {
        self.plant.state()
    }

    /// The actual current in the actuator now: the current loop's (without a drive effect, the
    /// command in effect).
    pub fn actual_current_a(&self) -> f64 {
        self.drive.current_a()
    }

    /// Sends the command (`u_a`, `tau_n_m`) and runs one control period of `period_s`.
    pub fn advance(&mut self, u_a: f64, tau_n_m: f64, period_s: f64) -> StepReport {
        if self.realism.is_ideal() {
            // The ideal loop passes the command through (and keeps it as the actual current).
            let i_a = self.drive.hold(u_a, period_s);
            return self.plant.advance_with_hip_torque(i_a, tau_n_m, period_s);
        }
        let n = self.realism.substeps(period_s);
        let h = period_s / n as f64;
        self.send(Command { u_a, tau_n_m }, h);
        let mut report = StepReport::empty();
        for _ in 0..n {
            let c = self.commands.at(self.step);
            let i_a = self.drive.hold(c.u_a, h);
            let r = self.plant.advance_with_hip_torque(i_a, c.tau_n_m, h);
            report.merge(&r);
            self.step += 1;
            if r.rejected.is_some() || r.fallen {
                break;
            }
            if self.realism.sensing.enabled {
                let x = readings(&self.plant.state(), self.plant.params().l0_m);
                self.sensors.update(x, h, &mut self.rng);
            }
        }
        if self.realism.sensing.enabled {
            self.receive();
        }
        report
    }

    /// The command into the line to the drives (or lost on the way).
    fn send(&mut self, c: Command, step_s: f64) {
        let t = &self.realism.timing;
        if !t.enabled {
            self.commands.send(c, self.step, 0);
            return;
        }
        if TimingEffects::lost(t.command_loss_probability, &mut self.rng) {
            return;
        }
        let delay = t.delay_steps(step_s, &mut self.rng);
        self.commands.send(c, self.step, delay);
    }

    /// This cycle's estimate frames, each encoder's kept from before when its frame is lost.
    fn receive(&mut self) {
        let reported = self.sensors.reported();
        let t = &self.realism.timing;
        let used = self.sensors.used();
        for ((got, fresh), new) in self
            .received
            .iter_mut()
            .zip(self.fresh.iter_mut())
            .zip(reported)
            .take(used)
        {
            let p = if t.enabled {
                t.estimate_loss_probability
            } else {
                0.0
            };
            *fresh = !TimingEffects::lost(p, &mut self.rng);
            if *fresh {
                *got = new;
            }
        }
    }

    /// Which of the carriage, leg and body estimates of [`RealRobot::measured`] arrived in the
    /// last control period: a lost frame leaves the one before in the reading, which hopperd's
    /// observer does not correct with (its estimator knows which estimates are new). All of
    /// them without sensing effects.
    pub fn fresh_estimates(&self) -> Fresh {
        if !self.realism.sensing.enabled || self.realism.lost_estimates_resent {
            return Fresh::ALL;
        }
        let [la, l, hip_y, ..] = self.fresh;
        Fresh { la, l, hip_y }
    }

    /// The rod compression L0 − L the leg encoder reports (the true one without sensing).
    pub fn measured_compression_m(&self) -> f64 {
        if self.realism.sensing.enabled {
            self.received[1].pos_m
        } else {
            readings(&self.plant.state(), self.plant.params().l0_m)[1]
        }
    }

    /// The state as the controller measures it: the true state with the carriage, the leg, the
    /// body and (on the planar robot) the leg angle and the hip's forward position read from the
    /// encoders' estimates, and in stance the ground estimated from them.
    pub fn measured(&self) -> PlantState {
        let mut s = self.plant.state();
        if !self.realism.sensing.enabled {
            return s;
        }
        let [carriage, leg, body, angle, boom] = self.received;
        if self.plant.is_planar() {
            s.theta_rad = angle.pos_m;
            s.dtheta_rad_per_s = angle.vel_m_per_s;
            s.hip_x_m = boom.pos_m;
            s.hip_dx_m_per_s = boom.vel_m_per_s;
        }
        s.la_m = carriage.pos_m;
        s.dla_m_per_s = carriage.vel_m_per_s;
        s.l_m = self.l0_believed_m - leg.pos_m;
        s.dl_m_per_s = -leg.vel_m_per_s;
        s.hip_y_m = body.pos_m;
        s.hip_dy_m_per_s = body.vel_m_per_s;
        // In stance the ground under the foot is what the planner estimates it to be, y − L cos θ
        // from the same readings (hopper-planner's `ground_m`), not the terrain's true height.
        if s.leg.is_some() {
            s.ground_m = s.foot_y_m();
        }
        s
    }
}

/// What the encoders read in state `s`: the carriage La, the rod's compression L0 − L (0 in
/// flight, the rod on its stop), the hip height, the leg angle θ and the hip's forward position
/// (both 0 on the 1D robot, whose sensors do not read them).
fn readings(s: &PlantState, l0_m: f64) -> [f64; AXES] {
    let compression = if s.leg.is_some() { l0_m - s.l_m } else { 0.0 };
    [s.la_m, compression, s.hip_y_m, s.theta_rad, s.hip_x_m]
}
