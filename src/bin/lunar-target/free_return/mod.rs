//! `free-return`: seed-001 chapter 3 from the command line — one symmetric or general free
//! return (CRTBP or DE421), families over flyby altitude (Figs. 3.11–3.12), latitude–azimuth
//! feasibility maps (Figs. 3.16–3.18) and the largest out-of-plane angles (Tables 5.3–5.4).

use crate::common::{EphemerisArgs, parse_epoch};
use crate::svg::{Series, heat_map, line_chart};
use anyhow::{Context, Result};
use clap::{Args, Subcommand, ValueEnum};
use lunar_targeting::mission::free_return::ephemeris::{EstimatePath, closure_at_eei};
use lunar_targeting::mission::free_return::flyby::FreeReturn;
use lunar_targeting::mission::free_return::scan::{Family, feasibility_map, out_of_plane_family};
use lunar_targeting::mission::free_return::symmetric::{default_corrector, max_out_of_plane_angle, planar_free_return};
use lunar_targeting::mission::free_return::{
    CrtbpModel, DAY_S, EntryTarget, FlybyGeometry, FreeReturnType, Passage, Symmetry,
};
use lunar_targeting::{EphemerisFreeReturn, SolveControl, Targeter};
use serde_json::json;
use std::fmt::Write as _;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};

mod picture;
mod report;

use report::{print_report, report_json, tli_burn_and_perilune, tli_burn_json, write_trajectory};

#[derive(Args)]
pub struct FreeReturnArgs {
    #[command(subcommand)]
    command: FreeReturnCommand,
}

#[derive(Subcommand)]
enum FreeReturnCommand {
    /// A symmetric free return of a Table 3.1 type in the CRTBP, from the two-body seed (§3.4–3.6).
    Symmetric(SymmetricArgs),
    /// A general (asymmetric) free return at (h, φ, θ), in the CRTBP or DE421 (§3.7, §6.1.2).
    General(GeneralArgs),
    /// Type 0 (or any symmetric) families over flyby altitude: TLI impulse and round trip,
    /// CSV + SVG (Figs. 3.11–3.12).
    Family(FamilyArgs),
    /// Latitude–azimuth feasibility map of general free returns at one flyby altitude, CSV + SVG
    /// (Figs. 3.16–3.18).
    Map(MapArgs),
    /// The largest out-of-plane angle of type 1 (azimuth) or type 2 (latitude) free returns at
    /// each altitude (Tables 5.3–5.4).
    MaxAngle(MaxAngleArgs),
}

#[derive(Args, Clone, Copy)]
struct EntryArgs {
    /// EEI altitude (km); §3.6: 121.
    #[arg(long, default_value_t = 121.0, allow_negative_numbers = true)]
    eei_altitude_km: f64,
    /// EEI flight-path angle (deg); §3.6: −6 (chapter 5's symmetric problem used 0, reading A2 in docs/seed-notes.md).
    #[arg(long, default_value_t = -6.0, allow_negative_numbers = true)]
    eei_fpa_deg: f64,
    /// TLI altitude of general free returns and maps (km; default 350, §3.7). Refused by
    /// `symmetric` and `family`, whose TLI is the image of the EEI.
    #[arg(long, allow_negative_numbers = true)]
    tli_altitude_km: Option<f64>,
    /// TLI flight-path angle of general free returns and maps (deg; default 0, §3.7). Refused by
    /// `symmetric` and `family`.
    #[arg(long, allow_negative_numbers = true)]
    tli_fpa_deg: Option<f64>,
}

impl EntryArgs {
    fn eei(&self) -> EntryTarget {
        EntryTarget { altitude_km: self.eei_altitude_km, flight_path_deg: self.eei_fpa_deg }
    }
    fn tli(&self) -> EntryTarget {
        EntryTarget {
            altitude_km: self.tli_altitude_km.unwrap_or(EntryTarget::SEED_TLI.altitude_km),
            flight_path_deg: self.tli_fpa_deg.unwrap_or(EntryTarget::SEED_TLI.flight_path_deg),
        }
    }

