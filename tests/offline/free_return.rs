//! Seed-001 chapter 3 and its tables, reproduced: the largest out-of-plane flyby angles
//! (Tables 5.3 and 5.4, oracle 20 (docs/seed-notes.md)), the general free return's feasibility (item 21), the
//! 0Ai family and the 2Ai latitude trend (item 22), the whole Table 3.1 set, and the bad inputs.
//! The CRTBP has the seed's §2.1 constants; tolerances are those of docs/seed-notes.md.

use lunar_targeting::mission::free_return::general::{
    GeneralSteps, continue_general_to, general_free_return, general_start,
};
use lunar_targeting::mission::free_return::symmetric::{
    altitude_family, continue_out_of_plane, default_corrector, max_out_of_plane_angle, planar_free_return,
    symmetric_free_return,
};
use lunar_targeting::mission::free_return::{
    CrtbpModel, DAY_S, Departure, EntryTarget, FlybyGeometry, FreeReturnError, FreeReturnType, Passage, Symmetry,
};
use lunar_targeting::solve::SolveControl;

/// Tables 5.3–5.4 come from chapter 5's symmetric problem, which targets γ_EEI = 0 (reading A2 in docs/seed-notes.md);
/// with −6° every entry moves (type 2 at 10000 km: 38.95° instead of 39.35°).
const EEI_ZERO: EntryTarget = EntryTarget { altitude_km: 121.0, flight_path_deg: 0.0 };

/// No cancel flag, no telemetry.
fn ctl() -> lunar_targeting::SolveControl<'static> {
    lunar_targeting::SolveControl::default()
}

fn max_angle(label: &str, altitude_km: f64) -> f64 {
    let m = CrtbpModel::default();
    let c = default_corrector();
    let ty: FreeReturnType = label.parse().unwrap();
    let planar = planar_free_return(&m, ty, altitude_km, &EEI_ZERO, &c, &mut SolveControl::default(), |_| {}).unwrap();
    max_out_of_plane_angle(&m, ty, &planar, &EEI_ZERO, 0.01, &c).unwrap().0
}

/// Table 5.3 "Max Azimuth" for type 1 free returns, every row, ±0.03° (item 20).
#[test]
fn table_5_3_max_azimuth_type_1() {
    let rows = [
        (0.0, 10.51),
        (100.0, 10.50),
        (1000.0, 10.44),
        (10_000.0, 9.88),
        (20_000.0, 9.37),
        (30_000.0, 8.91),
        (40_000.0, 8.49),
        (50_000.0, 8.10),
        (90_000.0, 6.79),
    ];
    let mut worst: f64 = 0.0;
    for (h, table) in rows {
        let ours = max_angle("1Ai", h);
        eprintln!("Table 5.3 h = {h:>6} km: seed {table:.2}°, ours {ours:.3}°");
        worst = worst.max((ours - table).abs());
        assert!((ours - table).abs() <= 0.03, "h = {h} km: {ours} vs {table}");
    }
    eprintln!("worst |Δ| = {worst:.3}°");
}

/// Table 5.4 "Max Latitude" for type 2 free returns, every row, ±0.03° (item 20); 90° from
/// 19450 km up.
#[test]
fn table_5_4_max_latitude_type_2() {
    let rows = [
        (100.0, 13.41),
        (1000.0, 15.98),
        (2500.0, 19.90),
        (5000.0, 26.15),
        (7500.0, 32.54),
        (10_000.0, 39.35),
        (12_500.0, 46.92),
        (15_000.0, 55.77),
        (17_500.0, 67.48),
        (19_450.0, 90.00),
    ];
    for (h, table) in rows {
        let ours = max_angle("2Ai", h);
        eprintln!("Table 5.4 h = {h:>6} km: seed {table:.2}°, ours {ours:.3}°");
        assert!((ours - table).abs() <= 0.03, "h = {h} km: {ours} vs {table}");
    }
}

