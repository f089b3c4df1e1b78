//! `lunar-targetd export`: a session rewritten with Foxglove's well-known schemas (the
//! `foxglove` SDK), so Foxglove shows something useful:
//! - `/scene` (`foxglove.SceneUpdate`, frame `icrf_earth`, 1 unit = 1 km): the Earth, and per
//!   succeeded request the coast arc from the burn to perilune (re-propagated with the engine's
//!   dynamics), the Moon at perilune, and the burn as an arrow along ΔV;
//! - `/targeting/telemetry` (JSON with a JSON schema): every convergence telemetry field,
//!   plottable, with the request id;
//! - `/events` (`foxglove.Log`): the daemon's events and every ack that was not ACCEPTED.
//!
//! Log times are the recorded ones.

use std::collections::HashMap;
use std::path::Path;

use foxglove::messages::{
    ArrowPrimitive, Color, LinePrimitive, Log, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
    Timestamp, Vector3,
};
use lunar_proto as proto;
use nalgebra::{SVector, Vector3 as V3};

use super::RecordError;
use super::channels;
use super::replay::Recording;
use crate::astro::Body;
use crate::astro::constants::de421;
use crate::astro::ephemeris::{Ephemeris, KernelSet};
use crate::astro::forces::{EphemerisGravity, ZonalHarmonics};
use crate::propagate::integrator::IntegratorOptions;
use crate::propagate::propagate_state_recorded;

#[derive(Clone, Debug, PartialEq)]
pub struct ExportReport {
    pub scene_updates: usize,
    pub telemetry: usize,
    pub logs: usize,
    /// Per drawn arc: | |arc end − Moon| − recorded r_p |, km. Small when the arc drawn is the
    /// trajectory the daemon solved for.
    pub arc_perilune_error_km: Vec<f64>,
}

const TELEMETRY_SCHEMA: &str = r#"{"type":"object","properties":{"request_id":{"type":"string"},"iteration":{"type":"integer"},"residual_norm":{"type":"number"},"tolerance_ratio":{"type":"number"},"step_norm":{"type":"number"},"function_evaluations":{"type":"integer"},"jacobian_evaluations":{"type":"integer"}}}"#;

fn timestamp(log_time_ns: u64) -> Timestamp {
    Timestamp::new((log_time_ns / 1_000_000_000) as u32, (log_time_ns % 1_000_000_000) as u32)
}

fn at(p: V3<f64>) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 { x: p.x, y: p.y, z: p.z }),
        orientation: Some(Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }),
    })
}

fn color(r: f64, g: f64, b: f64) -> Option<Color> {
    Some(Color { r, g, b, a: 1.0 })
}

fn sphere(centre: V3<f64>, radius_km: f64, c: Option<Color>) -> SpherePrimitive {
    let d = 2.0 * radius_km;
    SpherePrimitive { pose: at(centre), size: Some(Vector3 { x: d, y: d, z: d }), color: c }
}

/// The quaternion turning +x onto `dir` (Foxglove arrows point along their pose's +x).
fn along(dir: V3<f64>) -> Quaternion {
    let d = dir.normalize();
    let x = V3::x();
    let axis = x.cross(&d);
    let s = axis.norm();
    let c = x.dot(&d);
    if s < 1e-12 {
        return if c > 0.0 {
            Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
        } else {
            Quaternion { x: 0.0, y: 0.0, z: 1.0, w: 0.0 }
        };
    }
    let angle = s.atan2(c);
    let a = axis / s * (angle / 2.0).sin();
    Quaternion { x: a.x, y: a.y, z: a.z, w: (angle / 2.0).cos() }
}

#[derive(Default)]
struct Exchange {
    request: Option<proto::TargetRequest>,
    result: Option<proto::TargetingResult>,
    burn: Option<(u64, proto::BurnCommand)>,
}

