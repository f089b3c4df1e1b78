//! Force models. Each gives the acceleration and its Jacobian (∂a/∂r, ∂a/∂v) for the
//! variational equations; a test checks every Jacobian against central differences.
//!
//! Small functions mirror the seeds' equations and carry their numbers. The composite models at
//! the end ([`EphemerisGravity`], [`Crtbp`]) implement [`Dynamics`], the integrators' view.

use crate::astro::EpochTdb;
use crate::astro::constants::{self, de421};
use crate::astro::dual::Dual;
use crate::astro::ephemeris::{CircularEarthMoon, Ephemeris, EphemerisError};
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DynamicsError {
    #[error(transparent)]
    Ephemeris(#[from] EphemerisError),
    #[error("state is not finite at t = {t_s} s")]
    NonFiniteState { t_s: f64 },
    #[error("spacecraft at the centre of {body} (r = {distance_km} km): the point-mass field is singular")]
    Singular { body: &'static str, distance_km: f64 },
}

/// Acceleration with its partial derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AccelerationJacobian {
    pub acceleration_km_s2: Vector3<f64>,
    pub d_accel_d_position: Matrix3<f64>,
    pub d_accel_d_velocity: Matrix3<f64>,
}

/// The right-hand side of r̈ = a(t, r, ṙ), as integrators see it.
pub trait Dynamics: Send + Sync {
    /// `t_s` is the integrator's independent variable: TDB seconds past J2000 for ephemeris
    /// models, seconds past the model epoch for the CRTBP.
    fn acceleration(&self, t_s: f64, r: &Vector3<f64>, v: &Vector3<f64>) -> Result<Vector3<f64>, DynamicsError>;
    fn acceleration_jacobian(
        &self,
        t_s: f64,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Result<AccelerationJacobian, DynamicsError>;
    /// Gravitational parameter of the central body (for osculating elements and checks).
    fn central_gm_km3_s2(&self) -> f64;
}

/// seed-000 Eq. (2), one body: a = −μ r/|r|³.
#[inline]
pub fn point_mass(gm: f64, r: &Vector3<f64>) -> Vector3<f64> {
    let r2 = r.norm_squared();
    -r * (gm / (r2 * r2.sqrt()))
}

/// ∂a/∂r of a point mass: μ (3 r rᵀ/r⁵ − I/r³) (seed-001 Eq. 2.20 terms).
#[inline]
pub fn point_mass_gradient(gm: f64, r: &Vector3<f64>) -> Matrix3<f64> {
    let r2 = r.norm_squared();
    let r3 = r2 * r2.sqrt();
    (r * r.transpose()) * (3.0 * gm / (r3 * r2)) - Matrix3::identity() * (gm / r3)
}

/// [`point_mass`] and [`point_mass_gradient`] at once, sharing |r|³ (the same operations, so
/// the same bits as the two apart, for one square root instead of two).
#[inline]
pub fn point_mass_and_gradient(gm: f64, r: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let r2 = r.norm_squared();
    let r3 = r2 * r2.sqrt();
    let a = -r * (gm / r3);
    let g = (r * r.transpose()) * (3.0 * gm / (r3 * r2)) - Matrix3::identity() * (gm / r3);
    (a, g)
}

/// Perturbation of a third body on a spacecraft in a frame centred on a non-inertial primary:
/// the direct term and the indirect term (the centre's own acceleration toward the body).
/// seed-000 Eqs. (14)–(15); seed-001 Eq. (2.18): −μ_b [ (r − r_b)/|r − r_b|³ + r_b/|r_b|³ ].
#[inline]
pub fn third_body(gm: f64, r: &Vector3<f64>, r_body: &Vector3<f64>) -> Vector3<f64> {
    point_mass(gm, &(r - r_body)) - point_mass(gm, &(-r_body))
}

/// ∂/∂r of [`third_body`]: only the direct term depends on r.
#[inline]
pub fn third_body_gradient(gm: f64, r: &Vector3<f64>, r_body: &Vector3<f64>) -> Matrix3<f64> {
    point_mass_gradient(gm, &(r - r_body))
}

/// Zonal harmonics J2–J4 of a body with its pole along `ẑ` of the axes `r` is given in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ZonalHarmonics {
    pub gm_km3_s2: f64,
    pub reference_radius_km: f64,
    /// J2, J3, J4 (unnormalised).
    pub j: [f64; 3],
}

impl ZonalHarmonics {
    /// Earth J2–J4 of EGM96 with its reference radius, and the DE421 GM.
    pub fn earth_egm96() -> Self {
        Self {
            gm_km3_s2: de421::GM_EARTH_KM3_S2,
            reference_radius_km: constants::egm96::REFERENCE_RADIUS_KM,
            j: [constants::egm96::J2, constants::egm96::J3, constants::egm96::J4],
        }
    }

    /// Earth J2 only (seed-001 §2.3.1: J2 = 0.001082636).
    pub fn earth_j2_seed001() -> Self {
        Self { j: [constants::SEED001_J2, 0.0, 0.0], ..Self::earth_egm96() }
    }

    /// Acceleration (km/s²) at body-centred `r` (pole = ẑ): the gradient of
    /// U = −(μ/r) Σ J_n (R/r)^n P_n(z/r), in Cartesian form. Equivalent to seed-000 Eqs. (3)–(4)
    /// (a test checks the radial and transverse components against them; seed-000 Eq. (4)
    /// prints the J4 factor as (7cos²φ − 1) where the derivative of P4 gives (7cos²φ − 3)).
    pub fn acceleration(&self, r: &Vector3<f64>) -> Vector3<f64> {
        let a = self.generic([Dual::<0>::constant(r.x), Dual::<0>::constant(r.y), Dual::<0>::constant(r.z)]);
        Vector3::new(a[0].value, a[1].value, a[2].value)
    }

    /// Acceleration and its exact Jacobian (forward-mode dual numbers on the same expression).
    pub fn acceleration_and_gradient(&self, r: &Vector3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
        let a = self.generic([Dual::<3>::variable(r.x, 0), Dual::<3>::variable(r.y, 1), Dual::<3>::variable(r.z, 2)]);
        let acc = Vector3::new(a[0].value, a[1].value, a[2].value);
        let g = Matrix3::from_fn(|i, j| a[i].partials[j]);
        (acc, g)
    }

    fn generic<const D: usize>(&self, p: [Dual<D>; 3]) -> [Dual<D>; 3] {
        let [x, y, z] = p;
        let r2 = x * x + y * y + z * z;
        let r = r2.sqrt();
        let s = z / r; // sin(latitude) = cos(colatitude)
        let s2 = s * s;
        let mu = self.gm_km3_s2;
        let re = self.reference_radius_km;
        let one = Dual::<D>::constant(1.0);
        let [j2, j3, j4] = self.j;
        // a = −∇U; write a = k_xy (x, y, ·) and a_z separately.
        let mu_r3 = Dual::<D>::constant(mu) / (r2 * r);
        let q = Dual::<D>::constant(re) / r; // R/r
        let q2 = q * q;
        // J2: −(3/2) J2 μ R²/r⁵ [x(1−5s²), y(1−5s²), z(3−5s²)]
        let c2 = mu_r3 * q2 * (-1.5 * j2);
        let mut kxy = c2 * (one - s2 * 5.0);
        let mut az = c2 * z * (Dual::<D>::constant(3.0) - s2 * 5.0);
        if j3 != 0.0 {
            // J3: −(5/2) J3 μ R³/r⁶ [x s(3−7s²)/r·r, …]: in terms of s:
            // a_xy = −(5/2) J3 μ R³/r⁷ · x (3z − 7z³/r²) = c3 · x · s (3 − 7s²)
            // a_z  = −(5/2) J3 μ R³/r⁷ · (6z² − 7z⁴/r² − 3r²/5) = c3 · r (6s² − 7s⁴ − 3/5)
            let c3 = mu_r3 * q2 * q * (-2.5 * j3);
            kxy = kxy + c3 * s * (Dual::<D>::constant(3.0) - s2 * 7.0);
            az = az + c3 * r * (s2 * 6.0 - s2 * s2 * 7.0 + (-0.6));
        }
        if j4 != 0.0 {
            // J4: (15/8) J4 μ R⁴/r⁷ [x(1 − 14s² + 21s⁴), y(…), z(5 − (70/3)s² + 21s⁴)]
            let c4 = mu_r3 * q2 * q2 * (1.875 * j4);
            kxy = kxy + c4 * (one - s2 * 14.0 + s2 * s2 * 21.0);
            az = az + c4 * z * (Dual::<D>::constant(5.0) - s2 * (70.0 / 3.0) + s2 * s2 * 21.0);
        }
        [kxy * x, kxy * y, az]
    }
}

/// Solar radiation pressure with constant pressure and no shadow, seed-001 Eq. (2.25):
/// a = (p c_R A/m) r̂_SP, r̂_SP the Sun→spacecraft unit vector.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SolarRadiationPressure {
    pub pressure_n_m2: f64,
    pub reflectivity_cr: f64,
    pub area_m2: f64,
    pub mass_kg: f64,
}

