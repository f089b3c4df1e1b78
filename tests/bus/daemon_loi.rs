//! LOI requests through lunar-targetd in this process (a real Zenoh session on a Unix socket,
//! unique namespace, no scouting): ack → telemetry → result → burn plan, the plan equal to the
//! engine's own answer bit for bit, and every session replayed with zero divergence.
use crate::support;

use lunar_proto as proto;
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::bus::client::Exchange;
use lunar_targeting::service::config::EngineSection;
use lunar_targeting::service::engine::Engine;
use lunar_targeting::solve::SolveControl;
use support::*;

async fn send(d: &TestDaemon, r: &proto::TargetRequest) -> Exchange {
    d.client.request(r, STEP, &mut |_| {}).await.expect("exchange")
}

/// A scan's repair passes run after its last progress message, silent, and in a debug build
/// on a busy machine they outlast [`STEP`] (measured: the DE421 scan below, 2026-12-17).
const SCAN_WITHIN: std::time::Duration = std::time::Duration::from_secs(300);

async fn send_scan(d: &TestDaemon, r: &proto::TargetRequest) -> Exchange {
    d.client.request(r, SCAN_WITHIN, &mut |_| {}).await.expect("exchange")
}

fn norm(v: &[f64; 3]) -> f64 {
    v.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// The succeeded exchange's plan, checked for what every LOI plan must be: four burns LOI-0 …
/// LOI-3 in order, counted, later burns later, the result without a perilune and no
/// BurnCommand (a plan of several burns goes out as the plan only).
fn loi_plan(ex: &Exchange) -> &proto::BurnPlan {
    assert_eq!(ex.ack.as_ref().expect("ack").status, proto::AckStatus::Accepted);
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Succeeded, "{}", result.message);
    assert!(result.perilune.is_none());
    assert!(ex.burn.is_none(), "an LOI commands no single BurnCommand");
    assert!(!ex.telemetry.is_empty(), "one telemetry message per NLP iteration");
    let plan = ex.plan.as_ref().expect("the burn plan");
    assert_eq!(plan.header.sequence, result.header.sequence + 1);
    assert_eq!((plan.burn_count, plan.burns.len()), (4, 4));
    for (i, b) in plan.burns.iter().enumerate() {
        assert_eq!((b.index as usize, b.label.as_str()), (i, ["LOI-0", "LOI-1", "LOI-2", "LOI-3"][i]));
    }
    for pair in plan.burns.windows(2) {
        assert!(pair[0].time_from_tli_s < pair[1].time_from_tli_s, "{pair:?}");
    }
    plan
}

// CRTBP LOI into (225°, 120°) from a general free return (seed-001 §5.4, Table 5.7: 951 m/s;
// ours 951.26 m/s in `mission::loi`): no calendar, so times from the TLI, Moon-centred rotating
// axes; the plan's ΔV equal to the engine's own, bit for bit. LOI-1 is at the LLO's altitude
// (100 km) and LOI-3 circularises there. Finite burns in the CRTBP are refused by name.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_crtbp_loi_request_is_answered_with_the_four_burn_plan() {
    let d = TestDaemon::start("loi-crtbp", |_| {}).await;
    let request = loi_request("loi-c1", proto::LoiModel::Crtbp);
    let ex = send(&d, &request).await;
    let plan = loi_plan(&ex);
    let total_m_s: f64 = plan.burns.iter().map(|b| norm(&b.dv_km_s)).sum::<f64>() * 1e3;
    assert!((total_m_s - 951.0).abs() < 3.0, "Σ|ΔV| {total_m_s} m/s (Table 5.7: 951)");
    for b in &plan.burns {
        assert_eq!(b.frame, proto::BurnFrame::CrtbpRotatingMoon);
        assert_eq!(b.epoch_tdb_s, None, "the CRTBP has no calendar");
        assert!(b.finite.is_none());
        assert!((norm(&b.dv_vnc_km_s) - norm(&b.dv_km_s)).abs() < 1e-12, "VNC is a rotation");
    }
    let loi3_altitude_km = norm(&plan.burns[3].position_km) - 1737.4;
    assert!((loi3_altitude_km - 100.0).abs() < 1.0, "LOI-3 at {loi3_altitude_km} km");

    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let direct = engine.solve(&request, None, &mut SolveControl::default()).expect("engine solves");
    assert!(direct.command.is_none());
    for (wire, own) in plan.burns.iter().zip(&direct.plan) {
        assert_eq!(wire.dv_km_s, own.dv_km_s, "same inputs, same bytes");
        assert_eq!(wire.time_from_tli_s, own.time_from_tli_s);
    }

    let mut finite = request.clone();
    finite.request_id = "loi-c2".into();
    if let proto::TargetSpec::Loi(l) = &mut finite.spec {
        l.finite_burns =
            Some(proto::FiniteBurnSpec { thrust_n: 35_000.0, specific_impulse_s: 320.0, delivered_mass_kg: 20_000.0 });
    }
    let a = send(&d, &finite).await.ack.expect("ack");
    assert_eq!((a.status, a.field.as_deref()), (proto::AckStatus::ValidationError, Some("spec.finite_burns")));
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));
}

