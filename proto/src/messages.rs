//! The message set (proto/README.md). Units are in field names; frames are explicit enums; epochs
//! are TDB seconds past J2000 (the engine's time), stamps are nanoseconds of the active clock.
//!
//! Every message travels inside its envelope enum (`NavStateMsg::V1(NavState)`): postcard
//! writes the variant index first, so a payload starts with its version (0 = v1) and a future
//! v2 is a new variant that v1 decoders reject by name instead of misreading.

use serde::{Deserialize, Serialize};

/// Common header of every message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Must equal [`crate::PROTO_VERSION`].
    pub proto_version: u16,
    /// Sender's message counter.
    pub sequence: u64,
    /// Nanoseconds of the sender's active clock (wall: Unix epoch; sim: TDB past J2000).
    pub stamp_ns: i64,
    /// Sender id (vehicle, rig or daemon instance).
    pub source: String,
}

/// Frame of a Cartesian state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum StateFrame {
    /// ICRF axes, Earth-centred.
    IcrfEarth,
    /// ICRF axes, Moon-centred.
    IcrfMoon,
}

/// A vehicle's navigation state.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavState {
    pub header: Header,
    pub vehicle: String,
    pub epoch_tdb_s: f64,
    pub frame: StateFrame,
    pub position_km: [f64; 3],
    pub velocity_km_s: [f64; 3],
}

/// Perilune targets; at least one is set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriluneTargets {
    pub radius_km: Option<f64>,
    pub latitude_deg: Option<f64>,
    pub inclination_deg: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum GravityModel {
    /// Earth, Moon, Sun point masses.
    PointMass,
    /// Point masses plus Earth J2–J4.
    PointMassJ2J4,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Corrector {
    Broyden,
    GaussNewton,
    LevenbergMarquardt,
    Dogleg,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FlybyBranch {
    FrontSide,
    BackSide,
}

/// Where the TLI departs from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum TliDeparture {
    /// Seed-000's circular parking orbit coplanar with the Moon at a fixed epoch.
    Coplanar { epoch_tdb_s: f64, parking_altitude_km: f64 },
    /// The vehicle's latest nav state (onboard formulation).
    FromNavState,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TliSpec {
    pub departure: TliDeparture,
    pub targets: PeriluneTargets,
    pub model: GravityModel,
    pub corrector: Corrector,
    pub branch: Option<FlybyBranch>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MidcourseSpec {
    pub targets: PeriluneTargets,
    pub model: GravityModel,
    pub corrector: Corrector,
}

/// A general free return in DE421 Earth + Moon + Sun (seed-001 §3.7, §6.1.2): the flyby at
/// `flyby_epoch_tdb_s` with altitude, latitude and azimuth given (its flight-path angle is
/// solved), leaving the Earth at `tli` and returning to `eei`. Answered with the TLI burn from a
/// circular parking orbit at the TLI altitude, in Earth-centred ICRF at the TLI epoch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FreeReturnSpec {
    pub flyby_epoch_tdb_s: f64,
    pub flyby: FlybySpec,
    pub tli: EntrySpec,
    pub eei: EntrySpec,
}

/// The flyby of a free return, in the Earth–Moon frame at the Moon (seed-001 Eqs. 3.12–3.14).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlybySpec {
    pub altitude_km: f64,
    pub latitude_deg: f64,
    /// Velocity azimuth, east of north (270 = due west: the planar posigrade case).
    pub azimuth_deg: f64,
}

/// An Earth end of a free return: altitude and flight-path angle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EntrySpec {
    pub altitude_km: f64,
    pub flight_path_angle_deg: f64,
}

/// What to target. New kinds are new variants at the end, so earlier payloads keep decoding.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum TargetSpec {
    Tli(TliSpec),
    Midcourse(MidcourseSpec),
    FreeReturn(FreeReturnSpec),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetRequest {
    pub header: Header,
    /// Unique per request; a repeat is answered from the stored result (DUPLICATE).
    pub request_id: String,
    pub vehicle: String,
    /// Deadline in the active clock (ns), if any.
    pub deadline_ns: Option<i64>,
    pub spec: TargetSpec,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CancelRequest {
    pub header: Header,
    pub request_id: String,
}

/// Command responses, after F´.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum AckStatus {
    Accepted,
    FormatError,
    ValidationError,
    Busy,
    Duplicate,
    ExecutionError,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RequestAck {
    pub header: Header,
    pub request_id: String,
    pub status: AckStatus,
    /// The offending field for VALIDATION_ERROR.
    pub field: Option<String>,
    pub message: String,
}

/// One corrector iteration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvergenceTelemetry {
    pub header: Header,
    pub request_id: String,
    pub iteration: u32,
    pub residual_norm: f64,
    /// max |F_i| / tol_i; below 1 means converged.
    pub tolerance_ratio: f64,
    pub step_norm: f64,
    pub function_evaluations: u32,
    pub jacobian_evaluations: u32,
}

/// Final states, after ROS 2 actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum GoalState {
    Succeeded,
    Canceled,
    Aborted,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Perilune {
    pub epoch_tdb_s: f64,
    pub radius_km: f64,
    pub latitude_deg: f64,
    pub inclination_deg: f64,
    pub position_me_km: [f64; 3],
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TargetingResult {
    pub header: Header,
    pub request_id: String,
    pub state: GoalState,
    pub message: String,
    pub iterations: u32,
    pub propagations: u32,
    pub perilune: Option<Perilune>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BurnCommand {
    pub header: Header,
    pub request_id: String,
    pub vehicle: String,
    pub ignition_epoch_tdb_s: f64,
    pub dv_icrf_km_s: [f64; 3],
    /// Velocity / normal / co-normal components of the same ΔV.
    pub dv_vnc_km_s: [f64; 3],
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Lifecycle {
    Starting,
    Running,
    Draining,
    Stopped,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Housekeeping {
    pub header: Header,
    pub lifecycle: Lifecycle,
    pub commands_accepted: u64,
    pub commands_rejected: u64,
    pub jobs_queued: u32,
    pub jobs_active: u32,
    pub jobs_done: u64,
    pub jobs_failed: u64,
    pub recorder_drops: u64,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Severity {
    Info,
    Warning,
    Error,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub header: Header,
    pub severity: Severity,
    pub code: String,
    pub message: String,
}

/// Simulation time, for rigs that drive the daemon's clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClockTick {
    pub header: Header,
    pub sim_time_ns: i64,
}

macro_rules! envelope {
    ($($env:ident => $msg:ident),* $(,)?) => {
        $(
            #[doc = concat!("Versioned envelope of [`", stringify!($msg), "`].")]
            #[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
            pub enum $env {
                V1($msg),
            }
        )*
    };
}

envelope! {
    NavStateMsg => NavState,
    TargetRequestMsg => TargetRequest,
    CancelRequestMsg => CancelRequest,
    RequestAckMsg => RequestAck,
    ConvergenceTelemetryMsg => ConvergenceTelemetry,
    TargetingResultMsg => TargetingResult,
    BurnCommandMsg => BurnCommand,
    HousekeepingMsg => Housekeeping,
    EventMsg => Event,
    ClockTickMsg => ClockTick,
}
