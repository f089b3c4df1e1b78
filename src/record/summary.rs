//! `lunar-targetd summary`: a session's requests, their answers and burns, one row each.

use std::collections::BTreeMap;
use std::fmt::Write;

use lunar_proto as proto;

use super::channels;
use super::replay::Recording;

#[derive(Default)]
struct Row {
    first_sequence: u32,
    kind: String,
    vehicle: String,
    ack: String,
    result: String,
    iterations: Option<u32>,
    telemetry: usize,
    dv_km_s: Option<f64>,
    rp_km: Option<f64>,
}

fn spec_kind(spec: &proto::TargetSpec) -> &'static str {
    match spec {
        proto::TargetSpec::Tli(t) => match t.departure {
            proto::TliDeparture::Coplanar { .. } => "tli-coplanar",
            proto::TliDeparture::FromNavState => "tli-from-nav",
        },
        proto::TargetSpec::Midcourse(_) => "midcourse",
        proto::TargetSpec::FreeReturn(_) => "free-return",
        proto::TargetSpec::Loi(l) => match l.model {
            proto::LoiModel::Crtbp => "loi-crtbp",
            proto::LoiModel::De421 { .. } => "loi-de421",
        },
        proto::TargetSpec::Scan(_) => "scan",
        proto::TargetSpec::CrtbpFreeReturn(_) => "free-return-crtbp",
        proto::TargetSpec::De421Scan(_) => "scan-de421",
        proto::TargetSpec::SteeredLoi(_) => "loi-steered",
        proto::TargetSpec::FeasibilityMap(_) => "feasibility-map",
    }
}

/// The table as text.
pub fn summary(recording: &Recording) -> String {
    let mut rows: BTreeMap<String, Row> = BTreeMap::new();
    let (mut rejected_without_id, mut events, mut housekeeping) = (0usize, 0usize, 0usize);
    for m in &recording.messages {
        let schema = channels::schema_for_topic(&m.topic);
        if schema == channels::TARGET_REQUEST {
            match proto::decode::<proto::TargetRequestMsg>(&m.data) {
                Ok(proto::TargetRequestMsg::V1(r)) => {
                    let row = rows.entry(r.request_id.clone()).or_default();
                    if row.kind.is_empty() {
                        row.first_sequence = m.sequence;
                        row.kind = spec_kind(&r.spec).into();
                        row.vehicle = r.vehicle.clone();
                    }
                }
                Err(_) => rejected_without_id += 1,
            }
        } else if schema == channels::REQUEST_ACK {
            if let Ok(proto::RequestAckMsg::V1(a)) = proto::decode(&m.data) {
                let row =
                    rows.entry(a.request_id).or_insert_with(|| Row { first_sequence: m.sequence, ..Row::default() });
                if row.ack.is_empty() {
                    row.ack = format!("{:?}", a.status);
                }
            }
        } else if schema == channels::TELEMETRY {
            if let Ok(proto::ConvergenceTelemetryMsg::V1(t)) = proto::decode(&m.data) {
                rows.entry(t.request_id).or_default().telemetry += 1;
            }
        } else if schema == channels::RESULT {
            if let Ok(proto::TargetingResultMsg::V1(r)) = proto::decode(&m.data) {
                let row = rows.entry(r.request_id).or_default();
                row.result = format!("{:?}", r.state);
                row.iterations = Some(r.iterations);
                row.rp_km = r.perilune.map(|p| p.radius_km);
            }
        } else if schema == channels::BURN {
            if let Ok(proto::BurnCommandMsg::V1(b)) = proto::decode(&m.data) {
                rows.entry(b.request_id).or_default().dv_km_s =
                    Some(b.dv_icrf_km_s.iter().map(|x| x * x).sum::<f64>().sqrt());
            }
        } else if schema == channels::PLAN {
            // Σ|ΔV| of the plan; a one-burn plan repeats its BurnCommand's.
            if let Ok(proto::BurnPlanMsg::V1(p)) = proto::decode(&m.data) {
                let norm = |v: &[f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
                rows.entry(p.request_id).or_default().dv_km_s = Some(p.burns.iter().map(|b| norm(&b.dv_km_s)).sum());
            }
        } else if schema == channels::EVENT {
            events += 1;
        } else if schema == channels::HOUSEKEEPING {
            housekeeping += 1;
        }
    }
    let mut out = String::new();
    let session = recording.metadata.get("session_id").map_or("?", |s| s.as_str());
    let _ = writeln!(out, "session {session}: {} messages, {} requests", recording.messages.len(), rows.len());
    let _ = writeln!(
        out,
        "{:<24} {:<13} {:<8} {:<16} {:<10} {:>5} {:>9} {:>12} {:>12}",
        "request", "kind", "vehicle", "ack", "result", "iter", "telemetry", "r_p km", "Σ|ΔV| km/s"
    );
    let mut sorted: Vec<(&String, &Row)> = rows.iter().collect();
    sorted.sort_by_key(|(_, r)| r.first_sequence);
    for (rid, r) in sorted {
        let opt = |x: Option<f64>, p: usize| x.map_or("-".to_string(), |v| format!("{v:.p$}"));
        let _ = writeln!(
            out,
            "{:<24} {:<13} {:<8} {:<16} {:<10} {:>5} {:>9} {:>12} {:>12}",
            rid,
            if r.kind.is_empty() { "-" } else { &r.kind },
            if r.vehicle.is_empty() { "-" } else { &r.vehicle },
            if r.ack.is_empty() { "-" } else { &r.ack },
            if r.result.is_empty() { "-" } else { &r.result },
            r.iterations.map_or("-".into(), |i| i.to_string()),
            r.telemetry,
            opt(r.rp_km, 3),
            opt(r.dv_km_s, 6),
        );
    }
    let _ = writeln!(
        out,
        "undecodable requests without an id: {rejected_without_id}; events: {events}; housekeeping: {housekeeping}"
    );
    out
}
