//! TLI targeting against seed-000 (Reed 2011): the nominal case and its second solution, the
//! J2–J4 sensitivity, the Figure 10–14 trends, a small Tables 1–4 grid, the onboard and
//! mid-course formulations, and bad input. Differences from the seed are explained in comments
//! and in docs/tli.md.

use lunar_targeting::astro::conic::KeplerPeriapsis;
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::astro::forces::{EphemerisGravity, ZonalHarmonics};
use lunar_targeting::astro::{EpochTdb, StateVector};
use lunar_targeting::mission::midcourse::{MidcourseProblem, solve_midcourse};
use lunar_targeting::mission::tli::*;
use lunar_targeting::propagate::{IntegratorOptions, propagate_state};
use lunar_targeting::solve::{CorrectorMethod, CorrectorOptions, JacobianSource, SolveControl, solve};
use nalgebra::{DVector, Vector3};

fn epoch(s: &str) -> EpochTdb {
    EpochTdb::parse(s).unwrap()
}

fn point_mass() -> Predictor {
    Predictor::new(EphemerisGravity::earth_moon_sun(KernelSet::embedded_de421()))
}

fn j2j4() -> Predictor {
    Predictor::new(
        EphemerisGravity::earth_moon_sun(KernelSet::embedded_de421()).with_earth_zonal(ZonalHarmonics::earth_egm96()),
    )
}

/// seed-000 nominal case: A = 300 km, 2000-01-11 12:00 (we take TDB; UTC moves γ by 0.02°).
fn nominal_orbit(p: &Predictor) -> CoplanarParkingOrbit {
    CoplanarParkingOrbit::new(epoch("2000-01-11T12:00:00 TDB"), 300.0, p.ephemeris()).unwrap()
}

fn nominal_targets() -> PeriluneTargets {
    PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None }
}

fn solve_from(p: &Predictor, guess: [f64; 2], method: CorrectorMethod) -> TliSolution {
    let options = SeedSolveOptions {
        corrector: CorrectorOptions {
            method,
            fd_step: if method == CorrectorMethod::Broyden { 1e-3 } else { 1e-6 },
            // The seed's correctors difference their Jacobians.
            jacobian: JacobianSource::FiniteDifference,
            ..Default::default()
        },
        initial_guess: Some(guess.to_vec()),
        ..Default::default()
    };
    solve_seed(p, &nominal_orbit(p), &nominal_targets(), SeedVariables::DvGamma, &options, &mut SolveControl::default())
        .unwrap()
}

/// seed-000 "Correctors": r_p = 2605.5 km, λ_p = 3° at ΔV ≈ 3.1034 km/s, γ ≈ 124.4°, and a second
/// solution at ΔV = 3.1158 km/s, γ = 136.9°. Started from the seed's values we converge to
/// (3.10409 km/s, 125.848°) and (3.15099 km/s, 137.170°), both back-side flybys (i ≈ 6.9°).
/// The seed's own (ΔV, γ) gives r_p ≈ 2100 km in our model. None of the assumptions the seed
/// leaves open moves γ by more than 0.8° (measured by examples/nominal_sensitivity.rs: UTC vs TDB
/// 0.02°, R_E 6371 vs 6378 km 0.02°, no Sun 0.2°, ode45-like tolerance 0.00°, analytic
/// ephemeris 0.8°); we have not found the cause of the 1.45° difference in γ.
#[test]
fn nominal_case_and_second_solution() {
    let p = point_mass();
    let first = solve_from(&p, [3.1034, 124.4], CorrectorMethod::Dogleg);
    assert!(first.converged);
    assert!((first.perilune.radius_km - 2605.5).abs() <= 1e-3 && (first.perilune.latitude_deg - 3.0).abs() <= 1e-3);
    assert!((first.variables.dv_km_s - 3.10409).abs() < 2e-5, "ΔV {}", first.variables.dv_km_s);
    let g1 = first.variables.phase_angle_deg.unwrap();
    assert!((g1 - 125.848).abs() < 0.01, "γ {g1}");
    // Within 1 m/s and 1.5° of the seed.
    assert!((first.variables.dv_km_s - 3.1034).abs() < 0.001 && (g1 - 124.4).abs() < 1.5);
    assert_eq!(first.branch, FlybyBranch::BackSide);

    let second = solve_from(&p, [3.1158, 136.9], CorrectorMethod::Dogleg);
    assert!(second.converged);
    let g2 = second.variables.phase_angle_deg.unwrap();
    assert!((second.variables.dv_km_s - 3.15099).abs() < 1e-4 && (g2 - 137.170).abs() < 0.01, "{:?}", second.variables);
    assert!((g2 - 136.9).abs() < 0.5, "second solution's γ within 0.5° of the seed");
    assert!((second.variables.dv_km_s - first.variables.dv_km_s).abs() > 0.02, "a distinct solution");
    // The burn is tangential (φ = 0): all of ΔV along V̂.
    let vnc = first.burn.dv_vnc_km_s;
    assert!((vnc.x - first.variables.dv_km_s).abs() < 1e-12 && vnc.y.abs() < 1e-12 && vnc.z.abs() < 1e-12);
}