// DE421 LOI at seed-001's example (§6.1.6.2, oracle 37): (225°, 120°), free-return epoch
// 2024-12-31 06:00 TDB, optimum 953.386 m/s ± 1, each impulse converted into a linearly
// steered 35 kN, Isp 320 s burn delivering 20000 kg (§6.2.1). Epochs are TDB, states and ΔV
// Moon-centred ICRF; the finite burns chain their masses (LOI-3 ends at the delivered mass,
// each earlier burn ends with the mass the next one starts with), and each finite burn's
// propellant is the rocket equation's within 1.04 % (oracle 46's range). The 2024 epoch is in
// the wall clock's past: a sim clock (unset) lets the plan out. A free-return epoch whose
// window leaves the ephemeris is refused at intake, naming the field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_de421_loi_request_with_finite_burns_is_answered_with_its_plan() {
    let d = TestDaemon::start("loi-de421", |c| c.clock = lunar_targeting::service::ClockMode::Sim).await;
    let model = proto::LoiModel::De421 {
        free_return_epoch_tdb_s: SEED_LOI_FREE_RETURN_TDB_S,
        earth_j2: false,
        solar_radiation_pressure: false,
    };
    let mut request = loi_request("loi-d1", model);
    let engine_spec =
        proto::FiniteBurnSpec { thrust_n: 35_000.0, specific_impulse_s: 320.0, delivered_mass_kg: 20_000.0 };
    if let proto::TargetSpec::Loi(l) = &mut request.spec {
        l.finite_burns = Some(engine_spec.clone());
    }
    let ex = send(&d, &request).await;
    let plan = loi_plan(&ex);
    let total_m_s: f64 = plan.burns.iter().map(|b| norm(&b.dv_km_s)).sum::<f64>() * 1e3;
    assert!((total_m_s - 953.386).abs() < 1.0, "Σ|ΔV| {total_m_s} m/s (oracle 37: 953.386)");
    let exhaust_km_s = engine_spec.specific_impulse_s * 9.806_65e-3;
    let mut mass_after_kg = engine_spec.delivered_mass_kg;
    for b in plan.burns.iter().rev() {
        assert_eq!(b.frame, proto::BurnFrame::IcrfMoon);
        let epoch = b.epoch_tdb_s.expect("a DE421 burn has its epoch");
        let f = b.finite.as_ref().expect("the finite burn");
        assert!(f.start_epoch_tdb_s < epoch && epoch < f.start_epoch_tdb_s + f.duration_s, "{b:?}");
        assert_eq!(f.mass_after_kg, mass_after_kg, "{}: masses chain from the delivered mass", b.label);
        let rocket_kg = mass_after_kg * (norm(&b.dv_km_s) / exhaust_km_s).exp_m1();
        let excess = (f.mass_before_kg - f.mass_after_kg) / rocket_kg - 1.0;
        assert!((0.0..=0.0104).contains(&excess), "{}: {:.4} % over the rocket equation", b.label, excess * 100.0);
        mass_after_kg = f.mass_before_kg;
    }

    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let direct = engine.solve(&request, None, &mut SolveControl::default()).expect("engine solves");
    assert_eq!(plan.burns.len(), direct.plan.len());
    for (wire, own) in plan.burns.iter().zip(&direct.plan) {
        assert_eq!(wire.dv_km_s, own.dv_km_s, "same inputs, same bytes");
        assert_eq!(wire.epoch_tdb_s, own.epoch_tdb_s);
        assert_eq!(wire.finite, own.finite);
    }

    let mut late = loi_request(
        "loi-late",
        proto::LoiModel::De421 {
            free_return_epoch_tdb_s: 1_577_880_000.0,
            earth_j2: false,
            solar_radiation_pressure: false,
        },
    );
    late.request_id = "loi-late".into();
    let a = send(&d, &late).await.ack.expect("ack");
    assert_eq!(a.status, proto::AckStatus::ValidationError, "{a:?}");
    assert_eq!(a.field.as_deref(), Some("spec.model.free_return_epoch_tdb_s"));
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));

    // Drawn for Foxglove (export and the live view share the code): the legs flown again from
    // the plan's pre-burn states and impulses meet the next burn (issue 18).
    let file = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"));
    let recording = lunar_targeting::record::replay::Recording::read(&std::fs::read(file.unwrap()).unwrap()).unwrap();
    let out = std::env::temp_dir().join(format!("lt-export-loi-{}.mcap", std::process::id()));
    let report = lunar_targeting::record::export::export(&recording, &out, None).unwrap();
    let _ = std::fs::remove_file(&out);
    eprintln!("LOI legs end {:?} km from the next burn", report.loi_leg_error_km);
    assert_eq!(report.loi_leg_error_km.len(), 3, "LOI-0 → 1 → 2 → 3: {report:?}");
    assert!(report.loi_leg_error_km.iter().all(|e| *e < 1.0), "{report:?}");
    assert_eq!(report.scene_updates, 2, "the Earth and the LOI");
}

