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
    Loi(LoiSpec),
    Scan(ScanSpec),
    CrtbpFreeReturn(CrtbpFreeReturnSpec),
    De421Scan(De421ScanSpec),
    SteeredLoi(SteeredLoiSpec),
    FeasibilityMap(FeasibilityMapSpec),
}

/// The latitude × azimuth feasibility map of general free returns at one flyby altitude in the
/// Earth–Moon CRTBP (seed-001 §3.7, Figs. 3.16–3.18; the CLI's `free-return map`): the flyby's
/// flight-path angle solved at every (latitude, azimuth), leaving the Earth at `tli` and
/// returning to `eei`. One request, a [`MapProgress`] per decided cell, one [`FeasibilityGrid`]
/// at the end; no burns.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeasibilityMapSpec {
    pub flyby_altitude_km: f64,
    /// Flyby latitudes in the Earth–Moon frame, deg, within [−90, 90].
    pub latitudes: GridAxis,
    /// Flyby velocity azimuths, deg east of north, within [0, 360] (270: planar posigrade).
    pub azimuths: GridAxis,
    pub tli: EntrySpec,
    pub eei: EntrySpec,
}

/// A free return in the Earth–Moon CRTBP (seed-001 §3.5–3.7). The CRTBP has no calendar: the
/// answer is a one-burn [`BurnPlan`] (the TLI from the circular parking orbit, Earth-centred
/// rotating axes, no epoch) and no [`BurnCommand`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CrtbpFreeReturnSpec {
    pub flyby: CrtbpFlyby,
    pub eei: EntrySpec,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum CrtbpFlyby {
    /// A symmetric free return of a Table 3.1 type ("0Ai" … "2Bii") at this flyby altitude,
    /// turned out of the Earth–Moon plane by `out_of_plane_deg` (types 1 and 2: the azimuth
    /// offset or the latitude; 0 for type 0). Its TLI is the image of its EEI.
    Symmetric { free_return_type: String, altitude_km: f64, out_of_plane_deg: f64 },
    /// A general free return through this flyby (§3.7), leaving the Earth at `tli`.
    General { flyby: FlybySpec, tli: EntrySpec },
}

/// The symmetric free-return types of seed-001 Table 3.1.
pub const FREE_RETURN_TYPES: [&str; 12] =
    ["0Ai", "0Aii", "0Bi", "0Bii", "1Ai", "1Aii", "1Bi", "1Bii", "2Ai", "2Aii", "2Bi", "2Bii"];

/// A lunar orbit insertion from a free return into a circular LLO (seed-001 ch. 5–6): the
/// minimum-ΔV impulsive sequence LOI-0 … LOI-3, answered with a [`BurnPlan`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LoiSpec {
    pub llo: LloSpec,
    pub model: LoiModel,
    /// Convert each impulse into a linearly steered finite burn (seed-001 §6.2.1; DE421 only).
    pub finite_burns: Option<FiniteBurnSpec>,
}

/// A circular low lunar orbit; Ω and i in the Earth–Moon frame (seed-001 §5.1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LloSpec {
    pub altitude_km: f64,
    pub node_longitude_deg: f64,
    pub inclination_deg: f64,
}

/// The model an LOI is solved in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum LoiModel {
    /// The Earth–Moon CRTBP, from a general free return optimised with it (seed-001 §5.4). The
    /// CRTBP has no calendar: the plan's burns carry times from the TLI and no epoch, and ΔV in
    /// the Earth–Moon rotating axes.
    Crtbp,
    /// DE421 Earth + Moon + Sun (seed-001 §6.1), the flyby pinned at `free_return_epoch_tdb_s`;
    /// Earth J2 and solar radiation pressure (A = 80 m², c_R = 0.9, 20000 kg) on request.
    De421 { free_return_epoch_tdb_s: f64, earth_j2: bool, solar_radiation_pressure: bool },
}

/// A grid of CRTBP LOI optima over LLO orientations (seed-001 Figs. 5.9, 5.18): one request, a
/// [`ScanProgress`] per solved cell, one [`ScanGrid`] at the end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanSpec {
    pub llo_altitude_km: f64,
    pub node_longitudes: GridAxis,
    pub inclinations: GridAxis,
    pub free_return: ScanFreeReturn,
}