/// The automatic guess (Hohmann estimate, Eq. 47, and a γ scan) needs no user guess.
#[test]
fn automatic_guess_finds_the_nominal_solution() {
    let p = point_mass();
    let orbit = nominal_orbit(&p);
    // Eq. (47): ≈ 3.1 km/s for 300 km.
    assert!((orbit.hohmann_dv_km_s() - 3.108).abs() < 0.005, "{}", orbit.hohmann_dv_km_s());
    let s = solve_seed(
        &p,
        &orbit,
        &nominal_targets(),
        SeedVariables::DvGamma,
        &SeedSolveOptions::default(),
        &mut SolveControl::default(),
    )
    .unwrap();
    assert!(s.converged);
    assert!(
        (s.variables.dv_km_s - 3.10409).abs() < 2e-5 && (s.variables.phase_angle_deg.unwrap() - 125.848).abs() < 0.01
    );
}

/// seed-000: flying the point-mass solution with J2–J4 moves the perilune to 7910 km and 5.56°.
/// We see 5300+ km and several degrees (our solution and constants differ; the sign and size
/// agree). Solving coplanar with J2–J4 has no solution: the latitude band along the r_p contour
/// excludes 3°, and the error says so; the onboard formulation's yaw reaches the targets.
#[test]
fn oblateness_moves_the_perilune_and_the_out_of_plane_angle_recovers_it() {
    let pm = point_mass();
    let first = solve_from(&pm, [3.1034, 124.4], CorrectorMethod::Dogleg);
    let with_j2 = j2j4();
    let flown = with_j2.predict(first.burn.ignition_epoch, &first.burn.post_burn_state()).unwrap();
    eprintln!("point-mass solution under J2-J4: r_p {:.1} km, latitude {:.3}°", flown.radius_km, flown.latitude_deg);
    assert!(flown.radius_km - 2605.5 > 3000.0, "r_p {}", flown.radius_km);
    assert!((flown.latitude_deg - 3.0).abs() > 0.5, "latitude {}", flown.latitude_deg);

    let orbit = nominal_orbit(&with_j2);
    let err = solve_seed(
        &with_j2,
        &orbit,
        &nominal_targets(),
        SeedVariables::DvGamma,
        &SeedSolveOptions::default(),
        &mut SolveControl::default(),
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(msg.contains("outside the bands") && msg.contains("out-of-plane"), "{msg}");

    let mut onboard =
        OnboardTliProblem::new(&with_j2, first.burn.ignition_epoch, first.burn.pre_burn_state, nominal_targets())
            .unwrap();
    let guess = [0.0, first.variables.dv_km_s, 0.0, 0.0];
    let s = solve_onboard(&mut onboard, guess, &CorrectorOptions::default(), &mut SolveControl::default()).unwrap();
    assert!(s.converged, "{:?}", s.termination);
    assert!((s.perilune.radius_km - 2605.5).abs() <= 1e-3 && (s.perilune.latitude_deg - 3.0).abs() <= 1e-3);
    assert!(s.variables.yaw_deg.unwrap().abs() > 0.1, "needs the out-of-plane angle");
}

/// Onboard formulation from a parking-orbit nav state with no guess, all three targets.
#[test]
fn onboard_targeting_from_a_nav_state_with_three_targets() {
    let p = point_mass();
    let first = solve_from(&p, [3.1034, 124.4], CorrectorMethod::Dogleg);
    // Start a quarter orbit earlier on the parking orbit.
    let pre = first.burn.pre_burn_state;
    let back = propagate_state(
        &p.dynamics,
        first.burn.ignition_epoch.tdb_seconds(),
        &pre.to_vector6(),
        first.burn.ignition_epoch.tdb_seconds() - 1400.0,
        &IntegratorOptions::default(),
        &mut [],
    )
    .unwrap();
    let nav = StateVector::from_slice(back.y.as_slice());
    let targets = PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: Some(7.5) };
    let mut problem = OnboardTliProblem::new(&p, EpochTdb::from_tdb_seconds(back.t_s).unwrap(), nav, targets).unwrap();
    // No guess: the automatic one's starts, direct transfers only (`solve_onboard_automatic`).
    // Three targets converge slowly from there (96 dogleg iterations; with 50 the direct
    // transfer is not reached, and the old unfiltered guess converged on a loop past apogee
    // instead): a known weak spot of the three-target onboard problem, hence the budget.
    let opts = CorrectorOptions { max_iterations: 300, max_evaluations: 3000, ..CorrectorOptions::default() };
    let s = solve_onboard_automatic(&mut problem, &opts, &mut SolveControl::default()).unwrap();
    assert!(s.converged, "{:?}", s.termination);
    assert!((s.perilune.inclination_deg - 7.5).abs() <= 1e-3);
    assert!(
        s.perilune.time_of_flight_s <= 6.0 * 86_400.0,
        "a direct transfer, {} d",
        s.perilune.time_of_flight_s / 86_400.0
    );
    assert!(s.variables.ignition_delay_s.unwrap() > 0.0);
}

