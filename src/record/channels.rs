//! Which schema a topic carries. Schemas are named by Rust type path; their data is a text
//! description of the postcard layout (the same as proto/README.md), so a reader without our
//! code knows how to decode the bytes.

/// Schema encoding of every lunar-targetd schema: UTF-8 text describing a postcard layout.
pub const SCHEMA_ENCODING: &str = "lunar-proto-text";
/// Message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "postcard";

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SchemaInfo {
    pub name: &'static str,
    pub description: &'static str,
}

macro_rules! schema {
    ($name:literal, $fields:literal) => {
        SchemaInfo {
            name: $name,
            description: concat!("postcard (proto/README.md): varint envelope tag (0 = V1), then ", $fields),
        }
    };
}

pub const NAV_STATE: SchemaInfo = schema!(
    "lunar_proto::NavStateMsg",
    "NavState { header: Header, vehicle: String, epoch_tdb_s: f64, frame: StateFrame (0 IcrfEarth, 1 IcrfMoon), position_km: [f64;3], velocity_km_s: [f64;3] }; Header { proto_version: u16, sequence: u64, stamp_ns: i64, source: String }"
);
pub const CLOCK_TICK: SchemaInfo =
    schema!("lunar_proto::ClockTickMsg", "ClockTick { header: Header, sim_time_ns: i64 }");
pub const TARGET_REQUEST: SchemaInfo = schema!(
    "lunar_proto::TargetRequestMsg",
    "TargetRequest { header: Header, request_id: String, vehicle: String, deadline_ns: Option<i64>, spec: TargetSpec (0 Tli(TliSpec), 1 Midcourse(MidcourseSpec), 2 FreeReturn(FreeReturnSpec), 3 Loi(LoiSpec), 4 Scan(ScanSpec), 5 CrtbpFreeReturn(CrtbpFreeReturnSpec), 6 De421Scan(De421ScanSpec), 7 SteeredLoi(SteeredLoiSpec), 8 FeasibilityMap(FeasibilityMapSpec)) }"
);
pub const CANCEL_REQUEST: SchemaInfo =
    schema!("lunar_proto::CancelRequestMsg", "CancelRequest { header: Header, request_id: String }");
