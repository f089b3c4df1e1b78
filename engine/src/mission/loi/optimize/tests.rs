use super::problem::Parameters;
use super::*;
use crate::astro::conic::KeplerPeriapsis;
use crate::mission::loi::{LunarOrbit, fixed_free_return, two_body_estimate};

/// Eq. (4.31): d = 100 sign(αβ) |α − β| / (1 + |β|); "there is usually an error if d > 2",
/// and d < 0 is a sign error.
fn gradient_metric(analytic: f64, numeric: f64) -> f64 {
    100.0 * (analytic * numeric).signum() * (analytic - numeric).abs() / (1.0 + numeric.abs())
}

#[test]
fn eqs_5_94_and_5_97_match_central_differences() {
    let mu = 4900.0;
    let (r, v) = (Vector3::new(1800.0, -900.0, 400.0), Vector3::new(0.4, 1.9, -0.3));
    let (dr, dv) = periapsis_radius_gradient(mu, &r, &v);
    let rp = |r: &Vector3<f64>, v: &Vector3<f64>| KeplerPeriapsis::from_state(mu, r, v).radius_km;
    for i in 0..3 {
        let (hr, hv) = (1e-3, 1e-7);
        let mut e = Vector3::zeros();
        e[i] = hr;
        let fd_r = (rp(&(r + e), &v) - rp(&(r - e), &v)) / (2.0 * hr);
        e[i] = hv;
        let fd_v = (rp(&r, &(v + e)) - rp(&r, &(v - e))) / (2.0 * hv);
        assert!((dr[i] - fd_r).abs() < 1e-6 * (1.0 + fd_r.abs()), "∂r_p/∂r_{i}: {} vs {fd_r}", dr[i]);
        assert!((dv[i] - fd_v).abs() < 1e-5 * (1.0 + fd_v.abs()), "∂r_p/∂v_{i}: {} vs {fd_v}", dv[i]);
    }
}

/// The problem at the two-body start (with a nonzero LOI-0, so that its cost gradient is
/// exercised too) and its start vector.
fn problem_at_start(kind: LoiFreeReturn) -> (LoiProblem<'static>, Vec<f64>) {
    let (m, fr) = fixed_free_return();
    let m: &'static CrtbpModel = Box::leak(Box::new(m));
    let e = two_body_estimate(m, &fr, &LunarOrbit::SEED_EXAMPLE, 10_000.0).unwrap();
    let start = LoiPlan::from_estimate(&e);
    let flown = fly(m, &fr, &start).unwrap();
    let span_s = fr.flyby_time_s - fr.tli.time_s;
    let (outbound, flyby) = match kind {
        LoiFreeReturn::Fixed => {
            let (_, trajectory) =
                propagate_state_recorded(&m.crtbp, 0.0, &fr.tli.state.to_vector6(), span_s, &m.integrator, &mut [])
                    .unwrap();
            (Outbound::Fixed { trajectory, span_s }, None)
        }
        LoiFreeReturn::Symmetric(limits) => (
            Outbound::Symmetric(limits),
            Some(problem::FlybyParameters {
                altitude_km: 150.0,
                latitude_rad: 0.02,
                velocity_km_s: fr.flyby_state.velocity_km_s * 1.001,
                tli_from_flyby_s: -fr.eei.time_from_flyby_s,
                eei_from_flyby_s: fr.eei.time_from_flyby_s,
            }),
        ),
        LoiFreeReturn::General(limits) | LoiFreeReturn::None(limits) => (
            Outbound::Flyby { limits, free_return: matches!(kind, LoiFreeReturn::General(_)) },
            // Off the planar start, so that the latitude and out-of-plane columns are exercised.
            Some(problem::FlybyParameters {
                altitude_km: 150.0,
                latitude_rad: 0.02,
                velocity_km_s: fr.flyby_state.velocity_km_s + Vector3::new(0.001, 0.0, 0.002),
                tli_from_flyby_s: fr.tli.time_from_flyby_s,
                eei_from_flyby_s: fr.eei.time_from_flyby_s,
            }),
        ),
    };
    let problem = LoiProblem {
        model: m,
        outbound,
        llo_state: llo_epoch_state(m, &e.llo),
        limits: LoiLimits::default(),
        flight: None,
    };
    let x0 = problem.pack(&Parameters {
        tli_to_loi0_s: start.tli_to_loi0_s + flyby.map_or(0.0, |f| f.tli_from_flyby_s),
        times_s: std::array::from_fn(|k| start.burns[k].time_from_llo_epoch_s),
        dv_km_s: std::array::from_fn(|k| start.burns[k].dv_km_s + Vector3::new(0.01, -0.02, 0.005)),
        node1: flown.states_before_burn[1],
        node2: flown.states_before_burn[2],
        flyby,
    });
    (problem, x0)
}