/// A grid of DE421 LOI optima over LLO orientations (seed-001 §6.1.5, Fig. 6.2): the CRTBP
/// scan from a general free return, then every solved cell carried into DE421 (Earth + Moon +
/// Sun, the flyby at `free_return_epoch_tdb_s`) and optimised there. Answered as a
/// [`ScanSpec`] is, each cell's Σ|ΔV| the DE421 optimum's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct De421ScanSpec {
    pub llo_altitude_km: f64,
    pub node_longitudes: GridAxis,
    pub inclinations: GridAxis,
    pub free_return_epoch_tdb_s: f64,
    pub earth_j2: bool,
    pub solar_radiation_pressure: bool,
}

/// `count` values `first_deg + k step_deg`, k = 0 … count − 1.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridAxis {
    pub first_deg: f64,
    pub step_deg: f64,
    pub count: u32,
}

impl GridAxis {
    pub fn values_deg(&self) -> Vec<f64> {
        (0..self.count).map(|k| self.first_deg + f64::from(k) * self.step_deg).collect()
    }
}

/// The free return a scan's LOI leaves from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ScanFreeReturn {
    /// The minimum-time 0Ai free return, unchanged (seed-001 §5.2, Fig. 5.9).
    Fixed,
    /// Any free return through a far-side flyby within the Apollo TLI/EEI ranges (§5.4, Fig. 5.18).
    General,
}

/// The least-propellant LOI with linearly steered constant-thrust burns in DE421 Earth + Moon +
/// Sun (seed-001 §6.2.2–6.2.5): the impulsive DE421 optimum into `llo` (as [`LoiSpec`] with
/// [`LoiModel::De421`]), converted to finite burns of `engine` (§6.2.1), then the burns' starts,
/// durations and steering optimised. Answered with a [`BurnPlan`] of finite burns only (no
/// [`BurnCommand`]): LOI-0 and LOI-1 … LOI-3, or LOI-0 and LOI-3 for [`LunarBurnCount::One`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SteeredLoiSpec {
    pub llo: LloSpec,
    pub free_return_epoch_tdb_s: f64,
    pub earth_j2: bool,
    pub solar_radiation_pressure: bool,
    pub engine: FiniteBurnSpec,
    pub lunar_burns: LunarBurnCount,
}

/// The finite burns a steered LOI flies at the Moon after LOI-0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum LunarBurnCount {
    /// LOI-1, LOI-2 and LOI-3 (§6.2.2).
    Three,
    /// One insertion, LOI-3, carrying the three lunar impulses' sum at the largest one (§6.2.5).
    One,
}

/// The engine of a finite-burn conversion and the mass it delivers into the LLO.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FiniteBurnSpec {
    pub thrust_n: f64,
    pub specific_impulse_s: f64,
    pub delivered_mass_kg: f64,
}

impl TargetSpec {
    /// Whether a success is answered with a v1 [`BurnCommand`] as well as its [`BurnPlan`]: every
    /// single-impulse kind with an epoch. An LOI's several burns, and a CRTBP free return's TLI
    /// (no calendar), go out as the plan only; a scan commands none.
    pub fn answers_with_burn_command(&self) -> bool {
        !matches!(
            self,
            TargetSpec::Loi(_)
                | TargetSpec::Scan(_)
                | TargetSpec::CrtbpFreeReturn(_)
                | TargetSpec::De421Scan(_)
                | TargetSpec::SteeredLoi(_)
                | TargetSpec::FeasibilityMap(_)
        )
    }

    /// Whether a success ends with a [`ScanGrid`] (and no burns).
    pub fn answers_with_grid(&self) -> bool {
        self.scan_axes().is_some()
    }

    /// Whether a success ends with a [`FeasibilityGrid`] (and no burns).
    pub fn answers_with_map(&self) -> bool {
        matches!(self, TargetSpec::FeasibilityMap(_))
    }

