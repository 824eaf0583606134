//! The serde attributes' helpers (feature `serde`): what the payloads' derived Serialize and
//! Deserialize need beyond their plain fields.
//!
//! The JSON form of a payload (what `hopper tap --json` prints and `hopper log` records) is its
//! fields under their own names, without the [`Header`] and the padding: a payload read back from
//! JSON gets the header this build writes, and the reader's `validate()` checks the rest. A
//! [`Plan`](crate::Plan)'s reference table is left out of the derive (only its first `n_samples`
//! mean anything and a field cannot see another): the writer adds them next to it.

use crate::layout::{Header, PayloadKind};
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serializer};

/// The kind a payload's header names.
pub(crate) trait Kind {
    const KIND: PayloadKind;
}

macro_rules! kinds {
    ($($payload:ident => $kind:ident),+) => {
        $(impl Kind for crate::$payload {
            const KIND: PayloadKind = PayloadKind::$kind;
        })+
    };
}

kinds!(
    StateSample => State,
    Event => Event,
    Plan => Plan,
    CommandRequest => CommandRequest,
    CommandResponse => CommandResponse,
    Stats => Stats,
    ModelEstimate => Model
);

/// The header this build writes for the payload `P`: what a payload read from JSON gets.
pub(crate) fn header<P: Kind>() -> Header {
    Header::new(P::KIND)
}

/// The reference table a plan read from JSON starts with (its samples are filled in by the reader).
pub(crate) fn zero_samples() -> [crate::RefSample; crate::PLAN_SAMPLES] {
    [crate::RefSample::ZERO; crate::PLAN_SAMPLES]
}

/// A counter array up to its last non-zero entry (`[3, 0, 1, 0, 0]` → `[3, 0, 1]`): lossless,
/// since what is cut is zeros, and short for a histogram whose far bins are empty (the 1000
/// wake-up bins of `Stats`, past serde's 32-element arrays anyway).
pub(crate) mod used_prefix {
    use super::*;

    pub fn serialize<S: Serializer, const N: usize>(a: &[u64; N], s: S) -> Result<S::Ok, S::Error> {
        let used = a.iter().rposition(|&c| c != 0).map_or(0, |i| i + 1);
        s.collect_seq(&a[..used])
    }

    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(
        d: D,
    ) -> Result<[u64; N], D::Error> {
        let v = Vec::<u64>::deserialize(d)?;
        let mut a = [0; N];
        a.get_mut(..v.len())
            .ok_or_else(|| D::Error::invalid_length(v.len(), &format!("at most {N}").as_str()))?
            .copy_from_slice(&v);
        Ok(a)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may unwrap: a panic is the failure report
mod tests {
    use crate::{Event, EventKind, LATENCY_BINS, Plan, Stats};

    #[test]
    fn a_payload_read_back_has_this_builds_header_and_passes_its_checks() {
        let e = Event::new(EventKind::Apex, 3, 0.1 + 0.2, 1, 1.0 / 3.0);
        let text = serde_json::to_string(&e).unwrap();
        assert!(!text.contains("header") && !text.contains("_pad"), "{text}");
        let back: Event = serde_json::from_str(&text).unwrap();
        assert_eq!(back, e);
        assert!(back.validate().is_ok());
        let p: Plan =
            serde_json::from_str(&serde_json::to_string(&Plan::zeroed()).unwrap()).unwrap();
        assert_eq!(p, Plan::zeroed());
    }

    #[test]
    fn the_wake_up_bins_travel_up_to_the_last_used_one() {
        let mut s = Stats::zeroed();
        s.latency_bins[2] = 7;
        s.latency_bins[LATENCY_BINS - 1] = 0;
        let v = serde_json::to_value(s).unwrap();
        assert_eq!(v["latency_bins"], serde_json::json!([0, 0, 7]));
        let back: Stats = serde_json::from_value(v.clone()).unwrap();
        assert_eq!(back, s);
        let mut long = v;
        long["latency_bins"] = serde_json::json!(vec![1; LATENCY_BINS + 1]);
        assert!(serde_json::from_value::<Stats>(long).is_err());
    }
}