/// §4.2.2.1: every entry of the analytic Jacobian (STMs, Eqs. 4.26–4.30, 5.94–5.97,
/// 5.147–5.153) against central differences, the metric of Eq. 4.31 below 2.
fn check_jacobian(kind: LoiFreeReturn) {
    let (mut problem, x0) = problem_at_start(kind);
    let (worst, i, j) = assert_jacobian_matches_differences(&mut problem, &x0);
    eprintln!("worst Eq. 4.31 metric {worst:.3e} at ∂c_{i}/∂x_{j}");
}

/// Every entry of `problem`'s gradient and Jacobian at `x0` against central differences (step
/// 10⁻⁶ in the solver's units), the metric of Eq. 4.31 below 2; the worst (d, row, column).
pub(in crate::mission::loi) fn assert_jacobian_matches_differences<P: crate::solve::nlp::NlpProblem>(
    problem: &mut P,
    x0: &[f64],
) -> (f64, usize, usize) {
    let (n, m) = (problem.n_variables(), problem.n_constraints());
    let mut c = vec![0.0; m];
    problem.evaluate(x0, &mut c).unwrap();
    let (mut g, mut jac) = (vec![0.0; n], vec![0.0; m * n]);
    problem.derivatives(x0, &mut g, &mut jac).unwrap();
    let mut worst = (0.0_f64, 0, 0);
    for j in 0..n {
        let h = 1e-6;
        let (mut xp, mut xm) = (x0.to_vec(), x0.to_vec());
        xp[j] += h;
        xm[j] -= h;
        let (mut cp, mut cm) = (vec![0.0; m], vec![0.0; m]);
        let fp = problem.evaluate(&xp, &mut cp).unwrap();
        let fm = problem.evaluate(&xm, &mut cm).unwrap();
        let dg = gradient_metric(g[j], (fp - fm) / (2.0 * h));
        assert!(dg.abs() < 2.0, "∂J/∂x_{j}: d = {dg}");
        for i in 0..m {
            let numeric = (cp[i] - cm[i]) / (2.0 * h);
            let d = gradient_metric(jac[i * n + j], numeric);
            if d.abs() > worst.0.abs() {
                worst = (d, i, j);
            }
            assert!(d.abs() < 2.0, "∂c_{i}/∂x_{j}: analytic {} numeric {numeric}, d = {d}", jac[i * n + j]);
        }
    }
    worst
}

#[test]
fn section_4_2_2_1_fixed_free_return_jacobian_passes_the_eq_4_31_check() {
    check_jacobian(LoiFreeReturn::Fixed);
}

#[test]
fn section_4_2_2_1_general_free_return_jacobian_passes_the_eq_4_31_check() {
    check_jacobian(LoiFreeReturn::General(FreeReturnLimits::default()));
}

#[test]
fn section_4_2_2_1_symmetric_free_return_jacobians_pass_the_eq_4_31_check() {
    check_jacobian(LoiFreeReturn::Symmetric(SymmetricLimits::seed(SymmetricType::Type1)));
    check_jacobian(LoiFreeReturn::Symmetric(SymmetricLimits::seed(SymmetricType::Type2)));
}

