//! lunar-targetd's messages drawn in Foxglove's well-known schemas, one message at a time.
//! `export` feeds it a recording and writes MCAP; the daemon's live view (`bus::live_view`)
//! feeds it the session as it happens and serves it over Foxglove's WebSocket protocol. Same
//! channels, same schemas:
//! - `/scene` (`foxglove.SceneUpdate`, frame `icrf_earth`, 1 unit = 1 km): the Earth, and per
//!   succeeded request the coast arc from the burn to perilune (re-propagated with the engine's
//!   dynamics), the Moon at perilune, and the burn as an arrow along ΔV; per DE421 LOI, its
//!   legs LOI-0 → … → LOI-3 and one period of the LLO after it, each burn an arrow;
//! - `/targeting/telemetry` (JSON with a JSON schema): every convergence telemetry field,
//!   plottable, with the request id;
//! - `/housekeeping` (JSON): the daemon's counters, plottable;
//! - `/events` (`foxglove.Log`): the daemon's events and every ack that was not ACCEPTED.
//!
//! It reads messages by their key's shape (`channels::schema_for_topic`), so a recorded channel
//! topic and a live concrete key are the same to it.

use std::collections::HashMap;
use std::sync::Arc;

use foxglove::messages::{
    ArrowPrimitive, Color, LinePrimitive, Log, Point3, Pose, Quaternion, SceneEntity, SceneUpdate, SpherePrimitive,
    Timestamp, Vector3,
};
use foxglove::{Channel, Context, RawChannel};
use lunar_proto as proto;
use nalgebra::{SVector, Vector3 as V3};

use super::RecordError;
use super::channels;
use crate::astro::Body;
use crate::astro::constants::de421;
use crate::astro::ephemeris::Ephemeris;
use crate::astro::forces::{EphemerisGravity, ZonalHarmonics};
use crate::picture::ephemeris::{Coast, sample_coast};
use crate::propagate::integrator::IntegratorOptions;
use crate::propagate::propagate_state_recorded;

/// What was drawn.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExportReport {
    pub scene_updates: usize,
    pub telemetry: usize,
    pub housekeeping: usize,
    pub logs: usize,
    /// Per drawn arc: | |arc end − Moon| − recorded r_p |, km. Small when the arc drawn is the
    /// trajectory the daemon solved for.
    pub arc_perilune_error_km: Vec<f64>,
    /// Per drawn LOI leg (LOI-k → LOI-k+1): how far its end is from the plan's next burn, km.
    pub loi_leg_error_km: Vec<f64>,
    /// Pictures written (`export --pictures`).
    pub pictures: Vec<std::path::PathBuf>,
}

const TELEMETRY_SCHEMA: &str = r#"{"type":"object","properties":{"request_id":{"type":"string"},"iteration":{"type":"integer"},"residual_norm":{"type":"number"},"tolerance_ratio":{"type":"number"},"step_norm":{"type":"number"},"function_evaluations":{"type":"integer"},"jacobian_evaluations":{"type":"integer"}}}"#;
const HOUSEKEEPING_SCHEMA: &str = r#"{"type":"object","properties":{"lifecycle":{"type":"string"},"commands_accepted":{"type":"integer"},"commands_rejected":{"type":"integer"},"jobs_queued":{"type":"integer"},"jobs_active":{"type":"integer"},"jobs_done":{"type":"integer"},"jobs_failed":{"type":"integer"},"recorder_drops":{"type":"integer"},"live_view_drops":{"type":"integer"}}}"#;

/// Arcs kept to draw again for a viewer that subscribes late (the live view).
const KEPT_ARCS: usize = 64;
/// Requests waiting for their answer (the oldest forgotten first), and vehicles whose last nav
/// state is held (a new one beyond this is ignored, as the daemon refuses it): a live view's
/// memory must not grow with traffic.
const PENDING_EXCHANGES: usize = 1024;
const NAV_VEHICLES: usize = 256;

#[derive(Default)]
struct Exchange {
    request: Option<proto::TargetRequest>,
    /// The vehicle's last nav state when the request arrived: where a mid-course or onboard
    /// TLI departs from.
    nav: Option<proto::NavState>,
    result: Option<proto::TargetingResult>,
    burn: Option<(u64, proto::BurnCommand)>,
    plan: Option<(u64, proto::BurnPlan)>,
    drawn: bool,
}

