//! `hopper run` on a real bus (one the kernel does not call vcan, `launcher::arming`): before
//! anything starts, the interface, the drives and their positions are checked (`hopper hw
//! check`'s rules; any failure ends the run, nothing armed), the config must name a calibration
//! (`files.calibration`: hopperd arms a real bus only with one), and hopperd gets `--arm` only on a person's intent: `--arm`, or `arm`
//! typed at the terminal after the bus, the drives found and the targets are shown. Without a
//! terminal and without `--arm` the run is refused (exit 2).

use crate::cli_error::CliError;
use crate::hw_cmd::check::{Expected, Heard};
use crate::hw_cmd::positions::{Bounds, Positions};
use launcher::arming::{Arming, Intent};
use std::io::{BufRead, Write};
use std::path::Path;

/// A run on a real bus, as `hopper run` will start it.
pub struct RealRun<'a> {
    pub bus: &'a str,
    /// Why the bus is real (the kernel's answer).
    pub why: &'a str,
    /// The hopperd config (None: the embedded one).
    pub config: Option<&'a Path>,
    pub hops: usize,
    pub targets_m: &'a [f64],
}

/// The interface, the drives and their positions checked as `hopper hw check` does (any
/// failure ends the run before anything starts), then a person's intent to arm
/// ([`operator_arming`]; `flag`: `--arm`).
pub fn check_and_ask(run: &RealRun<'_>, flag: bool) -> Result<Arming, CliError> {
    let bus = run.bus;
    let stack = stack_config::load(run.config).map_err(|e| CliError::Input(e.to_string()))?;
    let bounds = Bounds::of(&stack);
    let layout = stack.can;
    eprintln!(
        "hopper run: {bus} is a real CAN bus ({}); checking it (nothing is sent)",
        run.why
    );
    if let Some(link) = crate::hw_cmd::interface_check(bus, crate::hw_cmd::BITRATE_BPS)? {
        for line in &link.lines {
            eprintln!("  {line}");
        }
        if !link.pass {
            return Err(CliError::Runtime(format!(
                "{bus}: the interface's settings are wrong (above); nothing was started or armed"
            )));
        }
    }
    let heard = crate::hw_cmd::listen(bus, &layout, std::time::Duration::from_secs(1))?;
    let expected = Expected::of(&layout);
    require_healthy(bus, &heard, expected)?;
    let at = Positions::read(&heard, &layout, bounds.l0_m);
    if !at.problems(bounds).is_empty() {
        return Err(CliError::Runtime(format!(
            "the encoders on {bus} say an offset or a sign is wrong; nothing was started or \
             armed:\n{}",
            at.line(bounds)
        )));
    }
    let Some(calibration) = &stack.calibration else {
        return Err(CliError::Input(format!(
            "{bus} is a real CAN bus and the config names no calibration (files.calibration): \
             hopperd arms the robot only calibrated; take one with `hopper calibrate --bus {bus} \
             --config <hopperd.toml>` (docs/hardware.md, Calibration); nothing was started or armed"
        )));
    };
    eprintln!(
        "hopper run: calibration of {} on {}",
        calibration.taken.date_utc, calibration.taken.bus
    );
    let briefing = Briefing {
        bus,
        why: run.why,
        heard: &heard,
        expected,
        hops: run.hops,
        targets_m: run.targets_m,
    };
    let (mut input, mut output) = (std::io::stdin().lock(), std::io::stderr());
    let terminal = at_terminal().then_some((
        &mut input as &mut dyn BufRead,
        &mut output as &mut dyn Write,
    ));
    operator_arming(&briefing, flag, terminal)
}

/// What the person is shown before being asked.
pub struct Briefing<'a> {
    pub bus: &'a str,
    /// Why the bus is real (the kernel's answer).
    pub why: &'a str,
    pub heard: &'a Heard,
    pub expected: Expected,
    pub hops: usize,
    pub targets_m: &'a [f64],
}

impl Briefing<'_> {
    /// The drives found, then the targets: the first few, the range, how many hops.
    pub fn text(&self) -> String {
        let mut t = format!(
            "{} is a real CAN bus ({}).\nDrives found:\n",
            self.bus, self.why
        );
        for line in self.heard.lines(self.expected) {
            t += &format!("  {line}\n");
        }
        let shown: Vec<String> = self
            .targets_m
            .iter()
            .take(5)
            .map(|h| format!("{h:.3}"))
            .collect();
        let (lo, hi) = self
            .targets_m
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), h| {
                (lo.min(*h), hi.max(*h))
            });
        t += &format!(
            "Targets: {} hops, apex {} m{} (range {lo:.3}–{hi:.3} m)\n",
            self.hops,
            shown.join(", "),
            if self.targets_m.len() > 5 {
                ", …"
            } else {
                ""
            }
        );
        t
    }
}

