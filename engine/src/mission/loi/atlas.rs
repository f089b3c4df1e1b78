//! Starts that reach the best optimum: an atlas of solved LOI optima over the LLO orientations
//! (Ω, i), and the single-LLO solve that starts from it.
//!
//! The two-body estimate of §5.1 is the seed's start, and from it the SQP reaches an optimum for
//! about two LLOs in three, sometimes a dearer local one (docs/loi.md, "Robustness"). A scan does
//! better because every cell also starts from its solved neighbours and the repair passes carry
//! the cheaper family across the grid. The atlas keeps what a scan found: for each solved cell
//! of the 10° grid, the optimum's NLP variables (burn times and impulses, t_R, the two
//! multiple-shooting nodes and the flyby), the warm start of [`optimize_loi_from_start`].
//! A request then starts from the solved cells around its LLO, so a request at a grid LLO gets
//! the scan's optimum and one between grid LLOs gets the cheapest optimum continued from its
//! corners.
//!
//! An atlas holds for the setup it was solved in: the free-return kind with its default limits,
//! the LLO altitude, the capture apolune and the free return (its flyby state). [`LoiAtlas::serves`]
//! says whether it holds for a request; when none does, the solve is the seed's, from the
//! estimate. The atlas is data made by the project's own scan (`lunar-target loi atlas`), versioned
//! in `engine/data/` and embedded; regenerating it is deterministic.

use super::scan::{LoiScan, ScanSetup, solve_halfway};
use super::{
    FreeReturnLimits, LoiError, LoiFreeReturn, LoiLimits, LunarOrbit, OptimalLoi, optimize_loi, two_body_estimate,
};
use super::{LoiWarmStart, WarmFlyby};
use crate::mission::free_return::FreeReturn;
use crate::solve::{IterationReport, SolveControl};
use nalgebra::{SVector, Vector3};
use serde::Serialize;
use std::fmt::Write as _;
use std::sync::OnceLock;

/// The first line of every atlas file.
const FORMAT_LINE: &str = "# lunar-targeting LOI atlas v1";

/// The free-return kinds an atlas is made for, each with its default limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AtlasKind {
    Fixed,
    General,
}

impl AtlasKind {
    /// The atlas kind of an LOI problem, when it has one (a kind with other than the default
    /// limits has none: its optima are other optima).
    pub fn of(kind: LoiFreeReturn) -> Option<Self> {
        match kind {
            LoiFreeReturn::Fixed => Some(Self::Fixed),
            LoiFreeReturn::General(l) if l == FreeReturnLimits::default() => Some(Self::General),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::Fixed => "fixed",
            Self::General => "general",
        }
    }

    fn parse(name: &str) -> Option<Self> {
        [Self::Fixed, Self::General].into_iter().find(|k| k.name() == name)
    }
}

/// One solved cell: the scan's optimum there, as a warm start.
#[derive(Clone, Debug, PartialEq)]
pub struct AtlasCell {
    pub total_dv_km_s: f64,
    pub start: LoiWarmStart,
}

/// The solved cells of one scan, with the setup they hold for.
#[derive(Clone, Debug, PartialEq)]
pub struct LoiAtlas {
    pub kind: AtlasKind,
    pub altitude_km: f64,
    pub capture_apolune_radius_km: f64,
    /// The free return's flyby state the scan started from (barycentric rotating, km and km/s).
    pub flyby_state: [f64; 6],
    /// Solved cells in the scan's order (node-major); unsolved cells are absent.
    pub cells: Vec<AtlasCell>,
}

/// Why an atlas cannot be made or read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum AtlasError {
    #[error("an atlas is made for the fixed or the general free return with default limits, not {0}")]
    Kind(String),
    #[error("atlas line {line}: {reason}")]
    Malformed { line: usize, reason: String },
}

/// A free return's flyby state agrees with an atlas's within these (km, km/s): a free return
/// re-solved by a slightly different build still uses the atlas, another free return does not.
const SAME_FLYBY_KM: f64 = 1e-3;
const SAME_FLYBY_KM_S: f64 = 1e-9;

fn flyby_state(free_return: &FreeReturn) -> [f64; 6] {
    let (r, v) = (free_return.flyby_state.position_km, free_return.flyby_state.velocity_km_s);
    [r.x, r.y, r.z, v.x, v.y, v.z]
}

