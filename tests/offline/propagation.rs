//! Integrators, events and state-transition matrices.

use lunar_targeting::astro::constants::de421::{GM_EARTH_KM3_S2, GM_MOON_KM3_S2};
use lunar_targeting::astro::ephemeris::{Ephemeris, KernelSet};
use lunar_targeting::astro::forces::{Crtbp, DynamicsError, EphemerisGravity, TwoBody, ZonalHarmonics};
use lunar_targeting::astro::{Body, EpochTdb};
use lunar_targeting::mission::tli::CoplanarParkingOrbit;
use lunar_targeting::propagate::events::{MoonDistance, MoonLocation, Perilune, PlaneCrossing};
use lunar_targeting::propagate::tableau::{dop853, dopri5};
use lunar_targeting::propagate::{
    Crossing, EventFunction, IntegrationError, IntegratorOptions, Method, OdeSystem, integrate, propagate_state,
    propagate_state_recorded, propagate_with_stm,
};
use nalgebra::{SVector, Vector3};

type V6 = SVector<f64, 6>;

fn v6(r: Vector3<f64>, v: Vector3<f64>) -> V6 {
    V6::from([r.x, r.y, r.z, v.x, v.y, v.z])
}

#[test]
fn tableaux_are_consistent() {
    for i in 1..16 {
        if i == 12 {
            continue; // the FSAL stage f(t + h, y_new)
        }
        let s: f64 = dop853::A[i].iter().sum();
        assert!((s - dop853::C[i]).abs() < 1e-14, "DOP853 row {i}: Σa = {s} vs c = {}", dop853::C[i]);
    }
    assert!((dop853::B.iter().sum::<f64>() - 1.0).abs() < 1e-14);
    for i in 1..7 {
        let s: f64 = dopri5::A[i].iter().sum();
        assert!((s - dopri5::C[i]).abs() < 1e-14, "DOPRI5 row {i}");
    }
    assert!(dopri5::E.iter().sum::<f64>().abs() < 1e-15);
}

/// seed-000's two-body check (Eqs. 33–39): the Moon's DE421 geocentric state at 2010-01-01
/// under μ = μ_E + μ_M; after one period (Eq. 37) the exact orbit is back where it started.
fn kepler_setup() -> (TwoBody, V6, f64) {
    let de = KernelSet::embedded_de421();
    let s = de.state(Body::Moon, Body::Earth, EpochTdb::parse("2010-01-01T00:00:00 TDB").unwrap()).unwrap();
    let mu = GM_EARTH_KM3_S2 + GM_MOON_KM3_S2;
    let r = s.position_km.norm();
    let period = 2.0 * std::f64::consts::PI * mu * (2.0 * mu / r - s.velocity_km_s.norm_squared()).powf(-1.5);
    (TwoBody { gm_km3_s2: mu }, s.to_vector6(), period)
}

fn position_error_after_one_period(method: Method, opts: IntegratorOptions) -> (f64, u64) {
    let (dynamics, y0, period) = kepler_setup();
    let sol = propagate_state(&dynamics, 0.0, &y0, period, &IntegratorOptions { method, ..opts }, &mut []).unwrap();
    assert_eq!(sol.t_s, period);
    (((sol.y - y0).fixed_rows::<3>(0)).norm(), sol.stats.function_evaluations)
}

#[test]
fn kepler_orbit_closes_after_one_period() {
    let (_, _, period) = kepler_setup();
    // seed-000 quotes "approximately 27.48 days" for its DE405 state at 2010-01-01.
    assert!((period / 86400.0 - 27.48).abs() < 0.3, "period {} d", period / 86400.0);
    let (e853, n853) =
        position_error_after_one_period(Method::Dop853, IntegratorOptions::adaptive(Method::Dop853, 1e-12));
    let (e45, _) = position_error_after_one_period(Method::Dopri5, IntegratorOptions::adaptive(Method::Dopri5, 1e-12));
    eprintln!("DOP853 rtol 1e-12: {:.3e} m with {n853} evaluations; DOPRI5: {:.3e} m", e853 * 1e3, e45 * 1e3);
    assert!(e853 < 1e-3, "DOP853 closes to {e853} km");
    assert!(e45 < 1e-2, "DOPRI5 closes to {e45} km");
}