/// Mid-course: a day after the point-mass TLI, flown under J2–J4, the ΔV that restores the targets
/// (minimum-norm for two targets and three ΔV components).
#[test]
fn midcourse_correction_restores_the_perilune_targets() {
    let pm = point_mass();
    let first = solve_from(&pm, [3.1034, 124.4], CorrectorMethod::Dogleg);
    let truth = j2j4();
    let t0 = first.burn.ignition_epoch.tdb_seconds();
    let coast = propagate_state(
        &truth.dynamics,
        t0,
        &first.burn.post_burn_state().to_vector6(),
        t0 + 86400.0,
        &IntegratorOptions::default(),
        &mut [],
    )
    .unwrap();
    let mut problem = MidcourseProblem::new(
        &truth,
        EpochTdb::from_tdb_seconds(coast.t_s).unwrap(),
        StateVector::from_slice(coast.y.as_slice()),
        nominal_targets(),
    )
    .unwrap();
    let s = solve_midcourse(
        &mut problem,
        &CorrectorOptions { method: CorrectorMethod::GaussNewton, ..Default::default() },
        &mut SolveControl::default(),
    )
    .unwrap();
    assert!(s.converged, "{:?}", s.termination);
    let dv_m_s = s.burn.dv_icrf_km_s.norm() * 1000.0;
    eprintln!("mid-course ΔV {dv_m_s:.3} m/s after {} propagations", s.propagations);
    assert!(dv_m_s > 0.1 && dv_m_s < 50.0, "{dv_m_s} m/s");
}

/// seed-000 Figs. 10 and 12 (departure at lunar perigee, 2000-01-19 23:00 UTC): closest approach
/// below 50 000 km only for γ between ≈ 100° and 144°, and flyby inclinations ≈ 6.8° (back side)
/// and 173.2° (front side) either side of the impact line.
#[test]
fn figure_10_to_13_trends() {
    let p = point_mass();
    let orbit = CoplanarParkingOrbit::new(epoch("2000-01-19T23:00:00 UTC"), 300.0, p.ephemeris()).unwrap();
    let problem = SeedTliProblem::new(&p, orbit, nominal_targets(), SeedVariables::DvGamma).unwrap();
    let (mut g_lo, mut g_hi) = (f64::INFINITY, f64::NEG_INFINITY);
    let (mut back, mut front) = (Vec::new(), Vec::new());
    for dv in [3.05, 3.1, 3.15, 3.2] {
        for g in (70..=200).step_by(2) {
            let x = DVector::from_vec(vec![dv, f64::from(g).to_radians()]);
            if let Ok(pr) = problem.predict(&x) {
                if pr.radius_km < 50_000.0 {
                    g_lo = g_lo.min(f64::from(g));
                    g_hi = g_hi.max(f64::from(g));
                }
                if pr.radius_km > 10_000.0 && pr.radius_km < 50_000.0 {
                    if pr.inclination_deg < 90.0 {
                        back.push(pr.inclination_deg)
                    } else {
                        front.push(pr.inclination_deg)
                    }
                }
            }
        }
    }
    eprintln!("close-approach band γ {g_lo}..{g_hi}°; back-side inclinations {back:?}; front-side {front:?}");
    assert!((g_lo - 100.0).abs() <= 6.0 && (g_hi - 144.0).abs() <= 6.0, "band {g_lo}..{g_hi}");
    assert!(!back.is_empty() && back.iter().all(|i| (i - 6.8).abs() < 0.6), "{back:?}");
    assert!(!front.is_empty() && front.iter().all(|i| (i - 173.2).abs() < 0.6), "{front:?}");
}