/// The 36 NLP variables of a warm start, then Ω, i and the cost, in the order of [`COLUMNS`].
const COLUMNS: &str = "node_deg,inclination_deg,total_dv_km_s,tli_to_loi0_s,t0_s,t1_s,t2_s,t3_s,\
dv0_x,dv0_y,dv0_z,dv1_x,dv1_y,dv1_z,dv2_x,dv2_y,dv2_z,dv3_x,dv3_y,dv3_z,\
node1_x,node1_y,node1_z,node1_vx,node1_vy,node1_vz,node2_x,node2_y,node2_z,node2_vx,node2_vy,node2_vz,\
flyby_altitude_km,flyby_angle_deg,flyby_vx,flyby_vy,flyby_vz,tli_from_flyby_s,eei_from_flyby_s";

impl LoiAtlas {
    /// The solved cells of `scan`, made in `setup`.
    pub fn from_scan(setup: &ScanSetup<'_>, scan: &LoiScan) -> Result<Self, AtlasError> {
        let kind = AtlasKind::of(setup.kind).ok_or_else(|| AtlasError::Kind(format!("{:?}", setup.kind)))?;
        let cells = scan
            .cells
            .iter()
            .flatten()
            .filter_map(|c| c.outcome.as_ref().ok())
            .map(|(o, _)| AtlasCell { total_dv_km_s: o.total_dv_km_s, start: LoiWarmStart::from_optimum(o) })
            .collect();
        Ok(Self {
            kind,
            altitude_km: setup.altitude_km,
            capture_apolune_radius_km: setup.capture_apolune_radius_km,
            flyby_state: flyby_state(setup.free_return),
            cells,
        })
    }

    /// Whether this atlas holds for an LOI into an LLO at `altitude_km` from `free_return`.
    pub fn serves(&self, setup: &ScanSetup<'_>) -> bool {
        let fb = flyby_state(setup.free_return);
        let same_flyby = (0..6).all(|k| {
            let tol = if k < 3 { SAME_FLYBY_KM } else { SAME_FLYBY_KM_S };
            (fb[k] - self.flyby_state[k]).abs() <= tol
        });
        AtlasKind::of(setup.kind) == Some(self.kind)
            && setup.limits == LoiLimits::default()
            && setup.altitude_km == self.altitude_km
            && setup.capture_apolune_radius_km == self.capture_apolune_radius_km
            && same_flyby
    }

    /// Up to `count` solved cells nearest `llo` in (Ω, i) (Ω the short way round), within
    /// `within_deg`, nearest first, one per orientation; ties in the atlas's order.
    pub fn nearest(&self, llo: &LunarOrbit, count: usize, within_deg: f64) -> Vec<&AtlasCell> {
        let distance = |c: &AtlasCell| {
            let d_node = (c.start.llo.node_longitude_deg - llo.node_longitude_deg + 180.0).rem_euclid(360.0) - 180.0;
            let d_inclination = c.start.llo.inclination_deg - llo.inclination_deg;
            d_node.hypot(d_inclination)
        };
        let mut near: Vec<(f64, usize)> =
            self.cells.iter().enumerate().map(|(k, c)| (distance(c), k)).filter(|(d, _)| *d <= within_deg).collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        // Ω = 360° repeats 0° in the seed's grid: one start per orientation.
        let mut chosen: Vec<&AtlasCell> = Vec::with_capacity(count);
        for (_, k) in near {
            let c = &self.cells[k];
            if chosen.len() < count && !chosen.iter().any(|d| same_orientation(&d.start.llo, &c.start.llo)) {
                chosen.push(c);
            }
        }
        chosen
    }