pub const REQUEST_ACK: SchemaInfo = schema!(
    "lunar_proto::RequestAckMsg",
    "RequestAck { header: Header, request_id: String, status: AckStatus (0 Accepted, 1 FormatError, 2 ValidationError, 3 Busy, 4 Duplicate, 5 ExecutionError, 6 NotOwner), field: Option<String>, message: String }"
);
pub const TELEMETRY: SchemaInfo = schema!(
    "lunar_proto::ConvergenceTelemetryMsg",
    "ConvergenceTelemetry { header: Header, request_id: String, iteration: u32, residual_norm: f64, tolerance_ratio: f64, step_norm: f64, function_evaluations: u32, jacobian_evaluations: u32 }"
);
pub const RESULT: SchemaInfo = schema!(
    "lunar_proto::TargetingResultMsg",
    "TargetingResult { header: Header, request_id: String, state: GoalState (0 Succeeded, 1 Canceled, 2 Aborted), message: String, iterations: u32, propagations: u32, perilune: Option<Perilune { epoch_tdb_s: f64, radius_km: f64, latitude_deg: f64, inclination_deg: f64, position_me_km: [f64;3] }> }"
);
pub const BURN: SchemaInfo = schema!(
    "lunar_proto::BurnCommandMsg",
    "BurnCommand { header: Header, request_id: String, vehicle: String, ignition_epoch_tdb_s: f64, dv_icrf_km_s: [f64;3], dv_vnc_km_s: [f64;3] }"
);
pub const PLAN: SchemaInfo = schema!(
    "lunar_proto::BurnPlanMsg",
    "BurnPlan { header: Header, request_id: String, vehicle: String, burn_count: u32, burns: Vec<PlannedBurn { index: u32, label: String, epoch_tdb_s: Option<f64>, time_from_tli_s: Option<f64>, frame: BurnFrame (0 IcrfEarth, 1 IcrfMoon, 2 CrtbpRotatingMoon, 3 CrtbpRotatingEarth), position_km: [f64;3], velocity_km_s: [f64;3], dv_km_s: [f64;3], dv_vnc_km_s: [f64;3], finite: Option<FiniteBurnPlan { start_epoch_tdb_s: f64, duration_s: f64, thrust_n: f64, specific_impulse_s: f64, steering: Steering (0 Linear { right_ascension_rad: f64, declination_rad: f64, right_ascension_rate_rad_s: f64, declination_rate_rad_s: f64 }), mass_before_kg: f64, mass_after_kg: f64 }> }> }"
);
pub const SIGNATURE: SchemaInfo = schema!(
    "lunar_proto::BurnSignatureMsg",
    "BurnSignature { header: Header, request_id: String, vehicle: String, signed_key: String, public_key: Vec<u8> (varint length, then bytes; 32), signature: Vec<u8> (64: Ed25519 over the signed payload's bytes) }"
);
pub const PROGRESS: SchemaInfo = schema!(
    "lunar_proto::ScanProgressMsg",
    "ScanProgress { header: Header, request_id: String, cell_index: u32, cell_count: u32, node_longitude_deg: f64, inclination_deg: f64, total_dv_km_s: Option<f64>, failure: Option<String> }"
);
pub const GRID: SchemaInfo = schema!(
    "lunar_proto::ScanGridMsg",
    "ScanGrid { header: Header, request_id: String, node_longitudes: GridAxis, inclinations: GridAxis, cells: Vec<CellOutcome (0 Solved { total_dv_km_s: f64 }, 1 Failed { reason_index: u32 }, 2 Canceled)>, reasons: Vec<String> }; GridAxis { first_deg: f64, step_deg: f64, count: u32 }"
);
pub const MAP_PROGRESS: SchemaInfo = schema!(
    "lunar_proto::MapProgressMsg",
    "MapProgress { header: Header, request_id: String, cell_index: u32, cell_count: u32, latitude_deg: f64, azimuth_deg: f64, cell: MapCell (0 Reached { tli_impulse_rotating_km_s: f64, round_trip_s: f64, flyby_flight_path_deg: f64, eei_speed_inertial_km_s: f64 }, 1 NotReached, 2 Canceled) }"
);
pub const MAP: SchemaInfo = schema!(
    "lunar_proto::FeasibilityGridMsg",
    "FeasibilityGrid { header: Header, request_id: String, flyby_altitude_km: f64, latitudes: GridAxis, azimuths: GridAxis, cells: Vec<MapCell (0 Reached { tli_impulse_rotating_km_s: f64, round_trip_s: f64, flyby_flight_path_deg: f64, eei_speed_inertial_km_s: f64 }, 1 NotReached, 2 Canceled)> }; GridAxis { first_deg: f64, step_deg: f64, count: u32 }"
);
pub const HOUSEKEEPING: SchemaInfo = schema!(
    "lunar_proto::HousekeepingMsg",
    "Housekeeping { header: Header, lifecycle: Lifecycle (0 Starting, 1 Running, 2 Draining, 3 Stopped), commands_accepted: u64, commands_rejected: u64, jobs_queued: u32, jobs_active: u32, jobs_done: u64, jobs_failed: u64, recorder_drops: u64 }"
);
pub const EVENT: SchemaInfo = schema!(
    "lunar_proto::EventMsg",
    "Event { header: Header, severity: Severity (0 Info, 1 Warning, 2 Error), code: String, message: String }"
);
pub const OBSERVATION: SchemaInfo = SchemaInfo {
    name: "lunar_targeting::record::Observation",
    description: "postcard: enum Observation { 0 Intake { input_sequence: u64, clock_ns: Option<i64>, queue_len: u32, lifecycle: varint (0 Starting, 1 Running, 2 Draining, 3 Stopped), key: Option<String> (the key it arrived on: a nav state's, an owned request's or cancel's), truncated: Option<{ len: u64, fnv1a64: u64 }> (an oversize input: only its first 256 bytes are recorded) }, 1 JobFinished { request_id: String (the exchange: <owner>/<rid> or <rid>), started: bool, canceled: Option<(u8 reason: 1 request, 2 deadline, 3 shutdown; u32 telemetry messages published)>, solve_clock_ns: Option<(i64 start, i64 end)> (active-clock readings around the solve) }, 2 Restored { answers: Vec<{ request_id: String, outputs: Vec<(String key, bytes payload)> }> } (answers remembered from earlier sessions at start-up) }",
};