/// Halving the step of RK-p divides the error by ≈ 2^p (seed-000 Fig. 4: slopes equal orders).
#[test]
fn fixed_step_methods_converge_at_their_order() {
    let (_, _, period) = kepler_setup();
    for (method, steps) in [
        (Method::Rk1, 200_000.0),
        (Method::Rk2, 8_000.0),
        (Method::Rk3, 2_000.0),
        (Method::Rk4, 500.0),
        (Method::Rk5, 400.0),
    ] {
        let coarse = position_error_after_one_period(method, IntegratorOptions::fixed(method, period / steps)).0;
        let fine = position_error_after_one_period(method, IntegratorOptions::fixed(method, period / (2.0 * steps))).0;
        let observed = (coarse / fine).log2();
        let order = match method {
            Method::Rk1 => 1.0,
            Method::Rk2 => 2.0,
            Method::Rk3 => 3.0,
            Method::Rk4 => 4.0,
            _ => 5.0,
        };
        eprintln!("{}: {coarse:.3e} → {fine:.3e} km, observed order {observed:.2}", method.name());
        assert!((observed - order).abs() < 0.3, "{}: observed order {observed}", method.name());
    }
}

/// A forced oscillator x'' = −ω₀²x + F cos Ωt per axis: explicit time dependence, exact
/// solution. Catches a wrong c_i (the failure mode of ode_solvers' DOP853).
struct Forced {
    w0: f64,
    w: f64,
    f: f64,
}

impl Forced {
    fn exact(&self, t: f64, x0: &V6) -> V6 {
        let k = self.f / (self.w0 * self.w0 - self.w * self.w);
        let mut y = V6::zeros();
        for i in 0..3 {
            let a = x0[i] - k;
            let b = x0[3 + i] / self.w0;
            y[i] = a * (self.w0 * t).cos() + b * (self.w0 * t).sin() + k * (self.w * t).cos();
            y[3 + i] = -a * self.w0 * (self.w0 * t).sin() + b * self.w0 * (self.w0 * t).cos()
                - k * self.w * (self.w * t).sin();
        }
        y
    }
}

impl OdeSystem<6> for Forced {
    fn derivative(&mut self, t: f64, y: &V6) -> Result<V6, DynamicsError> {
        let mut d = V6::zeros();
        for i in 0..3 {
            d[i] = y[3 + i];
            d[3 + i] = -self.w0 * self.w0 * y[i] + self.f * (self.w * t).cos();
        }
        Ok(d)
    }
}

#[test]
fn dop853_and_dopri5_on_a_time_dependent_right_hand_side_forward_backward_and_dense() {
    let x0 = V6::from([1.0, 0.0, -0.5, 0.0, 1.0, 0.3]);
    for method in [Method::Dop853, Method::Dopri5] {
        let mut sys = Forced { w0: 1.0, w: 3.7, f: 2.0 };
        let opts = IntegratorOptions::adaptive(method, 1e-11);
        let mut steps = Vec::new();
        let mut rec = |s: &lunar_targeting::propagate::DenseStep<6>| steps.push(*s);
        let sol = integrate(&mut sys, 0.0, &x0, 20.0, &opts, &mut [], Some(&mut rec)).unwrap();
        let exact = sys.exact(20.0, &x0);
        assert!((sol.y - exact).norm() < 1e-8, "{}: end error {:e}", method.name(), (sol.y - exact).norm());
        // Dense output between steps.
        let mut worst = 0.0f64;
        for s in &steps {
            for frac in [0.25, 0.5, 0.8] {
                let t = s.t_start_s + frac * s.h_s;
                worst = worst.max((s.at(t) - sys.exact(t, &x0)).norm());
            }
        }
        assert!(worst < 1e-7, "{}: dense error {worst:e}", method.name());
        // Backward from the end returns to the start.
        let back = integrate(&mut sys, 20.0, &sol.y, 0.0, &opts, &mut [], None).unwrap();
        assert!((back.y - x0).norm() < 1e-8, "{}: backward error {:e}", method.name(), (back.y - x0).norm());
    }
}

