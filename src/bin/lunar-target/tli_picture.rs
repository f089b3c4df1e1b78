//! `--plot FILE.svg` for paths in the ephemeris model (issue 18): `tli|midcourse` (the coast
//! from the burn to perilune, flown again in the targeter's own model) and DE421 free returns,
//! drawn in the Earth–Moon rotating frame (x towards the Moon at each instant, z along the
//! Moon's orbital angular momentum), in Earth-centred inertial axes (the Moon's orbit plane at
//! the flyby), and around the Moon.

use std::path::Path;

use anyhow::{Context, Result};
use lunar_targeting::astro::constants::de421::{EARTH_MEAN_RADIUS_KM, MOON_MEAN_RADIUS_KM};
use lunar_targeting::astro::ephemeris::Ephemeris;
use lunar_targeting::astro::{Body as Ephem, EpochTdb};
use lunar_targeting::mission::tli::{Predictor, TliSolution};
use lunar_targeting::propagate::propagate_state_recorded;
use nalgebra::Vector3;

use crate::picture::{EarthMoonPath, Event, earth_moon_panels};

/// Sampling of the picture along the coast: two minutes of the dense output.
const PICTURE_INTERVAL_S: f64 = 120.0;

/// Rotating axes at `t`: x̂ towards the Moon, ẑ along r_M × v_M, ŷ = ẑ × x̂.
fn earth_moon_axes(eph: &dyn Ephemeris, t_s: f64) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
    let moon = eph.state(Ephem::Moon, Ephem::Earth, EpochTdb::from_tdb_seconds(t_s)?)?;
    let x = moon.position_km.normalize();
    let z = moon.position_km.cross(&moon.velocity_km_s).normalize();
    Ok((x, z.cross(&x), moon.position_km))
}

pub fn write_picture(path: &Path, predictor: &Predictor, sol: &TliSolution, what: &str) -> Result<()> {
    let t0 = sol.burn.ignition_epoch.tdb_seconds();
    let t_p = sol.perilune.epoch.tdb_seconds();
    let y0 = sol.burn.post_burn_state().to_vector6();
    let (_, traj) = propagate_state_recorded(&predictor.dynamics, t0, &y0, t_p, &predictor.integrator, &mut [])
        .context("flying the coast again for the picture")?;
    let n = ((t_p - t0) / PICTURE_INTERVAL_S).ceil().max(1.0) as usize;
    let samples: Vec<(f64, Vector3<f64>)> = (0..=n)
        .map(|i| t0 + (t_p - t0) * i as f64 / n as f64)
        .filter_map(|t| traj.at(t).map(|y| (t, Vector3::new(y[0], y[1], y[2]))))
        .collect();
    let last = samples.len().saturating_sub(1);
    let events = [
        Event { label: format!("burn (|ΔV| {:.4} km/s)", sol.burn.dv_icrf_km_s.norm()), index: 0, above: false },
        Event {
            label: format!("perilune (r_p {:.1} km, lat {:+.2}°)", sol.perilune.radius_km, sol.perilune.latitude_deg),
            index: last,
            above: true,
        },
    ];
    let title = format!("{what}, {:.3} d to perilune (DE421 Moon)", (t_p - t0) / 86400.0);
    let svg = ephemeris_panels(predictor.ephemeris(), &title, &samples, &events, 1, sol.perilune.radius_km)?;
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}

/// An Earth-centred ICRF path `(TDB s, position)` against the ephemeris Moon, in three panels:
/// the rotating frame, the inertial axes of the Moon's orbit plane at `events[flyby]`, and
/// around the Moon (a view of max(4 r, 8 R_M) with `flyby_radius_km` = r).
pub fn ephemeris_panels(
    eph: &dyn Ephemeris,
    title: &str,
    samples: &[(f64, Vector3<f64>)],
    events: &[Event],
    flyby: usize,
    flyby_radius_km: f64,
) -> Result<String> {
    let flyby_index = events.get(flyby).context("the flyby event")?.index;
    let t_f = samples.get(flyby_index).context("the flyby sample")?.0;
    let (xf, yf, moon_f) = earth_moon_axes(eph, t_f)?;
    let d_f = moon_f.norm();
    let (mut rotating, mut inertial, mut moon_centred) = (Vec::new(), Vec::new(), Vec::new());
    for (t, r) in samples {
        let (x, y, moon) = earth_moon_axes(eph, *t)?;
        rotating.push([r.dot(&x), r.dot(&y)]);
        inertial.push([r.dot(&xf), r.dot(&yf)]);
        // Moon-centred in the rotating axes, drawn where the Moon is at the flyby.
        moon_centred.push([(r - moon).dot(&x) + d_f, (r - moon).dot(&y)]);
    }
    let path = EarthMoonPath {
        rotating,
        inertial,
        inertial_title: "Earth-centred inertial (Moon's orbit plane at the flyby)",
        moon_centred,
        moon_distance_km: d_f,
        earth_radius_km: EARTH_MEAN_RADIUS_KM,
        moon_radius_km: MOON_MEAN_RADIUS_KM,
    };
    Ok(earth_moon_panels(title, path, events, flyby, flyby_radius_km))
}