/// Item 22 and §3.6: along the 0Ai family (Δh = 100 km, EEI 121 km / −6°) the TLI impulse falls to
/// a minimum "near 13000 km" and rises beyond, and the minimum-impulse member flies ≈ 65 hr
/// longer than the minimum-time one at 100 km.
///
/// The seed's saving of "approximately 25 m/s" is not reproduced: we find 19.0 m/s with every
/// reading of "the impulse from a circular orbit at the same altitude" (rotating speed, inertial
/// speed, inertial vector difference: 19.0, 19.0, 18.4 m/s), while the location (13550 km) and
/// the +65.5 hr agree. The 25 m/s is read off a figure (Fig. 3.11); the test holds our value to
/// 15–25 m/s so a change in either direction is seen.
#[test]
fn item_22_0ai_family_minimum_impulse() {
    let m = CrtbpModel::default();
    let c = default_corrector();
    let ty: FreeReturnType = "0Ai".parse().unwrap();
    let first =
        planar_free_return(&m, ty, 100.0, &EntryTarget::APOLLO_EEI, &c, &mut SolveControl::default(), |_| {}).unwrap();
    let altitudes: Vec<f64> = (1..=200).map(|k| 100.0 * k as f64).collect();
    let (family, stopped) = altitude_family(&m, ty, &first, &altitudes, &EntryTarget::APOLLO_EEI, &c, |_, _| {});
    assert!(stopped.is_none(), "{stopped:?}");
    assert_eq!(family.len(), 200);
    assert!(family.iter().zip(&altitudes).all(|(fr, h)| (fr.geometry.altitude_km - h).abs() < 1e-9));
    let best = family.iter().min_by(|a, b| a.tli_impulse_km_s(&m).total_cmp(&b.tli_impulse_km_s(&m))).unwrap();
    let saving_m_s = (first.tli_impulse_km_s(&m) - best.tli_impulse_km_s(&m)) * 1000.0;
    let extra_hr = (best.round_trip_s() - first.round_trip_s()) / 3600.0;
    eprintln!("0Ai minimum impulse at {} km: saving {saving_m_s:.1} m/s, +{extra_hr:.1} hr", best.geometry.altitude_km);
    assert!((12_000.0..=14_500.0).contains(&best.geometry.altitude_km));
    assert!((15.0..=25.0).contains(&saving_m_s), "{saving_m_s}");
    assert!((extra_hr - 65.0).abs() <= 0.2 * 65.0, "{extra_hr}");
    // Flight time rises with flyby altitude for circumlunar free returns (§3.6).
    assert!(family.windows(2).all(|w| w[1].round_trip_s() > w[0].round_trip_s()));
}

/// Item 22: type 2Ai at 20000 km, latitude 0° → 90°: the TLI impulse rises by ≈ 10 m/s (±20%),
/// with the rotating-speed reading (the inertial readings fall by ≈ 7 m/s; docs/seed-notes.md, pitfalls).
#[test]
fn item_22_type_2ai_latitude_raises_the_impulse() {
    let m = CrtbpModel::default();
    let c = default_corrector();
    let ty: FreeReturnType = "2Ai".parse().unwrap();
    let planar =
        planar_free_return(&m, ty, 20_000.0, &EntryTarget::APOLLO_EEI, &c, &mut SolveControl::default(), |_| {})
            .unwrap();
    let polar = continue_out_of_plane(
        &m,
        ty,
        &planar,
        90.0,
        &EntryTarget::APOLLO_EEI,
        &c,
        &mut SolveControl::default(),
        |_| {},
    )
    .unwrap();
    let rise_m_s = (polar.tli_impulse_km_s(&m) - planar.tli_impulse_km_s(&m)) * 1000.0;
    eprintln!("2Ai at 20000 km, latitude 0 → 90°: +{rise_m_s:.1} m/s");
    assert!((rise_m_s - 10.0).abs() <= 2.0, "{rise_m_s}");
    assert!((polar.geometry.latitude_deg - 90.0).abs() < 1e-12);
    assert_eq!(polar.departure(), Departure::Posigrade);
}