impl SolarRadiationPressure {
    /// seed-001 §6.1.6.2: A = 80 m², c_R = 0.9, m = 20000 kg, p = 4.51e-6 N/m².
    pub fn seed001_example() -> Self {
        Self {
            pressure_n_m2: constants::SOLAR_PRESSURE_NEAR_EARTH_N_M2,
            reflectivity_cr: 0.9,
            area_m2: 80.0,
            mass_kg: 20_000.0,
        }
    }

    /// Magnitude in km/s² (N/m² · m² / kg = m/s², then /1000).
    pub fn magnitude_km_s2(&self) -> f64 {
        self.pressure_n_m2 * self.reflectivity_cr * self.area_m2 / self.mass_kg / 1000.0
    }

    /// `sun_to_sc` = r − r_sun.
    pub fn acceleration(&self, sun_to_sc: &Vector3<f64>) -> Vector3<f64> {
        sun_to_sc.normalize() * self.magnitude_km_s2()
    }

    /// seed-001 Eq. (2.30): k (I/d − d dᵀ/d³).
    pub fn gradient(&self, sun_to_sc: &Vector3<f64>) -> Matrix3<f64> {
        let d = sun_to_sc.norm();
        (Matrix3::identity() / d - (sun_to_sc * sun_to_sc.transpose()) / (d * d * d)) * self.magnitude_km_s2()
    }
}

