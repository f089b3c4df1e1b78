//! `propagate`: a state to a stop condition.

use crate::common::{CentreArg, EphemerisArgs, ForceModelArg, epoch_json, parse_epoch, parse_vec3, vec_json};
use anyhow::{Result, bail};
use clap::Args;
use lunar_targeting::astro::Body as Ephem;
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::constants::{LUNAR_SOI_RADIUS_KM, de421};
use lunar_targeting::astro::ephemeris::Ephemeris;
use lunar_targeting::astro::forces::{Centre, EphemerisGravity, SolarRadiationPressure, ZonalHarmonics};
use lunar_targeting::propagate::events::{MoonDistance, MoonLocation, OriginDistance, Perilune};
use lunar_targeting::propagate::{
    Crossing, EventFunction, IntegratorOptions, Method, propagate_state, propagate_state_recorded, propagate_with_stm,
};

use lunar_targeting::picture::Event;
use lunar_targeting::picture::ephemeris::{ephemeris_panels, sample_coast};
use nalgebra::{SVector, Vector3};
use serde_json::json;

#[derive(Args)]
pub struct PropagateArgs {
    /// Epoch of the initial state.
    #[arg(long)]
    epoch: String,
    /// Initial position, km, ICRF axes, "x,y,z".
    #[arg(long, allow_hyphen_values = true)]
    position: String,
    /// Initial velocity, km/s, ICRF axes, "vx,vy,vz".
    #[arg(long, allow_hyphen_values = true)]
    velocity: String,
    #[arg(long, value_enum, default_value_t = CentreArg::Earth)]
    centre: CentreArg,
    #[arg(long, value_enum, default_value_t = ForceModelArg::PointMass)]
    model: ForceModelArg,
    /// Leave the Sun out.
    #[arg(long)]
    no_sun: bool,
    /// Add solar radiation pressure (seed-001 §6.1.6.2 example: 80 m², c_R 0.9, 20000 kg).
    #[arg(long)]
    srp: bool,
    /// Stop condition: perilune | duration | moon-altitude:KM | earth-altitude:KM | soi or soi:KM
    #[arg(long, default_value = "perilune")]
    stop: String,
    /// Longest propagation (s); negative propagates backward.
    #[arg(long, default_value_t = 30.0 * 86400.0, allow_hyphen_values = true)]
    duration_s: f64,
    #[arg(long, default_value = "dop853")]
    method: Method,
    #[arg(long, default_value_t = 1e-12)]
    rtol: f64,
    #[arg(long, default_value_t = 1e-12)]
    atol: f64,
    /// Step of fixed-step methods, s.
    #[arg(long, default_value_t = 60.0)]
    step_s: f64,
    /// Also propagate and print the state-transition matrix.
    #[arg(long)]
    stm: bool,
    /// Draw the path (Earth–Moon rotating frame, Earth-centred inertial, around the Moon at the
    /// closest approach) as SVG.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<std::path::PathBuf>,
    #[command(flatten)]
    eph: EphemerisArgs,
    #[arg(long)]
    json: bool,
}