// Seed-001 §6.2.5's one-burn LOI on the bus (oracle 46: 7047 kg ± 5 at (130°, 90°); ours 7100.9
// kg in `mission::loi`, 0.75 % over the rocket equation of our impulsive 947.31 m/s, inside the
// seed's 0–1.04 %: docs/loi.md). The plan is LOI-0 and LOI-3, both finite from the start: each
// burn's epoch is its start, its masses chain back from the delivered 20000 kg, and its ΔV is the
// thrust's ∫ T/m û dt: at most the rocket equation's c ln(m₀/m_f), and at least its cosine of the
// steering's widest angle from the burn's middle direction. The plan equals the engine's own bit for
// bit, a free-return epoch out of the ephemeris is refused by field, and the session replays.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_steered_loi_request_is_answered_with_its_finite_burn_plan() {
    let d = TestDaemon::start("loi-steered", |c| c.clock = lunar_targeting::service::ClockMode::Sim).await;
    let request = steered_loi_request("loi-s1");
    let ex = send(&d, &request).await;
    assert_eq!(ex.ack.as_ref().expect("ack").status, proto::AckStatus::Accepted);
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Succeeded, "{}", result.message);
    assert!(ex.burn.is_none(), "a steered LOI commands no single BurnCommand");
    assert!(!ex.telemetry.is_empty(), "one telemetry message per NLP iteration");
    let plan = ex.plan.as_ref().expect("the burn plan");
    let labels: Vec<&str> = plan.burns.iter().map(|b| b.label.as_str()).collect();
    assert_eq!((plan.burn_count, labels), (2, vec!["LOI-0", "LOI-3"]));
    let exhaust_km_s = 320.0 * 9.806_65e-3;
    let mut mass_after_kg = 20_000.0;
    for b in plan.burns.iter().rev() {
        assert_eq!(b.frame, proto::BurnFrame::IcrfMoon);
        let f = b.finite.as_ref().expect("every burn is finite");
        assert_eq!(b.epoch_tdb_s, Some(f.start_epoch_tdb_s), "{}: given at its start", b.label);
        assert_eq!(f.mass_after_kg, mass_after_kg, "{}: masses chain from the delivered mass", b.label);
        let rocket_km_s = exhaust_km_s * (f.mass_before_kg / f.mass_after_kg).ln();
        // |∫ w û| ≥ ∫ w û·û_mid ≥ cos φ ∫ w, φ the widest angle of û(t) from the burn's
        // middle direction: the turning loss is bounded by the sweep.
        let proto::Steering::Linear {
            right_ascension_rad,
            declination_rad,
            right_ascension_rate_rad_s,
            declination_rate_rad_s,
        } = f.steering;
        let direction = |t: f64| {
            let (a, d) =
                (right_ascension_rad + right_ascension_rate_rad_s * t, declination_rad + declination_rate_rad_s * t);
            [a.cos() * d.cos(), a.sin() * d.cos(), d.sin()]
        };
        let mid = direction(f.duration_s / 2.0);
        let widest = (0..=100)
            .map(|k| direction(f.duration_s * f64::from(k) / 100.0))
            .map(|u| (u[0] * mid[0] + u[1] * mid[1] + u[2] * mid[2]).clamp(-1.0, 1.0).acos())
            .fold(0.0, f64::max);
        let ratio = norm(&b.dv_km_s) / rocket_km_s;
        eprintln!("{}: thrust ΔV / rocket equation {ratio:.6}, sweep ±{:.3}°", b.label, widest.to_degrees());
        assert!(ratio <= 1.0 + 1e-12 && ratio >= widest.cos() - 1e-9, "{}: {ratio} (cos φ {})", b.label, widest.cos());
        mass_after_kg = f.mass_before_kg;
    }
    let propellant_kg = mass_after_kg - 20_000.0;
    assert!((7047.0 - 5.0..=7047.0 * 1.0104).contains(&propellant_kg), "{propellant_kg} kg (oracle 46: 7047)");
    assert!(result.message.contains("propellant"), "{}", result.message);

    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let direct = engine.solve(&request, None, &mut SolveControl::default()).expect("engine solves");
    assert_eq!(plan.burns, direct.plan, "same inputs, same bytes");

    let mut late = steered_loi_request("loi-s2");
    if let proto::TargetSpec::SteeredLoi(s) = &mut late.spec {
        s.free_return_epoch_tdb_s = 1_577_880_000.0;
    }
    let a = send(&d, &late).await.ack.expect("ack");
    assert_eq!(
        (a.status, a.field.as_deref()),
        (proto::AckStatus::ValidationError, Some("spec.free_return_epoch_tdb_s"))
    );
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));
}