/// The symmetric flyby state of §5.3's gradients is the chapter-3 flyby (Eqs. 3.12–3.14) at
/// latitude 0 and azimuth 270° + φ (type 1), or latitude φ and azimuth 270° (type 2); Eq. 5.108
/// reproduces Tables 5.3 and 5.4's "curve fit" columns to 0.01°.
#[test]
fn symmetric_flyby_state_is_the_chapter_3_flyby_and_eq_5_108_fits_tables_5_3_5_4() {
    use crate::mission::free_return::flyby::FreeReturnModel;
    use crate::mission::free_return::{FlybyGeometry, Passage};
    let (problem, _) = problem_at_start(LoiFreeReturn::Symmetric(SymmetricLimits::seed(SymmetricType::Type1)));
    for (kind, phi) in [(SymmetricType::Type1, 4.9_f64), (SymmetricType::Type2, 11.1)] {
        let (x, _) = problem.symmetric_flyby_state(kind, 32_000.0, phi.to_radians(), 1.1);
        let g = match kind {
            SymmetricType::Type1 => {
                FlybyGeometry { azimuth_deg: 270.0 + phi, ..FlybyGeometry::planar(32_000.0, 0.0, Passage::Circumlunar) }
            }
            SymmetricType::Type2 => {
                FlybyGeometry { latitude_deg: phi, ..FlybyGeometry::planar(32_000.0, 270.0, Passage::Circumlunar) }
            }
        };
        let (want, _, _) = problem.model.flyby_state(&g, 1.1).unwrap();
        assert!((x - want).norm() < 1e-9, "{kind:?}: {x:?} vs {want:?}");
    }
    for (h, want) in [(0.0, 10.50), (1000.0, 10.44), (10_000.0, 9.91), (50_000.0, 8.11), (90_000.0, 6.83)] {
        let got = SymmetricType::Type1.max_angle_deg(h).0;
        assert!((got - want).abs() < 0.01, "type 1 at {h} km: {got}");
    }
    for (h, want) in [(100.0, 13.55), (2500.0, 19.57), (10_000.0, 39.65), (17_500.0, 67.61), (19_450.0, 89.91)] {
        let got = SymmetricType::Type2.max_angle_deg(h).0;
        assert!((got - want).abs() < 0.01, "type 2 at {h} km: {got}");
    }
}

/// Oracle 29 (§5.3.3, Tables 5.5–5.6; T_MAX = 10 d, EEI 121 km at γ_T = 0° as printed, reading
/// A2): type 1 costs 1014 m/s with the flyby at 32233 km, azimuth 4.9°, 1107 m/s, t_EEI = 5.00 d
/// and TLI → LLO 6.1 d; type 2 costs 1019 m/s at 32694 km, latitude 11.1°, 1085 m/s (± 3 m/s,
/// ± 150 km, ± 0.3°). Ours: 1013.96 m/s (32233.2 km, 4.87°, 1107.2 m/s) and 1018.75 m/s
/// (32694.0 km, 11.06°, 1085.4 m/s). Table 5.5's type-2 components sum to 1036.7 m/s, not the
/// text's 1019 (reading A6); ours agree with the text.
#[test]
fn oracle_29_variable_symmetric_optima_match_tables_5_5_and_5_6() {
    for (kind, cost, h, phi, v) in
        [(SymmetricType::Type1, 1014.0, 32_233.0, 4.9, 1.107), (SymmetricType::Type2, 1019.0, 32_694.0, 11.1, 1.085)]
    {
        let o = optimum(LoiFreeReturn::Symmetric(SymmetricLimits::seed(kind)));
        assert!((o.total_dv_km_s * 1e3 - cost).abs() < 3.0, "{kind:?}: {} m/s", o.total_dv_km_s * 1e3);
        let f = o.free_return.as_ref().unwrap();
        assert!((f.flyby_altitude_km - h).abs() < 150.0, "{kind:?}: h = {}", f.flyby_altitude_km);
        assert!((f.symmetric_angle_deg.unwrap() - phi).abs() < 0.3, "{kind:?}: φ = {:?}", f.symmetric_angle_deg);
        assert!((f.flyby_velocity_km_s.norm() - v).abs() < 0.003, "{kind:?}: v = {}", f.flyby_velocity_km_s.norm());
        assert!((f.eei_from_flyby_s.unwrap() / 86_400.0 - 5.0).abs() < 0.01, "{kind:?}: {:?}", f.eei_from_flyby_s);
        assert!(
            (o.tli_to_llo_epoch_s / 86_400.0 - 6.1).abs() < 0.05,
            "{kind:?}: {} d",
            o.tli_to_llo_epoch_s / 86_400.0
        );
        // The image TLI meets the EEI target mirrored: 121 km, γ = 0°.
        assert!((f.tli_altitude_km - 121.0).abs() < 1e-3 && f.tli_flight_path_deg.abs() < 1e-6, "{f:?}");
        let active: Vec<&str> = o.inequalities.iter().filter(|c| c.active).map(|c| c.name).collect();
        for name in ["t_R − t_MIN ≥ 0", "t_MAX − (t₃ − t₁) ≥ 0", "h_P − h_P,MIN ≥ 0", "T_MAX/2 − t_EEI ≥ 0"]
        {
            assert!(active.contains(&name), "{kind:?}: {name} not active: {active:?}");
        }
        assert!(
            o.recheck.single_shooting_mismatch_km < 1e-3 && o.recheck.forward_llo_miss_km < 1e-3,
            "{:?}",
            o.recheck
        );
    }
}

