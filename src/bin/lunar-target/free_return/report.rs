//! What one solved free return prints: the text report, the JSON report (every speed key naming
//! its frame), the TLI burn a DE421 free return answers with, and the `--trajectory` CSV.

use anyhow::{Context, Result};
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::mission::burn::ImpulsiveBurn;
use lunar_targeting::mission::free_return::DAY_S;
use lunar_targeting::mission::free_return::ephemeris::{EphemerisModel, tli_burn};
use lunar_targeting::mission::free_return::flyby::{FreeReturn, FreeReturnModel};
use lunar_targeting::mission::tli::PerilunePrediction;
use lunar_targeting::{ForceModel, Targeter};
use serde_json::{Value, json};
use std::fmt::Write as _;
use std::path::Path;

use crate::common::{epoch_json, vec_json};

/// The TLI impulse from the Earth-inertial TLI speed (equal to the integration-frame reading in
/// DE421, whose integration frame is Earth-centred ICRF; different in the rotating CRTBP).
pub(super) fn tli_impulse_inertial_km_s(model: &dyn FreeReturnModel, fr: &FreeReturn) -> f64 {
    let r = model.earth_radius_km() + fr.tli.altitude_km;
    fr.tli.inertial_speed_km_s - (model.earth_gm_km3_s2() / r).sqrt()
}

pub(super) fn endpoint_json(
    e: &lunar_targeting::mission::free_return::flyby::Endpoint,
    epoch: Option<EpochTdb>,
) -> Value {
    let mut v = json!({
        "time_from_flyby_s": e.time_from_flyby_s,
        "position_km": vec_json(&e.state.position_km),
        "velocity_km_s": vec_json(&e.state.velocity_km_s),
        "altitude_km": e.altitude_km,
        "flight_path_deg": e.flight_path_deg,
        "speed_integration_frame_km_s": e.speed_km_s,
        "speed_earth_inertial_km_s": e.inertial_speed_km_s,
    });
    if let Some(t) = epoch.and_then(|t0| EpochTdb::from_tdb_seconds(t0.tdb_seconds() + e.time_from_flyby_s).ok()) {
        v["epoch"] = epoch_json(t);
    }
    v
}

/// What the TLI targeter and a guidance consumer need from a DE421 free return: its TLI as a burn
/// from the circular parking orbit, and the closest approach flown from it in the TLI
/// targeter's model (as the daemon answers a free-return request).
pub(super) fn tli_burn_and_perilune(
    targeter: &Targeter,
    model: &EphemerisModel,
    fr: &FreeReturn,
) -> Result<(ImpulsiveBurn, PerilunePrediction)> {
    let burn = tli_burn(model, fr)?;
    let perilune = targeter.predictor(ForceModel::PointMass).predict(burn.ignition_epoch, &burn.post_burn_state())?;
    Ok((burn, perilune))
}

pub(super) fn tli_burn_json(burn: &ImpulsiveBurn, perilune: &PerilunePrediction) -> Value {
    json!({
        "frame": "icrf_earth_centred",
        "epoch": epoch_json(burn.ignition_epoch),
        "pre_burn_state": {
            "position_km": vec_json(&burn.pre_burn_state.position_km),
            "velocity_km_s": vec_json(&burn.pre_burn_state.velocity_km_s),
        },
        "dv_icrf_km_s": vec_json(&burn.dv_icrf_km_s),
        "dv_vnc_km_s": vec_json(&burn.dv_vnc_km_s),
        "dv_km_s": burn.dv_icrf_km_s.norm(),
        "closest_approach": {
            "epoch": epoch_json(perilune.epoch),
            "radius_km": perilune.radius_km,
            "latitude_me_deg": perilune.latitude_deg,
            "inclination_me_deg": perilune.inclination_deg,
        },
        "reading": "the TLI from a circular parking orbit at the TLI altitude (same position, circular speed along the local horizontal); the closest approach flown from it in the TLI targeter's DE421 point-mass model, which `tli` from `pre_burn_state` can target; the flyby point is where h, φ, θ are imposed, not the closest approach",
    })
}