/// The Foxglove channels and the state that turns a stream of lunar-targetd messages into them.
pub struct FoxgloveView {
    scene: Channel<SceneUpdate>,
    events: Channel<Log>,
    telemetry: Arc<RawChannel>,
    housekeeping: Arc<RawChannel>,
    ephemeris: Arc<dyn Ephemeris>,
    exchanges: HashMap<String, Exchange>,
    /// Exchange ids in order of arrival, for forgetting the oldest (may hold ids already gone).
    arrival: std::collections::VecDeque<String>,
    last_nav: HashMap<String, proto::NavState>,
    earth_drawn: bool,
    /// The Earth and the latest arcs, oldest first, for [`FoxgloveView::redraw_scene`].
    kept: Vec<SceneEntity>,
    /// Messages the live view could not take (its queue was full); `None` for an export.
    live_view_drops: Option<u64>,
    /// Each drawn coast with its request id, sampled for a picture, when
    /// [`FoxgloveView::keep_coasts`] asked.
    pub coasts: Option<Vec<(String, Coast)>>,
    pub report: ExportReport,
}

impl FoxgloveView {
    /// Declares the channels on `ctx` (whose sinks, an MCAP writer or a WebSocket server,
    /// decide where they go).
    pub fn new(ctx: &Arc<Context>, ephemeris: Arc<dyn Ephemeris>) -> Result<Self, RecordError> {
        let json = |topic: &str, name: &str, schema: &str| {
            ctx.channel_builder(topic)
                .message_encoding("json")
                .schema(foxglove::Schema::new(name, "jsonschema", schema.as_bytes().to_vec()))
                .build_raw()
                .map_err(|e| RecordError::Mcap(e.to_string()))
        };
        Ok(FoxgloveView {
            scene: ctx.channel_builder("/scene").build::<SceneUpdate>(),
            events: ctx.channel_builder("/events").build::<Log>(),
            telemetry: json("/targeting/telemetry", "lunar.ConvergenceTelemetry", TELEMETRY_SCHEMA)?,
            housekeeping: json("/housekeeping", "lunar.Housekeeping", HOUSEKEEPING_SCHEMA)?,
            ephemeris,
            exchanges: HashMap::new(),
            arrival: std::collections::VecDeque::new(),
            last_nav: HashMap::new(),
            earth_drawn: false,
            kept: Vec::new(),
            live_view_drops: None,
            coasts: None,
            report: ExportReport::default(),
        })
    }

    /// From now on every drawn coast is also kept, sampled for a picture (`export --pictures`;
    /// not the live view, whose memory must stay bounded).
    pub fn keep_coasts(&mut self) {
        self.coasts.get_or_insert_with(Vec::new);
    }

    /// The live view's own drop count, shown with the daemon's housekeeping counters.
    pub fn set_live_view_drops(&mut self, dropped: u64) {
        self.live_view_drops = Some(dropped);
    }

    /// Draws the Earth and the kept arcs again (a viewer subscribed after they were drawn).
    pub fn redraw_scene(&mut self, log_time_ns: u64) {
        if !self.kept.is_empty() {
            self.scene.log_with_time(&SceneUpdate { deletions: vec![], entities: self.kept.clone() }, log_time_ns);
            self.report.scene_updates += 1;
        }
    }