/// Tables 1–4 in miniature, from the ±0.1 % corners of the (ΔV, γ) guess (default FD step
/// 1e-6): Levenberg–Marquardt and the dogleg converge from all four to the nominal solution;
/// Broyden and Gauss–Newton from at least two. `lunar-target tli-tables` runs the full grids.
#[test]
fn tables_1_to_4_corners_converge_for_every_corrector() {
    let p = point_mass();
    let orbit = nominal_orbit(&p);
    let targets = nominal_targets();
    let mut problem = SeedTliProblem::new(&p, orbit, targets.clone(), SeedVariables::DvGamma).unwrap();
    let tol = targets.tolerances(&problem.scaling);
    // Deviations about our nominal solution, as the seed's grid is about its own.
    let (dv0, g0) = (3.104093, 125.8484f64.to_radians());
    for method in CorrectorMethod::ALL {
        let opts = CorrectorOptions { method, jacobian: JacobianSource::FiniteDifference, ..Default::default() };
        let mut converged = 0;
        for (ddv, dg) in [(-0.001, -0.001), (0.001, 0.001), (-0.001, 0.001), (0.001, -0.001)] {
            let x0 = DVector::from_vec(vec![dv0 * (1.0 + ddv), g0 * (1.0 + dg)]);
            let r = solve(&mut problem, &x0, &tol, &opts, &mut SolveControl::default()).unwrap();
            let at_nominal = (r.x[0] - dv0).abs() < 1e-5 && (r.x[1] - g0).abs() < 1e-5;
            let at_second = (r.x[0] - 3.15099).abs() < 1e-4 && (r.x[1].to_degrees() - 137.1705).abs() < 1e-3;
            if matches!(method, CorrectorMethod::Broyden | CorrectorMethod::GaussNewton) {
                // As in the seed, Broyden and Gauss–Newton do not converge from every corner
                // (Tables 1–2 have NC cells; Gauss–Newton fails along the −0.1 % ΔV row in
                // both); those that converge land on one of the two known solutions.
                if r.converged() {
                    converged += 1;
                    assert!(at_nominal || at_second, "broyden went elsewhere: {} {}", r.x[0], r.x[1].to_degrees());
                }
            } else {
                assert!(r.converged(), "{} from ({ddv}, {dg}): {:?}", method.name(), r.termination);
                assert!(at_nominal, "{} went elsewhere: {} {}", method.name(), r.x[0], r.x[1].to_degrees());
                converged += 1;
            }
        }
        assert!(converged >= 2, "{}: {converged} of 4 corners", method.name());
    }
}

/// Eqs. (42)–(44): the conic periapsis of a two-body state is exact for a two-body orbit, and the
/// sphere-of-influence shortcut underestimates the true r_p, less so for smaller spheres (Fig. 9).
#[test]
fn sphere_of_influence_shortcut_error_shrinks_with_the_sphere() {
    let mu: f64 = 4902.800076;
    let (rp, e): (f64, f64) = (2000.0, 1.3);
    let (r, v) = (Vector3::new(rp, 0.0, 0.0), Vector3::new(0.0, (mu * (1.0 + e) / rp).sqrt(), 0.0));
    let k = KeplerPeriapsis::from_state(mu, &r, &v);
    assert!((k.radius_km - rp).abs() < 1e-9 && (k.eccentricity - e).abs() < 1e-12);

    let p = point_mass();
    let first = solve_from(&p, [3.1034, 124.4], CorrectorMethod::Dogleg);
    let truth = first.perilune.radius_km;
    let mut previous = f64::INFINITY;
    for radius in [66_000.0, 40_000.0, 20_000.0] {
        let mut shortcut = point_mass();
        shortcut.method = PeriluneMethod::SphereOfInfluence { radius_km: radius };
        let est = shortcut.predict(first.burn.ignition_epoch, &first.burn.post_burn_state()).unwrap();
        let err = (est.radius_km - truth).abs();
        eprintln!("sphere {radius} km: Kepler r_p {:.1} km (true {truth:.1})", est.radius_km);
        assert!(err < previous, "error must shrink with the sphere");
        previous = err;
    }
}

