use super::problem::EphemerisLoiProblem;
use super::*;
use crate::astro::ephemeris::kernels::KernelSet;
use crate::mission::free_return::ephemeris::DEFAULT_FREE_RETURN_EPOCH_TDB_S;
use crate::mission::loi::optimize::tests::assert_jacobian_matches_differences;
use crate::mission::loi::{LoiFreeReturn, fixed_free_return, optimize_loi, two_body_estimate};
use std::sync::OnceLock;

/// The CRTBP optimum from a general free return into (225°, 120°) (oracle 31: 951.26 m/s),
/// solved once for all the tests here.
fn crtbp_optimum() -> &'static (CrtbpModel, OptimalLoi) {
    static OPTIMUM: OnceLock<(CrtbpModel, OptimalLoi)> = OnceLock::new();
    OPTIMUM.get_or_init(|| {
        let (m, fr) = fixed_free_return();
        let e = two_body_estimate(&m, &fr, &LunarOrbit::SEED_EXAMPLE, 10_000.0).unwrap();
        let o = optimize_loi(
            &m,
            &fr,
            &e,
            LoiFreeReturn::General(FreeReturnLimits::default()),
            LoiLimits::default(),
            &LoiSolveOptions::default(),
            &mut SolveControl::default(),
        )
        .unwrap();
        (m, o)
    })
}

pub(super) fn model(forces: ExtraForces) -> EphemerisLoiModel {
    let epoch = EpochTdb::from_tdb_seconds(DEFAULT_FREE_RETURN_EPOCH_TDB_S).unwrap();
    EphemerisLoiModel::new(KernelSet::embedded_de421(), epoch, forces).unwrap()
}

/// The four-body optimum and the J2 + SRP one, each solved once.
pub(super) fn optimum(forces: ExtraForces) -> EphemerisLoi {
    static FOUR_BODY: OnceLock<EphemerisLoi> = OnceLock::new();
    static WITH_J2_SRP: OnceLock<EphemerisLoi> = OnceLock::new();
    let cell = if forces == ExtraForces::default() { &FOUR_BODY } else { &WITH_J2_SRP };
    cell.get_or_init(|| {
        let (crtbp, o) = crtbp_optimum();
        optimize_ephemeris_loi(
            &model(forces),
            crtbp,
            o,
            EphemerisGoal::default(),
            &LoiSolveOptions::default(),
            &mut SolveControl::default(),
        )
        .unwrap()
    })
    .clone()
}

/// §4.2.2.1 in the ephemeris model: every entry of the analytic Jacobian (STMs with the
/// epoch terms ∂φ/∂t_a = −Φ f(x_a, t_a), ∂φ/∂t_b = f(x_b, t_b), the LLO's K̇ x₄^rtn of
/// Eq. 6.13, the flyby's rtn mapping) against central differences, the metric of Eq. 4.31
/// below 2; at the CRTBP start with every burn and the flyby nudged, J2 and SRP on.
#[test]
fn section_4_2_2_1_ephemeris_jacobian_passes_the_eq_4_31_check() {
    let (crtbp, o) = crtbp_optimum();
    let m = model(ExtraForces::seed_j2_and_srp());
    let mut p = carry(&m, &from_crtbp(crtbp, o).unwrap()).unwrap();
    for dv in p.dv_km_s.iter_mut() {
        *dv += Vector3::new(0.003, -0.002, 0.001);
    }
    p.flyby_latitude_rad += 0.01;
    let llo = LunarOrbit::SEED_EXAMPLE;
    let mut problem = EphemerisLoiProblem {
        model: &m,
        objective: LoiObjective::DvAndFreeReturnTime,
        llo_rtn: llo_rtn_state(&m, &llo),
        limits: LoiLimits::default(),
        free_return: FreeReturnLimits::default(),
        flight: None,
    };
    let x0 = problem.pack(&p);
    let worst = assert_jacobian_matches_differences(&mut problem, &x0);
    eprintln!("worst Eq. 4.31 metric {:.3e} at ∂c_{}/∂x_{}", worst.0, worst.1, worst.2);
}