pub fn export(recording: &Recording, out: &Path) -> Result<ExportReport, RecordError> {
    let ctx = foxglove::Context::new();
    let writer = ctx.mcap_writer().create_new_buffered_file(out).map_err(|e| RecordError::Mcap(e.to_string()))?;
    let scene = ctx.channel_builder("/scene").build::<SceneUpdate>();
    let events = ctx.channel_builder("/events").build::<Log>();
    let telemetry = ctx
        .channel_builder("/targeting/telemetry")
        .message_encoding("json")
        .schema(foxglove::Schema::new("lunar.ConvergenceTelemetry", "jsonschema", TELEMETRY_SCHEMA.as_bytes().to_vec()))
        .build_raw()
        .map_err(|e| RecordError::Mcap(e.to_string()))?;

    let eph: std::sync::Arc<dyn Ephemeris> = KernelSet::embedded_de421();
    let mut report = ExportReport { scene_updates: 0, telemetry: 0, logs: 0, arc_perilune_error_km: Vec::new() };
    let first_time = recording.messages.iter().map(|m| m.log_time).min().unwrap_or(0);
    let earth = SceneEntity {
        timestamp: Some(timestamp(first_time)),
        frame_id: "icrf_earth".into(),
        id: "earth".into(),
        spheres: vec![sphere(V3::zeros(), de421::EARTH_MEAN_RADIUS_KM, color(0.2, 0.4, 1.0))],
        ..Default::default()
    };
    scene.log_with_time(&SceneUpdate { deletions: vec![], entities: vec![earth] }, first_time);
    report.scene_updates += 1;

    let mut exchanges: HashMap<String, Exchange> = HashMap::new();
    for m in &recording.messages {
        let s = channels::schema_for_topic(&m.topic);
        if s == channels::TARGET_REQUEST {
            if let Ok(proto::TargetRequestMsg::V1(r)) = proto::decode(&m.data) {
                exchanges.entry(r.request_id.clone()).or_default().request.get_or_insert(r);
            }
        } else if s == channels::TELEMETRY {
            if let Ok(proto::ConvergenceTelemetryMsg::V1(t)) = proto::decode(&m.data) {
                let json = serde_json::json!({
                    "request_id": t.request_id, "iteration": t.iteration, "residual_norm": t.residual_norm,
                    "tolerance_ratio": t.tolerance_ratio, "step_norm": t.step_norm,
                    "function_evaluations": t.function_evaluations, "jacobian_evaluations": t.jacobian_evaluations,
                });
                telemetry
                    .log_with_meta(json.to_string().as_bytes(), foxglove::PartialMetadata::with_log_time(m.log_time));
                report.telemetry += 1;
            }
        } else if s == channels::RESULT {
            if let Ok(proto::TargetingResultMsg::V1(r)) = proto::decode(&m.data) {
                exchanges.entry(r.request_id.clone()).or_default().result.get_or_insert(r);
            }
        } else if s == channels::BURN {
            if let Ok(proto::BurnCommandMsg::V1(b)) = proto::decode(&m.data) {
                exchanges.entry(b.request_id.clone()).or_default().burn.get_or_insert((m.log_time, b));
            }
        } else if s == channels::EVENT {
            if let Ok(proto::EventMsg::V1(e)) = proto::decode(&m.data) {
                let level = match e.severity {
                    proto::Severity::Info => 2,
                    proto::Severity::Warning => 3,
                    proto::Severity::Error => 4,
                };
                let log = Log {
                    timestamp: Some(timestamp(m.log_time)),
                    level,
                    message: e.message,
                    name: e.code,
                    ..Default::default()
                };
                events.log_with_time(&log, m.log_time);
                report.logs += 1;
            }
        } else if s == channels::REQUEST_ACK
            && let Ok(proto::RequestAckMsg::V1(a)) = proto::decode(&m.data)
            && a.status != proto::AckStatus::Accepted
        {
            let field = a.field.map(|f| format!(" [{f}]")).unwrap_or_default();
            let log = Log {
                timestamp: Some(timestamp(m.log_time)),
                level: 3,
                message: format!("{}: {:?}{field} {}", a.request_id, a.status, a.message),
                name: "ack".into(),
                ..Default::default()
            };
            events.log_with_time(&log, m.log_time);
            report.logs += 1;
        }
    }

    let mut ids: Vec<&String> = exchanges.keys().collect();
    ids.sort();
    for rid in ids {
        let ex = &exchanges[rid];
        let (Some(request), Some(result), Some((log_time, burn))) = (&ex.request, &ex.result, &ex.burn) else {
            continue;
        };
        let Some(perilune) = &result.perilune else { continue };
        let mut g = EphemerisGravity::earth_moon_sun(eph.clone());
        let model = match &request.spec {
            proto::TargetSpec::Tli(t) => t.model,
            proto::TargetSpec::Midcourse(m) => m.model,
            // The TLI targeter's point-mass model, in which the perilune was flown.
            proto::TargetSpec::FreeReturn(_) => proto::GravityModel::PointMass,
            // An LOI answers with a burn plan and no BurnCommand (its arcs are not drawn yet); a
            // scan with a grid.
            proto::TargetSpec::Loi(_) | proto::TargetSpec::Scan(_) | proto::TargetSpec::CrtbpFreeReturn(_) => continue,
        };
        if model == proto::GravityModel::PointMassJ2J4 {
            g = g.with_earth_zonal(ZonalHarmonics::earth_egm96());
        }
        // The BurnCommand carries ΔV only: the arc starts from the request's departure
        // (coplanar parking orbit) or the vehicle's nav state, as the engine's did.
        let Some((r0, v0)) = departure_state(recording, request, burn, eph.as_ref()) else { continue };
        let t0 = burn.ignition_epoch_tdb_s;
        let state = SVector::<f64, 6>::new(r0.x, r0.y, r0.z, v0.x, v0.y, v0.z);
        let Ok((_, traj)) =
            propagate_state_recorded(&g, t0, &state, perilune.epoch_tdb_s, &IntegratorOptions::default(), &mut [])
        else {
            continue;
        };
        let n = 400;
        let points: Vec<Point3> = (0..=n)
            .filter_map(|i| traj.at(t0 + (perilune.epoch_tdb_s - t0) * i as f64 / n as f64))
            .map(|s| Point3 { x: s[0], y: s[1], z: s[2] })
            .collect();
        let moon = eph
            .state(
                Body::Moon,
                Body::Earth,
                crate::astro::EpochTdb::from_tdb_seconds(perilune.epoch_tdb_s)
                    .map_err(|e| RecordError::Invalid(e.to_string()))?,
            )
            .map_err(|e| RecordError::Invalid(e.to_string()))?;
        if let Some(end) = points.last() {
            let miss = (V3::new(end.x, end.y, end.z) - moon.position_km).norm() - perilune.radius_km;
            report.arc_perilune_error_km.push(miss.abs());
        }
        let dv = V3::from(burn.dv_icrf_km_s);
        let arrow = ArrowPrimitive {
            pose: Some(Pose { position: Some(Vector3 { x: r0.x, y: r0.y, z: r0.z }), orientation: Some(along(dv)) }),
            shaft_length: 20_000.0,
            shaft_diameter: 1_500.0,
            head_length: 8_000.0,
            head_diameter: 4_000.0,
            color: color(1.0, 0.3, 0.1),
        };
        let entity = SceneEntity {
            timestamp: Some(timestamp(*log_time)),
            frame_id: "icrf_earth".into(),
            id: format!("request/{rid}"),
            lines: vec![LinePrimitive {
                r#type: 0,
                pose: at(V3::zeros()),
                thickness: 2.0,
                scale_invariant: true,
                points,
                color: color(1.0, 1.0, 0.3),
                ..Default::default()
            }],
            spheres: vec![sphere(moon.position_km, de421::MOON_MEAN_RADIUS_KM, color(0.7, 0.7, 0.7))],
            arrows: vec![arrow],
            ..Default::default()
        };
        scene.log_with_time(&SceneUpdate { deletions: vec![], entities: vec![entity] }, *log_time);
        report.scene_updates += 1;
    }
    writer.close().map_err(|e| RecordError::Mcap(e.to_string()))?;
    Ok(report)
}