    /// The atlas as text: a header naming the setup, then one CSV line per solved cell. Numbers
    /// are written in Rust's shortest round-trip form, so [`LoiAtlas::parse`] gives back the same
    /// bits.
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        let fb = self.flyby_state;
        let _ = writeln!(out, "{FORMAT_LINE}");
        let _ = writeln!(out, "# kind={}", self.kind.name());
        let _ = writeln!(out, "# altitude_km={:?}", self.altitude_km);
        let _ = writeln!(out, "# capture_apolune_radius_km={:?}", self.capture_apolune_radius_km);
        let _ = writeln!(out, "# flyby_state={:?},{:?},{:?},{:?},{:?},{:?}", fb[0], fb[1], fb[2], fb[3], fb[4], fb[5]);
        let _ = writeln!(out, "{COLUMNS}");
        for c in &self.cells {
            let s = &c.start;
            let mut row: Vec<f64> =
                vec![s.llo.node_longitude_deg, s.llo.inclination_deg, c.total_dv_km_s, s.tli_to_loi0_s];
            row.extend(s.times_from_llo_epoch_s);
            row.extend(s.dv_km_s.iter().flat_map(|v| [v.x, v.y, v.z]));
            row.extend(s.nodes.iter().flat_map(|n| n.iter().copied()));
            match &s.flyby {
                Some(f) => {
                    row.extend([f.altitude_km, f.angle_deg, f.velocity_km_s.x, f.velocity_km_s.y, f.velocity_km_s.z]);
                    row.extend([f.tli_from_flyby_s, f.eei_from_flyby_s.unwrap_or(f64::NAN)]);
                }
                None => row.extend([f64::NAN; 7]),
            }
            let line: Vec<String> =
                row.iter().map(|v| if v.is_nan() { String::new() } else { format!("{v:?}") }).collect();
            let _ = writeln!(out, "{}", line.join(","));
        }
        out
    }

    /// Reads [`LoiAtlas::to_text`]'s form back.
    pub fn parse(text: &str) -> Result<Self, AtlasError> {
        let malformed = |line: usize, reason: String| AtlasError::Malformed { line, reason };
        let number = |n: usize, s: &str| s.parse::<f64>().map_err(|e| malformed(n, format!("`{s}`: {e}")));
        let mut lines = text.lines().enumerate().map(|(k, l)| (k + 1, l));
        match lines.next() {
            Some((_, FORMAT_LINE)) => {}
            _ => return Err(malformed(1, format!("expected `{FORMAT_LINE}`"))),
        }
        // `# key=value`, in the order `to_text` writes them.
        let mut header = |key: &str| -> Result<(usize, String), AtlasError> {
            let (n, l) = lines.next().ok_or_else(|| malformed(0, format!("ends before `{key}`")))?;
            l.strip_prefix("# ")
                .and_then(|l| l.strip_prefix(key))
                .and_then(|l| l.strip_prefix('='))
                .map(|v| (n, v.to_owned()))
                .ok_or_else(|| malformed(n, format!("expected `# {key}=…`")))
        };
        let (n, kind_name) = header("kind")?;
        let kind = AtlasKind::parse(&kind_name).ok_or_else(|| malformed(n, format!("unknown kind `{kind_name}`")))?;
        let (n, v) = header("altitude_km")?;
        let altitude_km = number(n, &v)?;
        let (n, v) = header("capture_apolune_radius_km")?;
        let capture_apolune_radius_km = number(n, &v)?;
        let (n, v) = header("flyby_state")?;
        let fb: Vec<f64> = v.split(',').map(|s| number(n, s)).collect::<Result<_, _>>()?;
        let flyby_state: [f64; 6] = fb.try_into().map_err(|_| malformed(n, "flyby_state needs 6 numbers".into()))?;
        match lines.next() {
            Some((_, l)) if l == COLUMNS => {}
            Some((n, _)) => return Err(malformed(n, "the column line differs from this build's".into())),
            None => return Err(malformed(0, "no column line".into())),
        }
        let mut cells = Vec::new();
        for (n, line) in lines {
            let fields: Vec<&str> = line.split(',').collect();
            if fields.len() != 39 {
                return Err(malformed(n, format!("{} fields, expected 39", fields.len())));
            }
            let v = |k: usize| number(n, fields[k]);
            let optional = |k: usize| if fields[k].is_empty() { Ok(None) } else { v(k).map(Some) };
            let vector =
                |k: usize| -> Result<Vector3<f64>, AtlasError> { Ok(Vector3::new(v(k)?, v(k + 1)?, v(k + 2)?)) };
            let state = |k: usize| -> Result<SVector<f64, 6>, AtlasError> {
                Ok(SVector::<f64, 6>::from_iterator((k..k + 6).map(v).collect::<Result<Vec<_>, _>>()?))
            };
            let flyby = match optional(32)? {
                None => None,
                Some(altitude_km) => Some(WarmFlyby {
                    altitude_km,
                    angle_deg: v(33)?,
                    velocity_km_s: vector(34)?,
                    tli_from_flyby_s: v(37)?,
                    eei_from_flyby_s: optional(38)?,
                }),
            };
            let start = LoiWarmStart {
                llo: LunarOrbit { altitude_km, node_longitude_deg: v(0)?, inclination_deg: v(1)? },
                tli_to_loi0_s: v(3)?,
                times_from_llo_epoch_s: [v(4)?, v(5)?, v(6)?, v(7)?],
                dv_km_s: [vector(8)?, vector(11)?, vector(14)?, vector(17)?],
                nodes: [state(20)?, state(26)?],
                flyby,
            };
            cells.push(AtlasCell { total_dv_km_s: v(2)?, start });
        }
        Ok(Self { kind, altitude_km, capture_apolune_radius_km, flyby_state, cells })
    }

    /// The atlas this build embeds for `kind` (`engine/data/loi_atlas_<kind>.csv`, written by
    /// `lunar-target loi atlas`), read once.
    pub fn embedded(kind: AtlasKind) -> Option<&'static LoiAtlas> {
        static FIXED: OnceLock<Option<LoiAtlas>> = OnceLock::new();
        static GENERAL: OnceLock<Option<LoiAtlas>> = OnceLock::new();
        let (cell, text) = match kind {
            AtlasKind::Fixed => (&FIXED, EMBEDDED_FIXED),
            AtlasKind::General => (&GENERAL, EMBEDDED_GENERAL),
        };
        // A malformed embedded atlas is a build artefact the tests read; the solve falls back to
        // the estimate rather than panic.
        cell.get_or_init(|| LoiAtlas::parse(text).ok()).as_ref()
    }
}

