//! Checks of decoded values. A failure names the field (dotted path) so the daemon can reject
//! with VALIDATION_ERROR and tell the sender exactly what was wrong.

use crate::messages::*;

#[derive(Debug, Clone, PartialEq)]
pub struct ValidationError {
    pub field: String,
    pub reason: String,
}

impl std::fmt::Display for ValidationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}: {}", self.field, self.reason)
    }
}

impl std::error::Error for ValidationError {}

pub trait Validate {
    fn validate(&self) -> Result<(), ValidationError>;
}

/// The smallest perilune radius the protocol accepts: DE421's mean lunar radius. The engine
/// holds the physical constant (`astro::constants::de421`); `proto` must not depend on the
/// engine, so this protocol limit is stated here and a test in the main crate keeps the two equal.
pub const MIN_PERILUNE_RADIUS_KM: f64 = 1737.4;
/// The lunar sphere of influence of seed-000 (Eq. 42).
pub const MAX_PERILUNE_RADIUS_KM: f64 = 66_000.0;

fn err(field: &str, reason: impl Into<String>) -> Result<(), ValidationError> {
    Err(ValidationError { field: field.to_string(), reason: reason.into() })
}

fn finite(field: &str, x: f64) -> Result<(), ValidationError> {
    if x.is_finite() { Ok(()) } else { err(field, format!("{x} is not finite")) }
}

fn finite3(field: &str, v: &[f64; 3]) -> Result<(), ValidationError> {
    for (i, x) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *x)?;
    }
    Ok(())
}

/// Identifiers become key-expression chunks: 1–64 characters of [A-Za-z0-9_.-].
pub fn identifier(field: &str, s: &str) -> Result<(), ValidationError> {
    if s.is_empty() || s.len() > 64 {
        return err(field, format!("length {} is not in 1..=64", s.len()));
    }
    if let Some(c) = s.chars().find(|c| !(c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))) {
        return err(field, format!("character {c:?} is not allowed (use A-Z a-z 0-9 _ - .)"));
    }
    Ok(())
}

fn text(field: &str, s: &str, max: usize) -> Result<(), ValidationError> {
    if s.len() > max { err(field, format!("{} bytes is longer than {max}", s.len())) } else { Ok(()) }
}

impl Validate for Header {
    fn validate(&self) -> Result<(), ValidationError> {
        if self.proto_version != crate::PROTO_VERSION {
            return err(
                "header.proto_version",
                format!("{} is not supported (this build speaks {})", self.proto_version, crate::PROTO_VERSION),
            );
        }
        identifier("header.source", &self.source)
    }
}

impl Validate for NavState {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("vehicle", &self.vehicle)?;
        finite("epoch_tdb_s", self.epoch_tdb_s)?;
        finite3("position_km", &self.position_km)?;
        finite3("velocity_km_s", &self.velocity_km_s)
    }
}

impl Validate for PeriluneTargets {
    fn validate(&self) -> Result<(), ValidationError> {
        if self.radius_km.is_none() && self.latitude_deg.is_none() && self.inclination_deg.is_none() {
            return err("spec.targets", "at least one of radius_km, latitude_deg, inclination_deg");
        }
        if let Some(r) = self.radius_km {
            finite("spec.targets.radius_km", r)?;
            // A perilune inside the Moon is an impact, not a flyby; beyond the lunar sphere of
            // influence (≈ 66,000 km) the Moon no longer shapes the arc.
            if !(MIN_PERILUNE_RADIUS_KM..=MAX_PERILUNE_RADIUS_KM).contains(&r) {
                return err(
                    "spec.targets.radius_km",
                    format!(
                        "{r} km is not in [{MIN_PERILUNE_RADIUS_KM}, {MAX_PERILUNE_RADIUS_KM}] (Moon surface to its sphere of influence)"
                    ),
                );
            }
        }
        if let Some(l) = self.latitude_deg {
            finite("spec.targets.latitude_deg", l)?;
            if l.abs() > 90.0 {
                return err("spec.targets.latitude_deg", format!("{l} is not in [-90, 90]"));
            }
        }
        if let Some(i) = self.inclination_deg {
            finite("spec.targets.inclination_deg", i)?;
            if !(0.0..=180.0).contains(&i) {
                return err("spec.targets.inclination_deg", format!("{i} is not in [0, 180]"));
            }
        }
        Ok(())
    }
}

