//! Where the robot is, as `hopper hw check` hears it: the last encoder estimates of the
//! actuator, the leg encoder and the body encoder through the CAN layout's units (offset, sign,
//! lead) and hopperd's reading of them (L = L0 − compression), before anything is armed.
//!
//! An offset or a sign that is wrong shows here: the carriage at rest sits on its home stop
//! (the spring's pre-load holds it there at 0 A), so La must read within hopperd's soft limits
//! `safety.la_min_m … la_max_m` (outside them hopperd would fault at once when armed), and the
//! leg can never be longer than its extension stop (L ≤ L0 + [`L_ABOVE_L0_TOLERANCE_M`]).

use crate::hw_cmd::check::Heard;
use can_driver::layout::CanLayout;
use serde_json::{Value, json};

/// How far above L0 a reading of L may be (encoder noise) before it says the zero is wrong.
pub const L_ABOVE_L0_TOLERANCE_M: f64 = 0.002;

/// The positions read, in model units (None: no estimate from that node).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Positions {
    pub la_m: Option<f64>,
    pub l_m: Option<f64>,
    pub y_m: Option<f64>,
}

/// The bounds the readings are held to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub la_min_m: f64,
    pub la_max_m: f64,
    pub l0_m: f64,
}

impl Bounds {
    /// hopperd's soft limits and the model's L0, from the stack's configs.
    pub fn of(s: &stack_config::StackConfig) -> Self {
        Self {
            la_min_m: s.daemon.safety.la_min_m,
            la_max_m: s.daemon.safety.la_max_m,
            l0_m: s.model.model.l0_m,
        }
    }
}

impl Positions {
    /// The last estimates of `heard` through `layout`'s units.
    pub fn read(heard: &Heard, layout: &CanLayout, l0_m: f64) -> Self {
        let pos = |id: u8| {
            heard
                .nodes
                .iter()
                .find(|n| n.node_id == id)
                .and_then(|n| n.last_pos_rev)
                .map(f64::from)
        };
        let m = |id: u8, units: Result<can_driver::units::AxisUnits, _>| {
            Some(units.ok()?.m_from_rev(pos(id)?))
        };
        let compression = m(layout.leg_encoder.node_id, layout.leg_encoder.units());
        Self {
            la_m: m(layout.actuator.node_id, layout.actuator.units()),
            l_m: compression.map(|c| l0_m - c),
            y_m: m(layout.body_encoder.node_id, layout.body_encoder.units()),
        }
    }

    /// Why the readings say an offset or sign is wrong (empty: plausible).
    pub fn problems(&self, b: Bounds) -> Vec<String> {
        let mut p = Vec::new();
        if let Some(la) = self.la_m
            && !(b.la_min_m..=b.la_max_m).contains(&la)
        {
            p.push(format!(
                "La reads {la:.4} m, outside safety.la_min_m … la_max_m = {} … {} m \
                 (actuator offset_m or sign?)",
                b.la_min_m, b.la_max_m
            ));
        }
        if let Some(l) = self.l_m
            && !(l > 0.0 && l <= b.l0_m + L_ABOVE_L0_TOLERANCE_M)
        {
            p.push(format!(
                "L reads {l:.4} m, the leg cannot be longer than L0 = {} m nor ≤ 0 \
                 (leg_encoder offset_m or sign?)",
                b.l0_m
            ));
        }
        p
    }

    pub fn line(&self, b: Bounds) -> String {
        let show = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4} m"));
        let problems = self.problems(b);
        format!(
            "{} positions  La {}  L {}  hip y {}{}",
            if problems.is_empty() { "PASS" } else { "FAIL" },
            show(self.la_m),
            show(self.l_m),
            show(self.y_m),
            if problems.is_empty() {
                String::new()
            } else {
                format!("  — {}", problems.join("; "))
            }
        )
    }

    pub fn to_json(self, b: Bounds) -> Value {
        json!({"la_m": self.la_m, "l_m": self.l_m, "y_m": self.y_m, "problems": self.problems(b)})
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    const B: Bounds = Bounds {
        la_min_m: -0.005,
        la_max_m: 0.105,
        l0_m: 0.534,
    };

    fn at(la_m: f64, l_m: f64) -> Positions {
        Positions {
            la_m: Some(la_m),
            l_m: Some(l_m),
            y_m: Some(0.6),
        }
    }

    #[test]
    fn a_robot_at_rest_passes_and_a_wrong_zero_is_named() {
        assert!(at(0.0, 0.534).problems(B).is_empty());
        assert!(at(0.0, 0.520).problems(B).is_empty(), "at rest on its foot");
        let p = at(-0.05, 0.534).problems(B);
        assert_eq!(p.len(), 1);
        assert!(p[0].starts_with("La reads -0.0500 m"), "{p:?}");
        let p = at(0.0, 0.548).problems(B);
        assert!(p[0].contains("leg_encoder offset_m or sign"), "{p:?}");
        assert!(
            at(0.0, 0.534)
                .line(B)
                .starts_with("PASS positions  La 0.0000 m")
        );
        let none = Positions {
            la_m: None,
            l_m: None,
            y_m: None,
        };
        assert!(
            none.problems(B).is_empty(),
            "silent nodes fail in the node lines"
        );
    }
}