pub const ALL: [SchemaInfo; 17] = [
    NAV_STATE,
    CLOCK_TICK,
    TARGET_REQUEST,
    CANCEL_REQUEST,
    REQUEST_ACK,
    TELEMETRY,
    RESULT,
    BURN,
    PLAN,
    SIGNATURE,
    PROGRESS,
    GRID,
    MAP_PROGRESS,
    MAP,
    HOUSEKEEPING,
    EVENT,
    OBSERVATION,
];

/// The MCAP channel a key is recorded on. Keys that end in a request id, an owner or a vehicle
/// (`…/nav/state/<v>`, `…/targeting/{ack,feedback,result,progress,grid,map_progress,map}/[<owner>/]<rid>`,
/// `…/targeting/{request,cancel}/<owner>`, `…/guidance/{burn,plan,signature}/<v>`) share
/// one channel per kind, named with `*` in place of that chunk: the id is in every payload on
/// those keys, and a channel per id would grow the file's channel table (and the writer's
/// memory) with every request. Other keys are their own channel.
pub fn channel_topic(key: &str) -> std::borrow::Cow<'_, str> {
    // Requests and cancels under an owner, or any deeper key a sender made up: one channel per
    // kind (`…/targeting/request/*`); the concrete key is in the input's observation.
    for marker in ["/targeting/request/", "/targeting/cancel/"] {
        if let Some(i) = key.find(marker) {
            return format!("{}*", &key[..i + marker.len()]).into();
        }
    }
    let schema = schema_for_topic(key);
    // An owner's answers, `…/<kind>/<owner>/<rid>`: one channel for every owner too (the
    // payload has the request id; replay groups by it, in recorded order).
    let chunks: Vec<&str> = key.split('/').collect();
    let n = chunks.len();
    let kinds = ["ack", "feedback", "result", "progress", "grid", "map_progress", "map"];
    if n >= 4 && chunks[n - 4] == "targeting" && kinds.contains(&chunks[n - 3]) {
        return format!("{}/*/*", chunks[..n - 2].join("/")).into();
    }
    let per_id = [NAV_STATE, REQUEST_ACK, TELEMETRY, RESULT, BURN, PLAN, SIGNATURE, PROGRESS, GRID, MAP_PROGRESS, MAP]
        .contains(&schema);
    match key.rsplit_once('/') {
        Some((prefix, last)) if per_id && last != "*" => format!("{prefix}/*").into(),
        _ => key.into(),
    }
}

