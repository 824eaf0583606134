//! The JSON form of every payload, as `hopper tap --json` prints it and `hopper log` records it,
//! the JSON Schemas of the MCAP channels, and the way back from JSON to the payloads (replay).
//!
//! Every field of a payload appears under its own name and unit (codes also by name, e.g.
//! `phase` and `phase_name`). Floats are written by serde_json in their shortest round-trip form
//! and read back with its `float_roundtrip` parser, so a value survives the trip bit for bit:
//! replay depends on it. A plan carries only its `n_samples` used reference samples.

use can_driver::CanFrame;
use ipc_types::{
    BeliefSource, CommandResponse, Event, EventKind, FaultReason, ModelEstimate, ModelResetReason,
    NodeCode, PLAN_SAMPLES, Phase, Plan, PlanValidity, RefSample, StateSample, Stats,
};
use serde::Serialize;
use serde::de::DeserializeOwned;
use serde_json::{Map, Value, json};

/// Name of a code, or "unknown(N)".
fn name_of<T: std::fmt::Debug, E>(r: Result<T, E>, code: u32) -> String {
    match r {
        Ok(v) => format!("{v:?}").to_lowercase(),
        Err(_) => format!("unknown({code})"),
    }
}

pub fn phase_name(code: u32) -> String {
    phase_str(code).to_string()
}

/// Lower-case name of a phase code ("unknown" for a code no variant has).
pub fn phase_str(code: u32) -> &'static str {
    match Phase::from_code(code) {
        Ok(Phase::Idle) => "idle",
        Ok(Phase::Armed) => "armed",
        Ok(Phase::Flight) => "flight",
        Ok(Phase::Stance) => "stance",
        Ok(Phase::Fault) => "fault",
        Err(_) => "unknown",
    }
}

/// A state sample's JSON: its derived fields and the phase by name. The recorder writes one per
/// cycle, serialised straight from this struct (no intermediate `Value`).
#[derive(Serialize)]
struct StateJson<'a> {
    #[serde(flatten)]
    sample: &'a StateSample,
    phase_name: &'static str,
}

impl<'a> From<&'a StateSample> for StateJson<'a> {
    fn from(sample: &'a StateSample) -> Self {
        Self {
            sample,
            phase_name: phase_str(sample.phase),
        }
    }
}

pub fn state(s: &StateSample) -> Value {
    serde_json::to_value(StateJson::from(s)).unwrap_or(Value::Null)
}

/// [`state`] appended to `out` as JSON text.
pub fn write_state(out: &mut Vec<u8>, s: &StateSample) -> Result<(), String> {
    serde_json::to_writer(out, &StateJson::from(s)).map_err(|e| e.to_string())
}

/// A fault reason's name, "none" for 0.
fn reason_name(code: u32) -> String {
    if code == 0 {
        "none".to_string()
    } else {
        name_of(FaultReason::from_code(code), code)
    }
}

#[derive(Serialize)]
struct EventJson<'a> {
    #[serde(flatten)]
    event: &'a Event,
    kind_name: String,
    reason_name: String,
    node_name: String,
}

pub fn event(e: &Event) -> Value {
    let named = EventJson {
        event: e,
        kind_name: name_of(EventKind::from_code(e.kind), e.kind),
        reason_name: reason_name(e.reason),
        node_name: name_of(NodeCode::from_code(e.node), e.node),
    };
    serde_json::to_value(named).unwrap_or(Value::Null)
}

/// A plan's JSON: its derived fields, the validity by name and only the `n_samples` used samples.
#[derive(Serialize)]
struct PlanJson<'a> {
    #[serde(flatten)]
    plan: &'a Plan,
    validity_name: String,
    samples: &'a [RefSample],
}

pub fn plan(p: &Plan) -> Value {
    let n = (p.n_samples as usize).min(PLAN_SAMPLES);
    let named = PlanJson {
        plan: p,
        validity_name: name_of(PlanValidity::from_code(p.validity), p.validity),
        samples: &p.samples[..n],
    };
    serde_json::to_value(named).unwrap_or(Value::Null)
}

/// A model estimate's JSON (hopper/model): its derived fields and the codes by name.
#[derive(Serialize)]
struct ModelJson<'a> {
    #[serde(flatten)]
    model: &'a ModelEstimate,
    reset_reason_name: String,
    source_name: String,
}

pub fn model(m: &ModelEstimate) -> Value {
    let named = ModelJson {
        model: m,
        reset_reason_name: name_of(ModelResetReason::from_code(m.reset_reason), m.reset_reason),
        source_name: name_of(BeliefSource::from_code(m.source), m.source),
    };
    serde_json::to_value(named).unwrap_or(Value::Null)
}

