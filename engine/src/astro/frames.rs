//! Reference frames and the rotations between them.
//!
//! A rotation here is always the matrix `M` with `v_to = M v_from` (components of the same
//! vector re-expressed). ICRF (= the "J2000" of DE kernels) is the hub.
//!
//! - `MoonPa`: principal axes from the DE421 libration angles (binary PCK).
//! - `MoonMe`: mean Earth/polar axes: PA rotated by the constant angles of `moon_080317.tf`.
//! - `MoonIau`: the IAU WGCCRE (2009) lunar rotation model, a fallback for kernels without
//!   librations; it approximates ME to a few tens of arcseconds.
//! - `EarthMoonRtn`: seed-001 §2.4 rotating axes r̂ (Earth→Moon), t̂ = n̂×r̂, n̂ (orbit normal),
//!   Eqs. (2.31)–(2.34); `EarthMoonPulsating` is the same axes with positions divided by the
//!   Earth–Moon distance (Eq. 2.35).
//! - `CrtbpRotating`: the CRTBP barycentric rotating frame (seed-001 §2.1). Its axes are the rtn
//!   axes of the model's Moon; it differs from `EarthMoonRtn` by its origin (the barycentre).

use crate::astro::ephemeris::text_kernel::frame_rotation;
use crate::astro::ephemeris::{Ephemeris, EphemerisError};
use crate::astro::{Body, EpochTdb, StateVector};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Frame {
    Icrf,
    MoonPa,
    MoonMe,
    MoonIau,
    EarthMoonRtn,
    EarthMoonPulsating,
    CrtbpRotating,
}

impl Frame {
    pub const ALL: [Frame; 7] = [
        Frame::Icrf,
        Frame::MoonPa,
        Frame::MoonMe,
        Frame::MoonIau,
        Frame::EarthMoonRtn,
        Frame::EarthMoonPulsating,
        Frame::CrtbpRotating,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Frame::Icrf => "icrf",
            Frame::MoonPa => "moon-pa",
            Frame::MoonMe => "moon-me",
            Frame::MoonIau => "moon-iau",
            Frame::EarthMoonRtn => "earth-moon-rtn",
            Frame::EarthMoonPulsating => "earth-moon-pulsating",
            Frame::CrtbpRotating => "crtbp-rotating",
        }
    }
}

impl fmt::Display for Frame {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error(
    "unknown frame {0:?} (known: icrf|j2000, moon-pa, moon-me, moon-iau, earth-moon-rtn, earth-moon-pulsating, crtbp-rotating)"
)]
pub struct UnknownFrame(pub String);

impl FromStr for Frame {
    type Err = UnknownFrame;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let k = s.trim().to_ascii_lowercase().replace('_', "-");
        Ok(match k.as_str() {
            "icrf" | "j2000" | "eme2000" => Frame::Icrf,
            "moon-pa" | "moon-pa-de421" => Frame::MoonPa,
            "moon-me" | "moon-me-de421" => Frame::MoonMe,
            "moon-iau" | "iau-moon" => Frame::MoonIau,
            "earth-moon-rtn" | "rtn" => Frame::EarthMoonRtn,
            "earth-moon-pulsating" | "pulsating" => Frame::EarthMoonPulsating,
            "crtbp-rotating" | "crtbp" => Frame::CrtbpRotating,
            _ => return Err(UnknownFrame(s.to_string())),
        })
    }
}

/// Where a lunar body-fixed rotation came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LunarOrientationSource {
    /// DE libration angles (binary PCK) and the frame kernel's PA→ME angles.
    Librations,
    /// IAU WGCCRE rotation model.
    IauModel,
}