// A 2 × 2 scan around seed-001's LLO from the fixed 0Ai free return (Fig. 5.9): one progress
// message per cell, in cell order on the telemetry's sequence, then the grid (after the result,
// no burns), equal to the engine's own scan. (225°, 120°) costs Table 5.1's optimum, 1206 m/s
// (oracle 26; ours 1206.17). The session replays with zero divergence.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_scan_request_streams_its_cells_in_order_and_ends_with_the_grid() {
    let d = TestDaemon::start("scan", |_| {}).await;
    let request = scan_request("scan-1", axis(215.0, 10.0, 2), axis(110.0, 10.0, 2));
    let ex = send_scan(&d, &request).await;
    assert_eq!(ex.ack.as_ref().expect("ack").status, proto::AckStatus::Accepted);
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Succeeded, "{}", result.message);
    assert!(ex.burn.is_none() && ex.plan.is_none(), "a scan commands no burn");
    let cells: Vec<u32> = ex.progress.iter().map(|p| p.cell_index).collect();
    assert_eq!(cells, [0, 1, 2, 3], "one progress message per cell, in cell order");
    for (k, p) in ex.progress.iter().enumerate() {
        assert_eq!((p.header.sequence, p.cell_count), (k as u64 + 1, 4));
    }
    assert_eq!(result.header.sequence, 5);
    let grid = ex.grid.as_ref().expect("the grid");
    assert_eq!(grid.header.sequence, 6);
    let seed_cell = &grid.cells[3]; // (225°, 120°)
    let proto::CellOutcome::Solved { total_dv_km_s } = seed_cell else { panic!("{seed_cell:?}") };
    assert!((total_dv_km_s * 1e3 - 1206.17).abs() < 0.5, "{} m/s", total_dv_km_s * 1e3);

    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let never = std::sync::atomic::AtomicBool::new(false);
    let direct = engine.scan(&request.spec, 1, &never, &mut |_| {}).expect("the engine scans");
    assert_eq!(direct.grid.as_ref().unwrap().cells, grid.cells, "one thread or two, the same grid");
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));
}