/// Oracle 26 (§5.2.4, Table 5.1's optimal column and Table 5.2): from the two-body estimate,
/// the optimum is 1206 m/s ± 3 with t_R = 1 day, t₃ − t₁ = 1 day and h_LOI = 100 km active,
/// TLI → LLO epoch 94.7 h ± 0.5, times ± 200 s and ΔV components ± 0.005 km/s. Ours: 1206.17
/// m/s (the addendum's independent multiple-shooting run: 1206.17).
#[test]
fn oracle_26_fixed_free_return_optimum_matches_table_5_1() {
    let (m, fr) = fixed_free_return();
    let e = two_body_estimate(&m, &fr, &LunarOrbit::SEED_EXAMPLE, 10_000.0).unwrap();
    let mut costs = Vec::new();
    let mut report = |r: &crate::solve::IterationReport| costs.push(r.objective.unwrap());
    let o = optimize_fixed_free_return(
        &m,
        &fr,
        &e,
        LoiLimits::default(),
        &LoiSolveOptions::default(),
        &mut SolveControl::reporting(&mut report),
    )
    .unwrap();
    assert!((o.total_dv_km_s * 1e3 - 1206.0).abs() < 3.0, "{} m/s", o.total_dv_km_s * 1e3);
    assert!((o.tli_to_llo_epoch_s / 3600.0 - 94.7).abs() < 0.5, "{} h", o.tli_to_llo_epoch_s / 3600.0);
    let times = [-254_660.0, -91_981.0, -62_563.0, -5_581.0];
    let dvs = [[-0.016, -0.004, 0.023], [0.005, 0.235, 0.273], [0.232, 0.011, -0.086], [0.300, 0.478, -0.086]];
    for (k, b) in o.plan.burns.iter().enumerate() {
        assert!((b.time_from_llo_epoch_s - times[k]).abs() < 200.0, "t_{k} = {}", b.time_from_llo_epoch_s);
        for i in 0..3 {
            assert!((b.dv_km_s[i] - dvs[k][i]).abs() < 0.005, "Δv_{k} = {:?}", b.dv_km_s);
        }
    }
    assert!((o.plan.tli_to_loi0_s - 86_400.0).abs() < 1e-3, "t_R = {}", o.plan.tli_to_loi0_s);
    let active: Vec<&str> = o.inequalities.iter().filter(|c| c.active).map(|c| c.name).collect();
    assert_eq!(active, ["t_R − t_MIN ≥ 0", "t_MAX − (t₃ − t₁) ≥ 0", "h_P − h_P,MIN ≥ 0"]);
    assert!(o.inequalities.iter().all(|c| c.multiplier >= 0.0), "{:?}", o.inequalities);
    assert!((o.incoming_perilune_altitude_km - 100.0).abs() < 1e-3);
    // Feasible in all three forms: the multiple-shooting defects, the seed's 17-parameter
    // continuity at LOI-0 (Eq. 5.67; Table 5.2's optimal column: 1e-4 km, 1e-9 km/s) and one
    // forward flight from TLI to the LLO.
    assert!(o.continuity_defect_km < 1e-3 && o.continuity_defect_km_s < 1e-8, "{o:?}");
    assert!(o.recheck.single_shooting_mismatch_km < 1e-3, "{:?}", o.recheck);
    assert!(o.recheck.single_shooting_mismatch_km_s < 1e-8, "{:?}", o.recheck);
    assert!(o.recheck.forward_llo_miss_km < 1e-3 && o.recheck.forward_llo_miss_km_s < 1e-8, "{:?}", o.recheck);
    // Telemetry: one report per iteration, the cost falling from the estimate's 1735 m/s.
    assert!(costs.len() > o.iterations / 2, "{} reports for {} iterations", costs.len(), o.iterations);
    assert!(costs[0] > 17.0 && *costs.last().unwrap() < 12.1, "{:?}", (costs[0], costs.last()));
    assert!(o.free_return.is_none());
}

fn seed_start() -> (CrtbpModel, FreeReturn, TwoBodyEstimate) {
    let (m, fr) = fixed_free_return();
    let e = two_body_estimate(&m, &fr, &LunarOrbit::SEED_EXAMPLE, 10_000.0).unwrap();
    (m, fr, e)
}