/// The concrete key a message on `topic` was published on: the topic itself, or for a shared
/// per-id channel (`…/*`) the id read from the payload (request id, or vehicle for nav states
/// and burns). `None` when the payload does not decode.
pub fn concrete_key(topic: &str, data: &[u8]) -> Option<String> {
    let Some(prefix) = topic.strip_suffix("/*") else {
        return Some(topic.to_string());
    };
    use lunar_proto as proto;
    let s = schema_for_topic(topic);
    let id = if s == NAV_STATE {
        proto::decode::<proto::NavStateMsg>(data).ok().map(|proto::NavStateMsg::V1(m)| m.vehicle)
    } else if s == REQUEST_ACK {
        proto::decode::<proto::RequestAckMsg>(data).ok().map(|proto::RequestAckMsg::V1(m)| m.request_id)
    } else if s == TELEMETRY {
        proto::decode::<proto::ConvergenceTelemetryMsg>(data)
            .ok()
            .map(|proto::ConvergenceTelemetryMsg::V1(m)| m.request_id)
    } else if s == RESULT {
        proto::decode::<proto::TargetingResultMsg>(data).ok().map(|proto::TargetingResultMsg::V1(m)| m.request_id)
    } else if s == BURN {
        proto::decode::<proto::BurnCommandMsg>(data).ok().map(|proto::BurnCommandMsg::V1(m)| m.vehicle)
    } else if s == PLAN {
        proto::decode::<proto::BurnPlanMsg>(data).ok().map(|proto::BurnPlanMsg::V1(m)| m.vehicle)
    } else if s == SIGNATURE {
        proto::decode::<proto::BurnSignatureMsg>(data).ok().map(|proto::BurnSignatureMsg::V1(m)| m.vehicle)
    } else if s == PROGRESS {
        proto::decode::<proto::ScanProgressMsg>(data).ok().map(|proto::ScanProgressMsg::V1(m)| m.request_id)
    } else if s == GRID {
        proto::decode::<proto::ScanGridMsg>(data).ok().map(|proto::ScanGridMsg::V1(m)| m.request_id)
    } else if s == MAP_PROGRESS {
        proto::decode::<proto::MapProgressMsg>(data).ok().map(|proto::MapProgressMsg::V1(m)| m.request_id)
    } else if s == MAP {
        proto::decode::<proto::FeasibilityGridMsg>(data).ok().map(|proto::FeasibilityGridMsg::V1(m)| m.request_id)
    } else {
        None
    }?;
    Some(format!("{prefix}/{id}"))
}