pub(super) fn report_json(
    model: &dyn FreeReturnModel,
    fr: &FreeReturn,
    model_name: &str,
    epoch: Option<EpochTdb>,
) -> Value {
    let frame = if epoch.is_some() { "icrf_earth_centred" } else { "crtbp_barycentric_rotating" };
    let mut flyby = json!({
        "altitude_km": fr.geometry.altitude_km,
        "latitude_deg": fr.geometry.latitude_deg,
        "azimuth_deg": fr.geometry.azimuth_deg,
        "flight_path_deg": fr.geometry.flight_path_deg,
        "passage": fr.geometry.passage,
        "speed_km_s": fr.flyby_speed_km_s,
        "position_km": vec_json(&fr.flyby_state.position_km),
        "velocity_km_s": vec_json(&fr.flyby_state.velocity_km_s),
    });
    if let Some(t) = epoch {
        flyby["epoch"] = epoch_json(t);
    }
    json!({
        "model": model_name,
        "frame": frame,
        "type": fr.label,
        "departure": fr.departure(),
        "flyby": flyby,
        "tli": endpoint_json(&fr.tli, epoch),
        "eei": endpoint_json(&fr.eei, epoch),
        "flight_times": {
            "tli_to_flyby_s": -fr.tli.time_from_flyby_s,
            "flyby_to_eei_s": fr.eei.time_from_flyby_s,
            "round_trip_s": fr.round_trip_s(),
            "round_trip_days": fr.round_trip_s() / DAY_S,
        },
        "tli_impulse_integration_frame_km_s": fr.tli_impulse_km_s(model),
        "tli_impulse_earth_inertial_km_s": tli_impulse_inertial_km_s(model, fr),
        "tli_impulse_reading": "TLI speed minus the circular speed at the TLI radius: in the integration frame (the seed's §3.6 reading: rotating in the CRTBP, Earth-centred ICRF in DE421, where the two agree) and Earth-inertial",
        "eei_speed_earth_inertial_km_s": fr.eei.inertial_speed_km_s,
        "iterations": fr.iterations,
        "function_evaluations": fr.function_evaluations,
        "jacobian_evaluations": fr.jacobian_evaluations,
        "propagations": fr.propagations,
        "residual_norm": fr.residual_norm,
        "totals": fr.totals,
        "totals_reading": "iterations and propagations above are the last corrector call's; totals cover every call that led here (accepted continuation members; failed trial steps not counted)",
    })
}

pub(super) fn print_report(model: &dyn FreeReturnModel, fr: &FreeReturn, title: &str, epoch: Option<EpochTdb>) {
    println!("{title}");
    let g = &fr.geometry;
    println!(
        "  flyby    h {:.3} km, φ {:.3}°, θ {:.3}°, γ {:.4}°, v {:.6} km/s{}",
        g.altitude_km,
        g.latitude_deg,
        g.azimuth_deg,
        g.flight_path_deg,
        fr.flyby_speed_km_s,
        epoch.map(|t| format!(", at {}", t.iso_tdb())).unwrap_or_default()
    );
    for (name, e) in [("TLI", &fr.tli), ("EEI", &fr.eei)] {
        println!(
            "  {name}      t {:+.1} s ({:+.4} d), h {:.4} km, γ {:+.5}°, v {:.6} km/s (inertial {:.6})",
            e.time_from_flyby_s,
            e.time_from_flyby_s / DAY_S,
            e.altitude_km,
            e.flight_path_deg,
            e.speed_km_s,
            e.inertial_speed_km_s
        );
    }
    println!("  round trip {:.4} d; departure {:?}", fr.round_trip_s() / DAY_S, fr.departure());
    println!(
        "  TLI impulse from a circular orbit at the TLI altitude: {:.4} km/s in the integration frame (§3.6), {:.4} km/s \
         Earth-inertial",
        fr.tli_impulse_km_s(model),
        tli_impulse_inertial_km_s(model, fr)
    );
    let t = fr.totals;
    let totals = if t.corrector_calls > 1 {
        format!(
            "; in all {} corrector calls (continuation members), {} iterations, {} segment propagations",
            t.corrector_calls, t.iterations, t.propagations
        )
    } else {
        String::new()
    };
    println!(
        "  converged in {} iterations, {} segment propagations, ‖c‖ = {:.2e}{totals}",
        fr.iterations, fr.propagations, fr.residual_norm
    );
}

/// Every 60 s of the dense output, the frame named on every row (the CRTBP's barycentric
/// rotating frame, or Earth-centred ICRF in DE421).
pub(super) fn write_trajectory(path: &Path, model: &dyn FreeReturnModel, fr: &FreeReturn, frame: &str) -> Result<()> {
    let mut csv = String::from("t_from_flyby_s,frame,x_km,y_km,z_km,vx_km_s,vy_km_s,vz_km_s\n");
    for (t, s) in fr.sampled_trajectory(model, TRAJECTORY_INTERVAL_S)? {
        let (r, v) = (s.position_km, s.velocity_km_s);
        writeln!(csv, "{t},{frame},{},{},{},{},{},{}", r.x, r.y, r.z, v.x, v.y, v.z)?;
    }
    std::fs::write(path, csv).with_context(|| format!("writing {}", path.display()))
}

/// Sampling of `--trajectory`: a minute, from the integrator's dense output.
const TRAJECTORY_INTERVAL_S: f64 = 60.0;