/// Which body the integration frame is centred on (axes are ICRF).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Centre {
    Earth,
    Moon,
}

/// Point-mass Earth, Moon and Sun from an ephemeris, centred on the Earth or the Moon, with
/// optional Earth zonal harmonics and SRP. seed-000 Eqs. (8), (14)–(15); seed-001 Eqs. (2.18),
/// (2.24), (2.25) and their gradients (2.20), (2.29), (2.30).
#[derive(Clone)]
pub struct EphemerisGravity {
    pub ephemeris: Arc<dyn Ephemeris>,
    pub centre: Centre,
    pub gm_earth_km3_s2: f64,
    pub gm_moon_km3_s2: f64,
    pub gm_sun_km3_s2: f64,
    /// Include the third body that is not the centre (Moon for Earth-centred, Earth for Moon).
    pub include_other_primary: bool,
    pub include_sun: bool,
    pub earth_zonal: Option<ZonalHarmonics>,
    pub srp: Option<SolarRadiationPressure>,
}

impl EphemerisGravity {
    /// Earth + Moon + Sun point masses (seed-001 Table 2.1 GMs), Earth-centred.
    pub fn earth_moon_sun(ephemeris: Arc<dyn Ephemeris>) -> Self {
        Self {
            ephemeris,
            centre: Centre::Earth,
            gm_earth_km3_s2: de421::GM_EARTH_KM3_S2,
            gm_moon_km3_s2: de421::GM_MOON_KM3_S2,
            gm_sun_km3_s2: de421::GM_SUN_KM3_S2,
            include_other_primary: true,
            include_sun: true,
            earth_zonal: None,
            srp: None,
        }
    }

    pub fn with_centre(mut self, centre: Centre) -> Self {
        self.centre = centre;
        self
    }

    pub fn with_earth_zonal(mut self, zonal: ZonalHarmonics) -> Self {
        self.earth_zonal = Some(zonal);
        self
    }

    pub fn with_srp(mut self, srp: SolarRadiationPressure) -> Self {
        self.srp = Some(srp);
        self
    }

    /// Earth, Moon, Sun positions relative to the centre at `t_s`.
    #[inline]
    fn bodies(&self, t_s: f64) -> Result<(Vector3<f64>, Vector3<f64>, Vector3<f64>), DynamicsError> {
        let t = EpochTdb::from_tdb_seconds(t_s).map_err(|_| EphemerisError::NonFiniteEpoch)?;
        let need_sun = self.include_sun || self.srp.is_some();
        let (moon, sun) = if need_sun {
            self.ephemeris.geocentric_moon_sun(t)?
        } else {
            (self.ephemeris.geocentric_moon(t)?, Vector3::zeros())
        };
        Ok(match self.centre {
            Centre::Earth => (Vector3::zeros(), moon, sun),
            Centre::Moon => (-moon, Vector3::zeros(), sun - moon),
        })
    }

