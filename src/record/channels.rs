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
    "TargetRequest { header: Header, request_id: String, vehicle: String, deadline_ns: Option<i64>, spec: TargetSpec (0 Tli(TliSpec), 1 Midcourse(MidcourseSpec)) }"
);
pub const CANCEL_REQUEST: SchemaInfo =
    schema!("lunar_proto::CancelRequestMsg", "CancelRequest { header: Header, request_id: String }");
pub const REQUEST_ACK: SchemaInfo = schema!(
    "lunar_proto::RequestAckMsg",
    "RequestAck { header: Header, request_id: String, status: AckStatus (0 Accepted, 1 FormatError, 2 ValidationError, 3 Busy, 4 Duplicate, 5 ExecutionError), field: Option<String>, message: String }"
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
    description: "postcard: enum Observation { 0 Intake { input_sequence: u64, clock_ns: Option<i64>, queue_len: u32, lifecycle: varint (0 Starting, 1 Running, 2 Draining, 3 Stopped) }, 1 JobFinished { request_id: String, started: bool, canceled: Option<(u8 reason: 1 request, 2 deadline, 3 shutdown; u32 telemetry messages published)> } }",
};

pub const ALL: [SchemaInfo; 11] = [
    NAV_STATE,
    CLOCK_TICK,
    TARGET_REQUEST,
    CANCEL_REQUEST,
    REQUEST_ACK,
    TELEMETRY,
    RESULT,
    BURN,
    HOUSEKEEPING,
    EVENT,
    OBSERVATION,
];

/// The schema of a topic, from the key's shape (`…/nav/state/<v>`, `…/targeting/ack/<rid>`, …).
pub fn schema_for_topic(topic: &str) -> SchemaInfo {
    if topic == super::OBSERVATION_TOPIC {
        return OBSERVATION;
    }
    let chunks: Vec<&str> = topic.split('/').collect();
    let n = chunks.len();
    let last2 = |a: &str, b: &str| n >= 2 && chunks[n - 2] == a && chunks[n - 1] == b;
    let parent = |a: &str, b: &str| n >= 3 && chunks[n - 3] == a && chunks[n - 2] == b;
    if parent("nav", "state") {
        NAV_STATE
    } else if last2("targeting", "request") {
        TARGET_REQUEST
    } else if last2("targeting", "cancel") {
        CANCEL_REQUEST
    } else if parent("targeting", "ack") {
        REQUEST_ACK
    } else if parent("targeting", "feedback") {
        TELEMETRY
    } else if parent("targeting", "result") {
        RESULT
    } else if parent("guidance", "burn") {
        BURN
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
        assert_eq!(schema_for_topic(&k.housekeeping("td")), HOUSEKEEPING);
        assert_eq!(schema_for_topic(&k.event("td")), EVENT);
        assert_eq!(schema_for_topic(crate::record::OBSERVATION_TOPIC), OBSERVATION);
    }
}
