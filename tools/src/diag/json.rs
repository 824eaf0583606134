//! The JSON form of every payload, as `hopper tap --json` prints it and `hopper log` records it,
//! the JSON Schemas of the MCAP channels, and the way back from JSON to the payloads (replay).
//!
//! Every field of a payload appears under its own name and unit (codes also by name, e.g.
//! `phase` and `phase_name`). Floats are written by serde_json in their shortest round-trip form
//! and read back with its `float_roundtrip` parser, so a value survives the trip bit for bit:
//! replay depends on it. A plan carries only its `n_samples` used reference samples.

use can_driver::CanFrame;
use ipc_types::{
    CommandResponse, Event, EventKind, FaultReason, NodeCode, PLAN_SAMPLES, Phase, Plan,
    PlanValidity, RefSample, StateSample, Stats,
};
use serde::Serialize;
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

/// A state sample as JSON (serialised straight from this struct: the recorder writes one per
/// cycle, so no intermediate `Value`).
#[derive(Serialize)]
struct StateJson {
    cycle: u64,
    t_s: f64,
    phase: u32,
    phase_name: &'static str,
    flags: u32,
    stance_id: u64,
    la_m: f64,
    l_m: f64,
    y_m: f64,
    dla_m_per_s: f64,
    dl_m_per_s: f64,
    dy_m_per_s: f64,
    u_a: f64,
    u_ff_a: f64,
    u_efl_a: f64,
    wakeup_latency_s: f64,
    apex_target_m: f64,
    // The planar robot's leg angle, hip position and hip torque (0 on the 1D robot).
    theta_rad: f64,
    dtheta_rad_per_s: f64,
    x_m: f64,
    dx_m_per_s: f64,
    tau_n_m: f64,
}