pub fn run(a: PropagateArgs) -> Result<()> {
    let eph = a.eph.load()?;
    let t0 = parse_epoch(&a.epoch)?;
    let r0 = parse_vec3(&a.position, "--position")?;
    let v0 = parse_vec3(&a.velocity, "--velocity")?;
    let centre = match a.centre {
        CentreArg::Earth => Centre::Earth,
        CentreArg::Moon => Centre::Moon,
    };
    let mut model = EphemerisGravity::earth_moon_sun(eph.clone()).with_centre(centre);
    model.include_sun = !a.no_sun;
    if a.model == ForceModelArg::J2j4 {
        model = model.with_earth_zonal(ZonalHarmonics::earth_egm96());
    }
    if a.srp {
        model = model.with_srp(SolarRadiationPressure::seed001_example());
    }
    let options = IntegratorOptions {
        method: a.method,
        relative_tolerance: a.rtol,
        absolute_tolerance: a.atol,
        fixed_step_s: a.step_s,
        ..IntegratorOptions::default()
    };
    let moon = || MoonLocation::for_centre(centre, eph.as_ref());
    let mut event: Option<Box<dyn EventFunction + '_>> = match a.stop.split_once(':').unwrap_or((a.stop.as_str(), "")) {
        ("perilune", "") => Some(Box::new(Perilune { moon: moon(), terminal: true })),
        ("duration", "") => None,
        ("moon-altitude", km) => {
            let km: f64 = km.parse().map_err(|_| anyhow::anyhow!("--stop moon-altitude:KM needs a number"))?;
            Some(Box::new(MoonDistance {
                moon: moon(),
                radius_km: de421::MOON_MEAN_RADIUS_KM + km,
                direction: Crossing::Falling,
                terminal: true,
                label: format!("moon altitude {km} km"),
            }))
        }
        ("soi", km) => {
            let radius = if km.is_empty() {
                LUNAR_SOI_RADIUS_KM
            } else {
                km.parse().map_err(|_| anyhow::anyhow!("--stop soi:KM needs a number"))?
            };
            Some(Box::new(MoonDistance {
                moon: moon(),
                radius_km: radius,
                direction: Crossing::Falling,
                terminal: true,
                label: format!("enter sphere of radius {radius} km"),
            }))
        }
        ("earth-altitude", km) => {
            if centre != Centre::Earth {
                bail!("--stop earth-altitude needs --centre earth");
            }
            let km: f64 = km.parse().map_err(|_| anyhow::anyhow!("--stop earth-altitude:KM needs a number"))?;
            Some(Box::new(OriginDistance {
                centre_km: nalgebra::Vector3::zeros(),
                radius_km: de421::EARTH_MEAN_RADIUS_KM + km,
                direction: Crossing::Either,
                terminal: true,
                label: format!("earth altitude {km} km"),
            }))
        }
        (other, _) => {
            bail!("unknown --stop {other:?} (perilune, duration, moon-altitude:KM, earth-altitude:KM, soi[:KM])")
        }
    };
    let y0 = SVector::<f64, 6>::from([r0.x, r0.y, r0.z, v0.x, v0.y, v0.z]);
    let tf = t0.tdb_seconds() + a.duration_s;
    let mut evs: Vec<&mut dyn EventFunction> = Vec::new();
    if let Some(e) = event.as_deref_mut() {
        evs.push(e);
    }
    let (t_end, y_end, stats, stopped, stm) = if a.stm {
        let (sol, x, phi) = propagate_with_stm(&model, t0.tdb_seconds(), &y0, tf, &options, &mut evs)?;
        (sol.t_s, x, sol.stats, sol.stopped_by_event.is_some(), Some(phi))
    } else {
        let sol = propagate_state(&model, t0.tdb_seconds(), &y0, tf, &options, &mut evs)?;
        (sol.t_s, sol.y, sol.stats, sol.stopped_by_event.is_some(), None)
    };
    let t_end = EpochTdb::from_tdb_seconds(t_end)?;
    let r = nalgebra::Vector3::new(y_end[0], y_end[1], y_end[2]);
    let v = nalgebra::Vector3::new(y_end[3], y_end[4], y_end[5]);
    let rel_moon = MoonLocation::for_centre(centre, eph.as_ref()).relative(t_end.tdb_seconds(), &y_end)?;
    let stop_reason = if stopped { a.stop.clone() } else { "duration".to_string() };
    if let Some(path) = &a.plot {
        let path_of = Propagation {
            model: &model,
            options: &options,
            centre,
            t0_s: t0.tdb_seconds(),
            y0,
            t_end_s: t_end.tdb_seconds(),
        };
        write_picture(path, eph.as_ref(), &path_of, &stop_reason)?;
    }
    if a.json {
        let mut out = json!({
            "ephemeris": eph.name(),
            "centre": format!("{centre:?}").to_lowercase(),
            "frame": "icrf",
            "initial_epoch": epoch_json(t0),
            "final_epoch": epoch_json(t_end),
            "elapsed_s": t_end.tdb_seconds() - t0.tdb_seconds(),
            "stopped_by": stop_reason,
            "position_km": vec_json(&r),
            "velocity_km_s": vec_json(&v),
            "moon_distance_km": rel_moon.0.norm(),
            "method": a.method.name(),
            "accepted_steps": stats.accepted_steps,
            "rejected_steps": stats.rejected_steps,
            "function_evaluations": stats.function_evaluations,
        });
        if let Some(phi) = stm {
            let rows: Vec<Vec<f64>> = (0..6).map(|i| (0..6).map(|j| phi[(i, j)]).collect()).collect();
            out["stm_rows"] = json!(rows);
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "stopped by {stop_reason} at {} ({:.3} s after start)",
            t_end.iso_tdb(),
            t_end.tdb_seconds() - t0.tdb_seconds()
        );
        println!("  position km    {:>18.6} {:>18.6} {:>18.6}", r.x, r.y, r.z);
        println!("  velocity km/s  {:>18.9} {:>18.9} {:>18.9}", v.x, v.y, v.z);
        println!("  moon distance  {:.6} km", rel_moon.0.norm());
        println!(
            "  {}: {} steps accepted, {} rejected, {} force evaluations",
            a.method.name(),
            stats.accepted_steps,
            stats.rejected_steps,
            stats.function_evaluations
        );
        if let Some(phi) = stm {
            println!("  STM Φ(t, t0):");
            for i in 0..6 {
                println!("    {}", (0..6).map(|j| format!("{:>13.5e}", phi[(i, j)])).collect::<Vec<_>>().join(" "));
            }
        }
    }
    Ok(())
}