#[test]
fn bad_input_gets_a_named_error() {
    let p = point_mass();
    let e = |r: Result<CoplanarParkingOrbit, TliError>| r.unwrap_err().to_string();
    assert!(
        e(CoplanarParkingOrbit::new(epoch("2000-01-11T12:00:00 TDB"), f64::NAN, p.ephemeris()))
            .contains("parking_altitude_km")
    );
    assert!(
        e(CoplanarParkingOrbit::new(epoch("2000-01-11T12:00:00 TDB"), -5.0, p.ephemeris()))
            .contains("parking_altitude_km")
    );
    assert!(
        e(CoplanarParkingOrbit::new(epoch("2060-01-01T00:00:00 TDB"), 300.0, p.ephemeris()))
            .contains("outside the coverage")
    );
    let orbit = nominal_orbit(&p);
    let bad = |t: PeriluneTargets| {
        SeedTliProblem::new(&p, orbit.clone(), t, SeedVariables::DvGamma).err().unwrap().to_string()
    };
    assert!(
        bad(PeriluneTargets { radius_km: Some(1000.0), latitude_deg: Some(3.0), inclination_deg: None })
            .contains("below the lunar surface")
    );
    assert!(
        bad(PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(95.0), inclination_deg: None })
            .contains("perilune_latitude_deg")
    );
    assert!(
        bad(PeriluneTargets { radius_km: Some(f64::NAN), latitude_deg: None, inclination_deg: None })
            .contains("perilune_radius_km")
    );
    assert!(
        bad(PeriluneTargets { radius_km: None, latitude_deg: None, inclination_deg: None }).contains("at least one")
    );
    let t = nominal_targets();
    let inside = StateVector::new(Vector3::new(3000.0, 0.0, 0.0), Vector3::new(0.0, 7.0, 0.0));
    assert!(
        OnboardTliProblem::new(&p, orbit.epoch, inside, t.clone())
            .err()
            .unwrap()
            .to_string()
            .contains("inside the Earth")
    );
    let hyperbolic = StateVector::new(Vector3::new(7000.0, 0.0, 0.0), Vector3::new(0.0, 11.5, 0.0));
    assert!(
        OnboardTliProblem::new(&p, orbit.epoch, hyperbolic, t.clone())
            .err()
            .unwrap()
            .to_string()
            .contains("hyperbolic")
    );
    let nan = StateVector::new(Vector3::new(f64::NAN, 0.0, 0.0), Vector3::new(0.0, 7.0, 0.0));
    assert!(OnboardTliProblem::new(&p, orbit.epoch, nan, t).err().unwrap().to_string().contains("not finite"));
    // A target no coplanar trajectory reaches (latitude 30° is beyond the ±7° band).
    let far = PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(30.0), inclination_deg: None };
    let err = solve_seed(
        &p,
        &orbit,
        &far,
        SeedVariables::DvGamma,
        &SeedSolveOptions::default(),
        &mut SolveControl::default(),
    )
    .unwrap_err();
    assert!(err.to_string().contains("latitude 30° is outside"), "{err}");
}

/// The STM Jacobian of the seed problem (variational equations + perilune-time shift + ME
/// rotation rate) equals central differences of the residuals; solving with it converges.
#[test]
fn stm_jacobian_matches_finite_differences_and_solves() {
    use lunar_targeting::solve::{JacobianSource, ResidualProblem};
    let p = point_mass();
    let targets = PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: Some(7.0) };
    let mut problem = SeedTliProblem::new(&p, nominal_orbit(&p), targets.clone(), SeedVariables::DvGammaPhi).unwrap();
    let x = DVector::from_vec(vec![3.1045, 125.7f64.to_radians(), 0.3f64.to_radians()]);
    let (f, j) = problem.residuals_and_jacobian(&x).unwrap().unwrap();
    let f_plain = problem.residuals(&x).unwrap();
    assert!((&f - &f_plain).norm() < 1e-6 * f.norm().max(1.0), "STM and plain propagations disagree");
    for k in 0..3 {
        let h = 1e-7;
        let mut xp = x.clone();
        let mut xm = x.clone();
        xp[k] += h;
        xm[k] -= h;
        let col = (problem.residuals(&xp).unwrap() - problem.residuals(&xm).unwrap()) / (2.0 * h);
        let rel = (j.column(k) - &col).norm() / col.norm();
        assert!(rel < 1e-4, "column {k}: STM {:?} vs FD {:?} (relative {rel:e})", j.column(k), col);
    }
    let mut square = SeedTliProblem::new(&p, nominal_orbit(&p), nominal_targets(), SeedVariables::DvGamma).unwrap();
    let tol = nominal_targets().tolerances(&square.scaling);
    let x0 = DVector::from_vec(vec![3.104093 * 1.001, 125.8484f64.to_radians() * 0.999]);
    let opts =
        CorrectorOptions { method: CorrectorMethod::Dogleg, jacobian: JacobianSource::Analytic, ..Default::default() };
    let r = solve(&mut square, &x0, &tol, &opts, &mut SolveControl::default()).unwrap();
    assert!(r.converged(), "{:?}", r.termination);
    assert!((r.x[0] - 3.104093).abs() < 1e-5);
}