    /// One message as it was published or recorded on `topic`. Undecodable bytes draw nothing.
    pub fn observe(&mut self, topic: &str, log_time_ns: u64, data: &[u8]) {
        if !self.earth_drawn {
            self.earth_drawn = true;
            let earth = SceneEntity {
                timestamp: Some(timestamp(log_time_ns)),
                frame_id: "icrf_earth".into(),
                id: "earth".into(),
                spheres: vec![sphere(V3::zeros(), de421::EARTH_MEAN_RADIUS_KM, color(0.2, 0.4, 1.0))],
                ..Default::default()
            };
            self.keep(earth.clone());
            self.scene.log_with_time(&SceneUpdate { deletions: vec![], entities: vec![earth] }, log_time_ns);
            self.report.scene_updates += 1;
        }
        let s = channels::schema_for_topic(topic);
        let mut completed = None;
        if s == channels::NAV_STATE {
            if let Ok(proto::NavStateMsg::V1(n)) = proto::decode(data) {
                if self.last_nav.len() < NAV_VEHICLES || self.last_nav.contains_key(&n.vehicle) {
                    self.last_nav.insert(n.vehicle.clone(), n);
                }
            }
        } else if s == channels::TARGET_REQUEST {
            if let Ok(proto::TargetRequestMsg::V1(r)) = proto::decode(data) {
                let nav = self.last_nav.get(&r.vehicle).cloned();
                let ex = self.exchange(&r.request_id);
                if ex.request.is_none() {
                    ex.nav = nav;
                    ex.request = Some(r);
                }
            }
        } else if s == channels::TELEMETRY {
            if let Ok(proto::ConvergenceTelemetryMsg::V1(t)) = proto::decode(data) {
                let json = serde_json::json!({
                    "request_id": t.request_id, "iteration": t.iteration, "residual_norm": t.residual_norm,
                    "tolerance_ratio": t.tolerance_ratio, "step_norm": t.step_norm,
                    "function_evaluations": t.function_evaluations, "jacobian_evaluations": t.jacobian_evaluations,
                });
                self.telemetry
                    .log_with_meta(json.to_string().as_bytes(), foxglove::PartialMetadata::with_log_time(log_time_ns));
                self.report.telemetry += 1;
            }
        } else if s == channels::HOUSEKEEPING {
            if let Ok(proto::HousekeepingMsg::V1(h)) = proto::decode(data) {
                let mut json = serde_json::json!({
                    "lifecycle": format!("{:?}", h.lifecycle), "commands_accepted": h.commands_accepted,
                    "commands_rejected": h.commands_rejected, "jobs_queued": h.jobs_queued,
                    "jobs_active": h.jobs_active, "jobs_done": h.jobs_done, "jobs_failed": h.jobs_failed,
                    "recorder_drops": h.recorder_drops,
                });
                if let Some(d) = self.live_view_drops {
                    json["live_view_drops"] = d.into();
                }
                self.housekeeping
                    .log_with_meta(json.to_string().as_bytes(), foxglove::PartialMetadata::with_log_time(log_time_ns));
                self.report.housekeeping += 1;
            }
        } else if s == channels::RESULT {
            if let Ok(proto::TargetingResultMsg::V1(r)) = proto::decode(data) {
                let id = r.request_id.clone();
                self.exchange(&id).result.get_or_insert(r);
                completed = Some(id);
            }
        } else if s == channels::BURN {
            if let Ok(proto::BurnCommandMsg::V1(b)) = proto::decode(data) {
                let id = b.request_id.clone();
                self.exchange(&id).burn.get_or_insert((log_time_ns, b));
                completed = Some(id);
            }
        } else if s == channels::PLAN {
            if let Ok(proto::BurnPlanMsg::V1(p)) = proto::decode(data) {
                let id = p.request_id.clone();
                self.exchange(&id).plan.get_or_insert((log_time_ns, p));
                completed = Some(id);
            }
        } else if s == channels::EVENT {
            if let Ok(proto::EventMsg::V1(e)) = proto::decode(data) {
                let level = match e.severity {
                    proto::Severity::Info => 2,
                    proto::Severity::Warning => 3,
                    proto::Severity::Error => 4,
                };
                self.log(log_time_ns, level, e.code, e.message);
            }
        } else if s == channels::REQUEST_ACK
            && let Ok(proto::RequestAckMsg::V1(a)) = proto::decode(data)
            && a.status != proto::AckStatus::Accepted
        {
            let field = a.field.map(|f| format!(" [{f}]")).unwrap_or_default();
            self.log(log_time_ns, 3, "ack".into(), format!("{}: {:?}{field} {}", a.request_id, a.status, a.message));
        }
        if let Some(id) = completed {
            self.draw_arc(&id);
        }
    }

    /// Request `id`'s exchange, made if new; the oldest is forgotten beyond
    /// [`PENDING_EXCHANGES`].
    fn exchange(&mut self, id: &str) -> &mut Exchange {
        if !self.exchanges.contains_key(id) {
            while self.exchanges.len() >= PENDING_EXCHANGES {
                let Some(oldest) = self.arrival.pop_front() else { break };
                self.exchanges.remove(&oldest);
            }
            if self.arrival.len() > 2 * PENDING_EXCHANGES {
                let exchanges = &self.exchanges;
                self.arrival.retain(|a| exchanges.contains_key(a));
            }
            self.arrival.push_back(id.to_string());
        }
        self.exchanges.entry(id.to_string()).or_default()
    }