/// What `propagate` flew, for its picture.
struct Propagation<'a> {
    model: &'a EphemerisGravity,
    options: &'a IntegratorOptions,
    centre: Centre,
    t0_s: f64,
    y0: SVector<f64, 6>,
    t_end_s: f64,
}

/// Flies the same arc again with dense output (to the stop the first flight found) and draws it
/// with the start, the stop and the closest approach to the Moon marked.
fn write_picture(path: &std::path::Path, eph: &dyn Ephemeris, p: &Propagation, stop_reason: &str) -> Result<()> {
    use anyhow::Context;
    let (_, traj) = propagate_state_recorded(p.model, p.t0_s, &p.y0, p.t_end_s, p.options, &mut [])
        .context("flying the arc again for the picture")?;
    let moon_at = |t: f64| -> Option<Vector3<f64>> {
        Some(eph.state(Ephem::Moon, Ephem::Earth, EpochTdb::from_tdb_seconds(t).ok()?).ok()?.position_km)
    };
    // Earth-centred whatever the integration centre was.
    let samples = sample_coast(p.t0_s, p.t_end_s, |t| {
        let y = traj.at(t)?;
        let r = Vector3::new(y[0], y[1], y[2]);
        Some(if p.centre == Centre::Moon { r + moon_at(t)? } else { r })
    });
    let moon_distances: Vec<f64> = samples
        .iter()
        .map(|(t, r)| moon_at(*t).map(|m| (r - m).norm()))
        .collect::<Option<_>>()
        .context("the Moon along the arc")?;
    let closest = (0..moon_distances.len()).min_by(|&i, &j| moon_distances[i].total_cmp(&moon_distances[j]));
    let closest = closest.context("no sample of the arc")?;
    let last = samples.len() - 1;
    let mut events = vec![
        Event { label: "start".into(), index: 0, above: false },
        Event {
            label: format!("closest to the Moon ({:.1} km)", moon_distances[closest]),
            index: closest,
            above: true,
        },
    ];
    if closest != last {
        events.push(Event { label: format!("stop: {stop_reason}"), index: last, above: false });
    }
    let title = format!("propagate, {:.3} d ({stop_reason})", (p.t_end_s - p.t0_s) / 86400.0);
    let svg = ephemeris_panels(eph, &title, &samples, &events, 1, moon_distances[closest])?;
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}
