//! Force models: every Jacobian equals central differences of its acceleration (relative error
//! < 1e-7, oracle 5 (docs/seed-notes.md)), the zonal field agrees with seed-000 Eqs. (3)–(4), and
//! the SRP magnitude matches seed-001 Table 6.1.

use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::constants::de421;
use lunar_targeting::astro::ephemeris::{AnalyticMoonSun, KernelSet};
use lunar_targeting::astro::forces::{
    Centre, Crtbp, Dynamics, EphemerisGravity, SolarRadiationPressure, TwoBody, ZonalHarmonics,
};
use nalgebra::{Matrix3, Vector3};
use std::sync::Arc;

/// Central-difference Jacobian of `f` at `x` with step `h`.
fn fd_jacobian(f: &dyn Fn(&Vector3<f64>) -> Vector3<f64>, x: &Vector3<f64>, h: f64) -> Matrix3<f64> {
    let mut j = Matrix3::zeros();
    for k in 0..3 {
        let mut e = Vector3::zeros();
        e[k] = h;
        let col = (f(&(x + e)) - f(&(x - e))) / (2.0 * h);
        j.set_column(k, &col);
    }
    j
}

fn assert_jacobians(model: &dyn Dynamics, t: f64, r: Vector3<f64>, v: Vector3<f64>, label: &str) {
    let jac = model.acceleration_jacobian(t, &r, &v).unwrap();
    let a = model.acceleration(t, &r, &v).unwrap();
    assert!((jac.acceleration_km_s2 - a).norm() <= 1e-15 * a.norm(), "{label}: acceleration differs between paths");
    let h_r = 1e-7 * r.norm().max(1.0);
    let fd_r = fd_jacobian(&|x| model.acceleration(t, x, &v).unwrap(), &r, h_r);
    let rel = (jac.d_accel_d_position - fd_r).norm() / fd_r.norm();
    assert!(rel < 1e-7, "{label}: ∂a/∂r relative error {rel:e}");
    let fd_v = fd_jacobian(&|x| model.acceleration(t, &r, x).unwrap(), &v, 1e-4);
    let scale = jac.d_accel_d_velocity.norm().max(1e-30);
    let rel_v = (jac.d_accel_d_velocity - fd_v).norm() / scale;
    assert!(
        jac.d_accel_d_velocity.norm() == 0.0 && fd_v.norm() == 0.0 || rel_v < 1e-7,
        "{label}: ∂a/∂v relative error {rel_v:e}"
    );
}

fn t_2024() -> f64 {
    EpochTdb::parse("2024-12-31T06:00:00 TDB").unwrap().tdb_seconds()
}

#[test]
fn point_mass_third_body_zonal_and_srp_gradients_match_central_differences() {
    let eph = KernelSet::embedded_de421();
    let points = [
        (Vector3::new(6678.0, 0.0, 0.0), "LEO"),
        (Vector3::new(4000.0, -3000.0, 5200.0), "LEO inclined"),
        (Vector3::new(200_000.0, 150_000.0, 60_000.0), "cislunar"),
        (Vector3::new(-30_000.0, 42_000.0, -9_000.0), "high orbit"),
    ];
    let v = Vector3::new(1.0, 2.0, 0.5);
    let models: Vec<(EphemerisGravity, &str)> = vec![
        (EphemerisGravity::earth_moon_sun(eph.clone()), "Earth+Moon+Sun"),
        (EphemerisGravity::earth_moon_sun(eph.clone()).with_earth_zonal(ZonalHarmonics::earth_egm96()), "+J2-J4"),
        (
            EphemerisGravity::earth_moon_sun(eph.clone()).with_earth_zonal(ZonalHarmonics::earth_j2_seed001()),
            "+J2 (seed-001)",
        ),
        (EphemerisGravity::earth_moon_sun(eph.clone()).with_srp(SolarRadiationPressure::seed001_example()), "+SRP"),
        (EphemerisGravity::earth_moon_sun(Arc::new(AnalyticMoonSun)), "analytic ephemeris"),
    ];
    for (m, label) in &models {
        for (r, where_) in points {
            assert_jacobians(m, t_2024(), r, v, &format!("{label} at {where_}"));
        }
    }
    // Moon-centred, with the Earth as third body and Earth J2 evaluated at r − r_ME.
    let moon_centred = EphemerisGravity::earth_moon_sun(eph.clone())
        .with_centre(Centre::Moon)
        .with_earth_zonal(ZonalHarmonics::earth_egm96());
    for r in [Vector3::new(1837.0, 0.0, 0.0), Vector3::new(-5000.0, 8000.0, 12000.0)] {
        assert_jacobians(&moon_centred, t_2024(), r, v, "Moon-centred");
    }
}

#[test]
fn crtbp_and_two_body_gradients_match_central_differences() {
    let c = Crtbp::default();
    for r in [Vector3::new(100_000.0, 20_000.0, 3_000.0), Vector3::new(381_569.9, -1_000.0, 200.0)] {
        assert_jacobians(&c, 0.0, r, Vector3::new(0.3, -1.1, 0.05), "CRTBP");
    }
    assert_jacobians(
        &TwoBody { gm_km3_s2: 398600.0 },
        0.0,
        Vector3::new(7000.0, 100.0, -300.0),
        Vector3::zeros(),
        "two-body",
    );
}