    /// A scan's (node longitude, inclination) axes; `None` for every other kind.
    pub fn scan_axes(&self) -> Option<(&GridAxis, &GridAxis)> {
        match self {
            TargetSpec::Scan(s) => Some((&s.node_longitudes, &s.inclinations)),
            TargetSpec::De421Scan(s) => Some((&s.node_longitudes, &s.inclinations)),
            _ => None,
        }
    }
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
    /// The sender may not do this (issue 16): a cancel of a request id that another identity
    /// owns (`field = "request_id"`), a request for a vehicle its owner may not command
    /// (`"vehicle"`), or an anonymous request where owners are required (`"key"`). Appended, so
    /// every earlier ack keeps its bytes.
    NotOwner,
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

/// The daemon's Ed25519 signature of one burn command or burn plan it published (issue 16):
/// for consumers behind bridges and recorders, where the bus's ACL no longer vouches for the
/// sender. Published right after the signed message on `guidance/signature/<vehicle>`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BurnSignature {
    pub header: Header,
    pub request_id: String,
    pub vehicle: String,
    /// The key the signed payload was published on (`…/guidance/burn/<vehicle>` or
    /// `…/guidance/plan/<vehicle>`).
    pub signed_key: String,
    /// The signer's Ed25519 public key (32 bytes). It names the key; trust comes from the
    /// consumer's own copy of it, never from this field.
    pub public_key: Vec<u8>,
    /// Ed25519 (RFC 8032, pure) over the signed payload's exact bytes (64 bytes).
    pub signature: Vec<u8>,
}

/// The axes (and origin) of a planned burn's ΔV and state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BurnFrame {
    /// ICRF axes, Earth-centred.
    IcrfEarth,
    /// ICRF axes, Moon-centred.
    IcrfMoon,
    /// The CRTBP's Earth–Moon rotating axes, Moon-centred, dimensional (km, km/s; the velocity
    /// is the rotating-frame one).
    CrtbpRotatingMoon,
    /// The same axes, Earth-centred.
    CrtbpRotatingEarth,
}

/// Every burn a solve commands, in order: one for a TLI, mid-course or free return, four for
/// an LOI. Each burn carries its index and the plan its count, so a consumer can tell a whole
/// plan from a part of one (a recorder or bridge that split it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BurnPlan {
    pub header: Header,
    pub request_id: String,
    pub vehicle: String,
    pub burn_count: u32,
    pub burns: Vec<PlannedBurn>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PlannedBurn {
    /// 0-based position in the plan.
    pub index: u32,
    /// "TLI", "TCM", "LOI-0" … "LOI-3".
    pub label: String,
    /// The impulse's epoch; `None` in a model without a calendar (the CRTBP).
    pub epoch_tdb_s: Option<f64>,
    /// From the TLI of the trajectory the plan flies (0 for the TLI itself); `None` when the
    /// plan does not know its TLI (a mid-course from a nav state).
    pub time_from_tli_s: Option<f64>,
    pub frame: BurnFrame,
    /// The state just before the burn, in `frame`.
    pub position_km: [f64; 3],
    pub velocity_km_s: [f64; 3],
    /// The impulsive ΔV in `frame`'s axes. For a burn planned finite from the start (a steered
    /// LOI, which has no impulse), the thrust's own velocity change ∫ (T/m) û dt over the burn,
    /// gravity excluded, and the epoch and state are the burn's start.
    pub dv_km_s: [f64; 3],
    /// Velocity / normal / co-normal components of the same ΔV (about the pre-burn state).
    pub dv_vnc_km_s: [f64; 3],
    /// The finite burn that replaces the impulse, when the request asked for one.
    pub finite: Option<FiniteBurnPlan>,
}

/// A constant-thrust burn: when it starts and how long it runs, how it points, the engine, and
/// the mass before and after.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FiniteBurnPlan {
    pub start_epoch_tdb_s: f64,
    pub duration_s: f64,
    pub thrust_n: f64,
    pub specific_impulse_s: f64,
    pub steering: Steering,
    pub mass_before_kg: f64,
    pub mass_after_kg: f64,
}

/// How a finite burn points its thrust, in its frame's axes. New laws (the primer-vector burns
/// of seed-001 §6.3) are new variants at the end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Steering {
    /// Seed-001 Eqs. 6.35–6.37: û = (cos α cos β, sin α cos β, sin β), α and β each changing at
    /// a constant rate from the burn's start.
    Linear {
        right_ascension_rad: f64,
        declination_rad: f64,
        right_ascension_rate_rad_s: f64,
        declination_rate_rad_s: f64,
    },
}