/// Table 3.1: every symmetric type, at 20000 km (1A at 5°, 2A at 30°; cislunar types at their
/// planar member only — their out-of-plane families are not characterised by the seed).
#[test]
fn every_table_3_1_type() {
    let m = CrtbpModel::default();
    let c = default_corrector();
    for ty in FreeReturnType::all() {
        let angle = match ty.symmetry {
            Symmetry::Planar => 0.0,
            Symmetry::AxisRotation => 5.0,
            Symmetry::VerticalPlane => 30.0,
        };
        let h = 20_000.0;
        let fr =
            match symmetric_free_return(&m, ty, h, angle, &EntryTarget::APOLLO_EEI, &c, &mut SolveControl::default()) {
                Ok(fr) => fr,
                Err(e) => panic!("{ty}: {e}"),
            };
        eprintln!(
            "{ty}: v {:.5} km/s, round trip {:.3} d, TLI impulse {:.4} km/s, EEI {:.5} km/s",
            fr.flyby_speed_km_s,
            fr.round_trip_s() / DAY_S,
            fr.tli_impulse_km_s(&m),
            fr.eei.inertial_speed_km_s
        );
        assert_eq!(fr.label.as_deref(), Some(ty.to_string().as_str()));
        assert_eq!(fr.departure(), ty.departure, "{ty}");
        assert!((fr.eei.altitude_km - 121.0).abs() < 1e-4 && (fr.eei.flight_path_deg + 6.0).abs() < 1e-6, "{ty}");
        let x_rel = fr.flyby_state.position_km.x - m.crtbp.moon_position_km().x;
        assert_eq!(x_rel.signum(), ty.passage.side(), "{ty}");
        // The symmetry of the type, at the flyby: type 1 crosses the x̂ axis orthogonally, type 2
        // the x̂ẑ plane perpendicularly.
        let (r, v) = (fr.flyby_state.position_km, fr.flyby_state.velocity_km_s);
        match ty.symmetry {
            Symmetry::Planar => assert!(r.y.abs() < 1e-9 && r.z.abs() < 1e-9 && v.x.abs() < 1e-12 && v.z.abs() < 1e-12),
            Symmetry::AxisRotation => {
                assert!(r.y.abs() < 1e-9 && r.z.abs() < 1e-9 && v.x.abs() < 1e-12 && v.z.abs() > 0.05)
            }
            Symmetry::VerticalPlane => {
                assert!(r.y.abs() < 1e-9 && r.z > 1000.0 && v.x.abs() < 1e-12 && v.z.abs() < 1e-12)
            }
        }
    }
}

/// Item 21 (Sec. 3.7, Figs. 3.16–3.18): at h = 100 km the general free return's latitude is
/// limited to about ±13°; beyond, the answer is a clear "infeasible at h, φ, θ" naming the last
/// member solved. At 20000 km any latitude is feasible.
#[test]
fn item_21_general_feasibility() {
    let m = CrtbpModel::default();
    let c = default_corrector();
    let (tli, eei) = (EntryTarget::SEED_TLI, EntryTarget::APOLLO_EEI);
    let start = general_start(&m, &tli, &eei, &c, &mut SolveControl::default()).unwrap();
    let at = |h: f64, lat: f64| FlybyGeometry {
        altitude_km: h,
        latitude_deg: lat,
        azimuth_deg: 270.0,
        flight_path_deg: 0.0,
        passage: Passage::Circumlunar,
    };
    let ok =
        continue_general_to(&m, &start, &at(100.0, 12.0), &tli, &eei, GeneralSteps::default(), &c, &mut ctl()).unwrap();
    assert!((ok.geometry.latitude_deg - 12.0).abs() < 1e-12);
    match continue_general_to(&m, &start, &at(100.0, 16.0), &tli, &eei, GeneralSteps::default(), &c, &mut ctl()) {
        Err(FreeReturnError::Infeasible { latitude_deg, reached_latitude_deg, .. }) => {
            assert_eq!(latitude_deg, 16.0);
            eprintln!("h = 100 km: general free returns end at latitude {reached_latitude_deg:.3}°");
            assert!((12.0..16.0).contains(&reached_latitude_deg), "{reached_latitude_deg}");
        }
        other => panic!("expected infeasible, got {other:?}"),
    }
    let high =
        general_free_return(&m, &at(20_000.0, 89.0), &tli, &eei, GeneralSteps::default(), &c, &mut ctl()).unwrap();
    assert!((high.tli.altitude_km - 350.0).abs() < 1e-4);
    assert!((high.eei.flight_path_deg + 6.0).abs() < 1e-6);
}

