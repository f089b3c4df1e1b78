//! Physical constants, each with its source. Which radius goes with which coefficients matters:
//! the zonal harmonics are only meaningful with the reference radius they were fitted with.

/// seed-001 Table 2.1 (DE421 values, km³/s²): the ephemeris-model gravitational parameters.
pub mod de421 {
    pub const GM_EARTH_KM3_S2: f64 = 398_600.436_233;
    pub const GM_MOON_KM3_S2: f64 = 4_902.800_076;
    pub const GM_SUN_KM3_S2: f64 = 132_712_440_040.944;
    /// Table 2.1 mean radii (km).
    pub const EARTH_MEAN_RADIUS_KM: f64 = 6_371.01;
    pub const MOON_MEAN_RADIUS_KM: f64 = 1_737.4;
    pub const SUN_MEAN_RADIUS_KM: f64 = 696_000.0;
}

/// seed-001 §2.1 (NSSDC fact sheet): the CRTBP constants.
pub mod crtbp {
    pub const EARTH_MOON_DISTANCE_KM: f64 = 384_400.0;
    pub const GM_EARTH_KM3_S2: f64 = 3.986e5;
    pub const GM_MOON_KM3_S2: f64 = 4.9e3;
    pub const EARTH_RADIUS_KM: f64 = 6_378.0;
    pub const MOON_RADIUS_KM: f64 = 1_738.0;
}

/// Earth zonal harmonics (unnormalised J_n) with the reference radius they belong to.
///
/// EGM96 (Lemoine et al. 1998, NASA/TP-1998-206861): J_n = −√(2n+1)·C̄_n0, reference radius
/// 6378.1363 km, GM 398600.4415 km³/s². Seed-000 names neither its coefficients nor its radius;
/// these are the standard ones for a J2–J4 model.
pub mod egm96 {
    pub const REFERENCE_RADIUS_KM: f64 = 6_378.136_3;
    pub const J2: f64 = 1.082_626_683_553_151e-3;
    pub const J3: f64 = -2.532_656_485_332_235_5e-6;
    pub const J4: f64 = -1.619_621_591_367e-6;
}

/// seed-001 §2.3.1: J2 from Tapley, Schutz & Born. The seed does not say which radius it used
/// with it (seed-001 §2.3.1); we pair it with the EGM96 reference radius.
pub const SEED001_J2: f64 = 0.001_082_636;

/// Earth equatorial radius used for parking-orbit radii (seed-000 Eq. 17: R_e + A), km.
pub const EARTH_EQUATORIAL_RADIUS_KM: f64 = egm96::REFERENCE_RADIUS_KM;

/// Seed-000's lunar radius: its target r_p = 2605.5 km is "1.5 lunar radii", so R_M = 1737.0 km.
pub const SEED000_MOON_RADIUS_KM: f64 = 1_737.0;

/// seed-001 §2.3.2: solar radiation pressure near the Earth, N/m².
pub const SOLAR_PRESSURE_NEAR_EARTH_N_M2: f64 = 4.51e-6;

/// Standard lunar sphere-of-influence radius quoted by seed-000 ("about 66,000 km").
pub const LUNAR_SOI_RADIUS_KM: f64 = 66_000.0;

/// IAU 2006 obliquity of the ecliptic at J2000 (84381.406″), radians.
pub const OBLIQUITY_J2000_RAD: f64 = 84_381.406 / 3600.0 * std::f64::consts::PI / 180.0;

pub const ARCSEC_TO_RAD: f64 = std::f64::consts::PI / (180.0 * 3600.0);