    fn log(&mut self, log_time_ns: u64, level: i32, name: String, message: String) {
        let log = Log { timestamp: Some(timestamp(log_time_ns)), level, message, name, ..Default::default() };
        self.events.log_with_time(&log, log_time_ns);
        self.report.logs += 1;
    }

    fn keep(&mut self, entity: SceneEntity) {
        self.kept.retain(|e| e.id != entity.id);
        // The Earth (first) stays; the oldest arc goes.
        if self.kept.len() > KEPT_ARCS {
            self.kept.remove(1);
        }
        self.kept.push(entity);
    }

    /// Draws request `id`'s arc once its request, result and burn (an LOI: its plan) are all
    /// known.
    fn draw_arc(&mut self, id: &str) {
        let Some(ex) = self.exchanges.get_mut(id) else { return };
        if let (false, Some(request), Some(_), Some((log_time, plan))) = (ex.drawn, &ex.request, &ex.result, &ex.plan)
            && let proto::TargetSpec::Loi(loi) = &request.spec
        {
            ex.drawn = true;
            let log_time = *log_time;
            if let Some((entity, errors)) = loi_entity(self.ephemeris.clone(), &request.request_id, loi, plan, log_time)
            {
                self.report.loi_leg_error_km.extend(errors);
                self.keep(entity.clone());
                self.scene.log_with_time(&SceneUpdate { deletions: vec![], entities: vec![entity] }, log_time);
                self.report.scene_updates += 1;
            }
            return;
        }
        let (false, Some(request), Some(result), Some((log_time, burn))) =
            (ex.drawn, &ex.request, &ex.result, &ex.burn)
        else {
            return;
        };
        ex.drawn = true;
        let log_time = *log_time;
        let keep = self.coasts.is_some();
        let Some((entity, miss_km, coast)) =
            arc_entity(self.ephemeris.clone(), request, ex.nav.as_ref(), result, burn, log_time, keep)
        else {
            return;
        };
        if let (Some(coasts), Some(coast)) = (&mut self.coasts, coast) {
            coasts.push((id.to_string(), coast));
        }
        self.report.arc_perilune_error_km.push(miss_km);
        self.keep(entity.clone());
        self.scene.log_with_time(&SceneUpdate { deletions: vec![], entities: vec![entity] }, log_time);
        self.report.scene_updates += 1;
    }
}

/// The coast from the burn to perilune, the Moon there and the burn arrow; with the arc's miss
/// of the recorded perilune radius, km, and (`keep_coast`) the coast sampled for a picture.
fn arc_entity(
    eph: Arc<dyn Ephemeris>,
    request: &proto::TargetRequest,
    nav: Option<&proto::NavState>,
    result: &proto::TargetingResult,
    burn: &proto::BurnCommand,
    log_time: u64,
    keep_coast: bool,
) -> Option<(SceneEntity, f64, Option<Coast>)> {
    let perilune = result.perilune.as_ref()?;
    let model = match &request.spec {
        proto::TargetSpec::Tli(t) => t.model,
        proto::TargetSpec::Midcourse(m) => m.model,
        // The TLI targeter's point-mass model, in which the perilune was flown.
        proto::TargetSpec::FreeReturn(_) => proto::GravityModel::PointMass,
        // An LOI answers with a burn plan and no BurnCommand (its arcs are not drawn yet); a
        // scan with a grid.
        proto::TargetSpec::Loi(_)
        | proto::TargetSpec::Scan(_)
        | proto::TargetSpec::CrtbpFreeReturn(_)
        | proto::TargetSpec::De421Scan(_)
        | proto::TargetSpec::SteeredLoi(_)
        | proto::TargetSpec::FeasibilityMap(_) => return None,
    };
    let mut g = EphemerisGravity::earth_moon_sun(eph.clone());
    if model == proto::GravityModel::PointMassJ2J4 {
        g = g.with_earth_zonal(ZonalHarmonics::earth_egm96());
    }
    // The BurnCommand carries ΔV only: the arc starts from the request's departure (coplanar
    // parking orbit) or the vehicle's nav state, as the engine's did.
    let (r0, v0) = departure_state(request, nav, burn, eph.as_ref())?;
    let t0 = burn.ignition_epoch_tdb_s;
    let state = SVector::<f64, 6>::new(r0.x, r0.y, r0.z, v0.x, v0.y, v0.z);
    let (_, traj) =
        propagate_state_recorded(&g, t0, &state, perilune.epoch_tdb_s, &IntegratorOptions::default(), &mut []).ok()?;
    let n = 400;
    let points: Vec<Point3> = (0..=n)
        .filter_map(|i| traj.at(t0 + (perilune.epoch_tdb_s - t0) * i as f64 / n as f64))
        .map(|s| Point3 { x: s[0], y: s[1], z: s[2] })
        .collect();
    let epoch = crate::astro::EpochTdb::from_tdb_seconds(perilune.epoch_tdb_s).ok()?;
    let moon = eph.state(Body::Moon, Body::Earth, epoch).ok()?;
    let end = points.last()?;
    let miss_km = ((V3::new(end.x, end.y, end.z) - moon.position_km).norm() - perilune.radius_km).abs();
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
        timestamp: Some(timestamp(log_time)),
        frame_id: "icrf_earth".into(),
        id: format!("request/{}", request.request_id),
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
    let coast = keep_coast.then(|| Coast {
        what: format!("request {}", request.request_id),
        samples: sample_coast(t0, perilune.epoch_tdb_s, |t| traj.at(t).map(|y| V3::new(y[0], y[1], y[2]))),
        dv_km_s: dv.norm(),
        perilune_radius_km: perilune.radius_km,
        perilune_latitude_deg: perilune.latitude_deg,
    });
    Some((entity, miss_km, coast))
}