/// The CRTBP Jacobi constant is an integral of Eq. (2.1).
#[test]
fn crtbp_jacobi_constant_is_conserved() {
    let c = Crtbp::default();
    let r = Vector3::new(c.moon_position_km().x + 1738.0 + 100.0, 0.0, 0.0);
    let v = Vector3::new(0.0, -2.56296, 0.0);
    let sol = propagate_state(
        &c,
        0.0,
        &v6(r, v),
        3.0 * 86400.0,
        &IntegratorOptions::adaptive(Method::Dop853, 1e-12),
        &mut [],
    )
    .unwrap();
    let c0 = c.jacobi_constant(&r, &v);
    let c1 =
        c.jacobi_constant(&Vector3::new(sol.y[0], sol.y[1], sol.y[2]), &Vector3::new(sol.y[3], sol.y[4], sol.y[5]));
    assert!(((c1 - c0) / c0).abs() < 1e-10, "ΔC/C = {:e}", (c1 - c0) / c0);
}

/// oracle 8 (docs/seed-notes.md) (seed-001 §3.2): for any x0 with x1 = φ_T(x0), φ_T(K x1) = K x0 for
/// K₁ = diag(1,−1,−1,−1,1,1) and K₂ = diag(1,−1,1,−1,1,−1). Tolerance 1e-6 km over 3 days.
#[test]
fn image_trajectory_theorem_holds_in_the_crtbp() {
    let c = Crtbp::default();
    let opts = IntegratorOptions::adaptive(Method::Dop853, 1e-12);
    let x0 = V6::from([250_000.0, 30_000.0, 12_000.0, 0.2, 0.6, -0.05]);
    let t = 3.0 * 86400.0;
    let x1 = propagate_state(&c, 0.0, &x0, t, &opts, &mut []).unwrap().y;
    for k in [[1.0, -1.0, -1.0, -1.0, 1.0, 1.0], [1.0, -1.0, 1.0, -1.0, 1.0, -1.0]] {
        let kx = |x: &V6| V6::from_fn(|i, _| k[i] * x[i]);
        let image = propagate_state(&c, 0.0, &kx(&x1), t, &opts, &mut []).unwrap().y;
        let err = (image - kx(&x0)).fixed_rows::<3>(0).norm();
        assert!(err < 1e-6, "image map {k:?}: {err:e} km");
    }
}

/// Perilune of a hyperbolic two-body flyby: time and radius from the closed form.
#[test]
fn perilune_event_on_a_hyperbolic_flyby_matches_the_closed_form() {
    let mu = GM_MOON_KM3_S2;
    let (rp, vinf) = (2000.0, 1.0);
    let a = -mu / (vinf * vinf);
    let e = 1.0 - rp / a;
    let nu0 = -f64::to_radians(120.0);
    let p = a * (1.0 - e * e);
    let r0 = p / (1.0 + e * nu0.cos());
    let pos = Vector3::new(r0 * nu0.cos(), r0 * nu0.sin(), 0.0);
    let vel = Vector3::new(-(mu / p).sqrt() * nu0.sin(), (mu / p).sqrt() * (e + nu0.cos()), 0.0);
    // Hyperbolic anomaly and time to periapsis.
    let f = 2.0 * (((e - 1.0) / (e + 1.0)).sqrt() * (nu0 / 2.0).tan()).atanh();
    let n = (mu / (-a).powi(3)).sqrt();
    let t_to_peri = -(e * f.sinh() - f) / n;
    let mut peri = Perilune { moon: MoonLocation::Origin, terminal: true };
    let mut evs: [&mut dyn EventFunction; 1] = [&mut peri];
    let sol = propagate_state(
        &TwoBody { gm_km3_s2: mu },
        0.0,
        &v6(pos, vel),
        10.0 * 86400.0,
        &IntegratorOptions::adaptive(Method::Dop853, 1e-12),
        &mut evs,
    )
    .unwrap();
    assert_eq!(sol.stopped_by_event, Some(0));
    let r_found = sol.y.fixed_rows::<3>(0).norm();
    assert!((sol.t_s - t_to_peri).abs() < 1e-6, "perilune at {} s, closed form {t_to_peri} s", sol.t_s);
    assert!((r_found - rp).abs() < 1e-6, "perilune radius {r_found} km");
}