/// The schema of a topic, from the key's shape (`…/nav/state/<v>`, `…/targeting/ack/<rid>`, …).
pub fn schema_for_topic(topic: &str) -> SchemaInfo {
    if topic == super::OBSERVATION_TOPIC {
        return OBSERVATION;
    }
    let chunks: Vec<&str> = topic.split('/').collect();
    let n = chunks.len();
    let last2 = |a: &str, b: &str| n >= 2 && chunks[n - 2] == a && chunks[n - 1] == b;
    let parent = |a: &str, b: &str| n >= 3 && chunks[n - 3] == a && chunks[n - 2] == b;
    // `…/targeting/<kind>/<rid>` or, owned, `…/targeting/<kind>/<owner>/<rid>`.
    let per_exchange =
        |kind: &str| parent("targeting", kind) || (n >= 4 && chunks[n - 4] == "targeting" && chunks[n - 3] == kind);
    if parent("nav", "state") {
        NAV_STATE
    } else if last2("targeting", "request") || parent("targeting", "request") {
        TARGET_REQUEST
    } else if last2("targeting", "cancel") || parent("targeting", "cancel") {
        CANCEL_REQUEST
    } else if per_exchange("ack") {
        REQUEST_ACK
    } else if per_exchange("feedback") {
        TELEMETRY
    } else if per_exchange("result") {
        RESULT
    } else if per_exchange("progress") {
        PROGRESS
    } else if per_exchange("grid") {
        GRID
    } else if per_exchange("map_progress") {
        MAP_PROGRESS
    } else if per_exchange("map") {
        MAP
    } else if parent("guidance", "burn") {
        BURN
    } else if parent("guidance", "plan") {
        PLAN
    } else if parent("guidance", "signature") {
        SIGNATURE
    } else if n >= 1 && chunks[n - 1] == "clock" {
        CLOCK_TICK
    } else if n >= 1 && chunks[n - 1] == "hk" {
        HOUSEKEEPING
    } else {
        EVENT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_map_to_their_schemas() {
        let k = lunar_proto::keys::Keys::new("lunar", Some("rig")).unwrap();
        assert_eq!(schema_for_topic(&k.nav_state("sc1")), NAV_STATE);
        assert_eq!(schema_for_topic(&k.clock()), CLOCK_TICK);
        assert_eq!(schema_for_topic(&k.request()), TARGET_REQUEST);
        assert_eq!(schema_for_topic(&k.cancel()), CANCEL_REQUEST);
        assert_eq!(schema_for_topic(&k.ack("r")), REQUEST_ACK);
        assert_eq!(schema_for_topic(&k.feedback("r")), TELEMETRY);
        assert_eq!(schema_for_topic(&k.result("r")), RESULT);
        assert_eq!(schema_for_topic(&k.burn("sc1")), BURN);
        assert_eq!(schema_for_topic(&k.plan("sc1")), PLAN);
        assert_eq!(schema_for_topic(&k.signature("sc1")), SIGNATURE);
        assert_eq!(schema_for_topic(&channel_topic(&k.signature("sc1"))), SIGNATURE);
        assert_eq!(schema_for_topic(&k.progress("r")), PROGRESS);
        assert_eq!(schema_for_topic(&k.grid("r")), GRID);
        assert_eq!(schema_for_topic(&k.map_progress("r")), MAP_PROGRESS);
        assert_eq!(schema_for_topic(&k.map("r")), MAP);
        // Issue 16: an owner's keys (one more chunk) carry the same schemas.
        let x = lunar_proto::keys::exchange_id(Some("alice"), "r");
        assert_eq!(schema_for_topic(&k.request_of(Some("alice"))), TARGET_REQUEST);
        assert_eq!(schema_for_topic(&k.cancel_of(Some("alice"))), CANCEL_REQUEST);
        for (key, schema) in [(k.ack(&x), REQUEST_ACK), (k.feedback(&x), TELEMETRY), (k.result(&x), RESULT)] {
            assert_eq!(schema_for_topic(&key), schema);
            assert_eq!(schema_for_topic(&channel_topic(&key)), schema);
        }
        assert_eq!(schema_for_topic(&k.progress(&x)), PROGRESS);
        assert_eq!(schema_for_topic(&k.grid(&x)), GRID);
        assert_eq!(schema_for_topic(&k.map(&x)), MAP);
        // …and one channel per kind for every owner, so that owners cannot grow the file's table.
        let y = lunar_proto::keys::exchange_id(Some("bob"), "s");
        assert_eq!(channel_topic(&k.ack(&x)), channel_topic(&k.ack(&y)));
        assert_eq!(channel_topic(&k.ack(&x)), "rig/lunar/v1/targeting/ack/*/*");
        assert_eq!(schema_for_topic(&channel_topic(&k.result(&x))), RESULT);
        assert_eq!(channel_topic(&k.request_of(Some("alice"))), channel_topic(&format!("{}/a/b", k.request())));
        assert_eq!(channel_topic(&k.request_of(Some("alice"))), "rig/lunar/v1/targeting/request/*");
        assert_eq!(channel_topic(&k.request()), k.request());
        assert_eq!(schema_for_topic(&k.housekeeping("td")), HOUSEKEEPING);
        assert_eq!(schema_for_topic(&k.event("td")), EVENT);
        assert_eq!(schema_for_topic(crate::record::OBSERVATION_TOPIC), OBSERVATION);
    }

    #[test]
    fn per_id_keys_share_one_channel_per_kind() {
        let k = lunar_proto::keys::Keys::new("lunar", Some("rig")).unwrap();
        assert_eq!(channel_topic(&k.ack("r1")), channel_topic(&k.ack("r2")));
        assert_eq!(channel_topic(&k.ack("r1")), "rig/lunar/v1/targeting/ack/*");
        assert_eq!(channel_topic(&k.nav_state("sc1")), k.nav_state_all());
        assert_eq!(channel_topic(&k.burn("sc1")), "rig/lunar/v1/guidance/burn/*");
        assert_eq!(channel_topic(&k.plan("sc1")), "rig/lunar/v1/guidance/plan/*");
        assert_eq!(schema_for_topic(&channel_topic(&k.result("r"))), RESULT);
        for fixed in [k.request(), k.cancel(), k.clock(), k.event("td"), k.housekeeping("td")] {
            assert_eq!(channel_topic(&fixed), fixed);
        }
    }
}