fn optimum(kind: LoiFreeReturn) -> OptimalLoi {
    let (m, fr, e) = seed_start();
    optimize_loi(&m, &fr, &e, kind, LoiLimits::default(), &LoiSolveOptions::default(), &mut SolveControl::default())
        .unwrap()
}

/// Oracle 31 (§5.4.3, Tables 5.7 and 5.8): the general free return lowers the cost to 951 m/s
/// ± 3; flyby h ≈ 19885 km, latitude 19.8°, v = (−0.374, −1.160, 0.122) km/s rotating; TLI leg
/// 6.43 d and EEI leg 3.57 d (the 10-day round trip active); Table 5.7's optimal times ± 300 s
/// and ΔV components ± 0.005 km/s; LOI-2 about 40 m/s. Ours: 951.26 m/s, h 19884.5 km,
/// φ 19.79°. Table 5.8 has all four range constraints active without saying at which bound;
/// ours: h_TLI at 400 km, γ_TLI at 7°, h_EEI at 125 km, γ_EEI at −6°.
#[test]
fn oracle_31_general_free_return_optimum_matches_table_5_7() {
    let o = optimum(LoiFreeReturn::General(FreeReturnLimits::default()));
    assert!((o.total_dv_km_s * 1e3 - 951.0).abs() < 3.0, "{} m/s", o.total_dv_km_s * 1e3);
    let f = o.free_return.as_ref().unwrap();
    assert!((f.flyby_altitude_km - 19_885.0).abs() < 150.0, "h = {}", f.flyby_altitude_km);
    assert!((f.flyby_latitude_deg - 19.8).abs() < 0.3, "φ = {}", f.flyby_latitude_deg);
    assert!(
        (f.flyby_velocity_km_s - Vector3::new(-0.374, -1.160, 0.122)).amax() < 0.005,
        "{:?}",
        f.flyby_velocity_km_s
    );
    assert!((f.tli_from_flyby_s + 555_721.0).abs() < 300.0, "t_TLI = {}", f.tli_from_flyby_s);
    assert!((f.eei_from_flyby_s.unwrap() - 308_279.0).abs() < 300.0, "t_EEI = {:?}", f.eei_from_flyby_s);
    let times = [-559_984.0, -91_128.0, -61_492.0, -4_728.0];
    let dvs = [[-0.017, -0.021, -0.018], [0.136, 0.200, 0.192], [0.032, -0.020, -0.014], [0.397, 0.296, 0.280]];
    for (k, b) in o.plan.burns.iter().enumerate() {
        assert!((b.time_from_llo_epoch_s - times[k]).abs() < 300.0, "t_{k} = {}", b.time_from_llo_epoch_s);
        for i in 0..3 {
            assert!((b.dv_km_s[i] - dvs[k][i]).abs() < 0.005, "Δv_{k} = {:?}", b.dv_km_s);
        }
    }
    assert!((o.plan.burns[2].dv_km_s.norm() - 0.040).abs() < 0.003, "LOI-2 {}", o.plan.burns[2].dv_km_s.norm());
    let active: Vec<&str> = o.inequalities.iter().filter(|c| c.active).map(|c| c.name).collect();
    for name in ["t_R − t_MIN ≥ 0", "t_MAX − (t₃ − t₁) ≥ 0", "h_P − h_P,MIN ≥ 0", "T_MAX − (t_EEI − t_TLI) ≥ 0"]
    {
        assert!(active.contains(&name), "{name} not active: {active:?}");
    }
    for (name, bound) in [("h_TLI range", 400.0), ("γ_TLI range", 7.0), ("h_EEI range", 125.0), ("γ_EEI range", -6.0)]
    {
        let c = o.inequalities.iter().find(|c| c.name == name).unwrap();
        assert!(c.active && (c.value - bound).abs() < 1e-6, "{c:?}");
    }
    assert!(
        o.recheck.single_shooting_mismatch_km < 1e-3 && o.recheck.single_shooting_mismatch_km_s < 1e-8,
        "{:?}",
        o.recheck
    );
    // The forward flight is 7.5 days from TLI through four burns: 0.2 m and 0.3 mm/s.
    assert!(o.recheck.forward_llo_miss_km < 1e-3 && o.recheck.forward_llo_miss_km_s < 1e-6, "{:?}", o.recheck);
    assert!(o.stationarity < 1e-4, "{}", o.stationarity);
}