/// A person's intent to arm: `--arm` (`flag`), or `arm` answered at `terminal` after the
/// briefing; no terminal and no flag is a refusal (exit 2), any other answer ends the run.
pub fn operator_arming(
    briefing: &Briefing<'_>,
    flag: bool,
    terminal: Option<(&mut dyn BufRead, &mut dyn Write)>,
) -> Result<Arming, CliError> {
    if flag {
        return Ok(Arming::Operator(Intent::Flag));
    }
    let Some((input, output)) = terminal else {
        return Err(no_intent(briefing.bus, briefing.why));
    };
    let ask = format!(
        "{}Type `arm` to arm the drives on {} and fly these targets; anything else aborts: ",
        briefing.text(),
        briefing.bus
    );
    output
        .write_all(ask.as_bytes())
        .and_then(|()| output.flush())
        .map_err(|e| CliError::Runtime(format!("cannot ask at the terminal: {e}")))?;
    let mut answer = String::new();
    input
        .read_line(&mut answer)
        .map_err(|e| CliError::Runtime(format!("cannot read the answer: {e}")))?;
    if answer.trim() == "arm" {
        Ok(Arming::Operator(Intent::Confirmed))
    } else {
        Err(CliError::Runtime(format!(
            "not armed (answer {:?}); nothing was started",
            answer.trim()
        )))
    }
}

/// The refusal when there is neither `--arm` nor a terminal to ask at (exit 2).
pub fn no_intent(bus: &str, why: &str) -> CliError {
    CliError::Input(format!(
        "{bus} is a real CAN bus ({why}): hopper run arms the drives only with --arm, or after \
         you type `arm` at a terminal; nothing was started"
    ))
}

/// Whether a person can be asked: stdin and stderr are terminals.
pub fn at_terminal() -> bool {
    use std::io::IsTerminal;
    std::io::stdin().is_terminal() && std::io::stderr().is_terminal()
}

/// The hw check's verdict: a failing node ends the run before anything starts.
pub fn require_healthy(bus: &str, heard: &Heard, expected: Expected) -> Result<(), CliError> {
    if heard.passed(expected) {
        return Ok(());
    }
    Err(CliError::Runtime(format!(
        "the drives on {bus} did not pass the hw check; nothing was started or armed:\n{}",
        heard.lines(expected).join("\n")
    )))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::hw_cmd::check::NodeReport;

    fn heard(error: u32) -> Heard {
        let node = |role, id| NodeReport {
            role,
            node_id: id,
            heartbeats: 10,
            estimates: 1000,
            axis_state: Some(1),
            axis_error: if id == 1 { error } else { 0 },
            last_pos_rev: Some(0.0),
        };
        Heard {
            nodes: vec![node("actuator", 1), node("leg_encoder", 2)],
            window_s: 1.0,
            unknown_nodes: vec![],
            error_frames: 0,
        }
    }

    const EXPECTED: Expected = Expected {
        heartbeat_hz: 10.0,
        encoder_hz: 1000.0,
    };

    fn briefing(h: &Heard) -> Briefing<'_> {
        Briefing {
            bus: "can1",
            why: "the kernel reports can1 as a \"can\" interface, not vcan",
            heard: h,
            expected: EXPECTED,
            hops: 30,
            targets_m: &[0.674, 0.7, 0.65, 0.62, 0.71, 0.784],
        }
    }

    fn ask(answer: &str) -> (Result<Arming, CliError>, String) {
        let h = heard(0);
        let mut input = std::io::Cursor::new(answer.as_bytes().to_vec());
        let mut output = Vec::new();
        let r = operator_arming(&briefing(&h), false, Some((&mut input, &mut output)));
        (r, String::from_utf8(output).unwrap())
    }

    #[test]
    fn arming_needs_the_flag_or_a_typed_arm_after_seeing_bus_drives_and_targets() {
        let h = heard(0);
        let b = briefing(&h);
        assert_eq!(
            operator_arming(&b, true, None).unwrap(),
            Arming::Operator(Intent::Flag)
        );
        let e = operator_arming(&b, false, None).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.to_string().contains("--arm"), "{e}");
        let (r, shown) = ask("arm\n");
        assert_eq!(r.unwrap(), Arming::Operator(Intent::Confirmed));
        assert!(shown.contains("can1 is a real CAN bus"), "{shown}");
        assert!(shown.contains("PASS node  1 actuator"), "{shown}");
        assert!(shown.contains("30 hops, apex 0.674, 0.700"), "{shown}");
        assert!(shown.contains("0.620–0.784 m"), "{shown}");
        for no in ["yes\n", "\n", "", "ARM please\n"] {
            let (r, _) = ask(no);
            assert_eq!(r.unwrap_err().exit_code(), 1, "{no:?}");
        }
    }

    #[test]
    fn a_drive_in_error_stops_the_run_before_anything_starts() {
        assert!(require_healthy("can1", &heard(0), EXPECTED).is_ok());
        let e = require_healthy("can1", &heard(0x800), EXPECTED).unwrap_err();
        assert!(e.to_string().contains("axis error 0x800"), "{e}");
    }
}