impl Validate for TargetRequest {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        identifier("vehicle", &self.vehicle)?;
        match &self.spec {
            TargetSpec::Tli(t) => {
                if let TliDeparture::Coplanar { epoch_tdb_s, parking_altitude_km } = t.departure {
                    finite("spec.departure.epoch_tdb_s", epoch_tdb_s)?;
                    finite("spec.departure.parking_altitude_km", parking_altitude_km)?;
                    if parking_altitude_km <= 0.0 {
                        return err(
                            "spec.departure.parking_altitude_km",
                            format!("{parking_altitude_km} must be positive"),
                        );
                    }
                }
                t.targets.validate()
            }
            TargetSpec::Midcourse(m) => m.targets.validate(),
            TargetSpec::FreeReturn(f) => f.validate(),
            TargetSpec::Loi(l) => l.validate(),
            TargetSpec::Scan(g) => g.validate(),
            TargetSpec::CrtbpFreeReturn(f) => f.validate(),
            TargetSpec::De421Scan(g) => {
                finite("spec.free_return_epoch_tdb_s", g.free_return_epoch_tdb_s)?;
                scan_grid(g.llo_altitude_km, &g.node_longitudes, &g.inclinations)
            }
            TargetSpec::SteeredLoi(l) => {
                llo(&l.llo)?;
                finite("spec.free_return_epoch_tdb_s", l.free_return_epoch_tdb_s)?;
                finite_burn_engine("spec.engine", &l.engine)
            }
            TargetSpec::FeasibilityMap(m) => {
                flyby_altitude("spec.flyby_altitude_km", m.flyby_altitude_km)?;
                grid_axes([
                    ("latitudes", &m.latitudes, -90.0..90.0 + 1e-9),
                    ("azimuths", &m.azimuths, 0.0..360.0 + 1e-9),
                ])?;
                entry("spec.tli", &m.tli)?;
                entry("spec.eei", &m.eei)
            }
        }
    }
}

/// The lowest LLO the engine plans into (seed-001 §5.1's 100 km; `mission::loi` holds the same
/// number and a test in the main crate keeps the two equal).
pub const MIN_LLO_ALTITUDE_KM: f64 = 100.0;
/// A low lunar orbit: well inside the 10000 km apolune radius of the capture ellipse (§5.1).
pub const MAX_LLO_ALTITUDE_KM: f64 = 5_000.0;

impl Validate for LoiSpec {
    fn validate(&self) -> Result<(), ValidationError> {
        llo(&self.llo)?;
        if let LoiModel::De421 { free_return_epoch_tdb_s, .. } = self.model {
            finite("spec.model.free_return_epoch_tdb_s", free_return_epoch_tdb_s)?;
        }
        if let Some(f) = &self.finite_burns {
            if self.model == LoiModel::Crtbp {
                return err("spec.finite_burns", "finite burns are planned in the DE421 model only");
            }
            finite_burn_engine("spec.finite_burns", f)?;
        }
        Ok(())
    }
}

/// An LLO the engine plans into (`spec.llo.*`).
fn llo(l: &LloSpec) -> Result<(), ValidationError> {
    finite("spec.llo.altitude_km", l.altitude_km)?;
    if !(MIN_LLO_ALTITUDE_KM..=MAX_LLO_ALTITUDE_KM).contains(&l.altitude_km) {
        return err(
            "spec.llo.altitude_km",
            format!("{} is not in [{MIN_LLO_ALTITUDE_KM}, {MAX_LLO_ALTITUDE_KM}]", l.altitude_km),
        );
    }
    finite("spec.llo.node_longitude_deg", l.node_longitude_deg)?;
    if !(0.0..360.0).contains(&l.node_longitude_deg) {
        return err("spec.llo.node_longitude_deg", format!("{} is not in [0, 360)", l.node_longitude_deg));
    }
    finite("spec.llo.inclination_deg", l.inclination_deg)?;
    if !(0.0..=180.0).contains(&l.inclination_deg) {
        return err("spec.llo.inclination_deg", format!("{} is not in [0, 180]", l.inclination_deg));
    }
    Ok(())
}

/// A finite-burn engine and delivered mass at `prefix` (thrust, Isp, mass: positive, bounded).
fn finite_burn_engine(prefix: &str, f: &FiniteBurnSpec) -> Result<(), ValidationError> {
    for (name, x, max) in [
        ("thrust_n", f.thrust_n, 1e7),
        ("specific_impulse_s", f.specific_impulse_s, 1e4),
        ("delivered_mass_kg", f.delivered_mass_kg, 1e7),
    ] {
        let field = format!("{prefix}.{name}");
        finite(&field, x)?;
        if !(x > 0.0 && x <= max) {
            return err(&field, format!("{x} is not in (0, {max}]"));
        }
    }
    Ok(())
}