/// The onboard formulation's STM Jacobian (issue 17): no propagation of the coast, the delay's
/// column dy₀/dτ − f(t_ig, y₀) with the prediction's start moving with the ignition, ΔV, pitch
/// and yaw in closed form. It equals central differences of the residuals, at a delay where the
/// coast is flown (600 s) and at the nav epoch itself.
#[test]
fn onboard_stm_jacobian_matches_finite_differences() {
    use lunar_targeting::solve::ResidualProblem;
    let p = point_mass();
    let first = solve_from(&p, [3.1034, 124.4], CorrectorMethod::Dogleg);
    let nav = first.burn.pre_burn_state;
    let targets = PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: Some(7.0) };
    let mut problem = OnboardTliProblem::new(&p, first.burn.ignition_epoch, nav, targets).unwrap();
    let scale = problem.departure.delay_scale_s;
    for delay_s in [600.0, 0.0] {
        let x = DVector::from_vec(vec![delay_s / scale, 3.1045, 0.2f64.to_radians(), -0.1f64.to_radians()]);
        let (f, j) = problem.residuals_and_jacobian(&x).expect("a sensitivity").unwrap();
        assert!((&f - problem.residuals(&x).unwrap()).norm() < 1e-9 * f.norm().max(1.0));
        for k in 0..4 {
            let h = 1e-6;
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[k] += h;
            xm[k] -= h;
            let col = (problem.residuals(&xp).unwrap() - problem.residuals(&xm).unwrap()) / (2.0 * h);
            let rel = (j.column(k) - &col).norm() / col.norm();
            assert!(rel < 1e-4, "delay {delay_s} s, column {k}: STM {:?} vs FD {:?} ({rel:e})", j.column(k), col);
        }
    }
}

/// Coarse iterations, fine answer (issue 17): from the seed's guess the corrector iterates at
/// 1e-9 and finishes at the predictor's 1e-12. The answer is a full-accuracy evaluation (flown
/// again from its burn it has the same perilune), within the 1 m / 0.001° targets, and it costs
/// fewer force evaluations than the single-stage solve; the iteration budget covers both stages.
#[test]
fn coarse_iterations_give_a_full_accuracy_answer_for_less_work() {
    let staged = point_mass();
    let single = Predictor { early_iteration_tolerance: None, ..staged.clone() };
    let solve_with = |p: &Predictor, max_iterations: usize| {
        let options = SeedSolveOptions {
            corrector: CorrectorOptions { max_iterations, ..CorrectorOptions::default() },
            initial_guess: Some(vec![3.1034, 124.4]),
            ..Default::default()
        };
        solve_seed(
            p,
            &nominal_orbit(p),
            &nominal_targets(),
            SeedVariables::DvGamma,
            &options,
            &mut SolveControl::default(),
        )
        .unwrap()
    };
    let (a, b) = (solve_with(&staged, 50), solve_with(&single, 50));
    assert!(a.converged && b.converged);
    assert!(a.coarse_propagations > 0 && a.coarse_propagations < a.propagations, "{a:?}");
    assert_eq!(b.coarse_propagations, 0);
    assert!(a.force_evaluations < b.force_evaluations, "{} vs {}", a.force_evaluations, b.force_evaluations);
    let again = staged.predict(a.burn.ignition_epoch, &a.burn.post_burn_state()).unwrap();
    assert!((again.radius_km - a.perilune.radius_km).abs() < 1e-4, "{} vs {}", again.radius_km, a.perilune.radius_km);
    assert!((a.perilune.radius_km - 2605.5).abs() <= 1e-3 && (a.perilune.latitude_deg - 3.0).abs() <= 1e-3);
    // Seven iterations are needed; with a budget of three neither stage may spend more.
    let short = solve_with(&staged, 3);
    assert!(!short.converged && short.iterations <= 3, "{} iterations", short.iterations);
}