    fn evaluate(
        &self,
        t_s: f64,
        r: &Vector3<f64>,
        with_gradient: bool,
    ) -> Result<(Vector3<f64>, Matrix3<f64>), DynamicsError> {
        if !(r.x.is_finite() && r.y.is_finite() && r.z.is_finite()) {
            return Err(DynamicsError::NonFiniteState { t_s });
        }
        let (earth, moon, sun) = self.bodies(t_s)?;
        let mut a = Vector3::zeros();
        let mut g = Matrix3::zeros();
        let (gm_c, gm_o, other) = match self.centre {
            Centre::Earth => (self.gm_earth_km3_s2, self.gm_moon_km3_s2, moon),
            Centre::Moon => (self.gm_moon_km3_s2, self.gm_earth_km3_s2, earth),
        };
        if r.norm_squared() == 0.0 {
            return Err(DynamicsError::Singular {
                body: if self.centre == Centre::Earth { "earth" } else { "moon" },
                distance_km: 0.0,
            });
        }
        // The terms in the order of `third_body` and its gradient, so that the fused
        // evaluation gives the bits of the separate one.
        let mut add = |gm: f64, to_body: Option<&Vector3<f64>>| match (with_gradient, to_body) {
            (false, None) => a += point_mass(gm, r),
            (false, Some(b)) => a += third_body(gm, r, b),
            (true, None) => {
                let (ab, gb) = point_mass_and_gradient(gm, r);
                a += ab;
                g += gb;
            }
            (true, Some(b)) => {
                let (direct, gb) = point_mass_and_gradient(gm, &(r - b));
                a += direct - point_mass(gm, &(-b));
                g += gb;
            }
        };
        add(gm_c, None);
        if self.include_other_primary {
            add(gm_o, Some(&other));
        }
        if self.include_sun {
            add(self.gm_sun_km3_s2, Some(&sun));
        }
        if let Some(z) = &self.earth_zonal {
            // Evaluated at the Earth→spacecraft vector; the Earth's pole is taken as ICRF ẑ
            // (no precession or nutation: the seeds' model).
            let r_ep = r - earth;
            if with_gradient {
                let (az, gz) = z.acceleration_and_gradient(&r_ep);
                a += az;
                g += gz;
            } else {
                a += z.acceleration(&r_ep);
            }
        }
        if let Some(s) = &self.srp {
            let d = r - sun;
            a += s.acceleration(&d);
            if with_gradient {
                g += s.gradient(&d);
            }
        }
        Ok((a, g))
    }
}

impl Dynamics for EphemerisGravity {
    #[inline]
    fn acceleration(&self, t_s: f64, r: &Vector3<f64>, _v: &Vector3<f64>) -> Result<Vector3<f64>, DynamicsError> {
        Ok(self.evaluate(t_s, r, false)?.0)
    }

    fn acceleration_jacobian(
        &self,
        t_s: f64,
        r: &Vector3<f64>,
        _v: &Vector3<f64>,
    ) -> Result<AccelerationJacobian, DynamicsError> {
        let (a, g) = self.evaluate(t_s, r, true)?;
        Ok(AccelerationJacobian { acceleration_km_s2: a, d_accel_d_position: g, d_accel_d_velocity: Matrix3::zeros() })
    }

    fn central_gm_km3_s2(&self) -> f64 {
        match self.centre {
            Centre::Earth => self.gm_earth_km3_s2,
            Centre::Moon => self.gm_moon_km3_s2,
        }
    }
}

/// Dimensional CRTBP in the barycentric rotating frame, seed-001 Eq. (2.1):
/// r̈ = −μ_E r_EP/r_EP³ − μ_M r_MP/r_MP³ − 2ω×ṙ − ω×(ω×r), Earth at x₁ = −μ* d, Moon at
/// x₂ = (1 − μ*) d.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crtbp {
    pub gm_earth_km3_s2: f64,
    pub gm_moon_km3_s2: f64,
    pub distance_km: f64,
}

impl Default for Crtbp {
    /// seed-001 §2.1 constants.
    fn default() -> Self {
        let c = CircularEarthMoon::default();
        Self {
            gm_earth_km3_s2: c.gm_earth_km3_s2,
            gm_moon_km3_s2: c.gm_moon_km3_s2,
            distance_km: c.earth_moon_distance_km,
        }
    }
}