/// Free-return flybys below the surface or beyond this altitude are no lunar flybys (the
/// engine's own limit, `mission::free_return`).
pub const MAX_FLYBY_ALTITUDE_KM: f64 = 100_000.0;

impl Validate for FreeReturnSpec {
    fn validate(&self) -> Result<(), ValidationError> {
        finite("spec.flyby_epoch_tdb_s", self.flyby_epoch_tdb_s)?;
        flyby("spec.flyby", &self.flyby)?;
        entry("spec.tli", &self.tli)?;
        entry("spec.eei", &self.eei)
    }
}

impl Validate for CrtbpFreeReturnSpec {
    fn validate(&self) -> Result<(), ValidationError> {
        match &self.flyby {
            CrtbpFlyby::Symmetric { free_return_type, altitude_km, out_of_plane_deg } => {
                if !FREE_RETURN_TYPES.contains(&free_return_type.as_str()) {
                    return err(
                        "spec.flyby.free_return_type",
                        format!("{free_return_type:?} is not a Table 3.1 type ({})", FREE_RETURN_TYPES.join(", ")),
                    );
                }
                flyby_altitude("spec.flyby.altitude_km", *altitude_km)?;
                finite("spec.flyby.out_of_plane_deg", *out_of_plane_deg)?;
                if free_return_type.starts_with('0') && *out_of_plane_deg != 0.0 {
                    return err(
                        "spec.flyby.out_of_plane_deg",
                        format!("{out_of_plane_deg}: type 0 free returns lie in the Earth–Moon plane"),
                    );
                }
                if out_of_plane_deg.abs() > 90.0 {
                    return err("spec.flyby.out_of_plane_deg", format!("{out_of_plane_deg} is not in [-90, 90]"));
                }
            }
            CrtbpFlyby::General { flyby: f, tli } => {
                flyby("spec.flyby.flyby", f)?;
                entry("spec.flyby.tli", tli)?;
            }
        }
        entry("spec.eei", &self.eei)
    }
}

fn flyby_altitude(field: &str, altitude_km: f64) -> Result<(), ValidationError> {
    finite(field, altitude_km)?;
    if !(0.0..=MAX_FLYBY_ALTITUDE_KM).contains(&altitude_km) {
        return err(field, format!("{altitude_km} is not in [0, {MAX_FLYBY_ALTITUDE_KM}]"));
    }
    Ok(())
}

/// A flyby's altitude, latitude and azimuth under `prefix`.
fn flyby(prefix: &str, f: &FlybySpec) -> Result<(), ValidationError> {
    flyby_altitude(&format!("{prefix}.altitude_km"), f.altitude_km)?;
    let latitude = format!("{prefix}.latitude_deg");
    finite(&latitude, f.latitude_deg)?;
    if f.latitude_deg.abs() > 90.0 {
        return err(&latitude, format!("{} is not in [-90, 90]", f.latitude_deg));
    }
    finite(&format!("{prefix}.azimuth_deg"), f.azimuth_deg)
}

/// An Earth end (TLI or EEI) under `prefix`: altitude 0–100000 km, flight-path angle in (−90°, 90°).
fn entry(prefix: &str, e: &EntrySpec) -> Result<(), ValidationError> {
    let altitude = format!("{prefix}.altitude_km");
    finite(&altitude, e.altitude_km)?;
    if !(0.0..=100_000.0).contains(&e.altitude_km) {
        return err(&altitude, format!("{} is not in [0, 100000]", e.altitude_km));
    }
    let angle = format!("{prefix}.flight_path_angle_deg");
    finite(&angle, e.flight_path_angle_deg)?;
    if e.flight_path_angle_deg.abs() >= 90.0 {
        return err(&angle, format!("{} is not in (-90, 90)", e.flight_path_angle_deg));
    }
    Ok(())
}

impl Validate for CancelRequest {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)
    }
}

impl Validate for ClockTick {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()
    }
}

impl Validate for RequestAck {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        text("message", &self.message, 1024)
    }
}

impl Validate for ConvergenceTelemetry {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)
    }
}

impl Validate for TargetingResult {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        text("message", &self.message, 1024)
    }
}

impl Validate for BurnCommand {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        identifier("vehicle", &self.vehicle)?;
        finite("ignition_epoch_tdb_s", self.ignition_epoch_tdb_s)?;
        finite3("dv_icrf_km_s", &self.dv_icrf_km_s)?;
        finite3("dv_vnc_km_s", &self.dv_vnc_km_s)
    }
}