/// Bad requests are typed errors naming the field, before any propagation.
#[test]
fn bad_inputs_name_the_field() {
    let m = CrtbpModel::default();
    let c = default_corrector();
    let ty: FreeReturnType = "0Ai".parse().unwrap();
    let field = |r: Result<_, FreeReturnError>| match r {
        Err(FreeReturnError::InvalidInput { field, .. }) => field,
        other => panic!("expected InvalidInput, got {other:?}"),
    };
    assert_eq!(
        field(symmetric_free_return(&m, ty, -5.0, 0.0, &EntryTarget::APOLLO_EEI, &c, &mut SolveControl::default())),
        "altitude_km"
    );
    assert_eq!(
        field(symmetric_free_return(&m, ty, f64::NAN, 0.0, &EntryTarget::APOLLO_EEI, &c, &mut SolveControl::default())),
        "altitude_km"
    );
    let bad_eei = EntryTarget { altitude_km: 121.0, flight_path_deg: f64::NAN };
    assert_eq!(
        field(symmetric_free_return(&m, ty, 100.0, 0.0, &bad_eei, &c, &mut SolveControl::default())),
        "eei_target"
    );
    let lat = FlybyGeometry {
        altitude_km: 100.0,
        latitude_deg: 95.0,
        azimuth_deg: 270.0,
        flight_path_deg: 0.0,
        passage: Passage::Circumlunar,
    };
    assert_eq!(
        field(general_free_return(
            &m,
            &lat,
            &EntryTarget::SEED_TLI,
            &EntryTarget::APOLLO_EEI,
            GeneralSteps::default(),
            &c,
            &mut ctl()
        )),
        "latitude_deg"
    );
    let t2: FreeReturnType = "2Ai".parse().unwrap();
    assert_eq!(
        field(symmetric_free_return(&m, t2, 100.0, 91.0, &EntryTarget::APOLLO_EEI, &c, &mut SolveControl::default())),
        "latitude_deg"
    );
}

mod ephemeris_model {
    use super::*;
    use lunar_targeting::astro::EpochTdb;
    use lunar_targeting::astro::ephemeris::{Ephemeris, KernelSet};
    use lunar_targeting::mission::free_return::ephemeris::{
        DEFAULT_FREE_RETURN_EPOCH_TDB_S, EphemerisModel, closure_at_eei, ephemeris_free_return,
    };
    use std::sync::Arc;

    /// The full DE421 SPK (the same data the embedded subset is cut from; the ephemeris tests
    /// check the subset against it bit for bit).
    fn full_de421() -> Arc<dyn Ephemeris> {
        Arc::new(KernelSet::load(crate::kernels::de421_bsp(), None, None).expect("the full DE421 SPK"))
    }

    /// The seed's general example (h 15000 km, φ 50°, θ 280°) in the DE421 model at the FRE: the
    /// dilated CRTBP estimate is too far off for this 9.6-day trajectory, so the planar start is
    /// continued in DE421; the answer meets its targets and closes from TLI alone to < 1 km.
    #[test]
    fn seed_general_example_in_de421() {
        let model =
            EphemerisModel::new(full_de421(), EpochTdb::from_tdb_seconds(DEFAULT_FREE_RETURN_EPOCH_TDB_S).unwrap())
                .unwrap();
        let g = FlybyGeometry {
            altitude_km: 15_000.0,
            latitude_deg: 50.0,
            azimuth_deg: 280.0,
            flight_path_deg: 0.0,
            passage: Passage::Circumlunar,
        };
        let (fr, est, path) = ephemeris_free_return(
            &model,
            &CrtbpModel::default(),
            &g,
            &EntryTarget::SEED_TLI,
            &EntryTarget::APOLLO_EEI,
            GeneralSteps::default(),
            &default_corrector(),
            &mut ctl(),
        )
        .unwrap();
        let (dr, dv) = closure_at_eei(&model, &fr).unwrap();
        eprintln!(
            "DE421 at the FRE: round trip {:.4} d (CRTBP {:.4} d), γ {:.4}°, path {path:?}, closure {dr:.2e} km / {dv:.2e} km/s",
            fr.round_trip_s() / DAY_S,
            est.crtbp.round_trip_s() / DAY_S,
            fr.geometry.flight_path_deg
        );
        assert!(dr < 1.0);
        assert!((fr.tli.altitude_km - 350.0).abs() < 1e-3 && (fr.eei.flight_path_deg + 6.0).abs() < 1e-5);
        assert_eq!(fr.departure(), Departure::Posigrade);
        // The Sun moves this long free return by hours, not days.
        assert!((fr.round_trip_s() - est.crtbp.round_trip_s()).abs() < 0.5 * DAY_S);
    }

