//! `tli|midcourse --plot FILE.svg` (issue 18): the coast from the burn to perilune, flown again
//! in the targeter's own model, drawn in the Earth–Moon rotating frame (x towards the Moon at
//! each instant, z along the Moon's orbital angular momentum), in Earth-centred inertial axes
//! (the Moon's orbit plane at perilune), and around the Moon.

use std::path::Path;

use anyhow::{Context, Result};
use lunar_targeting::astro::constants::de421::{EARTH_MEAN_RADIUS_KM, MOON_MEAN_RADIUS_KM};
use lunar_targeting::astro::{Body as Ephem, EpochTdb};
use lunar_targeting::mission::tli::{Predictor, TliSolution};
use lunar_targeting::propagate::propagate_state_recorded;
use nalgebra::Vector3;

use crate::picture::{Body, Mark, Panel, panels};

/// Sampling of the picture along the coast: two minutes of the dense output.
const PICTURE_INTERVAL_S: f64 = 120.0;

/// Rotating axes at `t`: x̂ towards the Moon, ẑ along r_M × v_M, ŷ = ẑ × x̂.
fn earth_moon_axes(predictor: &Predictor, t_s: f64) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>)> {
    let moon = predictor.ephemeris().state(Ephem::Moon, Ephem::Earth, EpochTdb::from_tdb_seconds(t_s)?)?;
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
    let (xp, yp, moon_p) = earth_moon_axes(predictor, t_p)?;
    let d_p = moon_p.norm();
    let (mut rotating, mut inertial, mut near_moon) = (Vec::new(), Vec::new(), Vec::new());
    let zoom_half_km = (4.0 * sol.perilune.radius_km).max(8.0 * MOON_MEAN_RADIUS_KM);
    for i in 0..=n {
        let t = t0 + (t_p - t0) * i as f64 / n as f64;
        let Some(y) = traj.at(t) else { continue };
        let r = Vector3::new(y[0], y[1], y[2]);
        let (x, yy, moon) = earth_moon_axes(predictor, t)?;
        rotating.push([r.dot(&x), r.dot(&yy)]);
        inertial.push([r.dot(&xp), r.dot(&yp)]);
        // Moon-centred in the rotating axes, drawn where the Moon is at perilune.
        let m = [(r - moon).dot(&x) + d_p, (r - moon).dot(&yy)];
        if (m[0] - d_p).abs() < 1.5 * zoom_half_km && m[1].abs() < 1.5 * zoom_half_km {
            near_moon.push(m);
        }
    }
    let (first, last) = (*rotating.first().context("a sampled coast")?, *rotating.last().context("a sampled coast")?);
    let tli_label = format!("burn (|ΔV| {:.4} km/s)", sol.burn.dv_icrf_km_s.norm());
    let perilune_label =
        format!("perilune (r_p {:.1} km, lat {:+.2}°)", sol.perilune.radius_km, sol.perilune.latitude_deg);
    let earth = || Body { name: "Earth", centre_km: [0.0, 0.0], radius_km: EARTH_MEAN_RADIUS_KM, colour: "#3a7bd5" };
    let moon = || Body { name: "Moon", centre_km: [d_p, 0.0], radius_km: MOON_MEAN_RADIUS_KM, colour: "#888" };
    let marks = |a: [f64; 2], b: [f64; 2]| {
        vec![
            Mark { label: tli_label.clone(), at_km: a, above: false },
            Mark { label: perilune_label.clone(), at_km: b, above: true },
        ]
    };
    let svg = panels(
        &format!("{what}, {:.3} d to perilune (DE421 Moon)", (t_p - t0) / 86400.0),
        &[
            Panel {
                title: "Earth–Moon rotating frame, Earth-centred".into(),
                marks: marks(first, last),
                path_km: rotating,
                bodies: vec![earth(), moon()],
                view_km: None,
            },
            Panel {
                title: "Earth-centred inertial (Moon's orbit plane at perilune)".into(),
                marks: marks(*inertial.first().unwrap_or(&first), *inertial.last().unwrap_or(&last)),
                path_km: inertial,
                bodies: vec![earth(), moon()],
                view_km: None,
            },
            Panel {
                title: "around the Moon, rotating frame".into(),
                marks: near_moon
                    .last()
                    .map(|m| vec![Mark { label: perilune_label.clone(), at_km: *m, above: false }])
                    .unwrap_or_default(),
                path_km: near_moon,
                bodies: vec![moon()],
                view_km: Some(([d_p, 0.0], zoom_half_km)),
            },
        ],
    );
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}