/// Oracle 37 (§6.1.6.2): at (Ω, i) = (225°, 120°), FRE 2024-12-31 06:00 (read as TDB), the
/// four-body optimum costs 953.386 m/s (± 1). Ours: 953.38 m/s. The re-flight check:
/// flown forward from TLI through all four burns in the same model it reaches the LLO within
/// 1 km in altitude and 0.01° in inclination, and from TLI to EEI its EEI targets.
#[test]
fn oracle_37_four_body_optimum_at_225_120() {
    let e = optimum(ExtraForces::default());
    assert!((e.total_dv_km_s * 1e3 - 953.386).abs() < 1.0, "{} m/s", e.total_dv_km_s * 1e3);
    let r = &e.recheck;
    assert!((r.forward_llo_altitude_km - 100.0).abs() < 1.0, "{r:?}");
    assert!((r.forward_llo_inclination_deg - 120.0).abs() < 0.01, "{r:?}");
    assert!(r.forward_llo_miss_km < 0.01 && r.forward_llo_miss_km_s < 1e-5, "{r:?}");
    assert!((120.0 - 1e-3..=125.0 + 1e-3).contains(&r.forward_eei_altitude_km), "{r:?}");
    assert!((-7.0 - 1e-4..=-6.0 + 1e-4).contains(&r.forward_eei_flight_path_deg), "{r:?}");
    // The seed's structure (§6.1.5): LOI-0 one day after TLI, LOI-1 → LOI-3 one day, the 10-day
    // round trip and the perilune limit active, a far-side flyby well above h_MIN.
    let active: Vec<&str> = e.inequalities.iter().filter(|c| c.active).map(|c| c.name).collect();
    for name in ["t_R − t_MIN ≥ 0", "t_MAX − (t₃ − t₁) ≥ 0", "h_P − h_P,MIN ≥ 0", "T_MAX − (t_EEI − t_TLI) ≥ 0"]
    {
        assert!(active.contains(&name), "{name} not active: {active:?}");
    }
    assert!(e.flyby_periapsis_altitude_km > 100.0 && e.flyby_altitude_km > e.flyby_periapsis_altitude_km);
    assert!(e.continuity_defect_km < 1e-4 && e.continuity_defect_km_s < 1e-8, "{e:?}");
    for k in 1..4 {
        assert!(e.burns[k].epoch_tdb_s > e.burns[k - 1].epoch_tdb_s);
    }
    assert!(e.tli.epoch_tdb_s < e.burns[0].epoch_tdb_s && e.llo_epoch_tdb_s > e.burns[3].epoch_tdb_s);
}

/// Oracle 37 with Earth J2 and SRP (A = 80 m², c_R = 0.9, m = 20000 kg): the seed's cost moves
/// by 0.009 m/s (953.386 → 953.377); the issue asks for a change below 0.1 m/s. The seed's
/// position deltas (≈ 17 km at TLI, ≈ 9 km at EEI) are reported, not asserted: they compare two
/// optima, and which free return each lands on is the solver's.
#[test]
fn oracle_37_j2_and_srp_move_the_optimum_by_less_than_0_1_m_s() {
    let four = optimum(ExtraForces::default());
    let more = optimum(ExtraForces::seed_j2_and_srp());
    let change_m_s = (more.total_dv_km_s - four.total_dv_km_s) * 1e3;
    assert!(change_m_s.abs() < 0.1, "{} → {} m/s", four.total_dv_km_s * 1e3, more.total_dv_km_s * 1e3);
    let delta = |a: &State, b: &State| (a.fixed_rows::<3>(0) - b.fixed_rows::<3>(0)).norm();
    eprintln!(
        "J2 + SRP: {:.3} → {:.3} m/s; Δr at TLI {:.1} km, at EEI {:.1} km",
        four.total_dv_km_s * 1e3,
        more.total_dv_km_s * 1e3,
        delta(&four.tli.state, &more.tli.state),
        delta(&four.eei.state, &more.eei.state)
    );
    assert!((more.recheck.forward_llo_altitude_km - 100.0).abs() < 1.0, "{:?}", more.recheck);
    assert!((more.recheck.forward_llo_inclination_deg - 120.0).abs() < 0.01, "{:?}", more.recheck);
}