impl From<&StateSample> for StateJson {
    fn from(s: &StateSample) -> Self {
        Self {
            cycle: s.cycle,
            t_s: s.t_s,
            phase: s.phase,
            phase_name: phase_str(s.phase),
            flags: s.flags,
            stance_id: s.stance_id,
            la_m: s.la_m,
            l_m: s.l_m,
            y_m: s.y_m,
            dla_m_per_s: s.dla_m_per_s,
            dl_m_per_s: s.dl_m_per_s,
            dy_m_per_s: s.dy_m_per_s,
            u_a: s.u_a,
            u_ff_a: s.u_ff_a,
            u_efl_a: s.u_efl_a,
            wakeup_latency_s: s.wakeup_latency_s,
            apex_target_m: s.apex_target_m,
            theta_rad: s.theta_rad,
            dtheta_rad_per_s: s.dtheta_rad_per_s,
            x_m: s.x_m,
            dx_m_per_s: s.dx_m_per_s,
            tau_n_m: s.tau_n_m,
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

pub fn event(e: &Event) -> Value {
    let reason = if e.reason == 0 {
        "none".to_string()
    } else {
        name_of(FaultReason::from_code(e.reason), e.reason)
    };
    json!({
        "cycle": e.cycle,
        "t_s": e.t_s,
        "stance_id": e.stance_id,
        "kind": e.kind,
        "kind_name": name_of(EventKind::from_code(e.kind), e.kind),
        "reason": e.reason,
        "reason_name": reason,
        "node": e.node,
        "node_name": name_of(NodeCode::from_code(e.node), e.node),
        "value": e.value,
    })
}

fn ref_sample(r: &RefSample) -> Value {
    json!({
        "la_m": r.la_m,
        "l_m": r.l_m,
        "dla_m_per_s": r.dla_m_per_s,
        "dl_m_per_s": r.dl_m_per_s,
        "ddl_m_per_s2": r.ddl_m_per_s2,
        "dddl_m_per_s3": r.dddl_m_per_s3,
        "ddddl_m_per_s4": r.ddddl_m_per_s4,
    })
}

pub fn plan(p: &Plan) -> Value {
    let n = (p.n_samples as usize).min(PLAN_SAMPLES);
    json!({
        "stance_id": p.stance_id,
        "u_ff_a": p.u_ff_a,
        "predicted_apex_m": p.predicted_apex_m,
        "h_des_m": p.h_des_m,
        "ground_m": p.ground_m,
        "dt_s": p.dt_s,
        "n_samples": p.n_samples,
        "validity": p.validity,
        "validity_name": name_of(PlanValidity::from_code(p.validity), p.validity),
        "samples": p.samples[..n].iter().map(ref_sample).collect::<Vec<_>>(),
    })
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

pub fn stats(s: &Stats) -> Value {
    let used = s
        .latency_bins
        .iter()
        .rposition(|&c| c != 0)
        .map_or(0, |i| i + 1);
    let p = |q| latency_percentile_us(s, q).unwrap_or(0.0);
    json!({
        "t_s": s.t_s,
        "cycles": s.cycles,
        "deadline_misses": s.deadline_misses,
        "latency_p50_us": p(0.5),
        "latency_p99_us": p(0.99),
        "latency_p999_us": p(0.999),
        "latency_max_s": s.latency_max_s,
        "latency_overflow": s.latency_overflow,
        "compute_last_s": s.compute_last_s,
        "compute_max_s": s.compute_max_s,
        "compute_sum_s": s.compute_sum_s,
        "can_rx_frames": s.can_rx_frames,
        "can_tx_frames": s.can_tx_frames,
        "can_error_frames": s.can_error_frames,
        "can_lost_frames": s.can_lost_frames,
        "can_rejected_frames": s.can_rejected_frames,
        "plans_applied": s.plans_applied,
        "plan_fallbacks": s.plan_fallbacks,
        "plans_ignored": s.plans_ignored,
        "plan_latency_max_s": s.plan_latency_max_s,
        "plan_latency_sum_s": s.plan_latency_sum_s,
        "faults": s.faults,
        "skipped_releases": s.skipped_releases,
        "publish_dropped": s.publish_dropped,
        "latency_bins": &s.latency_bins[..used],
    })
}

pub fn response(r: &CommandResponse) -> Value {
    let fault = if r.fault_reason == 0 {
        "none".to_string()
    } else {
        name_of(FaultReason::from_code(r.fault_reason), r.fault_reason)
    };
    json!({
        "request_id": r.request_id,
        "status": name_of(ipc_types::CommandStatus::from_code(r.status), r.status),
        "phase": phase_name(r.phase),
        "fault": fault,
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

/// Reading payloads back: every field must be present with the right type.
fn field<'a>(v: &'a Value, what: &str, key: &str) -> Result<&'a Value, String> {
    v.get(key)
        .ok_or_else(|| format!("{what}: field `{key}` is missing"))
}

fn f64_of(v: &Value, what: &str, key: &str) -> Result<f64, String> {
    field(v, what, key)?
        .as_f64()
        .ok_or_else(|| format!("{what}: field `{key}` is not a number"))
}

fn u64_of(v: &Value, what: &str, key: &str) -> Result<u64, String> {
    field(v, what, key)?
        .as_u64()
        .ok_or_else(|| format!("{what}: field `{key}` is not an unsigned integer"))
}

fn u32_of(v: &Value, what: &str, key: &str) -> Result<u32, String> {
    u32::try_from(u64_of(v, what, key)?)
        .map_err(|_| format!("{what}: field `{key}` does not fit 32 bits"))
}

pub fn state_from(v: &Value) -> Result<StateSample, String> {
    const W: &str = "state sample";
    let f = |k| f64_of(v, W, k);
    let s = StateSample {
        cycle: u64_of(v, W, "cycle")?,
        t_s: f("t_s")?,
        phase: u32_of(v, W, "phase")?,
        flags: u32_of(v, W, "flags")?,
        stance_id: u64_of(v, W, "stance_id")?,
        la_m: f("la_m")?,
        l_m: f("l_m")?,
        y_m: f("y_m")?,
        dla_m_per_s: f("dla_m_per_s")?,
        dl_m_per_s: f("dl_m_per_s")?,
        dy_m_per_s: f("dy_m_per_s")?,
        u_a: f("u_a")?,
        u_ff_a: f("u_ff_a")?,
        u_efl_a: f("u_efl_a")?,
        wakeup_latency_s: f("wakeup_latency_s")?,
        apex_target_m: f("apex_target_m")?,
        theta_rad: f("theta_rad")?,
        dtheta_rad_per_s: f("dtheta_rad_per_s")?,
        x_m: f("x_m")?,
        dx_m_per_s: f("dx_m_per_s")?,
        tau_n_m: f("tau_n_m")?,
        ..StateSample::zeroed()
    };
    s.validate().map_err(|e| e.to_string())?;
    Ok(s)
}

pub fn event_from(v: &Value) -> Result<Event, String> {
    const W: &str = "event";
    let mut e = Event::new(
        EventKind::Apex,
        u64_of(v, W, "cycle")?,
        f64_of(v, W, "t_s")?,
        u64_of(v, W, "stance_id")?,
        f64_of(v, W, "value")?,
    );
    e.kind = u32_of(v, W, "kind")?;
    e.reason = u32_of(v, W, "reason")?;
    e.node = u32_of(v, W, "node")?;
    e.validate().map_err(|e| e.to_string())?;
    Ok(e)
}

/// A plan from its JSON (boxed: 28 KB).
pub fn plan_from(v: &Value) -> Result<Box<Plan>, String> {
    const W: &str = "plan";
    let mut p = Box::new(Plan::zeroed());
    p.stance_id = u64_of(v, W, "stance_id")?;
    p.u_ff_a = f64_of(v, W, "u_ff_a")?;
    p.predicted_apex_m = f64_of(v, W, "predicted_apex_m")?;
    p.h_des_m = f64_of(v, W, "h_des_m")?;
    p.ground_m = f64_of(v, W, "ground_m")?;
    p.dt_s = f64_of(v, W, "dt_s")?;
    p.n_samples = u32_of(v, W, "n_samples")?;
    p.validity = u32_of(v, W, "validity")?;
    let samples = field(v, W, "samples")?
        .as_array()
        .ok_or("plan: field `samples` is not an array")?;
    if samples.len() != p.n_samples as usize || samples.len() > PLAN_SAMPLES {
        return Err(format!(
            "plan: {} samples recorded but n_samples = {} (at most {PLAN_SAMPLES})",
            samples.len(),
            p.n_samples
        ));
    }
    const S: &str = "plan sample";
    for (out, s) in p.samples.iter_mut().zip(samples) {
        *out = RefSample {
            la_m: f64_of(s, S, "la_m")?,
            l_m: f64_of(s, S, "l_m")?,
            dla_m_per_s: f64_of(s, S, "dla_m_per_s")?,
            dl_m_per_s: f64_of(s, S, "dl_m_per_s")?,
            ddl_m_per_s2: f64_of(s, S, "ddl_m_per_s2")?,
            dddl_m_per_s3: f64_of(s, S, "dddl_m_per_s3")?,
            ddddl_m_per_s4: f64_of(s, S, "ddddl_m_per_s4")?,
        };
    }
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
            "state sample: field `l_m` is missing"
        );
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