/// A targeter working from a live nav state never commands a burn in the past (issue seen on
/// the J2–J4 onboard example of docs/tli.md: the least-change solution ignited 8.3 s before the nav epoch).
/// The ignition is pinned at the earliest allowed time and the rest re-solved, with a note;
/// with a lead time of 120 s the burn is at least 120 s out.
#[test]
fn onboard_ignition_is_never_before_the_nav_epoch() {
    let p = j2j4();
    let nav = StateVector::new(
        Vector3::new(-5251.455741, -3987.131257, -1059.481657),
        Vector3::new(4.735773159, -5.579852126, -2.474889780),
    );
    let epoch = epoch("2000-01-11T12:00:00 TDB");
    for lead in [0.0, 120.0] {
        let mut problem = OnboardTliProblem::new(&p, epoch, nav, nominal_targets()).unwrap();
        problem.departure.min_lead_s = lead;
        let guess = onboard_initial_guess(&problem).unwrap();
        let s = solve_onboard(&mut problem, guess, &CorrectorOptions::default(), &mut SolveControl::default()).unwrap();
        assert!(s.converged, "{:?}", s.termination);
        let delay = s.variables.ignition_delay_s.unwrap();
        assert!(delay >= lead, "ignition {delay} s after the nav epoch, lead {lead} s");
        assert!(s.burn.ignition_epoch.tdb_seconds() >= epoch.tdb_seconds() + lead);
        assert!((s.perilune.radius_km - 2605.5).abs() <= 1e-3 && (s.perilune.latitude_deg - 3.0).abs() <= 1e-3);
        // Without a lead the least-change solution is 8.3 s early: the move is reported.
        assert!(lead > 0.0 || s.notes.iter().any(|n| n.contains("pinned")), "{:?}", s.notes);
    }
    let mut problem = OnboardTliProblem::new(&p, epoch, nav, nominal_targets()).unwrap();
    problem.departure.min_lead_s = -1.0;
    let err =
        solve_onboard(&mut problem, [0.0, 3.1, 0.0, 0.0], &CorrectorOptions::default(), &mut SolveControl::default());
    assert!(matches!(err, Err(TliError::InvalidInput { field: "min_lead_s", .. })));
}

/// `branch: FrontSide` never returns a back-side flyby in its place. For the nominal targets
/// no coplanar front-side direct transfer exists (the front-side band along the r_p contour is
/// −6.7° .. −5.8°), so the answer is a named error that says so; at latitude −6° the front
/// side is reached.
#[test]
fn the_requested_branch_or_a_named_error() {
    let p = point_mass();
    let orbit = nominal_orbit(&p);
    let front = SeedSolveOptions { branch: Some(FlybyBranch::FrontSide), ..SeedSolveOptions::default() };
    let err = solve_seed(&p, &orbit, &nominal_targets(), SeedVariables::DvGamma, &front, &mut SolveControl::default())
        .unwrap_err();
    match &err {
        TliError::BranchNotFound { requested: FlybyBranch::FrontSide, found, reason } => {
            assert!(found.contains(&FlybyBranch::BackSide), "{found:?}");
            assert!(reason.contains("front-side") && reason.contains("outside"), "{reason}");
        }
        other => panic!("{other}"),
    }
    let south = PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(-6.0), inclination_deg: None };
    let s = solve_seed(&p, &orbit, &south, SeedVariables::DvGamma, &front, &mut SolveControl::default()).unwrap();
    assert!(s.converged && s.branch == FlybyBranch::FrontSide, "{:?} {:?}", s.termination, s.branch);
    assert!((s.perilune.latitude_deg + 6.0).abs() <= 1e-3);
}

/// CLI friction: a negative altitude reaches the typed validation (not clap's "unexpected
/// argument"); `--method` lists its values in `--help`; an epoch may be TDB seconds; a guess of
/// 30 km/s is refused at once instead of being flown.
#[test]
fn cli_negative_numbers_methods_epochs_and_bounded_guesses() {
    use std::process::Command;
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let run = |args: &[&str]| Command::new(bin).args(args).output().unwrap();
    let base = ["tli", "--epoch", "864000", "--rp-km", "2605.5", "--lat-deg", "3"];
    let neg = run(&[&base[..], &["--altitude-km", "-100"]].concat());
    assert_eq!(neg.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&neg.stderr).contains("parking_altitude_km"),
        "{}",
        String::from_utf8_lossy(&neg.stderr)
    );
    let help = run(&["tli", "--help"]);
    assert!(
        String::from_utf8_lossy(&help.stdout).contains("broyden, gauss-newton, levenberg-marquardt, dogleg, hybrid")
    );
    let ok = run(&[&base[..], &["--altitude-km", "300", "--json"]].concat());
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).unwrap();
    assert!((v["burn"]["ignition_epoch"]["tdb_s_past_j2000"].as_f64().unwrap() - 864_000.0).abs() < 1e-9);
    // Issue 17: the solve's own time in --json (the CLI's wall clock; never asserted as a speed).
    assert!(v["solve_time_s"].as_f64().is_some_and(|t| t > 0.0), "{v}");
    let wild = run(&[&base[..], &["--altitude-km", "300", "--guess", "30,125"]].concat());
    assert_eq!(wild.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&wild.stderr).contains("initial_guess"));
}