/// A DE421 LOI's legs flown again from the plan (each burn's pre-burn state plus its ΔV, in
/// the LOI's own forces), Earth-centred for the scene; with each leg's miss of the next burn.
/// The CRTBP's plans have no calendar and are not drawn in this frame.
fn loi_entity(
    eph: Arc<dyn Ephemeris>,
    request_id: &str,
    loi: &proto::LoiSpec,
    plan: &proto::BurnPlan,
    log_time: u64,
) -> Option<(SceneEntity, Vec<f64>)> {
    use crate::mission::loi::ephemeris::{EphemerisLoiModel, ExtraForces};
    let proto::LoiModel::De421 { free_return_epoch_tdb_s, earth_j2, solar_radiation_pressure } = loi.model else {
        return None;
    };
    let forces = ExtraForces {
        earth_j2,
        srp: solar_radiation_pressure.then(crate::astro::forces::SolarRadiationPressure::seed001_example),
    };
    let epoch = crate::astro::EpochTdb::from_tdb_seconds(free_return_epoch_tdb_s).ok()?;
    let model = EphemerisLoiModel::new(eph.clone(), epoch, forces).ok()?;
    let moon_at = |t: f64| -> Option<V3<f64>> {
        let epoch = crate::astro::EpochTdb::from_tdb_seconds(t).ok()?;
        Some(eph.state(Body::Moon, Body::Earth, epoch).ok()?.position_km)
    };
    let burns: Vec<&proto::PlannedBurn> = plan.burns.iter().filter(|b| b.frame == proto::BurnFrame::IcrfMoon).collect();
    let (mut lines, mut arrows, mut errors) = (Vec::new(), Vec::new(), Vec::new());
    for (k, b) in burns.iter().enumerate() {
        let t0 = b.epoch_tdb_s?;
        let (r, v, dv) = (V3::from(b.position_km), V3::from(b.velocity_km_s), V3::from(b.dv_km_s));
        let at_burn = r + moon_at(t0)?;
        arrows.push(ArrowPrimitive {
            pose: Some(Pose {
                position: Some(Vector3 { x: at_burn.x, y: at_burn.y, z: at_burn.z }),
                orientation: Some(along(dv)),
            }),
            shaft_length: 2_000.0,
            shaft_diameter: 150.0,
            head_length: 800.0,
            head_diameter: 400.0,
            color: color(1.0, 0.3, 0.1),
        });
        // To the next burn, or once round the LLO after the last.
        let t1 = match burns.get(k + 1) {
            Some(next) => next.epoch_tdb_s?,
            None => t0 + std::f64::consts::TAU * (r.norm().powi(3) / de421::GM_MOON_KM3_S2).sqrt(),
        };
        let state = SVector::<f64, 6>::new(r.x, r.y, r.z, v.x + dv.x, v.y + dv.y, v.z + dv.z);
        let (sol, traj) =
            propagate_state_recorded(&model.moon_centred, t0, &state, t1, &IntegratorOptions::default(), &mut [])
                .ok()?;
        if let Some(next) = burns.get(k + 1) {
            errors.push((V3::new(sol.y[0], sol.y[1], sol.y[2]) - V3::from(next.position_km)).norm());
        }
        let n = 200;
        let points = (0..=n)
            .map(|i| t0 + (t1 - t0) * i as f64 / n as f64)
            .filter_map(|t| {
                let y = traj.at(t)?;
                let p = V3::new(y[0], y[1], y[2]) + moon_at(t)?;
                Some(Point3 { x: p.x, y: p.y, z: p.z })
            })
            .collect();
        lines.push(LinePrimitive {
            r#type: 0,
            pose: at(V3::zeros()),
            thickness: 2.0,
            scale_invariant: true,
            points,
            color: if k + 1 < burns.len() { color(1.0, 1.0, 0.3) } else { color(0.3, 1.0, 0.5) },
            ..Default::default()
        });
    }
    let moon = moon_at(burns.last()?.epoch_tdb_s?)?;
    let entity = SceneEntity {
        timestamp: Some(timestamp(log_time)),
        frame_id: "icrf_earth".into(),
        id: format!("request/{request_id}"),
        lines,
        spheres: vec![sphere(moon, de421::MOON_MEAN_RADIUS_KM, color(0.7, 0.7, 0.7))],
        arrows,
        ..Default::default()
    };
    Some((entity, errors))
}