/// ICRF → `frame` rotation at `t`.
pub fn icrf_to(frame: Frame, t: EpochTdb, eph: &dyn Ephemeris) -> Result<Matrix3<f64>, EphemerisError> {
    match frame {
        Frame::Icrf => Ok(Matrix3::identity()),
        Frame::MoonPa => eph.icrf_to_moon_pa(t),
        Frame::MoonMe => {
            let pa_to_me = eph
                .moon_pa_to_me()
                .ok_or_else(|| EphemerisError::NoLunarOrientation { model: eph.name().to_string() })?;
            Ok(pa_to_me * eph.icrf_to_moon_pa(t)?)
        }
        Frame::MoonIau => Ok(icrf_to_moon_iau(t)),
        Frame::EarthMoonRtn | Frame::EarthMoonPulsating | Frame::CrtbpRotating => {
            let moon = eph.state(Body::Moon, Body::Earth, t)?;
            Ok(rtn_to_icrf(&moon).transpose())
        }
    }
}

/// `from` → `to` rotation at `t`.
pub fn rotation(from: Frame, to: Frame, t: EpochTdb, eph: &dyn Ephemeris) -> Result<Matrix3<f64>, EphemerisError> {
    Ok(icrf_to(to, t, eph)? * icrf_to(from, t, eph)?.transpose())
}

/// ICRF → lunar mean-Earth axes, from librations when the ephemeris has them and from the IAU
/// model otherwise. Says which it used.
pub fn icrf_to_moon_me_or_iau(
    t: EpochTdb,
    eph: &dyn Ephemeris,
) -> Result<(Matrix3<f64>, LunarOrientationSource), EphemerisError> {
    match icrf_to(Frame::MoonMe, t, eph) {
        Ok(m) => Ok((m, LunarOrientationSource::Librations)),
        Err(EphemerisError::NoLunarOrientation { .. }) => Ok((icrf_to_moon_iau(t), LunarOrientationSource::IauModel)),
        Err(e) => Err(e),
    }
}

/// The rtn axes of seed-001 Eqs. (2.31)–(2.34) as columns: R = [r̂ t̂ n̂] takes rtn components
/// to ICRF components.
pub fn rtn_to_icrf(moon_wrt_earth: &StateVector) -> Matrix3<f64> {
    let r_hat = moon_wrt_earth.position_km.normalize();
    let n_hat = moon_wrt_earth.position_km.cross(&moon_wrt_earth.velocity_km_s).normalize();
    let t_hat = n_hat.cross(&r_hat);
    Matrix3::from_columns(&[r_hat, t_hat, n_hat])
}

/// seed-001 Eq. (2.35): Earth-centred ICRF position → rotating–pulsating coordinates,
/// r' = Rᵀ r / r_EM(t); the Moon sits at (1, 0, 0).
pub fn icrf_to_pulsating_position(r_icrf_km: &Vector3<f64>, moon_wrt_earth: &StateVector) -> Vector3<f64> {
    rtn_to_icrf(moon_wrt_earth).transpose() * r_icrf_km / moon_wrt_earth.position_km.norm()
}

/// Angular velocity (ICRF components, rad/s) of the rtn axes, exactly: ω = (h/r²) n̂ +
/// (r (a·n̂)/h) r̂, with a the Moon's geocentric acceleration.
pub fn rtn_angular_velocity(moon_wrt_earth: &StateVector, moon_acceleration_km_s2: &Vector3<f64>) -> Vector3<f64> {
    let r = moon_wrt_earth.position_km;
    let h_vec = r.cross(&moon_wrt_earth.velocity_km_s);
    let h = h_vec.norm();
    let n_hat = h_vec / h;
    let rn = r.norm();
    n_hat * (h / (rn * rn)) + (r / rn) * (rn * moon_acceleration_km_s2.dot(&n_hat) / h)
}

/// Re-expresses a state (relative to the new frame's origin, ICRF axes) in axes with rotation
/// `icrf_to_frame` turning at `omega_icrf` (rad/s, ICRF components): r' = M r, v' = M (v − ω×r).
pub fn to_rotating(state: &StateVector, icrf_to_frame: &Matrix3<f64>, omega_icrf: &Vector3<f64>) -> StateVector {
    let r = state.position_km;
    let v = state.velocity_km_s - omega_icrf.cross(&r);
    StateVector::new(icrf_to_frame * r, icrf_to_frame * v)
}