static EMBEDDED_FIXED: &str = include_str!("../../../data/loi_atlas_fixed.csv");
static EMBEDDED_GENERAL: &str = include_str!("../../../data/loi_atlas_general.csv");

/// The solved atlas cells a request starts from by default, all within [`ATLAS_REACH_DEG`] of
/// its LLO: the four corners of a 10° grid cell (at a grid LLO the cell itself, and these when
/// it fails).
pub const DEFAULT_ATLAS_STARTS: usize = 4;
const ATLAS_REACH_DEG: f64 = 15.0;

/// How a single-LLO optimum was found.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "start")]
pub enum LoiStart {
    /// Continued from the atlas's optimum at this LLO (Ω, i), the cheapest of the atlas starts.
    Atlas { node_longitude_deg: f64, inclination_deg: f64 },
    /// From the two-body estimate of §5.1 (the seed's method): no atlas serves the setup, or
    /// no atlas start reached an optimum.
    Estimate,
}

/// The work of a single-LLO search: every attempt's, the failed ones included.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct LoiSearchWork {
    /// Solves started (atlas starts, halfway LLOs, the estimate).
    pub attempts: usize,
    /// Iterations reported over all attempts.
    pub iterations: usize,
    /// Function and derivative evaluations over all attempts (each attempt's last report).
    pub function_evaluations: usize,
    pub derivative_evaluations: usize,
}

/// An optimum for one LLO and how it was found.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SearchedLoi {
    pub optimum: OptimalLoi,
    pub start: LoiStart,
    pub work: LoiSearchWork,
}

/// Counts the work of several solves that report through one [`SolveControl`].
struct WorkMeter {
    work: LoiSearchWork,
    /// The running solve's last report: (iteration, function and derivative evaluations).
    last: Option<(usize, usize, usize)>,
}

impl WorkMeter {
    fn note(&mut self, r: &IterationReport) {
        // A solve's counters start again: the previous one ended at its last report.
        if self.last.is_some_and(|(iteration, ..)| r.iteration <= iteration) {
            self.close();
        }
        self.work.iterations += 1;
        self.last = Some((r.iteration, r.function_evaluations, r.jacobian_evaluations));
    }

    fn close(&mut self) {
        if let Some((_, f, d)) = self.last.take() {
            self.work.function_evaluations += f;
            self.work.derivative_evaluations += d;
        }
    }

    fn finish(mut self) -> LoiSearchWork {
        self.close();
        self.work
    }
}