/// The post-burn state at ignition: the parking-orbit state the coplanar formulation departs
/// from (ΔV along velocity), or the vehicle's nav state when the request came, plus ΔV.
fn departure_state(
    request: &proto::TargetRequest,
    nav: Option<&proto::NavState>,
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
            let nav = nav.filter(|n| n.frame == proto::StateFrame::IcrfEarth)?;
            Some((V3::from(nav.position_km), V3::from(nav.velocity_km_s) + dv))
        }
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

    // A live view runs as long as the daemon: requests that never get an answer (rejected, or a
    // flood) and nav states of made-up vehicles must not grow it.
    #[test]
    fn pending_requests_and_vehicles_stay_bounded() {
        let ctx = Context::new();
        let mut view = FoxgloveView::new(&ctx, crate::astro::ephemeris::KernelSet::embedded_de421()).unwrap();
        let header = proto::Header { proto_version: 1, sequence: 0, stamp_ns: 0, source: "t".into() };
        for i in 0..5000 {
            let request = proto::TargetRequest {
                header: header.clone(),
                request_id: format!("r{i}"),
                vehicle: format!("v{i}"),
                deadline_ns: None,
                spec: proto::TargetSpec::Loi(proto::LoiSpec {
                    llo: proto::LloSpec { altitude_km: 100.0, node_longitude_deg: 0.0, inclination_deg: 90.0 },
                    model: proto::LoiModel::Crtbp,
                    finite_burns: None,
                }),
            };
            let nav = proto::NavState {
                header: header.clone(),
                vehicle: format!("v{i}"),
                epoch_tdb_s: 0.0,
                frame: proto::StateFrame::IcrfEarth,
                position_km: [7000.0, 0.0, 0.0],
                velocity_km_s: [0.0, 7.5, 0.0],
            };
            view.observe("ns/lunar/v1/nav/state/x", 0, &proto::encode(&proto::NavStateMsg::V1(nav)).unwrap());
            view.observe(
                "ns/lunar/v1/targeting/request",
                0,
                &proto::encode(&proto::TargetRequestMsg::V1(request)).unwrap(),
            );
        }
        assert_eq!(view.exchanges.len(), PENDING_EXCHANGES);
        assert!(view.arrival.len() <= 2 * PENDING_EXCHANGES + 1, "{}", view.arrival.len());
        assert!(view.exchanges.contains_key("r4999") && !view.exchanges.contains_key("r0"), "the oldest forgotten");
        assert_eq!(view.last_nav.len(), NAV_VEHICLES);
    }
}