/// From docs/tli.md's nav state (point masses) with no guess, the direct transfer: earliest
/// ignition (within a minute of the nav epoch), a flight within the 6-day window (it was a
/// 9.56-day loop at +1131 s), the targets met; alternatives, if any, ignite no earlier.
#[test]
fn onboard_automatic_guess_takes_the_direct_transfer() {
    use lunar_targeting::{OnboardTli, Targeter};
    let targeter = Targeter::embedded_de421();
    let problem = OnboardTli {
        model: lunar_targeting::ForceModel::PointMass,
        nav_epoch: epoch("2000-01-11T12:00:00 TDB"),
        nav_state: StateVector::new(
            Vector3::new(-5251.455741, -3987.131257, -1059.481657),
            Vector3::new(4.735773159, -5.579852126, -2.474889780),
        ),
        targets: nominal_targets(),
        corrector: CorrectorOptions::default(),
        initial_guess: None,
    };
    let s = targeter.onboard_tli(&problem, &mut SolveControl::default()).unwrap();
    assert!(s.converged);
    let delay = s.variables.ignition_delay_s.unwrap();
    assert!((0.0..60.0).contains(&delay), "ignition +{delay} s");
    assert!(s.perilune.time_of_flight_s < 4.0 * 86_400.0, "{} d", s.perilune.time_of_flight_s / 86_400.0);
    assert!((s.perilune.radius_km - 2605.5).abs() <= 1e-3 && (s.perilune.latitude_deg - 3.0).abs() <= 1e-3);
    assert!(s.alternatives.iter().all(|a| a.ignition_delay_s >= delay && a.time_of_flight_s <= 6.0 * 86_400.0));
}

/// Issue 17 item 4: three targets over the seed formulation's two variables (ΔV, γ) are refused
/// by name, before any propagation, instead of ending in "no trajectory reaches the targets".
#[test]
fn three_targets_over_two_variables_are_refused_as_over_determined() {
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let out = std::process::Command::new(bin)
        .args(["tli", "--epoch", "864000", "--altitude-km", "300", "--rp-km", "2605.5", "--lat-deg", "3"])
        .args(["--inc-deg", "6.9806"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("targets: 3 targets over-determine the 2 variables"), "{err}");
}

/// A coplanar request whose latitude no coplanar departure reaches, as a user typed it (issue
/// 34): `tli --epoch "2024-02-14T18:00:00 TDB" --altitude-km 185 --rp-km 2237.4 --lat-deg 0`.
/// It used to answer "step size underflow … too stiff or singular" (one start's corrector
/// stopped on a flight grazing a singularity, and that stopped the whole search); it answers
/// what it does for the other unreachable targets: the latitude bands along the r_p contour.
/// An independent contour search found −6.09° … −4.86° and 2.51° … 4.50°; ours are −6.086° …
/// −4.858° and 2.505° … 4.694°. Three edges agree to 0.01°; the front side's upper edge is
/// 0.19° above the independent one's, not investigated (the bound here is 0.25°).
#[test]
fn an_unreachable_coplanar_latitude_is_named_not_a_step_size_underflow() {
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let args =
        ["tli", "--epoch", "2024-02-14T18:00:00 TDB", "--altitude-km", "185", "--rp-km", "2237.4", "--lat-deg", "0"];
    let out = std::process::Command::new(bin).args(args).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no trajectory reaches the targets") && err.contains("outside the bands"), "{err}");
    assert!(!err.contains("step size underflow"), "{err}");
    let bands: Vec<f64> = err
        .split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-'))
        .filter_map(|w| w.parse::<f64>().ok())
        .filter(|v| v.abs() < 10.0 && *v != 0.0)
        .collect();
    for (got, want) in bands.iter().zip([-6.09, -4.86, 2.51, 4.50]) {
        assert!((got - want).abs() < 0.25, "band edge {got}° against the independent search's {want}° ({err})");
    }
    assert_eq!(bands.len(), 4, "{err}");
}