/// One finished cell of a scan's first pass, in cell order (`cell_index` = node index × number of
/// inclinations + inclination index), numbered on from the ack like telemetry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanProgress {
    pub header: Header,
    pub request_id: String,
    pub cell_index: u32,
    pub cell_count: u32,
    pub node_longitude_deg: f64,
    pub inclination_deg: f64,
    /// Σ|ΔV| of the cell's first-pass optimum; `None` when it has none and `failure` says why.
    pub total_dv_km_s: Option<f64>,
    /// At most [`MAX_SCAN_REASON_BYTES`].
    pub failure: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum CellOutcome {
    /// Σ|ΔV| of the cell's optimum.
    Solved { total_dv_km_s: f64 },
    /// No optimum; the reason is `ScanGrid::reasons[reason_index]`.
    Failed { reason_index: u32 },
    /// Not solved: the scan was canceled first.
    Canceled,
}

/// A scan's grid, after its repair pass (a cell that failed or costs more than a solved
/// neighbour is solved again from it); for a canceled scan, the cells finished before the
/// cancel. Failure reasons are stored once each (at most [`MAX_SCAN_REASONS`], 200 bytes each).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScanGrid {
    pub header: Header,
    pub request_id: String,
    pub node_longitudes: GridAxis,
    pub inclinations: GridAxis,
    /// Node-major: `cells[node_index × inclinations.count + inclination_index]`.
    pub cells: Vec<CellOutcome>,
    pub reasons: Vec<String>,
}

/// At most this many cells in one scan request: the grid must fit one message.
pub const MAX_SCAN_CELLS: u32 = 1024;
/// Distinct failure reasons a grid carries (the last one collects the rest).
pub const MAX_SCAN_REASONS: usize = 16;
/// Bytes of one failure reason, cut at a character boundary.
pub const MAX_SCAN_REASON_BYTES: usize = 200;

/// A feasibility-map cell: a free return through it, or none.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum MapCell {
    /// A free return through this flyby latitude and azimuth.
    Reached {
        /// The TLI impulse from the circular parking orbit, as the CRTBP's rotating frame reads
        /// it (seed-001 §3.6's convention, the CLI's `tli_impulse_km_s`).
        tli_impulse_rotating_km_s: f64,
        /// TLI to EEI.
        round_trip_s: f64,
        /// The flyby's solved flight-path angle.
        flyby_flight_path_deg: f64,
        /// The speed at EEI in inertial axes.
        eei_speed_inertial_km_s: f64,
    },
    /// None was reached: the continuation from its neighbour failed here, or failed before it
    /// along its row or column (the map's sweep, proto/README.md).
    NotReached,
    /// Not decided: the map was canceled first.
    Canceled,
}

/// One decided cell of a feasibility map, in the order the sweep decides them (`cell_index` =
/// latitude index × number of azimuths + azimuth index), numbered on from the ack like telemetry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MapProgress {
    pub header: Header,
    pub request_id: String,
    pub cell_index: u32,
    pub cell_count: u32,
    pub latitude_deg: f64,
    pub azimuth_deg: f64,
    /// `Reached` or `NotReached` (never `Canceled`).
    pub cell: MapCell,
}

/// A feasibility map's every cell, latitude-major: `cells[latitude_index × azimuths.count +
/// azimuth_index]`; for a canceled map, the cells decided before the cancel and the rest
/// `Canceled`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeasibilityGrid {
    pub header: Header,
    pub request_id: String,
    pub flyby_altitude_km: f64,
    pub latitudes: GridAxis,
    pub azimuths: GridAxis,
    pub cells: Vec<MapCell>,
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
    BurnPlanMsg => BurnPlan,
    BurnSignatureMsg => BurnSignature,
    ScanProgressMsg => ScanProgress,
    ScanGridMsg => ScanGrid,
    MapProgressMsg => MapProgress,
    FeasibilityGridMsg => FeasibilityGrid,
    HousekeepingMsg => Housekeeping,
    EventMsg => Event,
    ClockTickMsg => ClockTick,
}