/// seed-000 Eqs. (3)–(4): radial and transverse zonal accelerations in terms of the co-latitude
/// φ. The transverse J4 factor is written here as (7cos²φ − 3), the derivative of P4; seed-000
/// prints (7cos²φ − 1), a typo (with −1 the two forms disagree by ~20 % of the J4 term).
#[test]
fn zonal_field_matches_seed000_equations_3_and_4() {
    let z = ZonalHarmonics::earth_egm96();
    let (mu, re) = (z.gm_km3_s2, z.reference_radius_km);
    let [j2, j3, j4] = z.j;
    for (r_km, colat_deg, lon_deg) in
        [(6678.0, 30.0, 10.0), (7000.0, 73.2, 200.0), (12000.0, 150.0, -40.0), (6800.0, 16.8, 0.0)]
    {
        let phi = f64::to_radians(colat_deg);
        let lam = f64::to_radians(lon_deg);
        let r_hat = Vector3::new(phi.sin() * lam.cos(), phi.sin() * lam.sin(), phi.cos());
        // Unit vector of increasing co-latitude (southward).
        let phi_hat = Vector3::new(phi.cos() * lam.cos(), phi.cos() * lam.sin(), -phi.sin());
        let a = z.acceleration(&(r_hat * r_km));
        let c = phi.cos();
        let q = re / r_km;
        let p2 = 0.5 * (3.0 * c * c - 1.0);
        let p3 = 0.5 * (5.0 * c * c * c - 3.0 * c);
        let p4 = (35.0 * c.powi(4) - 30.0 * c * c + 3.0) / 8.0;
        // Eq. (3) without its leading point-mass term.
        let a_r =
            -mu / (r_km * r_km) * (-3.0 * j2 * q * q * p2 - 4.0 * j3 * q.powi(3) * p3 - 5.0 * j4 * q.powi(4) * p4);
        // Eq. (4), corrected J4 factor; a_t is along increasing co-latitude.
        let a_t = 3.0 * mu / (r_km * r_km)
            * q
            * q
            * phi.sin()
            * c
            * (j2 + 0.5 * j3 * q / c * (5.0 * c * c - 1.0) + 5.0 / 6.0 * j4 * q * q * (7.0 * c * c - 3.0));
        let scale = mu / (r_km * r_km) * j2 * q * q;
        assert!(
            (a.dot(&r_hat) - a_r).abs() < 1e-9 * scale,
            "radial at r={r_km}, φ={colat_deg}: {} vs {a_r}",
            a.dot(&r_hat)
        );
        assert!(
            (a.dot(&phi_hat) - a_t).abs() < 1e-9 * scale,
            "transverse at r={r_km}, φ={colat_deg}: {} vs {a_t}",
            a.dot(&phi_hat)
        );
        // Zonal: no east–west component.
        assert!(a.dot(&r_hat.cross(&phi_hat)).abs() < 1e-12 * scale);
    }
}

/// seed-001 Table 6.1: SRP acceleration 1.62e-11 km/s² for A = 80 m², c_R = 0.9, m ≈ 20000 kg.
#[test]
fn srp_magnitude_matches_seed001_table_6_1() {
    let a = SolarRadiationPressure::seed001_example().magnitude_km_s2();
    assert!((a - 1.62e-11).abs() < 0.005e-11, "{a:e}");
}

/// oracle 1 (docs/seed-notes.md): CRTBP constants.
#[test]
fn crtbp_constants_match_oracle_1() {
    let c = Crtbp::default();
    assert!((c.mass_ratio() - 0.01214374).abs() < 1e-8);
    assert!((c.omega_rad_s() - 2.6653037e-6).abs() / 2.6653037e-6 < 1e-7);
    assert!((1.0 / c.omega_rad_s() - 375191.77).abs() < 0.01);
    assert!((c.moon_position_km().x - 379731.945).abs() < 1e-3);
    assert!((c.earth_position_km().x + 4668.055).abs() < 1e-3);
    // oracle 2 (docs/seed-notes.md): lunar sphere of influence.
    let soi = c.distance_km * (c.gm_moon_km3_s2 / c.gm_earth_km3_s2).powf(0.4);
    assert!((soi - 66167.8).abs() < 0.5, "{soi}");
}

#[test]
fn non_finite_states_are_rejected() {
    let m = EphemerisGravity::earth_moon_sun(KernelSet::embedded_de421());
    let err = m.acceleration(t_2024(), &Vector3::new(f64::NAN, 0.0, 0.0), &Vector3::zeros()).unwrap_err();
    assert!(err.to_string().contains("not finite"), "{err}");
    let err = m.acceleration(1e12, &Vector3::new(7000.0, 0.0, 0.0), &Vector3::zeros()).unwrap_err();
    assert!(err.to_string().contains("outside the coverage"), "{err}");
    let _ = de421::GM_EARTH_KM3_S2;
}