/// seed-000's nominal departure (Eqs. 17–25): 300 km circular LEO coplanar with the Moon at
/// 2000-01-11 12:00 TDB, γ = 124.4°, ΔV = 3.1034 km/s tangential.
fn translunar_state() -> (f64, SVector<f64, 6>) {
    let de = KernelSet::embedded_de421();
    let orbit =
        CoplanarParkingOrbit::new(EpochTdb::parse("2000-01-11T12:00:00 TDB").unwrap(), 300.0, de.as_ref()).unwrap();
    let s = orbit.departure_state(3.1034, 124.4f64.to_radians(), 0.0).unwrap();
    (orbit.epoch.tdb_seconds(), s.to_vector6())
}

/// A translunar coast stops at perilune: d|r − r_M|²/dt = 0 there and the distance is a minimum.
#[test]
fn translunar_perilune_event_is_a_minimum_of_moon_distance() {
    let de = KernelSet::embedded_de421();
    let model = EphemerisGravity::earth_moon_sun(de.clone());
    let (t0, y0) = translunar_state();
    let mut peri = Perilune { moon: MoonLocation::Ephemeris(de.as_ref()), terminal: true };
    let mut soi = MoonDistance {
        moon: MoonLocation::Ephemeris(de.as_ref()),
        radius_km: 66_000.0,
        direction: Crossing::Falling,
        terminal: false,
        label: "soi".into(),
    };
    let mut evs: [&mut dyn EventFunction; 2] = [&mut peri, &mut soi];
    let (sol, traj) =
        propagate_state_recorded(&model, t0, &y0, t0 + 10.0 * 86400.0, &IntegratorOptions::default(), &mut evs)
            .unwrap();
    assert_eq!(sol.stopped_by_event, Some(0), "events: {:?}", sol.events.iter().map(|e| &e.name).collect::<Vec<_>>());
    let dist = |t: f64| {
        let y = traj.at(t).unwrap();
        let m = de.state(Body::Moon, Body::Earth, EpochTdb::from_tdb_seconds(t).unwrap()).unwrap().position_km;
        (Vector3::new(y[0], y[1], y[2]) - m).norm()
    };
    let rp = dist(sol.t_s);
    assert!(dist(sol.t_s - 60.0) > rp && dist(sol.t_s + 1.0) >= rp - 1e-6, "not a minimum");
    assert!(rp < 20_000.0, "flyby perilune {rp} km");
    // The SOI entry came first and lies on the sphere.
    let entry = &sol.events[0];
    assert_eq!(entry.name, "soi");
    let m = de.state(Body::Moon, Body::Earth, EpochTdb::from_tdb_seconds(entry.t_s).unwrap()).unwrap().position_km;
    assert!(((Vector3::new(entry.y[0], entry.y[1], entry.y[2]) - m).norm() - 66_000.0).abs() < 1e-5);
    eprintln!(
        "perilune {rp:.3} km after {:.3} d, {} steps, {} evaluations",
        (sol.t_s - t0) / 86400.0,
        sol.stats.accepted_steps,
        sol.stats.function_evaluations
    );
}

/// Φ from the variational equations equals central differences of propagated states
/// (Earth+Moon+Sun+J2–J4, one day from LEO after TLI).
#[test]
fn stm_matches_finite_differences_of_propagated_states() {
    let de = KernelSet::embedded_de421();
    let model = EphemerisGravity::earth_moon_sun(de).with_earth_zonal(ZonalHarmonics::earth_egm96());
    let (t0, y0) = translunar_state();
    let tf = t0 + 86400.0;
    let opts = IntegratorOptions::default();
    let (_, x_stm, phi) = propagate_with_stm(&model, t0, &y0, tf, &opts, &mut []).unwrap();
    let plain = propagate_state(&model, t0, &y0, tf, &opts, &mut []).unwrap();
    assert!((x_stm - plain.y).fixed_rows::<3>(0).norm() < 1e-4, "state with STM drifts from the plain propagation");
    for j in 0..6 {
        let h = if j < 3 { 1e-3 } else { 1e-6 };
        let mut dp = y0;
        let mut dm = y0;
        dp[j] += h;
        dm[j] -= h;
        let yp = propagate_state(&model, t0, &dp, tf, &opts, &mut []).unwrap().y;
        let ym = propagate_state(&model, t0, &dm, tf, &opts, &mut []).unwrap().y;
        let col = (yp - ym) / (2.0 * h);
        let rel = (phi.column(j) - col).norm() / col.norm();
        assert!(rel < 1e-5, "STM column {j}: relative error {rel:e}");
        // Error control on the six state components only: fewer steps, the STM still to 1e-5.
        let six = IntegratorOptions { error_control_components: Some(6), ..opts };
        let (_, _, phi6) = propagate_with_stm(&model, t0, &y0, tf, &six, &mut []).unwrap();
        let rel6 = (phi6.column(j) - col).norm() / col.norm();
        assert!(rel6 < 1e-5, "STM column {j} with state-only error control: relative error {rel6:e}");
    }
}

