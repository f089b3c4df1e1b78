//! `loi`: lunar-orbit insertion from a free return (seed-001 chapter 5). Today the two-body
//! three-burn estimate of §5.1 and its patch mismatch in the CRTBP; the optimisation of
//! §5.2–5.4 is not built yet.

use crate::common::vec_json;
use anyhow::Result;
use clap::{Args, Subcommand};
use lunar_targeting::mission::loi::patch_mismatch;
use lunar_targeting::{LunarOrbit, Targeter};
use serde_json::json;

#[derive(Args)]
pub struct LoiArgs {
    #[command(subcommand)]
    command: LoiCommand,
}

#[derive(Subcommand)]
enum LoiCommand {
    /// The two-body three-burn LOI estimate (§5.1, Eqs. 5.1–5.64) from the fixed free return
    /// (the minimum-time 0Ai) in the CRTBP, and its patch mismatch when flown (Table 5.2).
    Estimate(EstimateArgs),
}

#[derive(Args)]
struct EstimateArgs {
    /// LLO longitude of the ascending node Ω (deg, Earth–Moon plane; Eq. 5.41).
    #[arg(long, default_value_t = 225.0, allow_negative_numbers = true)]
    node_deg: f64,
    /// LLO inclination i to the Earth–Moon plane (deg; retrograde above 90).
    #[arg(long, default_value_t = 120.0, allow_negative_numbers = true)]
    inclination_deg: f64,
    /// LLO altitude (km, at least 100).
    #[arg(long, default_value_t = 100.0, allow_negative_numbers = true)]
    altitude_km: f64,
    /// Apolune radius of the capture ellipse (km from the Moon's centre; §5.1: 10000).
    #[arg(long, default_value_t = 10_000.0, allow_negative_numbers = true)]
    apolune_radius_km: f64,
    #[arg(long)]
    json: bool,
}

pub fn run(a: LoiArgs) -> Result<()> {
    match a.command {
        LoiCommand::Estimate(a) => run_estimate(a),
    }
}

fn run_estimate(a: EstimateArgs) -> Result<()> {
    let targeter = Targeter::embedded_de421();
    let llo =
        LunarOrbit { altitude_km: a.altitude_km, node_longitude_deg: a.node_deg, inclination_deg: a.inclination_deg };
    llo.validate()?;
    let free_return = targeter.fixed_free_return()?;
    let e = targeter.loi_two_body_estimate(&free_return, &llo, a.apolune_radius_km)?;
    let d = patch_mismatch(targeter.crtbp(), &e)?;
    if a.json {
        let burns: Vec<_> = e
            .burns
            .iter()
            .map(|b| {
                json!({
                    "label": b.label,
                    "time_from_llo_epoch_s": b.time_from_llo_epoch_s,
                    "position_moon_km": vec_json(&b.position_km),
                    "dv_rotating_km_s": vec_json(&b.dv_km_s),
                    "dv_magnitude_km_s": b.dv_km_s.norm(),
                })
            })
            .collect();
        let out = json!({
            "model": "crtbp",
            "frame": "earth_moon_rotating_axes_moon_centred",
            "llo": llo,
            "capture_apolune_radius_km": e.capture_apolune_radius_km,
            "tli_to_loi0_s": e.tli_to_loi0_s,
            "incoming_eccentricity": e.incoming_eccentricity,
            "loi1_true_anomaly_deg": e.loi1_true_anomaly_deg,
            "burns": burns,
            "total_dv_km_s": e.total_dv_km_s,
            "patch_mismatch": { "position_km": vec_json(&d.position_km), "velocity_km_s": vec_json(&d.velocity_km_s) },
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!(
        "two-body LOI estimate, CRTBP, fixed free return (0Ai, 100 km): LLO {} km, Ω {}°, i {}°, capture apolune {} km",
        llo.altitude_km, llo.node_longitude_deg, llo.inclination_deg, e.capture_apolune_radius_km
    );
    println!(
        "  t_R (TLI → LOI-0 at the sphere of influence) {:.1} s; incoming e {:.4}, LOI-1 at true anomaly {:.3}°",
        e.tli_to_loi0_s, e.incoming_eccentricity, e.loi1_true_anomaly_deg
    );
    println!("  burn   t from LLO epoch s   ΔV rotating axes km/s               |ΔV| m/s");
    for b in &e.burns {
        println!(
            "  {}  {:>14.1}   {:>9.6} {:>9.6} {:>9.6}   {:>9.2}",
            b.label,
            b.time_from_llo_epoch_s,
            b.dv_km_s.x,
            b.dv_km_s.y,
            b.dv_km_s.z,
            b.dv_km_s.norm() * 1e3
        );
    }
    println!("  total {:.2} m/s", e.total_dv_km_s * 1e3);
    println!(
        "  flown in the CRTBP, the LOI arcs miss the free return at LOI-0 by |Δr| {:.1} km ({:.3}, {:.3}, {:.3}), |Δv| {:.4} km/s",
        d.position_km.norm(),
        d.position_km.x,
        d.position_km.y,
        d.position_km.z,
        d.velocity_km_s.norm()
    );
    Ok(())
}