/// The optimal LOI into `llo` for one request (§5.2–5.4): from as many of the `atlas`'s solved
/// cells nearest `llo` as asked (when the atlas serves `setup`), the nearest continued through
/// halfway LLOs where its direct warm start fails, the cheapest optimum kept (the first of
/// equals: the order is fixed, so the answer is too); from the two-body estimate when no atlas
/// start reaches one. The warm starts use [`super::LoiSolveOptions::careful`], as the scan's
/// repair does.
pub fn search_loi(
    setup: &ScanSetup<'_>,
    llo: &LunarOrbit,
    atlas: Option<(&LoiAtlas, usize)>,
    control: &mut SolveControl<'_>,
) -> Result<SearchedLoi, LoiError> {
    let (atlas, atlas_starts) = (atlas.map(|(a, _)| a), atlas.map_or(0, |(_, n)| n.max(1)));
    llo.validate()?;
    let cancel = control.cancel;
    let mut meter = WorkMeter { work: LoiSearchWork::default(), last: None };
    let mut best: Option<(OptimalLoi, LoiStart)> = None;
    // Each failed start: where it started, and why it failed.
    let mut failures: Vec<(String, LoiError)> = Vec::new();
    let mut starts = atlas.filter(|a| a.serves(setup)).map(|a| a.nearest(llo, atlas_starts, ATLAS_REACH_DEG));
    // At a grid LLO the atlas holds the scan's optimum itself, already the cheapest its
    // neighbours reached in the repair: it alone is the start (its neighbours when it fails).
    if let Some(s) = starts.as_mut().filter(|s| s.first().is_some_and(|c| same_orientation(&c.start.llo, llo))) {
        s.truncate(1);
    }
    let mut tried = 0;
    loop {
        let Some(cell) = starts.as_ref().and_then(|s| s.get(tried)).copied() else { break };
        tried += 1;
        if control.is_canceled() {
            break;
        }
        let mut forward = |r: &IterationReport| {
            meter.note(r);
            control.report(r);
        };
        let mut attempts = 0;
        let outcome = {
            let mut child = SolveControl::new(cancel, &mut forward);
            // The nearest start is continued through halfway LLOs when its direct warm start
            // fails; the others, tried for a cheaper family, get the direct start only.
            let halvings = if tried == 1 || best.is_none() { HALVINGS } else { 0 };
            solve_halfway(setup, &cell.start, *llo, halvings, 1.0, &mut child, &mut attempts)
        };
        meter.work.attempts += attempts;
        let (node_longitude_deg, inclination_deg) = (cell.start.llo.node_longitude_deg, cell.start.llo.inclination_deg);
        match outcome {
            Ok(o) if best.as_ref().is_none_or(|(b, _)| o.total_dv_km_s < b.total_dv_km_s) => {
                best = Some((o, LoiStart::Atlas { node_longitude_deg, inclination_deg }))
            }
            Ok(_) => {}
            Err(e) => failures.push((format!("from the atlas cell ({node_longitude_deg}°, {inclination_deg}°)"), e)),
        }
        // The grid LLO's own optimum failed: its neighbours, as for any other LLO.
        if best.is_none() && tried == 1 && starts.as_ref().is_some_and(|s| s.len() == 1) {
            starts = atlas.map(|a| a.nearest(llo, atlas_starts + 1, ATLAS_REACH_DEG));
        }
    }
    if best.is_none() && !control.is_canceled() {
        meter.work.attempts += 1;
        let mut forward = |r: &IterationReport| {
            meter.note(r);
            control.report(r);
        };
        let mut child = SolveControl::new(cancel, &mut forward);
        let estimated = two_body_estimate(setup.model, setup.free_return, llo, setup.capture_apolune_radius_km)
            .and_then(|e| {
                optimize_loi(setup.model, setup.free_return, &e, setup.kind, setup.limits, &setup.options, &mut child)
            });
        match estimated {
            Ok(o) => best = Some((o, LoiStart::Estimate)),
            Err(e) => failures.push(("from the two-body estimate".into(), e)),
        }
    }
    let work = meter.finish();
    match best {
        Some((optimum, start)) => Ok(SearchedLoi { optimum, start, work }),
        // One start tried: its own error, typed (a canceled solve stays a canceled solve).
        None if failures.len() == 1 => Err(failures.swap_remove(0).1),
        None => Err(LoiError::NoStartConverged {
            reasons: failures.iter().map(|(from, e)| format!("{from}: {e}")).collect::<Vec<_>>().join("; "),
        }),
    }
}

/// The same LLO orientation (Ω the short way round), to well below any grid's resolution.
fn same_orientation(a: &LunarOrbit, b: &LunarOrbit) -> bool {
    let d_node = (a.node_longitude_deg - b.node_longitude_deg + 180.0).rem_euclid(360.0) - 180.0;
    d_node.abs() < 1e-6 && (a.inclination_deg - b.inclination_deg).abs() < 1e-6
}