/// Oracle 32 (§5.4.3): a non-free-return outbound "costs 943 m/s", 10 m/s below the general
/// free return. The seed does not state that problem; ours is §5.4's without the EEI rows and
/// the round-trip limit (the TLI ranges, t_R ≥ 1 day and the LOI rows kept) and reaches
/// 868.4 m/s, 75 m/s below the seed, with TLI → LLO 9.3 days (the general free return: 7.5).
/// Held to the general optimum's 7.48 days it is 891.4 m/s. A relaxation of the general
/// problem can never cost more than it, so that is asserted, and the optimum is re-flown.
#[test]
fn oracle_32_no_free_return_is_cheaper_than_the_general_free_return() {
    let general = optimum(LoiFreeReturn::General(FreeReturnLimits::default()));
    let none = optimum(LoiFreeReturn::None(FreeReturnLimits::default()));
    assert!(none.total_dv_km_s <= general.total_dv_km_s, "{} vs {}", none.total_dv_km_s, general.total_dv_km_s);
    assert!(none.total_dv_km_s * 1e3 < 943.0 + 3.0, "{} m/s", none.total_dv_km_s * 1e3);
    assert!((none.total_dv_km_s * 1e3 - 868.4).abs() < 1.0, "{} m/s", none.total_dv_km_s * 1e3);
    let f = none.free_return.as_ref().unwrap();
    assert!(f.eei_from_flyby_s.is_none() && (299.999..=400.001).contains(&f.tli_altitude_km), "{f:?}");
    assert!(
        none.recheck.single_shooting_mismatch_km < 1e-3 && none.recheck.forward_llo_miss_km < 1e-3,
        "{:?}",
        none.recheck
    );
}

/// The engine never reads a clock or an unseeded RNG: the same problem twice gives the same
/// bits.
#[test]
fn the_same_problem_gives_the_same_bits() {
    let a = optimum(LoiFreeReturn::Fixed);
    let b = optimum(LoiFreeReturn::Fixed);
    assert_eq!(serde_json::to_string(&a).unwrap(), serde_json::to_string(&b).unwrap());
}

#[test]
fn bad_input_budgets_and_cancel_end_with_named_reasons() {
    let (m, fr, mut e) = seed_start();
    let run = |e: &TwoBodyEstimate, options: &LoiSolveOptions, control: &mut SolveControl<'_>| {
        optimize_loi(&m, &fr, e, LoiFreeReturn::Fixed, LoiLimits::default(), options, control)
    };
    let budget = LoiSolveOptions {
        nlp: NlpOptions { max_iterations: 3, ..LoiSolveOptions::default().nlp },
        ..LoiSolveOptions::default()
    };
    let err = run(&e, &budget, &mut SolveControl::default()).unwrap_err();
    assert!(
        matches!(err, LoiError::NotOptimal(crate::solve::nlp::NlpError::IterationLimit { iterations: 3, .. })),
        "{err}"
    );
    let flag = std::sync::atomic::AtomicBool::new(true);
    let mut report = |_: &crate::solve::IterationReport| {};
    let err = run(&e, &LoiSolveOptions::default(), &mut SolveControl::new(Some(&flag), &mut report)).unwrap_err();
    assert!(matches!(err, LoiError::NotOptimal(crate::solve::nlp::NlpError::Canceled)), "{err}");
    e.llo.altitude_km = 50.0;
    let err = run(&e, &LoiSolveOptions::default(), &mut SolveControl::default()).unwrap_err();
    assert!(matches!(err, LoiError::InvalidInput { field: "llo.altitude_km", .. }), "{err}");
}

/// An impulse is one vector in either axes, R_z(ωt) apart: the inertial axes are the rotating
/// ones at the LLO epoch, so a quarter revolution before it the rotating x̂ lies along the
/// inertial −ŷ.
#[test]
fn dv_in_inertial_axes_is_the_rotating_vector_turned_by_omega_t() {
    let w = 2.6617e-6;
    let quarter = std::f64::consts::FRAC_PI_2 / w;
    let burn = |t: f64| crate::mission::loi::LoiBurn {
        label: "LOI-1",
        time_from_llo_epoch_s: t,
        position_km: Vector3::zeros(),
        dv_km_s: Vector3::new(0.3, 0.0, 0.1),
    };
    assert_eq!(burn(0.0).dv_inertial_km_s(w), Vector3::new(0.3, 0.0, 0.1));
    let v = burn(-quarter).dv_inertial_km_s(w);
    assert!((v - Vector3::new(0.0, -0.3, 0.1)).norm() < 1e-12, "{v:?}");
}
