//! An Earth-centred ICRF path against an ephemeris Moon (DE421): the three panels of
//! [`super::earth_moon_panels`] in the Earth–Moon rotating frame (x towards the Moon at each
//! instant, z along the Moon's orbital angular momentum), in Earth-centred inertial axes (the
//! Moon's orbit plane at the flyby), and around the Moon.

use nalgebra::Vector3;

use super::{EarthMoonPath, Event, earth_moon_panels};
use crate::astro::constants::de421::{EARTH_MEAN_RADIUS_KM, MOON_MEAN_RADIUS_KM};
use crate::astro::ephemeris::{Ephemeris, EphemerisError};
use crate::astro::{Body, EpochTdb};

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PictureError {
    /// The message carries the ephemeris error, so it is not also the source (an error chain
    /// would print it twice).
    #[error("the picture's ephemeris: {0}")]
    Ephemeris(EphemerisError),
    #[error("the picture's epoch: {0}")]
    Epoch(String),
    #[error("{0}")]
    Missing(&'static str),
}

impl From<EphemerisError> for PictureError {
    fn from(e: EphemerisError) -> Self {
        PictureError::Ephemeris(e)
    }
}

/// Rotating axes at `t`: x̂ towards the Moon, ẑ along r_M × v_M, ŷ = ẑ × x̂.
fn earth_moon_axes(eph: &dyn Ephemeris, t_s: f64) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>), PictureError> {
    let epoch = EpochTdb::from_tdb_seconds(t_s).map_err(|e| PictureError::Epoch(e.to_string()))?;
    let moon = eph.state(Body::Moon, Body::Earth, epoch)?;
    let x = moon.position_km.normalize();
    let z = moon.position_km.cross(&moon.velocity_km_s).normalize();
    Ok((x, z.cross(&x), moon.position_km))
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
) -> Result<String, PictureError> {
    let flyby_index = events.get(flyby).ok_or(PictureError::Missing("no flyby event"))?.index;
    let t_f = samples.get(flyby_index).ok_or(PictureError::Missing("no flyby sample"))?.0;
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

/// Sampling of a coast picture: two minutes of the dense output.
pub const COAST_PICTURE_INTERVAL_S: f64 = 120.0;

/// What a coast from a burn to perilune looked like: the path (TDB s, Earth-centred ICRF km)
/// and the numbers its labels carry.
pub struct Coast {
    /// "TLI", "mid-course correction", a request id…
    pub what: String,
    pub samples: Vec<(f64, Vector3<f64>)>,
    pub dv_km_s: f64,
    pub perilune_radius_km: f64,
    pub perilune_latitude_deg: f64,
}

/// The samples of `at` (a dense output) every [`COAST_PICTURE_INTERVAL_S`] from `t0_s` to
/// `t_end_s`, both included.
pub fn sample_coast(t0_s: f64, t_end_s: f64, at: impl Fn(f64) -> Option<Vector3<f64>>) -> Vec<(f64, Vector3<f64>)> {
    let n = ((t_end_s - t0_s).abs() / COAST_PICTURE_INTERVAL_S).ceil().max(1.0) as usize;
    (0..=n).map(|i| t0_s + (t_end_s - t0_s) * i as f64 / n as f64).filter_map(|t| Some((t, at(t)?))).collect()
}

/// A coast from the burn to perilune (`tli`, `midcourse`, and each request of `export`), with
/// the burn and the perilune marked.
pub fn coast_panels(eph: &dyn Ephemeris, coast: &Coast) -> Result<String, PictureError> {
    let (t0, t_p) = match (coast.samples.first(), coast.samples.last()) {
        (Some(a), Some(b)) => (a.0, b.0),
        _ => return Err(PictureError::Missing("no sample of the coast")),
    };
    let events = [
        Event { label: format!("burn (|ΔV| {:.4} km/s)", coast.dv_km_s), index: 0, above: false },
        Event {
            label: format!(
                "perilune (r_p {:.1} km, lat {:+.2}°)",
                coast.perilune_radius_km, coast.perilune_latitude_deg
            ),
            index: coast.samples.len() - 1,
            above: true,
        },
    ];
    let title = format!("{}, {:.3} d to perilune (DE421 Moon)", coast.what, (t_p - t0) / 86400.0);
    ephemeris_panels(eph, &title, &coast.samples, &events, 1, coast.perilune_radius_km)
}