#[test]
fn plane_crossing_event_both_directions() {
    let c = Crtbp::default();
    let x0 = V6::from([c.moon_position_km().x + 1838.0, 0.0, 0.0, 0.0, -2.56296, 0.0]);
    let mut cross = PlaneCrossing {
        normal: Vector3::y(),
        point_km: Vector3::zeros(),
        direction: Crossing::Either,
        terminal: true,
        label: "x-axis".into(),
    };
    let mut evs: [&mut dyn EventFunction; 1] = [&mut cross];
    // Starting on the axis (g = 0) does not count; the next crossing does.
    let sol = propagate_state(&c, 0.0, &x0, 8.0 * 86400.0, &IntegratorOptions::default(), &mut evs).unwrap();
    assert_eq!(sol.stopped_by_event, Some(0));
    assert!(sol.y[1].abs() < 1e-6, "y at crossing {}", sol.y[1]);
    assert!(sol.t_s > 3600.0);
}

#[test]
fn bad_integrator_input_is_a_named_error() {
    let d = TwoBody { gm_km3_s2: 398600.0 };
    let y0 = V6::from([7000.0, 0.0, 0.0, 0.0, 7.5, 0.0]);
    let nan = V6::from([f64::NAN, 0.0, 0.0, 0.0, 7.5, 0.0]);
    assert!(matches!(
        propagate_state(&d, 0.0, &nan, 10.0, &IntegratorOptions::default(), &mut []),
        Err(IntegrationError::NonFiniteInput)
    ));
    let bad = IntegratorOptions { relative_tolerance: -1.0, ..IntegratorOptions::default() };
    assert!(matches!(propagate_state(&d, 0.0, &y0, 10.0, &bad, &mut []), Err(IntegrationError::InvalidOption(_))));
    let few = IntegratorOptions { max_steps: 3, ..IntegratorOptions::default() };
    assert!(matches!(
        propagate_state(&d, 0.0, &y0, 86400.0, &few, &mut []),
        Err(IntegrationError::TooManySteps { .. })
    ));
    // Out of ephemeris coverage mid-flight surfaces the ephemeris error.
    let m = EphemerisGravity::earth_moon_sun(KernelSet::embedded_de421());
    let t_late = EpochTdb::parse("2049-12-31T00:00:00 TDB").unwrap().tdb_seconds();
    let err =
        propagate_state(&m, t_late, &y0, t_late + 5.0 * 86400.0, &IntegratorOptions::default(), &mut []).unwrap_err();
    assert!(err.to_string().contains("outside the coverage"), "{err}");
}