impl Validate for BurnSignature {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        identifier("vehicle", &self.vehicle)?;
        text("signed_key", &self.signed_key, 512)?;
        if self.public_key.len() != 32 {
            return err("public_key", format!("{} bytes is not an Ed25519 public key (32)", self.public_key.len()));
        }
        if self.signature.len() != 64 {
            return err("signature", format!("{} bytes is not an Ed25519 signature (64)", self.signature.len()));
        }
        Ok(())
    }
}

impl Validate for ScanSpec {
    fn validate(&self) -> Result<(), ValidationError> {
        scan_grid(self.llo_altitude_km, &self.node_longitudes, &self.inclinations)
    }
}

/// A scan's LLO altitude and axes (CRTBP and DE421 scans alike): the altitude in the LLO range,
/// each axis inside its angle's range with a positive step, at most [`MAX_SCAN_CELLS`] cells.
fn scan_grid(llo_altitude_km: f64, node_longitudes: &GridAxis, inclinations: &GridAxis) -> Result<(), ValidationError> {
    finite("spec.llo_altitude_km", llo_altitude_km)?;
    if !(MIN_LLO_ALTITUDE_KM..=MAX_LLO_ALTITUDE_KM).contains(&llo_altitude_km) {
        return err(
            "spec.llo_altitude_km",
            format!("{llo_altitude_km} is not in [{MIN_LLO_ALTITUDE_KM}, {MAX_LLO_ALTITUDE_KM}]"),
        );
    }
    grid_axes([("node_longitudes", node_longitudes, 0.0..360.0), ("inclinations", inclinations, 0.0..180.0 + 1e-9)])
}

/// Two grid axes (`spec.<name>.*`): finite, at least one value, positive steps, inside their
/// ranges, and at most [`MAX_SCAN_CELLS`] cells together (the second axis's count is named).
fn grid_axes(axes: [(&str, &GridAxis, std::ops::Range<f64>); 2]) -> Result<(), ValidationError> {
    for (name, axis, range) in &axes {
        let field = |f: &str| format!("spec.{name}.{f}");
        finite(&field("first_deg"), axis.first_deg)?;
        finite(&field("step_deg"), axis.step_deg)?;
        if axis.count == 0 {
            return err(&field("count"), "at least one value");
        }
        if axis.count > 1 && axis.step_deg <= 0.0 {
            return err(&field("step_deg"), format!("{} must be positive", axis.step_deg));
        }
        let last = axis.first_deg + f64::from(axis.count - 1) * axis.step_deg;
        if !range.contains(&axis.first_deg) || !range.contains(&last) {
            let (lo, hi) = (range.start, range.end.round());
            return err(&field("first_deg"), format!("the axis {} … {last} leaves [{lo}, {hi}]", axis.first_deg));
        }
    }
    let cells = u64::from(axes[0].1.count) * u64::from(axes[1].1.count);
    if cells > u64::from(MAX_SCAN_CELLS) {
        return err(
            &format!("spec.{}.count", axes[1].0),
            format!("{cells} cells are more than {MAX_SCAN_CELLS} (one grid message): split the scan"),
        );
    }
    Ok(())
}

impl Validate for BurnPlan {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        identifier("vehicle", &self.vehicle)?;
        if usize::try_from(self.burn_count).ok() != Some(self.burns.len()) {
            return err("burn_count", format!("{} but the plan holds {} burns", self.burn_count, self.burns.len()));
        }
        for (i, b) in self.burns.iter().enumerate() {
            let field = |name: &str| format!("burns[{i}].{name}");
            if usize::try_from(b.index).ok() != Some(i) {
                return err(&field("index"), format!("{} at position {i}", b.index));
            }
            text(&field("label"), &b.label, 32)?;
            if let Some(t) = b.epoch_tdb_s {
                finite(&field("epoch_tdb_s"), t)?;
            }
            if let Some(t) = b.time_from_tli_s {
                finite(&field("time_from_tli_s"), t)?;
            }
            finite3(&field("position_km"), &b.position_km)?;
            finite3(&field("velocity_km_s"), &b.velocity_km_s)?;
            finite3(&field("dv_km_s"), &b.dv_km_s)?;
            finite3(&field("dv_vnc_km_s"), &b.dv_vnc_km_s)?;
            if let Some(f) = &b.finite {
                for (name, x) in [
                    ("finite.start_epoch_tdb_s", f.start_epoch_tdb_s),
                    ("finite.duration_s", f.duration_s),
                    ("finite.thrust_n", f.thrust_n),
                    ("finite.specific_impulse_s", f.specific_impulse_s),
                    ("finite.mass_before_kg", f.mass_before_kg),
                    ("finite.mass_after_kg", f.mass_after_kg),
                ] {
                    finite(&field(name), x)?;
                }
                let Steering::Linear {
                    right_ascension_rad,
                    declination_rad,
                    right_ascension_rate_rad_s,
                    declination_rate_rad_s,
                } = f.steering;
                for x in [right_ascension_rad, declination_rad, right_ascension_rate_rad_s, declination_rate_rad_s] {
                    finite(&field("finite.steering"), x)?;
                }
            }
        }
        Ok(())
    }
}