    /// Symmetric free returns have no TLI target of their own: their TLI is the EEI's image.
    fn refuse_tli(&self, command: &str) -> Result<()> {
        if self.tli_altitude_km.is_some() || self.tli_fpa_deg.is_some() {
            anyhow::bail!(
                "--tli-altitude-km/--tli-fpa-deg: `{command}` solves symmetric free returns, whose TLI is the image of the EEI (it mirrors --eei-altitude-km and --eei-fpa-deg); they apply to `general` and `map`"
            );
        }
        Ok(())
    }
}

/// An out-of-plane angle means nothing to a planar (type 0) free return.
fn refuse_planar_angle(fr_type: FreeReturnType, angle_deg: f64) -> Result<()> {
    if angle_deg != 0.0 && fr_type.symmetry == Symmetry::Planar {
        anyhow::bail!(
            "--angle-deg {angle_deg}: type {fr_type} free returns lie in the Earth–Moon plane; the angle applies to types 1 and 2"
        );
    }
    Ok(())
}

#[derive(Args)]
struct SymmetricArgs {
    /// Table 3.1 label: 0Ai, 0Aii, 0Bi, 0Bii, 1Ai, …, 2Bii.
    #[arg(long = "type", default_value = "0Ai")]
    fr_type: String,
    /// Flyby altitude (km).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    altitude_km: f64,
    /// Out-of-plane angle (deg): the azimuth offset of type 1 (chapter 5's ϕ, north from west),
    /// the latitude of type 2.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    angle_deg: f64,
    #[command(flatten)]
    targets: EntryArgs,
    /// Write the whole Earth–Moon–Earth path (t from flyby, rotating-frame state) as CSV.
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// Draw the path as SVG: rotating frame, Earth-centred inertial, around the Moon.
    #[arg(long)]
    plot: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
enum ModelArg {
    /// Circular restricted three-body problem, seed-001 §2.1 constants.
    Crtbp,
    /// DE421 Earth + Moon + Sun, flyby pinned at --epoch (§6.1.2).
    De421,
}

#[derive(Args)]
struct GeneralArgs {
    #[arg(long, default_value_t = 15_000.0, allow_negative_numbers = true)]
    altitude_km: f64,
    #[arg(long, default_value_t = 50.0, allow_negative_numbers = true)]
    latitude_deg: f64,
    /// Flyby velocity azimuth, east of north (270 = due west, the planar posigrade case).
    #[arg(long, default_value_t = 280.0, allow_negative_numbers = true)]
    azimuth_deg: f64,
    #[arg(long, value_enum, default_value_t = ModelArg::Crtbp)]
    model: ModelArg,
    /// Free-return epoch of the DE421 model (default 2024-12-31 06:00 TDB, §6.1.3 read as TDB,
    /// reading A10 in docs/seed-notes.md). Refused with --model crtbp (the CRTBP has no epoch).
    #[arg(long)]
    epoch: Option<String>,
    #[command(flatten)]
    eph: EphemerisArgs,
    #[command(flatten)]
    targets: EntryArgs,
    #[arg(long)]
    trajectory: Option<PathBuf>,
    /// Draw the path as SVG: rotating frame, Earth-centred inertial, around the Moon.
    #[arg(long)]
    plot: Option<PathBuf>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct FamilyArgs {
    /// Comma-separated Table 3.1 labels.
    #[arg(long, default_value = "0Ai,0Aii,0Bi,0Bii", value_delimiter = ',')]
    types: Vec<String>,
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    from_km: f64,
    #[arg(long, default_value_t = 20_000.0, allow_negative_numbers = true)]
    to_km: f64,
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    step_km: f64,
    /// Out-of-plane angle for type 1/2 families (deg).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    angle_deg: f64,
    #[command(flatten)]
    targets: EntryArgs,
    /// Output stem: STEM.csv, STEM_impulse.svg, STEM_time.svg (in the working directory unless
    /// a path is given; the committed figures are docs/figures/free_return_family*).
    #[arg(long, default_value = "free_return_family")]
    out: PathBuf,
}

#[derive(Args)]
struct MapArgs {
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    altitude_km: f64,
    #[arg(long, default_value_t = -20.0, allow_negative_numbers = true)]
    lat_min_deg: f64,
    #[arg(long, default_value_t = 20.0, allow_negative_numbers = true)]
    lat_max_deg: f64,
    #[arg(long, default_value_t = 41)]
    lat_steps: usize,
    #[arg(long, default_value_t = 200.0, allow_negative_numbers = true)]
    az_min_deg: f64,
    #[arg(long, default_value_t = 340.0, allow_negative_numbers = true)]
    az_max_deg: f64,
    #[arg(long, default_value_t = 71)]
    az_steps: usize,
    #[command(flatten)]
    targets: EntryArgs,
    /// Output stem: STEM.csv, STEM_impulse.svg, STEM_time.svg, STEM_eei_speed.svg (in the
    /// working directory unless a path is given).
    #[arg(long, default_value = "free_return_map")]
    out: PathBuf,
}

#[derive(Args)]
struct MaxAngleArgs {
    /// 1Ai (Table 5.3, max azimuth) or 2Ai (Table 5.4, max latitude); any type 1/2 label.
    #[arg(long = "type", default_value = "1Ai")]
    fr_type: String,
    /// Comma-separated flyby altitudes (km).
    #[arg(long, value_delimiter = ',', default_value = "0,100,1000,10000,20000,30000,40000,50000,90000")]
    altitudes_km: Vec<f64>,
    /// Resolution of the search (deg); the seed stepped 0.01°.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    resolution_deg: f64,
    /// EEI flight-path angle (deg): Tables 5.3–5.4 reproduce with 0 (reading A2 in docs/seed-notes.md).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    eei_fpa_deg: f64,
    #[arg(long)]
    json: bool,
}

pub fn run(a: FreeReturnArgs) -> Result<()> {
    match a.command {
        FreeReturnCommand::Symmetric(a) => run_symmetric(a),
        FreeReturnCommand::General(a) => run_general(a),
        FreeReturnCommand::Family(a) => run_family(a),
        FreeReturnCommand::Map(a) => run_map(a),
        FreeReturnCommand::MaxAngle(a) => run_max_angle(a),
    }
}

fn parse_type(label: &str) -> Result<FreeReturnType> {
    Ok(label.parse::<FreeReturnType>()?)
}

fn run_symmetric(a: SymmetricArgs) -> Result<()> {
    let targeter = Targeter::embedded_de421();
    let m = targeter.crtbp();
    let ty = parse_type(&a.fr_type)?;
    a.targets.refuse_tli("symmetric")?;
    refuse_planar_angle(ty, a.angle_deg)?;
    let fr = targeter.symmetric_free_return(
        ty,
        a.altitude_km,
        a.angle_deg,
        &a.targets.eei(),
        &mut SolveControl::default(),
    )?;
    let outputs = Outputs { trajectory: a.trajectory.as_deref(), plot: a.plot.as_deref(), json: a.json };
    output_crtbp(m, &fr, &format!("type {ty} free return"), outputs)
}

/// What a CRTBP free return writes besides its report.
struct Outputs<'a> {
    trajectory: Option<&'a Path>,
    plot: Option<&'a Path>,
    json: bool,
}

/// A CRTBP free return's outputs: the trajectory file and picture if asked, then the JSON or
/// text report with its closure flown from the TLI state.
fn output_crtbp(m: &CrtbpModel, fr: &FreeReturn, what: &str, outputs: Outputs<'_>) -> Result<()> {
    let as_json = outputs.json;
    if let Some(path) = outputs.trajectory {
        write_trajectory(path, m, fr, "crtbp_barycentric_rotating")?;
    }
    if let Some(path) = outputs.plot {
        picture::write_picture(path, m, fr, what)?;
    }
    let (dr, dv) = closure_at_eei(m, fr)?;
    if as_json {
        let mut report = report_json(m, fr, "crtbp", None);
        report["closure_from_tli"] = json!({ "position_km": dr, "velocity_km_s": dv });
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print_report(m, fr, &format!("{what}, CRTBP (barycentric rotating frame)"), None);
        println!("  re-propagated from TLI alone: EEI miss {dr:.3e} km, {dv:.3e} km/s");
    }
    Ok(())
}

fn run_general(a: GeneralArgs) -> Result<()> {
    let targeter = Targeter::new(a.eph.load()?);
    let crtbp = targeter.crtbp();
    let g = FlybyGeometry {
        altitude_km: a.altitude_km,
        latitude_deg: a.latitude_deg,
        azimuth_deg: a.azimuth_deg,
        flight_path_deg: 0.0,
        passage: Passage::Circumlunar,
    };
    let (tli, eei) = (a.targets.tli(), a.targets.eei());
    match a.model {
        ModelArg::Crtbp if a.epoch.is_some() => {
            anyhow::bail!("--epoch: the CRTBP has no epoch (its Moon is on a circle); use --model de421 for an epoch")
        }
        ModelArg::Crtbp => {
            let fr = targeter.general_free_return(&g, &tli, &eei, &mut SolveControl::default())?;
            let outputs = Outputs { trajectory: a.trajectory.as_deref(), plot: a.plot.as_deref(), json: a.json };
            output_crtbp(crtbp, &fr, "general free return", outputs)?;
        }
        ModelArg::De421 => {
            let epoch = parse_epoch(a.epoch.as_deref().unwrap_or("2024-12-31T06:00:00 TDB"))?;
            let EphemerisFreeReturn { free_return: fr, estimate: est, path, model } =
                targeter.ephemeris_free_return(epoch, &g, &tli, &eei, &mut SolveControl::default())?;
            let (dr, dv) = closure_at_eei(&model, &fr)?;
            if let Some(path) = &a.trajectory {
                write_trajectory(path, &model, &fr, "icrf_earth_centred")?;
            }
            if let Some(path) = &a.plot {
                picture::write_ephemeris_picture(path, targeter.ephemeris().as_ref(), &model, &fr)?;
            }
            let mut report = report_json(&model, &fr, "de421_earth_moon_sun", Some(epoch));
            report["dilation"] = json!({
                "earth_moon_distance_km": model.earth_moon_distance_km(),
                "ratio": est.dilation,
                "crtbp_estimate": report_json(crtbp, &est.crtbp, "crtbp", None),
                "path": path,
            });
            report["closure_from_tli"] = json!({ "position_km": dr, "velocity_km_s": dv });
            let (burn, perilune) = tli_burn_and_perilune(&targeter, &model, &fr)?;
            report["tli_burn"] = tli_burn_json(&burn, &perilune);
            if a.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print_report(
                    &model,
                    &fr,
                    "general free return, DE421 Earth+Moon+Sun (Earth-centred ICRF)",
                    Some(epoch),
                );
                let d = burn.dv_icrf_km_s;
                println!(
                    "  TLI burn from the circular parking orbit: ignition {}, ΔV ICRF [{:.9}, {:.9}, {:.9}] km/s \
                     (|ΔV| {:.6}); closest approach r_p {:.3} km at Moon-ME latitude {:.4}° (the flyby point above is \
                     where h, φ, θ are imposed)",
                    burn.ignition_epoch.iso_tdb(),
                    d.x,
                    d.y,
                    d.z,
                    d.norm(),
                    perilune.radius_km,
                    perilune.latitude_deg
                );
                println!(
                    "  initial estimate: CRTBP at h = {:.1} km, dilated by {:.6} (r_EM = {:.1} km); {}",
                    est.crtbp.geometry.altitude_km,
                    est.dilation,
                    model.earth_moon_distance_km(),
                    match path {
                        EstimatePath::Dilated => "converged from it",
                        EstimatePath::ContinuedInEphemerisModel =>
                            "it did not converge here, so the 100 km planar free return was continued in DE421",
                    }
                );
                println!("  re-propagated from TLI alone: EEI miss {dr:.3e} km, {dv:.3e} km/s");
            }
        }
    }
    Ok(())
}