/// With error control on the state only, a propagation carrying tangent vectors (or the STM)
/// takes the bare propagation's steps — initial step included — so its state is bit-identical
/// and its tangents are the exact derivatives of what the bare propagation computes; Φ·d from
/// the tangents equals the STM's Φ times d to round-off.
#[test]
fn tangents_ride_on_the_bare_propagations_steps() {
    use lunar_targeting::propagate::{
        IntegratorOptions, Method, propagate_state, propagate_with_stm, propagate_with_tangents,
    };
    let crtbp = Crtbp::default();
    let opts = IntegratorOptions {
        error_control_components: Some(6),
        absolute_tolerance: 1e-9,
        ..IntegratorOptions::adaptive(Method::Dop853, 1e-12)
    };
    let x0 = SVector::<f64, 6>::from([381_569.9, 0.0, 0.0, 0.0, -2.563, 0.0]);
    let d = [
        SVector::<f64, 6>::from([0.0, 0.0, 0.0, 0.0, -1.0, 0.0]),
        SVector::<f64, 6>::from([1.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
    ];
    let t = 2.5 * 86_400.0;
    let bare = propagate_state(&crtbp, 0.0, &x0, t, &opts, &mut []).unwrap();
    let (sol, x, tangents) = propagate_with_tangents::<18>(&crtbp, 0.0, &x0, &d, t, &opts, &mut []).unwrap();
    assert_eq!(x, bare.y);
    assert_eq!(sol.stats.accepted_steps, bare.stats.accepted_steps);
    let (_, xs, phi) = propagate_with_stm(&crtbp, 0.0, &x0, t, &opts, &mut []).unwrap();
    assert_eq!(xs, bare.y);
    for (tan, dir) in tangents.iter().zip(&d) {
        assert!((tan - phi * dir).norm() <= 1e-9 * (phi * dir).norm());
    }
}

/// `integrators --problem P --json` (issue 17's heyoka comparison, `benches/heyoka_compare.py`):
/// the problem's span and start, a reference far tighter than every row, and DOP853's error
/// falling with its tolerance (the table is measured, not assumed).
fn heyoka_comparison_json(problem: &str, span_days: f64, rows: usize) -> serde_json::Value {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lunar-target"))
        .args(["integrators", "--problem", problem, "--json", "--repeats", "1"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let p = &v["problem"];
    let days = (p["tf_s"].as_f64().unwrap() - p["t0_s"].as_f64().unwrap()) / 86_400.0;
    assert!((days - span_days).abs() < 1e-3, "{days} d");
    assert_eq!(p["state0"].as_array().unwrap().len(), 6);
    let uncertainty = v["reference"]["uncertainty_km"].as_f64().unwrap();
    let dop853: Vec<(f64, f64)> = v["rows"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["method"] == "dop853")
        .map(|r| (r["tolerance"].as_f64().unwrap(), r["position_error_km"].as_f64().unwrap()))
        .collect();
    assert_eq!(dop853.len(), rows);
    for w in dop853.windows(2) {
        assert!(w[1].1 < w[0].1, "error must fall with the tolerance: {dop853:?}");
    }
    assert!(uncertainty < 0.1 * dop853.last().unwrap().1, "reference ±{uncertainty} km");
    v
}

/// The CRTBP 0Ai free return, TLI to EEI (seed-001 §3.6: 5.714 d; 1e-8 … 1e-14).
#[test]
fn integrators_crtbp_free_return_json_is_a_measured_error_table() {
    heyoka_comparison_json("crtbp-free-return", 5.714, 7);
}

/// Seed-000's nominal coast, TLI to perilune (3.783 d; 1e-8 … 1e-13), with DE421's geocentric Moon and Sun
/// sampled over the span, ends included, for heyoka's fits: the samples are DE421's own.
#[test]
fn integrators_translunar_coast_json_carries_de421_samples_over_the_span() {
    let v = heyoka_comparison_json("translunar-coast", 3.783, 6);
    let samples = &v["problem"]["ephemeris_samples"];
    let times: Vec<f64> = samples["t_s"].as_array().unwrap().iter().map(|t| t.as_f64().unwrap()).collect();
    assert_eq!(times.len(), 401);
    assert_eq!(times[0], v["problem"]["t0_s"].as_f64().unwrap());
    assert_eq!(*times.last().unwrap(), v["problem"]["tf_s"].as_f64().unwrap());
    let de = KernelSet::embedded_de421();
    for k in [0, 200, 400] {
        let t = EpochTdb::from_tdb_seconds(times[k]).unwrap();
        for (name, body) in [("moon_km", Body::Moon), ("sun_km", Body::Sun)] {
            let want = de.state(body, Body::Earth, t).unwrap().position_km;
            let got: Vec<f64> = samples[name][k].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            // Our combined Moon + Sun evaluation against the generic SPK chain: 1 mm.
            assert!((Vector3::from_column_slice(&got) - want).norm() < 1e-6, "{name} at sample {k}");
        }
    }
}
