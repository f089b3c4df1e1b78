//! `--plot FILE.svg` for a CRTBP free return: the path in the Earth–Moon rotating
//! frame, in Earth-centred inertial axes, and around the Moon, like seed-001's Figs. 3.x.

use std::path::Path;

use anyhow::{Context, Result};
use lunar_targeting::astro::ephemeris::Ephemeris;
use lunar_targeting::mission::free_return::CrtbpModel;
use lunar_targeting::mission::free_return::ephemeris::EphemerisModel;
use lunar_targeting::mission::free_return::flyby::FreeReturn;
use lunar_targeting::mission::free_return::flyby::FreeReturnModel;

use lunar_targeting::picture::ephemeris::ephemeris_panels;
use lunar_targeting::picture::{EarthMoonPath, Event, earth_moon_panels};

/// Sampling of the picture: two minutes of the dense output (a 6-day path: ~4300 points).
const PICTURE_INTERVAL_S: f64 = 120.0;

pub(super) fn write_picture(path: &Path, m: &CrtbpModel, fr: &FreeReturn, what: &str) -> Result<()> {
    let c = &m.crtbp;
    let mu = c.gm_moon_km3_s2 / (c.gm_earth_km3_s2 + c.gm_moon_km3_s2);
    let d = c.distance_km;
    let n_rad_s = ((c.gm_earth_km3_s2 + c.gm_moon_km3_s2) / d.powi(3)).sqrt();
    let samples = fr.sampled_trajectory(m, PICTURE_INTERVAL_S)?;
    // Earth-centred, in the rotating axes (x towards the Moon) and in the inertial axes that
    // coincide with them at the flyby (t measured from it).
    let rotating: Vec<[f64; 2]> = samples.iter().map(|(_, s)| [s.position_km.x + mu * d, s.position_km.y]).collect();
    let inertial: Vec<[f64; 2]> = samples
        .iter()
        .zip(&rotating)
        .map(|((t, _), r)| {
            let (sin, cos) = (n_rad_s * t).sin_cos();
            [r[0] * cos - r[1] * sin, r[0] * sin + r[1] * cos]
        })
        .collect();
    let flyby = samples.iter().position(|(t, _)| *t == 0.0).context("the flyby sample")?;
    let events = [
        Event { label: format!("TLI (h {:.0} km)", fr.tli.altitude_km), index: 0, above: false },
        Event { label: flyby_label(fr), index: flyby, above: true },
        Event { label: format!("EEI (h {:.0} km)", fr.eei.altitude_km), index: samples.len() - 1, above: true },
    ];
    let title =
        format!("{what} (CRTBP), TLI → EEI {:.3} d", (fr.eei.time_from_flyby_s - fr.tli.time_from_flyby_s) / 86400.0);
    let picture = EarthMoonPath {
        // In the CRTBP the Moon stands still in the rotating frame: Moon-centred is Earth-centred.
        moon_centred: rotating.clone(),
        rotating,
        inertial,
        inertial_title: "Earth-centred inertial (rotating axes at the flyby)",
        moon_distance_km: d,
        earth_radius_km: m.earth_radius_km,
        moon_radius_km: m.moon_radius_km,
    };
    let svg = earth_moon_panels(&title, picture, &events, 1, m.moon_radius_km + fr.geometry.altitude_km);
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}

/// A DE421 free return, integrated Earth-centred in ICRF axes, against the ephemeris Moon.
pub(super) fn write_ephemeris_picture(
    path: &Path,
    eph: &dyn Ephemeris,
    m: &EphemerisModel,
    fr: &FreeReturn,
) -> Result<()> {
    let t_f = m.flyby_time_s();
    let samples: Vec<_> =
        fr.sampled_trajectory(m, PICTURE_INTERVAL_S)?.into_iter().map(|(t, s)| (t_f + t, s.position_km)).collect();
    let flyby = samples.iter().position(|(t, _)| *t == t_f).context("the flyby sample")?;
    let events = [
        Event { label: format!("TLI (h {:.0} km)", fr.tli.altitude_km), index: 0, above: false },
        Event { label: flyby_label(fr), index: flyby, above: true },
        Event { label: format!("EEI (h {:.0} km)", fr.eei.altitude_km), index: samples.len() - 1, above: true },
    ];
    let title = format!(
        "DE421 free return, TLI → EEI {:.3} d",
        (fr.eei.time_from_flyby_s - fr.tli.time_from_flyby_s) / 86400.0
    );
    let svg = ephemeris_panels(eph, &title, &samples, &events, 1, m.moon_radius_km + fr.geometry.altitude_km)?;
    std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))
}

/// The flyby point is the perilune only when its flight-path angle is zero (every symmetric free
/// return); a general free return's flyby point is where its conditions are set, not its
/// closest approach.
fn flyby_label(fr: &FreeReturn) -> String {
    let g = &fr.geometry;
    if g.flight_path_deg.abs() < 1e-9 {
        format!("perilune (h {:.0} km)", g.altitude_km)
    } else {
        format!("flyby point (h {:.0} km, γ {:+.1}°)", g.altitude_km, g.flight_path_deg)
    }
}