/// A progress bar on a terminal, nothing otherwise.
struct Progress {
    total: usize,
    done: usize,
    label: String,
    tty: bool,
}

impl Progress {
    fn new(label: &str, total: usize) -> Self {
        Self { total, done: 0, label: label.to_string(), tty: std::io::stderr().is_terminal() }
    }
    fn tick(&mut self, n: usize) {
        self.done = (self.done + n).min(self.total);
        if self.tty {
            let width = 40;
            let filled = width * self.done / self.total.max(1);
            eprint!(
                "\r{} [{}{}] {}/{}",
                self.label,
                "#".repeat(filled),
                ".".repeat(width - filled),
                self.done,
                self.total
            );
        }
    }
    fn finish(&self) {
        if self.tty {
            eprintln!();
        }
    }
}

fn write_out(stem: &Path, suffix: &str, content: &str) -> Result<PathBuf> {
    if let Some(parent) = stem.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    let mut name = stem.as_os_str().to_owned();
    name.push(suffix);
    let path = PathBuf::from(name);
    std::fs::write(&path, content).with_context(|| format!("writing {}", path.display()))?;
    Ok(path)
}

fn run_family(a: FamilyArgs) -> Result<()> {
    anyhow::ensure!(a.step_km > 0.0 && a.to_km >= a.from_km, "need --step-km > 0 and --to-km ≥ --from-km");
    let m = CrtbpModel::default();
    let c = default_corrector();
    let eei = a.targets.eei();
    a.targets.refuse_tli("family")?;
    let n = ((a.to_km - a.from_km) / a.step_km).floor() as usize + 1;
    let altitudes: Vec<f64> = (0..n).map(|k| a.from_km + a.step_km * k as f64).collect();
    let types: Vec<FreeReturnType> = a.types.iter().map(|t| parse_type(t)).collect::<Result<_>>()?;
    for &ty in &types {
        refuse_planar_angle(ty, a.angle_deg)?;
    }
    let mut progress = Progress::new("families", n * types.len());
    let mut csv = String::from(
        "type,flyby_altitude_km,angle_deg,flyby_speed_km_s,flyby_to_eei_s,round_trip_days,tli_impulse_km_s,eei_inertial_speed_km_s,iterations\n",
    );
    let (mut impulse, mut time) = (Vec::new(), Vec::new());
    for ty in types {
        let Family { members, stopped } =
            out_of_plane_family(&m, ty, &altitudes, a.angle_deg, &eei, &c, |_| progress.tick(1))?;
        if let Some(e) = &stopped {
            eprintln!("\n{ty}: family ends: {e}");
        }
        for fr in &members {
            writeln!(
                csv,
                "{ty},{},{},{},{},{},{},{},{}",
                fr.geometry.altitude_km,
                a.angle_deg,
                fr.flyby_speed_km_s,
                fr.eei.time_from_flyby_s,
                fr.round_trip_s() / DAY_S,
                fr.tli_impulse_km_s(&m),
                fr.eei.inertial_speed_km_s,
                fr.iterations
            )?;
        }
        impulse.push(Series {
            label: ty.to_string(),
            points: members.iter().map(|fr| (fr.geometry.altitude_km, fr.tli_impulse_km_s(&m) * 1000.0)).collect(),
        });
        time.push(Series {
            label: ty.to_string(),
            points: members.iter().map(|fr| (fr.geometry.altitude_km, fr.round_trip_s() / DAY_S)).collect(),
        });
    }
    progress.finish();
    let target = format!("EEI {} km, {}°", eei.altitude_km, eei.flight_path_deg);
    let files = [
        write_out(&a.out, ".csv", &csv)?,
        write_out(
            &a.out,
            "_impulse.svg",
            &line_chart(
                &format!("TLI impulse from a circular orbit ({target})"),
                "flyby altitude (km)",
                "TLI impulse (m/s)",
                &impulse,
            ),
        )?,
        write_out(
            &a.out,
            "_time.svg",
            &line_chart(&format!("Round-trip time ({target})"), "flyby altitude (km)", "TLI → EEI (days)", &time),
        )?,
    ];
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn run_map(a: MapArgs) -> Result<()> {
    anyhow::ensure!(a.lat_steps >= 2 && a.az_steps >= 2, "need at least 2 steps per axis");
    let m = CrtbpModel::default();
    let c = default_corrector();
    let (tli, eei) = (a.targets.tli(), a.targets.eei());
    let lin = |lo: f64, hi: f64, n: usize| -> Vec<f64> {
        (0..n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64).collect()
    };
    let lats = lin(a.lat_min_deg, a.lat_max_deg, a.lat_steps);
    let azs = lin(a.az_min_deg, a.az_max_deg, a.az_steps);
    let mut progress = Progress::new("map", lats.len() * azs.len());
    let map = feasibility_map(&m, a.altitude_km, &lats, &azs, &tli, &eei, &c, None, |_| progress.tick(1))?;
    progress.finish();
    let mut csv = String::from(
        "latitude_deg,azimuth_deg,feasible,flyby_fpa_deg,flyby_speed_km_s,round_trip_days,tli_impulse_km_s,eei_inertial_speed_km_s\n",
    );
    for (i, row) in map.cells.iter().enumerate() {
        for (j, cell) in row.iter().enumerate() {
            match cell {
                Some(fr) => writeln!(
                    csv,
                    "{},{},1,{},{},{},{},{}",
                    lats[i],
                    azs[j],
                    fr.geometry.flight_path_deg,
                    fr.flyby_speed_km_s,
                    fr.round_trip_s() / DAY_S,
                    fr.tli_impulse_km_s(&m),
                    fr.eei.inertial_speed_km_s
                )?,
                None => writeln!(csv, "{},{},0,,,,,", lats[i], azs[j])?,
            }
        }
    }
    let pick = |f: &dyn Fn(&FreeReturn) -> f64| map.map(f);
    let feasible = map.feasible_count();
    let title = |q: &str| format!("{q}, general free returns at h = {} km (grey: none)", a.altitude_km);
    let (xl, yl) = ("flyby azimuth θ (deg, east of north)", "flyby latitude φ (deg)");
    let files = [
        write_out(&a.out, ".csv", &csv)?,
        write_out(
            &a.out,
            "_impulse.svg",
            &heat_map(
                &title("TLI impulse (m/s)"),
                xl,
                yl,
                &azs,
                &lats,
                &pick(&|fr| fr.tli_impulse_km_s(&m) * 1000.0),
                false,
            ),
        )?,
        write_out(
            &a.out,
            "_time.svg",
            &heat_map(&title("round trip (days)"), xl, yl, &azs, &lats, &pick(&|fr| fr.round_trip_s() / DAY_S), false),
        )?,
        write_out(
            &a.out,
            "_eei_speed.svg",
            &heat_map(&title("EEI speed (km/s)"), xl, yl, &azs, &lats, &pick(&|fr| fr.eei.inertial_speed_km_s), false),
        )?,
    ];
    println!("{feasible} of {} cells feasible", lats.len() * azs.len());
    for f in files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

fn run_max_angle(a: MaxAngleArgs) -> Result<()> {
    let m = CrtbpModel::default();
    let c = default_corrector();
    let ty = parse_type(&a.fr_type)?;
    let eei = EntryTarget { altitude_km: 121.0, flight_path_deg: a.eei_fpa_deg };
    let mut rows = Vec::new();
    for &h in &a.altitudes_km {
        let planar = planar_free_return(&m, ty, h, &eei, &c, &mut SolveControl::default(), |_| {})?;
        let (angle, fr) = max_out_of_plane_angle(&m, ty, &planar, &eei, a.resolution_deg, &c)?;
        rows.push(json!({ "altitude_km": h, "max_angle_deg": angle, "flyby_speed_km_s": fr.flyby_speed_km_s, "round_trip_days": fr.round_trip_s() / DAY_S }));
        if !a.json {
            println!(
                "{ty}  h {h:>8.1} km  max {} {angle:.3}°",
                if ty.symmetry == lunar_targeting::mission::free_return::Symmetry::VerticalPlane {
                    "latitude"
                } else {
                    "azimuth"
                }
            );
        }
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(
                &json!({ "type": ty.to_string(), "eei_fpa_deg": a.eei_fpa_deg, "rows": rows })
            )?
        );
    }
    Ok(())
}