// A cancel during a scan stops its remaining cells: the cells told before it keep their
// outcomes, every later one is Canceled, the result is CANCELED and the grid still follows it.
// Replayed, the scan stops after the same cell: zero divergence.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_canceled_scan_keeps_the_cells_told_before_the_cancel() {
    let d = TestDaemon::start("scan-cancel", |_| {}).await;
    let request = scan_request("scan-c", axis(200.0, 10.0, 4), axis(100.0, 10.0, 3));
    let mut follower = d.client.follow("scan-c", "sc1").await.unwrap();
    follower.expects_grid = true;
    let progress = d.client.session.declare_subscriber(d.client.keys.progress("scan-c")).await.unwrap();
    d.client.put_when_matched(&d.client.keys.request(), encode_request(&request), STEP).await.unwrap();
    for _ in 0..2 {
        tokio::time::timeout(STEP, progress.recv_async()).await.expect("progress").unwrap();
    }
    d.client
        .publish_cancel(proto::CancelRequest { header: header(), request_id: "scan-c".into() }, STEP)
        .await
        .unwrap();
    let ex = follower.collect(STEP, &mut |_| {}).await.unwrap();
    let result = ex.result.expect("result");
    assert_eq!(result.state, proto::GoalState::Canceled, "{}", result.message);
    let grid = ex.grid.expect("a canceled scan's grid");
    assert_eq!(grid.header.sequence, result.header.sequence + 1);
    let told = grid.cells.iter().take_while(|c| !matches!(c, proto::CellOutcome::Canceled)).count();
    assert!((2..12).contains(&told), "{told} cells told before the cancel");
    assert!(grid.cells[told..].iter().all(|c| matches!(c, proto::CellOutcome::Canceled)), "{:?}", grid.cells);
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));
}

// A DE421 scan (issue 15): the CRTBP scan from a general free return, then each cell carried
// into DE421 with the flyby at seed-001's 2024-12-31 06:00 (the CLI's `loi scan --model
// de421`). One progress message per DE421 cell, in cell order, then the grid, equal to the
// engine's own on one thread. (225°, 120°) is oracle 37's 953.386 ± 1 m/s. A flyby epoch whose
// window leaves the ephemeris is refused at intake by field. The session replays exactly.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_de421_scan_request_streams_its_de421_cells_and_ends_with_the_grid() {
    let d = TestDaemon::start("scan-de421", |_| {}).await;
    let de421_scan = |id: &str, free_return_epoch_tdb_s: f64| proto::TargetRequest {
        spec: proto::TargetSpec::De421Scan(proto::De421ScanSpec {
            llo_altitude_km: 100.0,
            node_longitudes: axis(225.0, 10.0, 1),
            inclinations: axis(110.0, 10.0, 2),
            free_return_epoch_tdb_s,
            earth_j2: false,
            solar_radiation_pressure: false,
        }),
        ..scan_request(id, axis(0.0, 1.0, 1), axis(90.0, 1.0, 1))
    };
    let request = de421_scan("scan-d1", SEED_LOI_FREE_RETURN_TDB_S);
    let ex = send_scan(&d, &request).await;
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Succeeded, "{}", result.message);
    assert!(result.message.contains("DE421 LOI scan 1 × 2"), "{}", result.message);
    assert!(ex.burn.is_none() && ex.plan.is_none(), "a scan commands no burn");
    let cells: Vec<(u32, f64)> = ex.progress.iter().map(|p| (p.cell_index, p.inclination_deg)).collect();
    assert_eq!(cells, [(0, 110.0), (1, 120.0)], "one progress message per cell, in cell order");
    let grid = ex.grid.as_ref().expect("the grid");
    let proto::CellOutcome::Solved { total_dv_km_s } = &grid.cells[1] else { panic!("{:?}", grid.cells) };
    assert!((total_dv_km_s * 1e3 - 953.386).abs() < 1.0, "{} m/s (oracle 37: 953.386)", total_dv_km_s * 1e3);

    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let never = std::sync::atomic::AtomicBool::new(false);
    let direct = engine.scan(&request.spec, 1, &never, &mut |_| {}).expect("the engine scans");
    assert_eq!(direct.grid.as_ref().unwrap().cells, grid.cells, "one thread or two, the same grid");

    // A flyby at 2050-01-01, whose free return's window leaves DE421: refused by field.
    let late = send(&d, &de421_scan("scan-d2", 1_577_880_000.0)).await;
    let ack = late.ack.as_ref().expect("ack");
    assert_eq!(ack.status, proto::AckStatus::ValidationError, "{}", ack.message);
    assert_eq!(ack.field.as_deref(), Some("spec.free_return_epoch_tdb_s"));
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));
}