impl Crtbp {
    pub fn mass_ratio(&self) -> f64 {
        self.gm_moon_km3_s2 / (self.gm_earth_km3_s2 + self.gm_moon_km3_s2)
    }
    /// ω of Eq. (2.2), rad/s.
    pub fn omega_rad_s(&self) -> f64 {
        ((self.gm_earth_km3_s2 + self.gm_moon_km3_s2) / self.distance_km.powi(3)).sqrt()
    }
    pub fn earth_position_km(&self) -> Vector3<f64> {
        Vector3::new(-self.mass_ratio() * self.distance_km, 0.0, 0.0)
    }
    pub fn moon_position_km(&self) -> Vector3<f64> {
        Vector3::new((1.0 - self.mass_ratio()) * self.distance_km, 0.0, 0.0)
    }

    /// Jacobi constant C = ω²(x² + y²) + 2μ_E/r₁ + 2μ_M/r₂ − |v|² (km²/s²), conserved by Eq. (2.1).
    pub fn jacobi_constant(&self, r: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
        let w = self.omega_rad_s();
        let r1 = (r - self.earth_position_km()).norm();
        let r2 = (r - self.moon_position_km()).norm();
        w * w * (r.x * r.x + r.y * r.y) + 2.0 * self.gm_earth_km3_s2 / r1 + 2.0 * self.gm_moon_km3_s2 / r2
            - v.norm_squared()
    }
}

impl Dynamics for Crtbp {
    fn acceleration(&self, t_s: f64, r: &Vector3<f64>, v: &Vector3<f64>) -> Result<Vector3<f64>, DynamicsError> {
        if !(r.iter().chain(v.iter()).all(|x| x.is_finite())) {
            return Err(DynamicsError::NonFiniteState { t_s });
        }
        let w = self.omega_rad_s();
        let omega = Vector3::new(0.0, 0.0, w);
        Ok(point_mass(self.gm_earth_km3_s2, &(r - self.earth_position_km()))
            + point_mass(self.gm_moon_km3_s2, &(r - self.moon_position_km()))
            - omega.cross(v) * 2.0
            - omega.cross(&omega.cross(r)))
    }

    /// seed-001 Eqs. (2.16)–(2.17).
    fn acceleration_jacobian(
        &self,
        t_s: f64,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Result<AccelerationJacobian, DynamicsError> {
        let a = self.acceleration(t_s, r, v)?;
        let w = self.omega_rad_s();
        let g = point_mass_gradient(self.gm_earth_km3_s2, &(r - self.earth_position_km()))
            + point_mass_gradient(self.gm_moon_km3_s2, &(r - self.moon_position_km()))
            + Matrix3::new(w * w, 0.0, 0.0, 0.0, w * w, 0.0, 0.0, 0.0, 0.0);
        let h = Matrix3::new(0.0, 2.0 * w, 0.0, -2.0 * w, 0.0, 0.0, 0.0, 0.0, 0.0);
        Ok(AccelerationJacobian { acceleration_km_s2: a, d_accel_d_position: g, d_accel_d_velocity: h })
    }

    fn central_gm_km3_s2(&self) -> f64 {
        self.gm_earth_km3_s2
    }
}

/// Two-body point mass (Kepler), for integrator checks (seed-000 Eq. 33).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TwoBody {
    pub gm_km3_s2: f64,
}

impl Dynamics for TwoBody {
    fn acceleration(&self, t_s: f64, r: &Vector3<f64>, _v: &Vector3<f64>) -> Result<Vector3<f64>, DynamicsError> {
        if !(r.iter().all(|x| x.is_finite())) {
            return Err(DynamicsError::NonFiniteState { t_s });
        }
        Ok(point_mass(self.gm_km3_s2, r))
    }
    fn acceleration_jacobian(
        &self,
        t_s: f64,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Result<AccelerationJacobian, DynamicsError> {
        Ok(AccelerationJacobian {
            acceleration_km_s2: self.acceleration(t_s, r, v)?,
            d_accel_d_position: point_mass_gradient(self.gm_km3_s2, r),
            d_accel_d_velocity: Matrix3::zeros(),
        })
    }
    fn central_gm_km3_s2(&self) -> f64 {
        self.gm_km3_s2
    }
}