/// Wake-up latency percentiles (µs, upper edge of the nearest-rank 1 µs bin) from the histogram.
pub fn latency_percentile_us(s: &Stats, q: f64) -> Option<f64> {
    let total: u64 = s.latency_bins.iter().sum::<u64>() + s.latency_overflow;
    if total == 0 {
        return None;
    }
    let rank = ((q * total as f64).ceil() as u64).clamp(1, total);
    let mut seen = 0;
    for (i, &c) in s.latency_bins.iter().enumerate() {
        seen += c;
        if seen >= rank {
            return Some((i + 1) as f64 * ipc_types::LATENCY_BIN_S * 1e6);
        }
    }
    // In the overflow: report the largest latency seen.
    Some(s.latency_max_s * 1e6)
}

/// Stats' JSON: the derived fields (the wake-up bins up to the last used one) and the p50, p99
/// and p99.9 wake-up latencies.
#[derive(Serialize)]
struct StatsJson<'a> {
    #[serde(flatten)]
    stats: &'a Stats,
    latency_p50_us: f64,
    latency_p99_us: f64,
    latency_p999_us: f64,
}

pub fn stats(s: &Stats) -> Value {
    let p = |q| latency_percentile_us(s, q).unwrap_or(0.0);
    let named = StatsJson {
        stats: s,
        latency_p50_us: p(0.5),
        latency_p99_us: p(0.99),
        latency_p999_us: p(0.999),
    };
    serde_json::to_value(named).unwrap_or(Value::Null)
}

/// A command's answer as `hopper cmd` prints it: every code by name (not the derived form).
pub fn response(r: &CommandResponse) -> Value {
    json!({
        "request_id": r.request_id,
        "status": name_of(ipc_types::CommandStatus::from_code(r.status), r.status),
        "phase": phase_name(r.phase),
        "fault": reason_name(r.fault_reason),
        "band_min_m": r.band_min_m,
        "band_max_m": r.band_max_m,
    })
}

#[derive(Serialize)]
struct CanFrameJson<'a> {
    t_s: f64,
    id: u32,
    extended: bool,
    remote: bool,
    error: bool,
    len: usize,
    data: &'a [u8],
}

impl<'a> CanFrameJson<'a> {
    fn new(f: &'a CanFrame, t_s: f64) -> Self {
        Self {
            t_s,
            id: f.id(),
            extended: f.is_extended(),
            remote: f.is_remote(),
            error: f.is_error(),
            len: f.len(),
            data: f.data(),
        }
    }
}

pub fn can_frame(f: &CanFrame, t_s: f64) -> Value {
    serde_json::to_value(CanFrameJson::new(f, t_s)).unwrap_or(Value::Null)
}

/// [`can_frame`] appended to `out` as JSON text.
pub fn write_can_frame(out: &mut Vec<u8>, f: &CanFrame, t_s: f64) -> Result<(), String> {
    serde_json::to_writer(out, &CanFrameJson::new(f, t_s)).map_err(|e| e.to_string())
}

/// A JSON Schema (draft 2020-12) describing `example`: every field with its JSON type.
pub fn schema_of(title: &str, example: &Value) -> Value {
    let mut s = schema_node(example);
    if let Value::Object(m) = &mut s {
        m.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        m.insert("title".into(), json!(title));
    }
    s
}

fn schema_node(v: &Value) -> Value {
    match v {
        Value::Null => json!({"type": "null"}),
        Value::Bool(_) => json!({"type": "boolean"}),
        Value::Number(n) if n.is_f64() => json!({"type": "number"}),
        Value::Number(_) => json!({"type": "integer"}),
        Value::String(_) => json!({"type": "string"}),
        Value::Array(a) => match a.first() {
            Some(first) => json!({"type": "array", "items": schema_node(first)}),
            None => json!({"type": "array"}),
        },
        Value::Object(m) => {
            let props: Map<String, Value> =
                m.iter().map(|(k, v)| (k.clone(), schema_node(v))).collect();
            json!({"type": "object", "properties": props})
        }
    }
}

/// Examples from which the channel schemas are derived (a plan with one sample, so that the
/// schema describes the sample objects; a stats message with one bin).
pub fn example_plan() -> Value {
    let mut p = Plan::zeroed();
    p.n_samples = 1;
    plan(&p)
}

pub fn example_stats() -> Value {
    let mut s = Stats::zeroed();
    s.latency_bins[0] = 1;
    stats(&s)
}

/// A payload from its JSON: every derived field must be present with the right type (the names
/// are ignored), then the payload's own checks.
fn from_json<T: DeserializeOwned>(v: &Value, what: &str) -> Result<T, String> {
    T::deserialize(v).map_err(|e| format!("{what}: {e}"))
}