/// Inverse of [`to_rotating`].
pub fn from_rotating(state: &StateVector, icrf_to_frame: &Matrix3<f64>, omega_icrf: &Vector3<f64>) -> StateVector {
    let r = icrf_to_frame.transpose() * state.position_km;
    let v = icrf_to_frame.transpose() * state.velocity_km_s + omega_icrf.cross(&r);
    StateVector::new(r, v)
}

/// IAU WGCCRE 2009 lunar orientation (Archinal et al. 2011, Table 2): ICRF → IAU_MOON.
pub fn icrf_to_moon_iau(t: EpochTdb) -> Matrix3<f64> {
    let deg = std::f64::consts::PI / 180.0;
    let d = t.tdb_seconds() / crate::astro::time::SECONDS_PER_DAY;
    let tc = d / 36_525.0;
    let e = |a: f64, b: f64| (a + b * d) * deg;
    let e1 = e(125.045, -0.052_992_1);
    let e2 = e(250.089, -0.105_984_2);
    let e3 = e(260.008, 13.012_000_9);
    let e4 = e(176.625, 13.340_715_4);
    let e5 = e(357.529, 0.985_600_3);
    let e6 = e(311.589, 26.405_708_4);
    let e7 = e(134.963, 13.064_993_0);
    let e8 = e(276.617, 0.328_714_6);
    let e9 = e(34.226, 1.748_487_7);
    let e10 = e(15.134, -0.158_976_3);
    let e11 = e(119.743, 0.003_609_6);
    let e12 = e(239.961, 0.164_357_3);
    let e13 = e(25.053, 12.959_008_8);
    let alpha = 269.9949 + 0.0031 * tc - 3.8787 * e1.sin() - 0.1204 * e2.sin() + 0.0700 * e3.sin() - 0.0172 * e4.sin()
        + 0.0072 * e6.sin()
        - 0.0052 * e10.sin()
        + 0.0043 * e13.sin();
    let delta = 66.5392 + 0.0130 * tc + 1.5419 * e1.cos() + 0.0239 * e2.cos() - 0.0278 * e3.cos() + 0.0068 * e4.cos()
        - 0.0029 * e6.cos()
        + 0.0009 * e7.cos()
        + 0.0008 * e10.cos()
        - 0.0009 * e13.cos();
    let w = 38.3213 + 13.176_358_15 * d - 1.4e-12 * d * d + 3.5610 * e1.sin() + 0.1208 * e2.sin() - 0.0642 * e3.sin()
        + 0.0158 * e4.sin()
        + 0.0252 * e5.sin()
        - 0.0066 * e6.sin()
        - 0.0047 * e7.sin()
        - 0.0046 * e8.sin()
        + 0.0028 * e9.sin()
        + 0.0052 * e10.sin()
        + 0.0040 * e11.sin()
        + 0.0019 * e12.sin()
        - 0.0044 * e13.sin();
    frame_rotation(3, w.rem_euclid(360.0) * deg)
        * frame_rotation(1, (90.0 - delta) * deg)
        * frame_rotation(3, (90.0 + alpha) * deg)
}

/// Velocity / normal / co-normal axes of a state (V̂ along v, N̂ along r×v, Ĉ = V̂×N̂), as the
/// rows of the ICRF → VNC rotation.
pub fn icrf_to_vnc(state: &StateVector) -> Matrix3<f64> {
    let v = state.velocity_km_s.normalize();
    let n = state.position_km.cross(&state.velocity_km_s).normalize();
    let c = v.cross(&n);
    Matrix3::from_rows(&[v.transpose(), n.transpose(), c.transpose()])
}
