//! `ephem`, `frame`, `ephem-subset`, `ephem-accuracy`.

use crate::common::{EphemerisArgs, epoch_json, parse_epoch, vec_json};
use anyhow::{Context, Result};
use clap::Args;
use lunar_targeting::astro::Body;
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::ephemeris::daf::Daf;
use lunar_targeting::astro::ephemeris::subset::{ENGINE_SPK_TARGETS, subset_pck, subset_spk};
use lunar_targeting::astro::ephemeris::{AnalyticMoonSun, Ephemeris, KernelSet};
use lunar_targeting::astro::frames::{self, Frame};
use serde_json::json;
use std::path::PathBuf;

#[derive(Args)]
pub struct EphemArgs {
    /// Target body: sun, moon, earth, emb, ssb (or a NAIF id).
    #[arg(long, default_value = "moon")]
    target: Body,
    /// Centre body.
    #[arg(long, default_value = "earth")]
    center: Body,
    /// Epoch, e.g. "2000-01-11T12:00:00 TDB" (no scale suffix = UTC).
    #[arg(long)]
    epoch: String,
    #[command(flatten)]
    eph: EphemerisArgs,
    #[arg(long)]
    json: bool,
}

pub fn run_ephem(a: EphemArgs) -> Result<()> {
    let eph = a.eph.load()?;
    let t = parse_epoch(&a.epoch)?;
    let s = eph.state(a.target, a.center, t)?;
    if a.json {
        let out = json!({
            "ephemeris": eph.name(),
            "target": a.target.name(),
            "center": a.center.name(),
            "frame": "icrf",
            "epoch": epoch_json(t),
            "position_km": vec_json(&s.position_km),
            "velocity_km_s": vec_json(&s.velocity_km_s),
            "distance_km": s.position_km.norm(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!("{} relative to {} at {} ({})", a.target, a.center, t.iso_tdb(), eph.name());
        println!("  TDB s past J2000  {:.6}", t.tdb_seconds());
        println!("  position km       {:>18.6} {:>18.6} {:>18.6}", s.position_km.x, s.position_km.y, s.position_km.z);
        println!(
            "  velocity km/s     {:>18.9} {:>18.9} {:>18.9}",
            s.velocity_km_s.x, s.velocity_km_s.y, s.velocity_km_s.z
        );
        println!("  distance km       {:>18.6}", s.position_km.norm());
    }
    Ok(())
}

#[derive(Args)]
pub struct FrameArgs {
    /// From frame: icrf, moon-pa, moon-me, moon-iau, earth-moon-rtn, earth-moon-pulsating, crtbp-rotating.
    #[arg(long)]
    from: Frame,
    #[arg(long)]
    to: Frame,
    #[arg(long)]
    epoch: String,
    #[command(flatten)]
    eph: EphemerisArgs,
    #[arg(long)]
    json: bool,
}

pub fn run_frame(a: FrameArgs) -> Result<()> {
    let eph = a.eph.load()?;
    let t = parse_epoch(&a.epoch)?;
    let m = frames::rotation(a.from, a.to, t, eph.as_ref())?;
    let rows: Vec<[f64; 3]> = (0..3).map(|i| [m[(i, 0)], m[(i, 1)], m[(i, 2)]]).collect();
    if a.json {
        let out = json!({
            "ephemeris": eph.name(),
            "from": a.from.name(),
            "to": a.to.name(),
            "epoch": epoch_json(t),
            "rotation_rows": rows,
            "convention": "v_to = M v_from",
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!("{} -> {} at {} ({}); v_to = M v_from", a.from, a.to, t.iso_tdb(), eph.name());
        for r in rows {
            println!("  {:>17.12} {:>17.12} {:>17.12}", r[0], r[1], r[2]);
        }
    }
    Ok(())
}

#[derive(Args)]
pub struct SubsetArgs {
    /// Full SPK (e.g. JPL's de421.bsp, as PyPI's skyfield-data ships it).
    #[arg(long)]
    spk: PathBuf,
    /// Full lunar PA binary PCK (e.g. tests/data/kernels/moon_pa_de421_1900-2050.bpc).
    #[arg(long)]
    pck: PathBuf,
    #[arg(long, default_value = "2000-01-01T00:00:00 TDB")]
    from: String,
    #[arg(long, default_value = "2050-01-01T00:00:00 TDB")]
    to: String,
    /// Output directory; writes de421_2000_2050.bsp and moon_pa_de421_2000_2050.bpc.
    #[arg(long, default_value = "data")]
    out_dir: PathBuf,
    #[arg(long)]
    json: bool,
}

pub fn run_subset(a: SubsetArgs) -> Result<()> {
    let from = parse_epoch(&a.from)?;
    let to = parse_epoch(&a.to)?;
    let spk = Daf::open(&a.spk)?;
    let pck = Daf::open(&a.pck)?;
    let provenance =
        format!("From {} and {}; span {} .. {}", a.spk.display(), a.pck.display(), from.iso_tdb(), to.iso_tdb());
    let spk_bytes = subset_spk(&spk, &ENGINE_SPK_TARGETS, from.tdb_seconds(), to.tdb_seconds(), &provenance)?;
    let pck_bytes = subset_pck(&pck, from.tdb_seconds(), to.tdb_seconds(), &provenance)?;
    std::fs::create_dir_all(&a.out_dir)?;
    let spk_out = a.out_dir.join("de421_2000_2050.bsp");
    let pck_out = a.out_dir.join("moon_pa_de421_2000_2050.bpc");
    std::fs::write(&spk_out, &spk_bytes).with_context(|| spk_out.display().to_string())?;
    std::fs::write(&pck_out, &pck_bytes).with_context(|| pck_out.display().to_string())?;
    if a.json {
        let out = json!({
            "spk_path": spk_out.display().to_string(),
            "spk_bytes": spk_bytes.len(),
            "pck_path": pck_out.display().to_string(),
            "pck_bytes": pck_bytes.len(),
            "from": epoch_json(from),
            "to": epoch_json(to),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "wrote {} ({} bytes) and {} ({} bytes)",
            spk_out.display(),
            spk_bytes.len(),
            pck_out.display(),
            pck_bytes.len()
        );
    }
    Ok(())
}

#[derive(Args)]
pub struct AccuracyArgs {
    #[arg(long, default_value = "2000-01-01T00:00:00 TDB")]
    from: String,
    #[arg(long, default_value = "2050-01-01T00:00:00 TDB")]
    to: String,
    /// Sampling interval, hours.
    #[arg(long, default_value_t = 6.0)]
    step_hours: f64,
    #[arg(long)]
    json: bool,
}

/// Error statistics of one body.
#[derive(Default, serde::Serialize)]
struct ErrorStats {
    samples: u64,
    rms_position_error_km: f64,
    max_position_error_km: f64,
    max_angular_error_arcsec: f64,
    rms_angular_error_arcsec: f64,
    max_velocity_error_km_s: f64,
}

pub fn run_accuracy(a: AccuracyArgs) -> Result<()> {
    let de = KernelSet::embedded_de421();
    let an = AnalyticMoonSun;
    let from = parse_epoch(&a.from)?;
    let to = parse_epoch(&a.to)?;
    let step = a.step_hours * 3600.0;
    anyhow::ensure!(step > 0.0, "--step-hours must be positive");
    let mut out = serde_json::Map::new();
    for body in [Body::Moon, Body::Sun] {
        let mut s = ErrorStats::default();
        let (mut sum2, mut ang2) = (0.0, 0.0);
        let mut t = from.tdb_seconds();
        while t <= to.tdb_seconds() {
            let e = EpochTdb::from_tdb_seconds(t)?;
            let truth = de.state(body, Body::Earth, e)?;
            let approx = an.state(body, Body::Earth, e)?;
            let dp = (approx.position_km - truth.position_km).norm();
            let dv = (approx.velocity_km_s - truth.velocity_km_s).norm();
            let ang = truth.position_km.angle(&approx.position_km).to_degrees() * 3600.0;
            s.samples += 1;
            sum2 += dp * dp;
            ang2 += ang * ang;
            s.max_position_error_km = s.max_position_error_km.max(dp);
            s.max_velocity_error_km_s = s.max_velocity_error_km_s.max(dv);
            s.max_angular_error_arcsec = s.max_angular_error_arcsec.max(ang);
            t += step;
        }
        s.rms_position_error_km = (sum2 / s.samples as f64).sqrt();
        s.rms_angular_error_arcsec = (ang2 / s.samples as f64).sqrt();
        if !a.json {
            println!(
                "{:<5} {} samples: position error rms {:.1} km, max {:.1} km; direction rms {:.1}\", max {:.1}\"; velocity max {:.2e} km/s",
                body.name(),
                s.samples,
                s.rms_position_error_km,
                s.max_position_error_km,
                s.rms_angular_error_arcsec,
                s.max_angular_error_arcsec,
                s.max_velocity_error_km_s
            );
        }
        out.insert(body.name().to_string(), serde_json::to_value(&s)?);
    }
    if a.json {
        out.insert("from".into(), epoch_json(from));
        out.insert("to".into(), epoch_json(to));
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}
