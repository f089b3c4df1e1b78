//! Two-body conics: the osculating periapsis of a state about one body.

use nalgebra::Vector3;

/// Periapsis of the osculating two-body conic, seed-000 Eqs. (42)–(44), with the time to reach
/// it (hyperbolic or elliptic Kepler equation).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KeplerPeriapsis {
    pub radius_km: f64,
    pub eccentricity: f64,
    pub time_to_periapsis_s: f64,
    pub position_km: Vector3<f64>,
    pub velocity_km_s: Vector3<f64>,
}

impl KeplerPeriapsis {
    /// From a body-centred state; `mu` is the body's GM (km³/s²).
    pub fn from_state(mu: f64, r: &Vector3<f64>, v: &Vector3<f64>) -> Self {
        let h_vec = r.cross(v);
        let h = h_vec.norm(); // Eq. (43)
        let e_vec = v.cross(&h_vec) / mu - r / r.norm(); // Eq. (44)
        let e = e_vec.norm();
        let rp = h * h / (mu * (1.0 + e)); // Eq. (42)
        let energy = 0.5 * v.norm_squared() - mu / r.norm();
        let a = -mu / (2.0 * energy);
        let rn = r.norm();
        let cos_nu = (e_vec.dot(r) / (e * rn)).clamp(-1.0, 1.0);
        let mut nu = cos_nu.acos();
        if r.dot(v) < 0.0 {
            nu = -nu;
        }
        // Time from the current true anomaly to periapsis (ν = 0).
        let time_to_periapsis_s = if e > 1.0 {
            let f = 2.0 * (((e - 1.0) / (e + 1.0)).sqrt() * (nu / 2.0).tan()).atanh();
            let n = (mu / (-a).powi(3)).sqrt();
            -(e * f.sinh() - f) / n
        } else {
            let ecc_anomaly = 2.0 * (((1.0 - e) / (1.0 + e)).sqrt() * (nu / 2.0).tan()).atan();
            let n = (mu / a.powi(3)).sqrt();
            -(ecc_anomaly - e * ecc_anomaly.sin()) / n
        };
        let p_hat = e_vec / e;
        let q_hat = h_vec.cross(&p_hat) / h;
        let vp = h / rp;
        Self { radius_km: rp, eccentricity: e, time_to_periapsis_s, position_km: p_hat * rp, velocity_km_s: q_hat * vp }
    }
}
