//! The bus between the controller and the drives: a command takes effect some time after it is
//! sent (transmission, the drive's own loop), with jitter, and a frame may be lost.

use rand::Rng;

/// Command latency and frame losses.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimingEffects {
    pub enabled: bool,
    /// From sending a command to the drive applying it, seconds (whole control periods, or a
    /// fraction of one).
    pub command_latency_s: f64,
    /// Extra latency, uniform in [0, this], drawn per command, seconds.
    pub latency_jitter_s: f64,
    /// Chance that one encoder's estimate frame of a cycle is lost (the controller keeps the
    /// last one it got from that encoder).
    pub estimate_loss_probability: f64,
    /// Chance that a command frame is lost (the drive keeps the last one it got).
    pub command_loss_probability: f64,
}

impl TimingEffects {
    pub const IDEAL: TimingEffects = TimingEffects {
        enabled: false,
        command_latency_s: 0.0,
        latency_jitter_s: 0.0,
        estimate_loss_probability: 0.0,
        command_loss_probability: 0.0,
    };
}

/// What the drives are told each cycle: the actuator's current and the hip torque.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    pub u_a: f64,
    pub tau_n_m: f64,
}

/// Commands in flight, at most this many (a latency of several periods at 8 drive steps each).
pub const MAX_IN_FLIGHT: usize = 32;

/// The commands on their way to the drives, each with the drive step it takes effect at.
#[derive(Debug, Clone)]
pub struct CommandLine {
    pending: [(u64, Command); MAX_IN_FLIGHT],
    len: usize,
    in_effect: Command,
}

impl Default for CommandLine {
    fn default() -> Self {
        CommandLine {
            pending: [(0, Command::default()); MAX_IN_FLIGHT],
            len: 0,
            in_effect: Command::default(),
        }
    }
}

impl CommandLine {
    /// Sends `c` at drive step `now`, taking effect `delay_steps` later; frames stay in order (a
    /// later command never overtakes an earlier one). A full line drops the oldest command.
    pub fn send(&mut self, c: Command, now: u64, delay_steps: u64) {
        let last = self.len.checked_sub(1).map_or(0, |i| self.pending[i].0);
        let at = (now + delay_steps).max(last);
        if self.len == MAX_IN_FLIGHT {
            self.pending.copy_within(1.., 0);
            self.len -= 1;
        }
        self.pending[self.len] = (at, c);
        self.len += 1;
    }

    /// The command the drives apply at drive step `now`.
    pub fn at(&mut self, now: u64) -> Command {
        let due = self.pending[..self.len]
            .iter()
            .take_while(|(at, _)| *at <= now)
            .count();
        if due > 0 {
            self.in_effect = self.pending[due - 1].1;
            self.pending.copy_within(due..self.len, 0);
            self.len -= due;
        }
        self.in_effect
    }
}

impl TimingEffects {
    /// Drive steps from sending to effect for one command: the latency plus its jitter, to the
    /// nearest step of `step_s`.
    pub fn delay_steps(&self, step_s: f64, rng: &mut impl Rng) -> u64 {
        let jitter = if self.latency_jitter_s > 0.0 {
            rng.random_range(0.0..=self.latency_jitter_s)
        } else {
            0.0
        };
        // `as` saturates; the profile bounds the latency to a few periods.
        ((self.command_latency_s + jitter) / step_s).round() as u64
    }

    /// Whether this frame is lost, with probability `p`.
    pub fn lost(p: f64, rng: &mut impl Rng) -> bool {
        p > 0.0 && rng.random_bool(p.min(1.0))
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn c(u_a: f64) -> Command {
        Command { u_a, tau_n_m: 0.0 }
    }

    #[test]
    fn a_command_takes_effect_exactly_its_latency_later() {
        // 8 drive steps a cycle, a latency of 2 cycles: the command of cycle k acts from cycle k + 2.
        let t = TimingEffects {
            enabled: true,
            command_latency_s: 2e-3,
            ..TimingEffects::IDEAL
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let steps = t.delay_steps(1e-3 / 8.0, &mut rng);
        assert_eq!(steps, 16);
        let mut line = CommandLine::default();
        let mut applied = Vec::new();
        for cycle in 0..6u64 {
            line.send(c(cycle as f64 + 1.0), cycle * 8, steps);
            for s in 0..8 {
                applied.push(line.at(cycle * 8 + s).u_a);
            }
        }
        let per_cycle: Vec<f64> = applied.chunks(8).map(|ch| ch[0]).collect();
        assert_eq!(per_cycle, [0.0, 0.0, 1.0, 2.0, 3.0, 4.0]);
        assert!(applied.chunks(8).all(|ch| ch.iter().all(|u| *u == ch[0])));
    }

    #[test]
    fn frames_stay_in_order_under_jitter() {
        let mut line = CommandLine::default();
        line.send(c(1.0), 0, 10);
        line.send(c(2.0), 1, 2); // would arrive first, but may not overtake
        assert_eq!(line.at(5).u_a, 0.0);
        assert_eq!(line.at(10).u_a, 2.0);
    }

    #[test]
    fn frames_are_lost_at_the_set_rate() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (n, p) = (200_000, 0.01);
        let lost = (0..n).filter(|_| TimingEffects::lost(p, &mut rng)).count() as f64;
        // Within 5 standard deviations of the binomial mean.
        let sd = (n as f64 * p * (1.0 - p)).sqrt();
        assert!((lost - n as f64 * p).abs() < 5.0 * sd, "{lost} lost of {n}");
        assert!(!TimingEffects::lost(0.0, &mut rng));
    }
}