impl Validate for ScanProgress {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        if self.cell_index >= self.cell_count {
            return err("cell_index", format!("{} of {} cells", self.cell_index, self.cell_count));
        }
        finite("node_longitude_deg", self.node_longitude_deg)?;
        finite("inclination_deg", self.inclination_deg)?;
        if let Some(dv) = self.total_dv_km_s {
            finite("total_dv_km_s", dv)?;
        }
        text("failure", self.failure.as_deref().unwrap_or(""), MAX_SCAN_REASON_BYTES)
    }
}

impl Validate for MapCell {
    fn validate(&self) -> Result<(), ValidationError> {
        if let MapCell::Reached {
            tli_impulse_rotating_km_s,
            round_trip_s,
            flyby_flight_path_deg,
            eei_speed_inertial_km_s,
        } = self
        {
            finite("tli_impulse_rotating_km_s", *tli_impulse_rotating_km_s)?;
            finite("round_trip_s", *round_trip_s)?;
            finite("flyby_flight_path_deg", *flyby_flight_path_deg)?;
            finite("eei_speed_inertial_km_s", *eei_speed_inertial_km_s)?;
        }
        Ok(())
    }
}

impl Validate for MapProgress {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        if self.cell_index >= self.cell_count {
            return err("cell_index", format!("{} of {} cells", self.cell_index, self.cell_count));
        }
        finite("latitude_deg", self.latitude_deg)?;
        finite("azimuth_deg", self.azimuth_deg)?;
        if self.cell == MapCell::Canceled {
            return err("cell", "a progress message tells a decided cell");
        }
        self.cell.validate().map_err(|e| ValidationError { field: format!("cell.{}", e.field), ..e })
    }
}

impl Validate for FeasibilityGrid {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        finite("flyby_altitude_km", self.flyby_altitude_km)?;
        let cells = u64::from(self.latitudes.count) * u64::from(self.azimuths.count);
        if u64::try_from(self.cells.len()).ok() != Some(cells) {
            return err("cells", format!("{} cells for a {cells}-cell map", self.cells.len()));
        }
        for (i, c) in self.cells.iter().enumerate() {
            c.validate().map_err(|e| ValidationError { field: format!("cells[{i}].{}", e.field), ..e })?;
        }
        Ok(())
    }
}

impl Validate for ScanGrid {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        identifier("request_id", &self.request_id)?;
        let cells = u64::from(self.node_longitudes.count) * u64::from(self.inclinations.count);
        if u64::try_from(self.cells.len()).ok() != Some(cells) {
            return err("cells", format!("{} cells for a {cells}-cell grid", self.cells.len()));
        }
        if self.reasons.len() > MAX_SCAN_REASONS {
            return err("reasons", format!("{} reasons, at most {MAX_SCAN_REASONS}", self.reasons.len()));
        }
        for (i, r) in self.reasons.iter().enumerate() {
            text(&format!("reasons[{i}]"), r, MAX_SCAN_REASON_BYTES)?;
        }
        for (i, c) in self.cells.iter().enumerate() {
            match c {
                CellOutcome::Solved { total_dv_km_s } => finite(&format!("cells[{i}].total_dv_km_s"), *total_dv_km_s)?,
                CellOutcome::Failed { reason_index } if *reason_index as usize >= self.reasons.len() => {
                    return err(&format!("cells[{i}].reason_index"), format!("{reason_index} has no reason"));
                }
                CellOutcome::Failed { .. } | CellOutcome::Canceled => {}
            }
        }
        Ok(())
    }
}

impl Validate for Housekeeping {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()
    }
}

impl Validate for Event {
    fn validate(&self) -> Result<(), ValidationError> {
        self.header.validate()?;
        text("message", &self.message, 1024)
    }
}