    /// §2.1.1 dilation at an epoch far from the mean distance (2024-12-25, near apogee: Earth–Moon
    /// distance ≈ 404000 km, k ≈ 1.05): the estimate's times scale by k^{3/2}, and the converged
    /// free return is again within 1 km of itself when flown from TLI.
    #[test]
    fn dilated_estimate_away_from_the_mean_distance() {
        let epoch = EpochTdb::parse("2024-12-25T00:00:00 TDB").unwrap();
        let model = EphemerisModel::new(KernelSet::embedded_de421(), epoch).unwrap();
        let crtbp = CrtbpModel::default();
        let k = model.dilation(&crtbp);
        assert!(k > 1.04, "k = {k}");
        let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
        let (fr, est, path) = ephemeris_free_return(
            &model,
            &crtbp,
            &g,
            &EntryTarget::SEED_TLI,
            &EntryTarget::APOLLO_EEI,
            GeneralSteps::default(),
            &default_corrector(),
            &mut ctl(),
        )
        .unwrap();
        eprintln!("path {path:?}");
        assert!((est.unknowns[1] * DAY_S - est.crtbp.eei.time_from_flyby_s * k.powf(1.5)).abs() < 1e-6);
        let (dr, _) = closure_at_eei(&model, &fr).unwrap();
        eprintln!(
            "k = {k:.5}: round trip {:.4} d vs dilated CRTBP {:.4} d; closure {dr:.2e} km",
            fr.round_trip_s() / DAY_S,
            est.crtbp.round_trip_s() * k.powf(1.5) / DAY_S
        );
        assert!(dr < 1.0);
    }
}