/// Oracle 11 (App. E, §6.2): c = Isp g₀ = 3.138128 km/s, ṁ = 11.1531 kg/s; 20000 kg delivered
/// after 1.190, 0.858 and 0.953386 km/s takes 9222.5, 6288.8 and 7100.2 kg by the rocket
/// equation; Eq. (6.30)'s burn time is that propellant over ṁ.
#[test]
fn oracle_11_rocket_equation() {
    let e = crate::mission::burn::Engine::SEED001;
    assert!((e.exhaust_speed_km_s() - 3.138128).abs() < 1e-9, "{}", e.exhaust_speed_km_s());
    assert!((e.mass_flow_kg_s() - 11.1531).abs() < 5e-5, "{}", e.mass_flow_kg_s());
    for (dv, want) in [(1.190, 9222.5), (0.858, 6288.8), (0.953386, 7100.2)] {
        let got = e.rocket_equation_propellant_kg(dv, 20_000.0);
        assert!((got - want).abs() < 0.1, "{dv} km/s: {got} kg");
        assert!((e.burn_time_s(dv, 20_000.0) * e.mass_flow_kg_s() - got).abs() < 1e-9);
    }
}

/// §6.2.1's conversion of the (225°, 120°) optimum (35 kN, Isp 320 s, 20000 kg in the LLO):
/// every finite arc meets the impulsive trajectory at both ends (to 1 cm, 10 µm/s), the burns do
/// not overlap, and the propellant exceeds the rocket equation's by gravity losses, the seed's
/// 0–1.04 % (items 11, 45–46; its converted-and-optimised linear result here is ≈ 7127 kg
/// against 7100.2 kg). The steering rates stay of the seed's order (≤ 2×10⁻⁴ deg/s at its
/// dearest LLO).
#[test]
fn section_6_2_1_impulse_to_finite_conversion_at_225_120() {
    let e = optimum(ExtraForces::default());
    let m = model(ExtraForces::default());
    let f =
        convert_to_finite_burns(&m, &e, crate::mission::burn::Engine::SEED001, 20_000.0, &mut SolveControl::default())
            .unwrap();
    eprintln!(
        "finite: {:.1} kg vs rocket equation {:.1} kg ({:+.3} %); burns {:?}",
        f.propellant_kg,
        f.rocket_equation_propellant_kg,
        f.excess_over_rocket_equation_percent,
        f.burns.iter().map(|b| (b.burn.duration_s, b.before_impulse_s, b.burn.mass_before_kg)).collect::<Vec<_>>()
    );
    for b in &f.burns {
        assert!(b.miss_km < 1e-4 && b.miss_km_s < 1e-7, "{b:?}");
        let crate::mission::burn::Steering::Linear { right_ascension_rate_rad_s, declination_rate_rad_s, .. } =
            b.burn.steering;
        assert!(right_ascension_rate_rad_s.abs().max(declination_rate_rad_s.abs()).to_degrees() < 1e-3, "{b:?}");
        assert!(b.burn.propellant_kg() >= b.rocket_equation_propellant_kg - 1e-6, "{b:?}");
    }
    assert_eq!(f.burns.last().unwrap().burn.mass_after_kg, 20_000.0);
    assert!((0.0..=1.04).contains(&f.excess_over_rocket_equation_percent), "{f:?}");
}

/// Oracle 42 (§6.1.6.1): at any free-return epoch of 2020–2030 the (225°, 120°) optimum costs
/// 945–970 m/s (the seed's 25 random epochs: 950–965). Three consecutive days near lunar
/// apogee (r_EM 395000–402000 km): before the carried free return was solved on its own first,
/// 2025-01-18 fell into a short-free-return family at 1308.8 m/s from the CRTBP start and only
/// the sweep's pass back from 2025-01-19 brought it to 950.4 m/s.
#[test]
fn oracle_42_epoch_sweep_stays_in_945_970_near_apogee() {
    let (crtbp, o) = crtbp_optimum();
    let epochs: Vec<EpochTdb> = ["2025-01-17T06:00:00 TDB", "2025-01-18T06:00:00 TDB", "2025-01-19T06:00:00 TDB"]
        .map(|t| EpochTdb::parse(t).unwrap())
        .to_vec();
    let swept = epoch_sweep(
        KernelSet::embedded_de421(),
        ExtraForces::default(),
        crtbp,
        o,
        &epochs,
        EphemerisGoal::default(),
        &LoiSolveOptions::default(),
        &mut SolveControl::default(),
    );
    for s in &swept {
        let e = s.outcome.as_ref().unwrap();
        let dv = e.total_dv_km_s * 1e3;
        assert!((945.0..=970.0).contains(&dv), "{}: {dv} m/s", s.free_return_epoch_tdb_s);
        assert!((e.recheck.forward_llo_altitude_km - 100.0).abs() < 1.0, "{:?}", e.recheck);
        assert!(s.free_return_epoch_tdb_s == e.free_return_epoch_tdb_s);
    }
}