/// Halvings of a failed atlas warm start: the scan repair's (a 10° step becomes 1.25° steps).
const HALVINGS: u32 = 3;

#[cfg(test)]
mod tests {
    use super::*;

    fn cell(node_deg: f64, inclination_deg: f64, flyby: bool) -> AtlasCell {
        let v = |a: f64| Vector3::new(a, -a / 3.0, 0.1 + 0.2 * a);
        AtlasCell {
            total_dv_km_s: 0.951_264_321_987_654_3,
            start: LoiWarmStart {
                llo: LunarOrbit { altitude_km: 100.0, node_longitude_deg: node_deg, inclination_deg },
                tli_to_loi0_s: 318_123.456_789_012_3,
                times_from_llo_epoch_s: [-101_715.1, -50_314.000_000_000_01, -27_510.0, -7072.5],
                dv_km_s: [v(0.226), v(-1e-300), v(-0.0), v(0.173)],
                nodes: [SVector::<f64, 6>::from_fn(|i, _| i as f64 * 1e5 / 3.0), SVector::<f64, 6>::repeat(-2.5e-7)],
                flyby: flyby.then_some(WarmFlyby {
                    altitude_km: 1234.567_890_123,
                    angle_deg: -3.3,
                    velocity_km_s: v(1.1),
                    tli_from_flyby_s: -280_000.25,
                    eei_from_flyby_s: Some(260_000.125),
                }),
            },
        }
    }

    fn atlas() -> LoiAtlas {
        LoiAtlas {
            kind: AtlasKind::General,
            altitude_km: 100.0,
            capture_apolune_radius_km: 10_000.0,
            flyby_state: [-379_730.1, 1e-12, -0.0, 0.123, -1.234_567_890_123_456_7, 0.0],
            cells: vec![cell(350.0, 90.0, true), cell(0.0, 100.0, true), cell(10.0, 180.0, false)],
        }
    }

    /// The text form gives back the same bits (shortest round-trip floats), a missing flyby
    /// included, so a regenerated atlas diffs only where the scan moved.
    #[test]
    fn the_text_form_round_trips_bit_for_bit() {
        let a = atlas();
        let text = a.to_text();
        let back = LoiAtlas::parse(&text).unwrap();
        assert_eq!(back, a);
        assert_eq!(back.to_text(), text);
        let bits = |x: &LoiAtlas| x.cells[0].start.dv_km_s[2].y.to_bits();
        assert_eq!(bits(&back), bits(&a), "−0.0 stays −0.0");
    }

    /// Bad atlas text is refused with the line and the reason.
    #[test]
    fn malformed_atlas_text_names_its_line() {
        let text = atlas().to_text();
        let err = |t: &str| LoiAtlas::parse(t).unwrap_err().to_string();
        assert!(err("").contains("line 1"), "{}", err(""));
        assert!(err(&text.replace("kind=general", "kind=sideways")).contains("unknown kind `sideways`"));
        let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
        lines[6] = lines[6].rsplit_once(',').map(|(head, _)| head.to_owned()).unwrap();
        let short = lines.join("\n");
        assert!(err(&short).contains("line 7: 38 fields, expected 39"), "{}", err(&short));
        let bad_number = text.replacen("318123.4567890123", "31x8", 1);
        assert!(err(&bad_number).contains("`31x8`"), "{}", err(&bad_number));
    }

    /// The nearest cells go the short way round in Ω, nearest first, ties in the atlas's order.
    #[test]
    fn nearest_cells_wrap_in_node_longitude() {
        let mut a = atlas();
        let llo = LunarOrbit { altitude_km: 100.0, node_longitude_deg: 356.0, inclination_deg: 94.0 };
        let near = |a: &LoiAtlas| -> Vec<(f64, f64)> {
            a.nearest(&llo, 4, 15.0)
                .iter()
                .map(|c| (c.start.llo.node_longitude_deg, c.start.llo.inclination_deg))
                .collect()
        };
        assert_eq!(near(&a), [(350.0, 90.0), (0.0, 100.0)], "(10°, 180°) is beyond 15°");
        // The scan's Ω = 360° column (359.999999°) is 0° again: one start, not two.
        a.cells.push(cell(359.999_999, 100.0, true));
        assert_eq!(near(&a), [(359.999_999, 100.0), (350.0, 90.0)], "nearest first");
    }
}