/// The post-burn state at ignition: the parking-orbit state the coplanar formulation departs
/// from (ΔV along velocity), or the vehicle's last nav state before the request, plus ΔV.
fn departure_state(
    recording: &Recording,
    request: &proto::TargetRequest,
    burn: &proto::BurnCommand,
    eph: &dyn Ephemeris,
) -> Option<(V3<f64>, V3<f64>)> {
    let dv = V3::from(burn.dv_icrf_km_s);
    match &request.spec {
        proto::TargetSpec::Tli(proto::TliSpec {
            departure: proto::TliDeparture::Coplanar { epoch_tdb_s, parking_altitude_km },
            ..
        }) => {
            let epoch = crate::astro::EpochTdb::from_tdb_seconds(*epoch_tdb_s).ok()?;
            let orbit = crate::mission::tli::CoplanarParkingOrbit::new(epoch, *parking_altitude_km, eph).ok()?;
            // The seed formulation burns along the velocity (Eq. 25, φ = 0): the departure phase
            // is where the parking velocity is parallel to ΔV. A 0.1° scan, then golden-section
            // refinement to 1e-12 rad.
            let cos_at = |g: f64| orbit.parking_state(g).velocity_km_s.normalize().dot(&dv.normalize());
            let step = 0.1f64.to_radians();
            let coarse = (0..3600).map(|i| i as f64 * step).max_by(|a, b| cos_at(*a).total_cmp(&cos_at(*b)))?;
            let (mut a, mut b) = (coarse - step, coarse + step);
            let phi = (5f64.sqrt() - 1.0) / 2.0;
            while b - a > 1e-12 {
                let (c, d) = (b - phi * (b - a), a + phi * (b - a));
                if cos_at(c) > cos_at(d) {
                    b = d;
                } else {
                    a = c;
                }
            }
            let s = orbit.parking_state(0.5 * (a + b));
            Some((s.position_km, s.velocity_km_s + dv))
        }
        _ => {
            let nav = recording
                .messages
                .iter()
                .filter(|m| channels::schema_for_topic(&m.topic) == channels::NAV_STATE)
                .filter_map(|m| proto::decode::<proto::NavStateMsg>(&m.data).ok())
                .map(|proto::NavStateMsg::V1(n)| n)
                .filter(|n| n.vehicle == request.vehicle && n.frame == proto::StateFrame::IcrfEarth)
                .last()?;
            Some((V3::from(nav.position_km), V3::from(nav.velocity_km_s) + dv))
        }
    }
}