/// The CLI: `free-return symmetric --json` carries the item-14 answer with every field a consumer
/// names; a bad altitude exits 1 naming the field; `family` writes its CSV and SVGs.
#[test]
fn cli_free_return() {
    use std::process::Command;
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let out = Command::new(bin).args(["free-return", "symmetric", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["flyby"]["speed_km_s"].as_f64().unwrap() - 2.56296).abs() < 0.5e-3);
    assert!((v["flight_times"]["flyby_to_eei_s"].as_f64().unwrap() - 246_845.0).abs() < 50.0);
    for key in ["tli", "eei"] {
        assert_eq!(v[key]["position_km"].as_array().unwrap().len(), 3);
        assert_eq!(v[key]["velocity_km_s"].as_array().unwrap().len(), 3);
    }
    // Every speed key names its frame (issue 15 item 4): in the CRTBP the rotating-frame and the
    // Earth-inertial readings differ.
    let (rot, inertial) = (
        v["tli_impulse_integration_frame_km_s"].as_f64().unwrap(),
        v["tli_impulse_earth_inertial_km_s"].as_f64().unwrap(),
    );
    assert!(rot > 3.0 && inertial > 3.0 && (rot - inertial).abs() > 1e-3, "{rot} {inertial}");
    assert!(v["eei_speed_earth_inertial_km_s"].as_f64().unwrap() > 10.9);
    assert!(
        v["eei"]["speed_integration_frame_km_s"].as_f64().is_some()
            && v["eei"]["speed_earth_inertial_km_s"].as_f64().is_some()
    );
    assert!(v["iterations"].as_u64().is_some() && v["type"] == "0Ai");
    // Issue 15 item 4: the last call's counts, and the totals of the continuation that led
    // there (the 0Ai from the two-body seed is hundreds of members).
    let t = &v["totals"];
    assert!(t["corrector_calls"].as_u64().unwrap() > 100, "{t}");
    assert!(t["iterations"].as_u64().unwrap() > v["iterations"].as_u64().unwrap());
    assert!(t["propagations"].as_u64().unwrap() > v["propagations"].as_u64().unwrap());

    // --trajectory: the frame on every row, a sample every minute of the dense output.
    let csv_path = std::env::temp_dir().join(format!("lt-fr-traj-{}.csv", std::process::id()));
    let out = Command::new(bin).args(["free-return", "symmetric", "--trajectory"]).arg(&csv_path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(&csv_path).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t_from_flyby_s,frame,x_km,y_km,z_km,vx_km_s,vy_km_s,vz_km_s"));
    let times: Vec<f64> = lines
        .map(|l| {
            assert!(l.split(',').nth(1) == Some("crtbp_barycentric_rotating"), "{l}");
            l.split(',').next().unwrap().parse().unwrap()
        })
        .collect();
    assert!(times.windows(2).all(|w| w[1] > w[0] && w[1] - w[0] <= 60.0 + 1e-9), "60 s sampling");
    let _ = std::fs::remove_file(&csv_path);

    let bad = Command::new(bin).args(["free-return", "symmetric", "--altitude-km", "-5"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("altitude_km"), "{}", String::from_utf8_lossy(&bad.stderr));

    let dir = std::env::temp_dir().join(format!("fr-family-{}", std::process::id()));
    let stem = dir.join("fam");
    let fam = Command::new(bin)
        .args([
            "free-return",
            "family",
            "--types",
            "0Ai",
            "--from-km",
            "100",
            "--to-km",
            "1000",
            "--step-km",
            "300",
            "--out",
        ])
        .arg(&stem)
        .output()
        .unwrap();
    assert!(fam.status.success(), "{}", String::from_utf8_lossy(&fam.stderr));
    let csv = std::fs::read_to_string(dir.join("fam.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 4, "{csv}");
    for svg in ["fam_impulse.svg", "fam_time.svg"] {
        assert!(std::fs::read_to_string(dir.join(svg)).unwrap().starts_with("<svg"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// §3.6 (Figs. 3.9–3.10), at a 100 km flyby: circumlunar free returns "remain within 150000 km
/// of the Earth–Moon line whereas cislunar free returns diverge from [it] by more than 500000 km",
/// and the cislunar ones take longer. Measured on the whole exposed trajectory.
#[test]
fn section_3_6_circumlunar_stays_near_the_earth_moon_line() {
    let m = CrtbpModel::default();
    let c = default_corrector();
    let reach = |label: &str| {
        let ty: FreeReturnType = label.parse().unwrap();
        let fr = symmetric_free_return(&m, ty, 100.0, 0.0, &EntryTarget::APOLLO_EEI, &c, &mut SolveControl::default())
            .unwrap();
        // Every minute of the dense output: the integration steps alone (hours long far out)
        // missed the 0Bi's farthest point by 1571 km (528304 km at the steps, 529875 km here).
        let path = fr.sampled_trajectory(&m, 60.0).unwrap();
        let max_y = path.iter().map(|(_, s)| s.position_km.y.abs()).fold(0.0, f64::max);
        eprintln!("{label}: max |y| {max_y:.0} km, round trip {:.3} d", fr.round_trip_s() / DAY_S);
        (max_y, fr.round_trip_s())
    };
    let (circum, t_circum) = reach("0Ai");
    let (cis, t_cis) = reach("0Bi");
    assert!(circum < 150_000.0, "{circum}");
    assert!(cis > 500_000.0, "{cis}");
    assert!(t_cis > t_circum);
}

/// Flags a command cannot honour are refused by name, never silently ignored: a TLI target for
/// a symmetric free return (its TLI is the EEI's image), an out-of-plane angle for type 0, an
/// epoch for the CRTBP. Each exits 1; the honoured form still works.
#[test]
fn cli_free_return_refuses_flags_it_cannot_honour() {
    use std::process::Command;
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let refused = |args: &[&str], flag: &str| {
        let out = Command::new(bin).args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(flag), "{args:?}: {err}");
    };
    refused(&["free-return", "symmetric", "--tli-altitude-km", "300"], "--tli-altitude-km");
    refused(&["free-return", "family", "--tli-fpa-deg", "1", "--out", "/nonexistent/x"], "--tli-fpa-deg");
    refused(&["free-return", "symmetric", "--angle-deg", "5"], "--angle-deg");
    refused(&["free-return", "family", "--types", "0Ai", "--angle-deg", "5", "--out", "/nonexistent/x"], "--angle-deg");
    refused(&["free-return", "general", "--epoch", "2024-12-31T06:00:00 TDB"], "--epoch");
    let ok =
        Command::new(bin).args(["free-return", "symmetric", "--type", "1Ai", "--angle-deg", "5"]).output().unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
}

/// Issue 15 item 3: from a free return to a TLI. A DE421 free return's answer — the TLI burn from
/// the circular parking orbit, and the closest approach flown from it in the TLI targeter's
/// model (as the daemon's result carries it) — given to the onboard TLI targeter as a nav state
/// (the pre-burn parking state at the TLI epoch), targets (that perilune's radius, Moon-ME
/// latitude and inclination) and a guess read off the answer to 1 m/s and 0.01°, gives back the
/// same burn (2 iterations, 3.5e-8 km/s apart). The perilune targets come from the same
/// predictor, so this checks that the answer is complete and consistent for the TLI targeter,
/// not the free-return model against the TLI one (`closure_at_eei` does that).
#[test]
fn a_de421_free_return_answer_fed_to_the_onboard_tli_gives_the_same_burn() {
    use lunar_targeting::mission::free_return::ephemeris::tli_burn;
    use lunar_targeting::mission::free_return::{EntryTarget, FlybyGeometry, Passage};
    use lunar_targeting::mission::tli::PeriluneTargets;
    use lunar_targeting::{ForceModel, OnboardTli, SolveControl, Targeter};
    let targeter = Targeter::embedded_de421();
    let epoch = lunar_targeting::astro::EpochTdb::parse("2030-01-20T00:00:00 TDB").unwrap();
    let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
    let fr = targeter
        .ephemeris_free_return(
            epoch,
            &g,
            &EntryTarget::SEED_TLI,
            &EntryTarget::APOLLO_EEI,
            &mut SolveControl::default(),
        )
        .unwrap();
    let burn = tli_burn(&fr.model, &fr.free_return).unwrap();
    let perilune =
        targeter.predictor(ForceModel::PointMass).predict(burn.ignition_epoch, &burn.post_burn_state()).unwrap();
    let problem = OnboardTli {
        model: ForceModel::PointMass,
        nav_epoch: burn.ignition_epoch,
        nav_state: burn.pre_burn_state,
        targets: PeriluneTargets {
            radius_km: Some(perilune.radius_km),
            latitude_deg: Some(perilune.latitude_deg),
            inclination_deg: Some(perilune.inclination_deg),
        },
        corrector: Default::default(),
        // The answer's own burn, in the onboard variables: no delay, |ΔV|, and the direction's
        // pitch toward −Ĉ and yaw toward N̂ from its VNC components. (Three targets leave a
        // family of solutions over four variables: from the automatic guess the corrector finds
        // another member, 42 s later and 7.7 m/s dearer, meeting the same perilune.)
        initial_guess: Some({
            let v = burn.dv_vnc_km_s;
            let dv = v.norm();
            // Read off the wire to a metre per second and a hundredth of a degree, as a
            // consumer's display would give it: the corrector has work to do.
            [0.0, dv + 1e-3, (-v.z).atan2(v.x).to_degrees() + 0.01, (v.y / dv).asin().to_degrees() - 0.01]
        }),
    };
    let tli = targeter.onboard_tli(&problem, &mut SolveControl::default()).unwrap();
    assert!(tli.converged, "{:?}", tli.termination);
    let dt = tli.burn.ignition_epoch.tdb_seconds() - burn.ignition_epoch.tdb_seconds();
    let ddv = (tli.burn.dv_icrf_km_s - burn.dv_icrf_km_s).norm();
    eprintln!("ignition {dt:.3e} s apart, ΔV {ddv:.3e} km/s apart, {} iterations", tli.iterations);
    // The two models are one (DE421 Earth + Moon + Sun point masses) with different integrator
    // settings: the free return's perilune is met again within the corrector's tolerance.
    assert!(dt.abs() < 1e-3 && ddv < 1e-6, "ignition {dt} s, ΔV {ddv} km/s apart");
}

/// Issue 15 item 3, the CLI side: `free-return general --model de421 --json` gives what the TLI
/// targeter and a guidance consumer need (`tli_burn`: epoch, pre-burn parking state, ΔV in ICRF
/// and VNC, the closest approach's radius and Moon-ME latitude), and it is the daemon's answer
/// to the same free return, bit for bit.
#[test]
fn cli_de421_free_return_json_carries_the_tli_burn_the_daemon_answers_with() {
    use lunar_targeting::astro::ephemeris::KernelSet;
    use lunar_targeting::service::config::EngineSection;
    use lunar_targeting::service::engine::Engine;
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lunar-target"))
        .args(["free-return", "general", "--model", "de421", "--epoch", "2030-01-20T00:00:00 TDB"])
        .args(["--altitude-km", "100", "--latitude-deg", "0", "--azimuth-deg", "270", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let b = &v["tli_burn"];
    let f3 = |x: &serde_json::Value| -> [f64; 3] {
        let a = x.as_array().unwrap();
        [a[0].as_f64().unwrap(), a[1].as_f64().unwrap(), a[2].as_f64().unwrap()]
    };
    let request = lunar_proto::TargetRequest {
        header: lunar_proto::Header { proto_version: 1, sequence: 0, stamp_ns: 0, source: "t".into() },
        request_id: "fr".into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: lunar_proto::TargetSpec::FreeReturn(lunar_proto::FreeReturnSpec {
            flyby_epoch_tdb_s: 948_369_600.0,
            flyby: lunar_proto::FlybySpec { altitude_km: 100.0, latitude_deg: 0.0, azimuth_deg: 270.0 },
            tli: lunar_proto::EntrySpec { altitude_km: 350.0, flight_path_angle_deg: 0.0 },
            eei: lunar_proto::EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
        }),
    };
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let answer = engine.solve(&request, None, &mut Default::default()).unwrap();
    let burn = answer.command.as_ref().expect("a free return commands its TLI");
    assert_eq!(f3(&b["dv_icrf_km_s"]), <[f64; 3]>::from(burn.dv_icrf_km_s));
    assert_eq!(f3(&b["dv_vnc_km_s"]), <[f64; 3]>::from(burn.dv_vnc_km_s));
    assert_eq!(f3(&b["pre_burn_state"]["position_km"]), <[f64; 3]>::from(burn.pre_burn_state.position_km));
    assert_eq!(b["epoch"]["tdb_s_past_j2000"].as_f64().unwrap(), burn.ignition_epoch.tdb_seconds());
    let p = answer.perilune.unwrap();
    assert_eq!(b["closest_approach"]["radius_km"].as_f64().unwrap(), p.radius_km);
    assert_eq!(b["closest_approach"]["latitude_me_deg"].as_f64().unwrap(), p.latitude_deg);
    assert_eq!(b["frame"], "icrf_earth_centred");
}

/// Issue 15 item 4: an unreachable general free return is reported at the flyby asked for (not at
/// the end of the continuation leg that stopped, whose other angles are still at their start),
/// naming the leg, with the last member solved.
#[test]
fn an_unreachable_general_free_return_names_the_flyby_asked_for_and_the_leg() {
    let m = CrtbpModel::default();
    let g = FlybyGeometry {
        altitude_km: 5000.0,
        latitude_deg: 50.0,
        azimuth_deg: 280.0,
        flight_path_deg: 0.0,
        passage: Passage::Circumlunar,
    };
    let e = general_free_return(
        &m,
        &g,
        &EntryTarget::SEED_TLI,
        &EntryTarget::APOLLO_EEI,
        GeneralSteps::default(),
        &default_corrector(),
        &mut ctl(),
    )
    .unwrap_err();
    let text = e.to_string();
    assert!(
        text.starts_with("infeasible at h = 5000 km, φ = 50°, θ = 280°: the latitude continuation stopped"),
        "{text}"
    );
    match e {
        FreeReturnError::Infeasible { reached_latitude_deg, reached_azimuth_deg, .. } => {
            assert!((20.0..50.0).contains(&reached_latitude_deg) && reached_azimuth_deg == 270.0, "{text}");
        }
        other => panic!("{other:?}"),
    }
}