pub fn state_from(v: &Value) -> Result<StateSample, String> {
    let s: StateSample = from_json(v, "state sample")?;
    s.validate().map_err(|e| e.to_string())?;
    Ok(s)
}

pub fn event_from(v: &Value) -> Result<Event, String> {
    let e: Event = from_json(v, "event")?;
    e.validate().map_err(|e| e.to_string())?;
    Ok(e)
}

/// A plan from its JSON (boxed: 28 KB).
pub fn plan_from(v: &Value) -> Result<Box<Plan>, String> {
    let mut p: Box<Plan> = Box::new(from_json(v, "plan")?);
    let samples: Vec<RefSample> = from_json(
        v.get("samples").ok_or("plan: missing field `samples`")?,
        "plan samples",
    )?;
    if samples.len() != p.n_samples as usize || samples.len() > PLAN_SAMPLES {
        return Err(format!(
            "plan: {} samples recorded but n_samples = {} (at most {PLAN_SAMPLES})",
            samples.len(),
            p.n_samples
        ));
    }
    p.samples[..samples.len()].copy_from_slice(&samples);
    p.validate().map_err(|e| e.to_string())?;
    Ok(p)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    /// Values whose shortest decimal form is long: a lossy float parser would change them.
    const AWKWARD: [f64; 4] = [0.1 + 0.2, 1.0 / 3.0, 5e-324, 2.2250738585072014e-308];

    #[test]
    fn a_state_sample_survives_json_bit_for_bit() {
        for (i, &x) in AWKWARD.iter().enumerate() {
            let mut s = StateSample::zeroed();
            s.cycle = 17 + i as u64;
            s.phase = Phase::Stance.code();
            s.u_a = x;
            s.la_m = -x;
            s.dl_m_per_s = x * 1e10;
            s.theta_rad = -x;
            s.dx_m_per_s = x * 3.0;
            s.tau_n_m = x;
            let text = serde_json::to_string(&state(&s)).unwrap();
            let back = state_from(&serde_json::from_str(&text).unwrap()).unwrap();
            assert_eq!(back.u_a.to_bits(), s.u_a.to_bits(), "{text}");
            assert_eq!(back, s);
        }
    }

    #[test]
    fn a_plan_survives_json_with_its_used_samples() {
        let mut p = Plan::zeroed();
        p.stance_id = 9;
        p.n_samples = 3;
        p.dt_s = 0.001;
        p.u_ff_a = 1.0 / 3.0;
        p.validity = PlanValidity::Reached.code();
        p.samples[2].ddddl_m_per_s4 = 0.1 + 0.2;
        let v = plan(&p);
        assert_eq!(v["samples"].as_array().unwrap().len(), 3);
        let back = plan_from(&serde_json::from_str(&v.to_string()).unwrap()).unwrap();
        assert_eq!(*back, p);
    }

    #[test]
    fn a_missing_or_mistyped_field_is_named() {
        let mut v = state(&StateSample::zeroed());
        v.as_object_mut().unwrap().remove("l_m");
        assert_eq!(
            state_from(&v).unwrap_err(),
            "state sample: missing field `l_m`"
        );
        let mut v = state(&StateSample::zeroed());
        v["cycle"] = json!("seven");
        let e = state_from(&v).unwrap_err();
        assert!(e.starts_with("state sample: invalid type: string"), "{e}");
        let mut v = state(&StateSample::zeroed());
        v["phase"] = json!(99);
        assert!(state_from(&v).unwrap_err().contains("phase code 99"));
    }

    #[test]
    fn the_schema_names_every_field_with_its_type() {
        let s = schema_of("StateSample", &state(&StateSample::zeroed()));
        assert_eq!(s["properties"]["l_m"]["type"], "number");
        assert_eq!(s["properties"]["cycle"]["type"], "integer");
        assert_eq!(s["properties"]["phase_name"]["type"], "string");
        let p = schema_of("Plan", &example_plan());
        assert_eq!(
            p["properties"]["samples"]["items"]["properties"]["l_m"]["type"],
            "number"
        );
    }

    fn keys(v: &Value) -> Vec<String> {
        let mut k: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        k.sort();
        k
    }

    fn sorted(names: &[&str]) -> Vec<String> {
        let mut k: Vec<String> = names.iter().map(|s| s.to_string()).collect();
        k.sort();
        k
    }

    /// The derived JSON has exactly the keys the hand-written one had (recordings stay readable).
    #[test]
    fn every_payload_keeps_its_json_keys() {
        let state_keys = [
            "cycle",
            "t_s",
            "phase",
            "phase_name",
            "flags",
            "stance_id",
            "la_m",
            "l_m",
            "y_m",
            "dla_m_per_s",
            "dl_m_per_s",
            "dy_m_per_s",
            "u_a",
            "u_ff_a",
            "u_efl_a",
            "wakeup_latency_s",
            "apex_target_m",
            "theta_rad",
            "dtheta_rad_per_s",
            "x_m",
            "dx_m_per_s",
            "tau_n_m",
            "plan_from_cycle",
            "i_est_a",
            "la_read_m",
            "l_read_m",
            "u_prev_a",
            "iq_a",
        ];
        assert_eq!(keys(&state(&StateSample::zeroed())), sorted(&state_keys));
        let event_keys = [
            "cycle",
            "t_s",
            "stance_id",
            "kind",
            "kind_name",
            "reason",
            "reason_name",
            "node",
            "node_name",
            "value",
        ];
        let e = Event::new(EventKind::Apex, 1, 0.5, 2, 0.7);
        assert_eq!(keys(&event(&e)), sorted(&event_keys));
        let plan_keys = [
            "stance_id",
            "u_ff_a",
            "predicted_apex_m",
            "h_des_m",
            "ground_m",
            "dt_s",
            "n_samples",
            "validity",
            "validity_name",
            "from_cycle",
            "gamma_n_per_a",
            "b1_n_s_per_m",
            "f1_n",
            "k_n_per_m",
            "samples",
        ];
        assert_eq!(keys(&example_plan()), sorted(&plan_keys));
        let sample_keys = [
            "la_m",
            "l_m",
            "dla_m_per_s",
            "dl_m_per_s",
            "ddl_m_per_s2",
            "dddl_m_per_s3",
            "ddddl_m_per_s4",
        ];
        assert_eq!(keys(&example_plan()["samples"][0]), sorted(&sample_keys));
        let stats_keys = [
            "t_s",
            "cycles",
            "deadline_misses",
            "latency_p50_us",
            "latency_p99_us",
            "latency_p999_us",
            "latency_max_s",
            "latency_overflow",
            "compute_last_s",
            "compute_max_s",
            "compute_sum_s",
            "can_rx_frames",
            "can_tx_frames",
            "can_error_frames",
            "can_lost_frames",
            "can_rejected_frames",
            "plans_applied",
            "plan_fallbacks",
            "plans_ignored",
            "replans_applied",
            "replans_stale",
            "replans_failed",
            "plan_latency_max_s",
            "plan_latency_sum_s",
            "faults",
            "skipped_releases",
            "publish_dropped",
            "latency_bins",
        ];
        assert_eq!(keys(&example_stats()), sorted(&stats_keys));
        let model_keys = [
            "t_s",
            "cycle",
            "hops",
            "gamma_n_per_a",
            "b1_n_s_per_m",
            "f1_n",
            "k_n_per_m",
            "gamma_std_n_per_a",
            "b1_std_n_s_per_m",
            "f1_std_n",
            "k_std_n_per_m",
            "samples_used",
            "samples_skipped",
            "windows",
            "windows_dropped",
            "resets",
            "reset_reason",
            "reset_reason_name",
            "reset_param",
            "reset_value",
            "source",
            "source_name",
            "identifying",
        ];
        assert_eq!(keys(&model(&ModelEstimate::zeroed())), sorted(&model_keys));
    }

    #[test]
    fn stats_carry_the_wake_up_bins_up_to_the_last_used_one() {
        let mut s = Stats::zeroed();
        s.latency_bins[0] = 5;
        s.latency_bins[3] = 2;
        assert_eq!(stats(&s)["latency_bins"], json!([5, 0, 0, 2]));
        assert_eq!(stats(&Stats::zeroed())["latency_bins"], json!([]));
    }

    #[test]
    fn an_event_survives_json_with_its_names() {
        let mut e = Event::new(EventKind::Fault, 4, 1.0 / 3.0, 2, 0.1 + 0.2);
        e.reason = FaultReason::StaleEncoder.code();
        let v = event(&e);
        assert_eq!(v["kind_name"], "fault");
        assert_eq!(event_from(&v).unwrap(), e);
    }

    #[test]
    fn latency_percentiles_are_nearest_rank_bin_upper_edges() {
        let mut s = Stats::zeroed();
        s.latency_bins[3] = 98;
        s.latency_bins[10] = 2;
        assert_eq!(latency_percentile_us(&s, 0.5), Some(4.0));
        assert_eq!(latency_percentile_us(&s, 0.99), Some(11.0));
        assert_eq!(latency_percentile_us(&Stats::zeroed(), 0.5), None);
    }
}
