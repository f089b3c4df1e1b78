//! Free-return feasibility maps through lunar-targetd in this process (a real Zenoh session on a
//! Unix socket, unique namespace, no scouting): ack → a `MapProgress` per decided cell → result →
//! `FeasibilityGrid`, the grid equal to the engine's own bit for bit, a cancel that keeps the
//! cells decided before it, and every session replayed with zero divergence.
use crate::support;

use std::collections::BTreeSet;

use lunar_proto as proto;
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::mission::free_return::{EntryTarget, FlybyGeometry, Passage};
use lunar_targeting::service::config::EngineSection;
use lunar_targeting::service::engine::Engine;
use lunar_targeting::{SolveControl, Targeter};
use support::*;

fn map_request(request_id: &str, latitudes: proto::GridAxis, azimuths: proto::GridAxis) -> proto::TargetRequest {
    proto::TargetRequest {
        header: header(),
        request_id: request_id.into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: proto::TargetSpec::FeasibilityMap(proto::FeasibilityMapSpec {
            flyby_altitude_km: 100.0,
            latitudes,
            azimuths,
            tli: proto::EntrySpec { altitude_km: 350.0, flight_path_angle_deg: 0.0 },
            eei: proto::EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
        }),
    }
}

fn impulse(c: &proto::MapCell) -> Option<f64> {
    match c {
        proto::MapCell::Reached { tli_impulse_rotating_km_s, .. } => Some(*tli_impulse_rotating_km_s),
        _ => None,
    }
}

// Seed-001 Fig. 3.16 / digest §9 item 21 (general free returns at a 100 km flyby are feasible to
// about ±13° of latitude; ours reach 13.48°), on a 5 × 5 map, φ −20° … 20°, θ 250° … 290° in 10°
// steps: every cell is told once; |φ| = 20° is not reached and |φ| = 10° is at θ = 270°. The map
// is symmetric about the Earth–Moon plane and, at φ = 0, about θ = 270° (the CRTBP's mirror
// images), to 1e-11 km/s. The centre cell's TLI impulse is the general free return solved
// directly there (`Targeter::general_free_return`) to 1e-9 km/s, and the grid equals the
// engine's own. A latitude axis beyond 90° is refused by field. The session replays.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_feasibility_map_tells_every_cell_and_ends_with_the_map() {
    let d = TestDaemon::start("map", |_| {}).await;
    let request = map_request("map-1", axis(-20.0, 10.0, 5), axis(250.0, 10.0, 5));
    let ex = d.client.request(&request, STEP, &mut |_| {}).await.expect("exchange");
    assert_eq!(ex.ack.as_ref().expect("ack").status, proto::AckStatus::Accepted);
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Succeeded, "{}", result.message);
    assert!(ex.burn.is_none() && ex.plan.is_none(), "a map commands no burn");
    let map = ex.map.as_ref().expect("the map");
    assert_eq!(map.header.sequence, result.header.sequence + 1);
    let told: BTreeSet<u32> = ex.map_progress.iter().map(|p| p.cell_index).collect();
    assert_eq!((ex.map_progress.len(), told.len()), (25, 25), "every cell told once");
    for p in &ex.map_progress {
        assert_eq!(p.cell, map.cells[p.cell_index as usize], "progress and map agree at {p:?}");
    }
    let at = |i: usize, j: usize| impulse(&map.cells[i * 5 + j]);
    for j in 0..5 {
        assert_eq!((at(0, j), at(4, j)), (None, None), "|φ| = 20° is beyond the ±13° of item 21");
    }
    let centre = at(2, 2).expect("(0°, 270°) is reached");
    for (a, b) in [(at(1, 2), at(3, 2)), (at(2, 1), at(2, 3))] {
        let (a, b) = (a.expect("reached"), b.expect("reached"));
        assert!((a - b).abs() < 1e-11, "mirror cells {a} and {b}");
    }
    let targeter = Targeter::embedded_de421();
    let geometry = FlybyGeometry {
        altitude_km: 100.0,
        latitude_deg: 0.0,
        azimuth_deg: 270.0,
        flight_path_deg: 0.0,
        passage: Passage::Circumlunar,
    };
    let (tli, eei) = (
        EntryTarget { altitude_km: 350.0, flight_path_deg: 0.0 },
        EntryTarget { altitude_km: 121.0, flight_path_deg: -6.0 },
    );
    let direct = targeter.general_free_return(&geometry, &tli, &eei, &mut SolveControl::default()).unwrap();
    let direct_km_s = direct.tli_impulse_km_s(targeter.crtbp());
    assert!((centre - direct_km_s).abs() < 1e-9, "continued {centre} vs solved {direct_km_s} km/s");

    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let proto::TargetSpec::FeasibilityMap(spec) = &request.spec else { unreachable!() };
    let never = std::sync::atomic::AtomicBool::new(false);
    let own = engine.feasibility_map(spec, &never, &mut |_| {}).expect("the engine maps");
    assert_eq!(own.map.expect("its map").cells, map.cells, "same inputs, same bytes");

    let bad = map_request("map-2", axis(70.0, 10.0, 4), axis(250.0, 10.0, 5));
    let a = d.client.request(&bad, STEP, &mut |_| {}).await.unwrap().ack.expect("ack");
    assert_eq!((a.status, a.field.as_deref()), (proto::AckStatus::ValidationError, Some("spec.latitudes.first_deg")));
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));
}

// A cancel during a map stops its sweep: the cells told before it keep their outcomes, every
// other is Canceled, the result is CANCELED and the map still follows it. Replayed, the sweep
// stops after the same cell: zero divergence.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_canceled_map_keeps_the_cells_told_before_the_cancel() {
    let d = TestDaemon::start("map-cancel", |_| {}).await;
    let request = map_request("map-c", axis(-12.0, 3.0, 9), axis(260.0, 2.5, 9));
    let mut follower = d.client.follow("map-c", "sc1").await.unwrap();
    follower.expects_map = true;
    let progress = d.client.session.declare_subscriber(d.client.keys.map_progress("map-c")).await.unwrap();
    d.client.put_when_matched(&d.client.keys.request(), encode_request(&request), STEP).await.unwrap();
    for _ in 0..3 {
        tokio::time::timeout(STEP, progress.recv_async()).await.expect("progress").unwrap();
    }
    d.client.publish_cancel(proto::CancelRequest { header: header(), request_id: "map-c".into() }, STEP).await.unwrap();
    let ex = follower.collect(STEP, &mut |_| {}).await.unwrap();
    let result = ex.result.expect("result");
    assert_eq!(result.state, proto::GoalState::Canceled, "{}", result.message);
    let map = ex.map.expect("a canceled map's cells");
    let told: Vec<usize> = ex.map_progress.iter().map(|p| p.cell_index as usize).collect();
    assert!((3..81).contains(&told.len()), "{} cells told before the cancel", told.len());
    for (k, c) in map.cells.iter().enumerate() {
        assert_eq!(told.contains(&k), *c != proto::MapCell::Canceled, "cell {k}: {c:?}");
    }
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));
}
