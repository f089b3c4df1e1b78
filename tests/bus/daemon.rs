//! lunar-targetd in this process, over a real Zenoh session on a Unix socket per test, with a
//! unique namespace, multicast and gossip scouting off, readiness by liveliness.
use crate::support;

use lunar_proto as proto;
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::bus::client::Exchange;
use lunar_targeting::service::config::EngineSection;
use lunar_targeting::service::engine::Engine;
use lunar_targeting::solve::SolveControl;
use support::*;

async fn send_raw(d: &TestDaemon, rid: &str, bytes: Vec<u8>) -> Exchange {
    let follower = d.client.follow(rid, "sc1").await.expect("follow");
    d.client.put_when_matched(&d.client.keys.request(), bytes, STEP).await.expect("put");
    follower.collect(STEP, &mut |_| {}).await.expect("exchange")
}

async fn send(d: &TestDaemon, r: &proto::TargetRequest) -> Exchange {
    d.client.request(r, STEP, &mut |_| {}).await.expect("exchange")
}

/// The daemon still answers a real request after a bad input.
async fn assert_healthy(d: &TestDaemon, rid: &str) {
    let ex = send(d, &nominal_tli(rid)).await;
    assert!(ex.succeeded(), "daemon unhealthy after bad input: {ex:?}");
}

fn ack_of(ex: &Exchange) -> &proto::RequestAck {
    ex.ack.as_ref().expect("an ack")
}

// seed-000 nominal case through the bus: the burn equals the engine's own answer bit for bit.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn nominal_tli_request_gets_ack_telemetry_result_and_the_engines_burn() {
    // seed-000's own epoch is in the wall clock's past: a sim clock (unset) lets it burn.
    let d = TestDaemon::start("nominal", |c| c.clock = lunar_targeting::service::ClockMode::Sim).await;
    let request = seed_nominal_tli("nominal-1");
    let ex = send(&d, &request).await;
    let ack = ack_of(&ex);
    assert_eq!(ack.status, proto::AckStatus::Accepted);
    assert_eq!(ack.header.sequence, 0);
    assert!(!ex.telemetry.is_empty(), "one telemetry message per iteration");
    for (i, t) in ex.telemetry.iter().enumerate() {
        assert_eq!(t.header.sequence, i as u64 + 1, "telemetry follows the ack in order");
        assert_eq!(t.request_id, "nominal-1");
    }
    assert!(ex.telemetry.last().unwrap().tolerance_ratio < 1.0, "the last iteration is converged");
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Succeeded, "{}", result.message);
    assert_eq!(result.header.sequence, ex.telemetry.len() as u64 + 1);
    let p = result.perilune.as_ref().expect("perilune");
    assert!((p.radius_km - 2605.5).abs() < 1e-2, "r_p {}", p.radius_km);
    assert!((p.latitude_deg - 3.0).abs() < 1e-3, "latitude {}", p.latitude_deg);
    let burn = ex.burn.as_ref().expect("burn");
    assert_eq!(burn.header.sequence, result.header.sequence + 1);
    assert_eq!(burn.vehicle, "sc1");
    // The same burn as a one-burn plan (every success has one; an LOI has four).
    let plan = ex.plan.as_ref().expect("burn plan");
    assert_eq!((plan.header.sequence, plan.burn_count, plan.burns.len()), (burn.header.sequence + 1, 1, 1));
    let planned = &plan.burns[0];
    assert_eq!((planned.index, planned.label.as_str(), planned.frame), (0, "TLI", proto::BurnFrame::IcrfEarth));
    assert_eq!((planned.epoch_tdb_s, planned.time_from_tli_s), (Some(burn.ignition_epoch_tdb_s), Some(0.0)));
    assert_eq!((planned.dv_km_s, planned.dv_vnc_km_s), (burn.dv_icrf_km_s, burn.dv_vnc_km_s));

    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let direct = engine.solve(&request, None, &mut SolveControl::default()).expect("engine solves");
    assert_eq!(
        burn.dv_icrf_km_s,
        <[f64; 3]>::from(direct.command.as_ref().unwrap().dv_icrf_km_s),
        "same inputs, same bytes"
    );
    assert_eq!(burn.ignition_epoch_tdb_s, direct.command.as_ref().unwrap().ignition_epoch.tdb_seconds());
    assert_eq!(ex.telemetry.len(), direct.iterations);
    // seed-000 nominal: ΔV ≈ 3.1 km/s (ours 3.104093 km/s, docs/tli.md).
    let dv = burn.dv_icrf_km_s.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((dv - 3.104093).abs() < 1e-5, "|ΔV| = {dv}");

    let hk = d.housekeeping_until(|hk| hk.jobs_done >= 1).await;
    assert_eq!(hk.commands_accepted, 1);
    assert_eq!(hk.jobs_failed, 0);
    assert_eq!(hk.lifecycle, proto::Lifecycle::Running);
    let report = d.stop().await;
    assert!(report.drained);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn undecodable_bytes_are_a_format_error_event_and_counted() {
    let d = TestDaemon::start("garbage", |_| {}).await;
    let events = d.events().await;
    d.client.put_when_matched(&d.client.keys.request(), vec![0xff; 7], STEP).await.unwrap();
    let e = next_event_with_code(&events, "FORMAT_ERROR").await;
    assert_eq!(e.severity, proto::Severity::Warning);
    d.housekeeping_until(|hk| hk.commands_rejected == 1).await;
    assert_healthy(&d, "after-garbage").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn trailing_bytes_are_answered_format_error_on_the_request_ack_key() {
    let d = TestDaemon::start("trailing", |_| {}).await;
    let mut bytes = encode_request(&nominal_tli("trail-1"));
    bytes.extend_from_slice(&[0, 1, 2]);
    let ex = send_raw(&d, "trail-1", bytes).await;
    let ack = ack_of(&ex);
    assert_eq!(ack.status, proto::AckStatus::FormatError);
    assert!(ack.message.contains("3 trailing bytes"), "{}", ack.message);
    assert!(ex.result.is_none());
    d.housekeeping_until(|hk| hk.commands_rejected == 1 && hk.commands_accepted == 0).await;
    assert_healthy(&d, "after-trailing").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn oversize_payload_is_a_format_error() {
    let d = TestDaemon::start("oversize", |_| {}).await;
    let mut bytes = encode_request(&nominal_tli("big-1"));
    bytes.resize(proto::MAX_MESSAGE_BYTES + 1, 0);
    let ex = send_raw(&d, "big-1", bytes).await;
    let ack = ack_of(&ex);
    assert_eq!(ack.status, proto::AckStatus::FormatError);
    assert!(ack.message.contains("exceeds"), "{}", ack.message);
    d.housekeeping_until(|hk| hk.commands_rejected == 1).await;
    assert_healthy(&d, "after-oversize").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_envelope_version_is_a_format_error_naming_the_version() {
    let d = TestDaemon::start("version", |_| {}).await;
    let mut bytes = encode_request(&nominal_tli("v2-1"));
    bytes[0] = 1; // a "v2" envelope
    let ex = send_raw(&d, "v2-1", bytes).await;
    let ack = ack_of(&ex);
    assert_eq!(ack.status, proto::AckStatus::FormatError);
    assert!(ack.message.contains("version tag 1"), "{}", ack.message);
    d.housekeeping_until(|hk| hk.commands_rejected == 1).await;
    assert_healthy(&d, "after-version").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn nan_and_infinite_fields_are_validation_errors_naming_the_field() {
    let d = TestDaemon::start("nan", |_| {}).await;
    let mut r = nominal_tli("nan-1");
    if let proto::TargetSpec::Tli(t) = &mut r.spec {
        t.targets.radius_km = Some(f64::NAN);
    }
    let ex = send(&d, &r).await;
    assert_eq!(ack_of(&ex).status, proto::AckStatus::ValidationError);
    assert_eq!(ack_of(&ex).field.as_deref(), Some("spec.targets.radius_km"));
    let mut r = nominal_tli("inf-1");
    if let proto::TargetSpec::Tli(t) = &mut r.spec {
        t.departure = proto::TliDeparture::Coplanar { epoch_tdb_s: f64::INFINITY, parking_altitude_km: 300.0 };
    }
    let ex = send(&d, &r).await;
    assert_eq!(ack_of(&ex).field.as_deref(), Some("spec.departure.epoch_tdb_s"));
    d.housekeeping_until(|hk| hk.commands_rejected == 2).await;
    assert_healthy(&d, "after-nan").await;
    d.stop().await;
}

fn nav(vehicle: &str, position_km: [f64; 3]) -> proto::NavState {
    proto::NavState {
        header: header(),
        vehicle: vehicle.into(),
        epoch_tdb_s: 10.0 * 86_400.0,
        frame: proto::StateFrame::IcrfEarth,
        position_km,
        velocity_km_s: [0.0, 7.7, 0.0],
    }
}

fn from_nav(request_id: &str, vehicle: &str) -> proto::TargetRequest {
    let mut r = nominal_tli(request_id);
    r.vehicle = vehicle.into();
    if let proto::TargetSpec::Tli(t) = &mut r.spec {
        t.departure = proto::TliDeparture::FromNavState;
    }
    r
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn nav_state_inside_the_earth_is_rejected_naming_position_and_not_stored() {
    let d = TestDaemon::start("inside", |_| {}).await;
    let events = d.events().await;
    d.client.publish_nav(nav("sc9", [1000.0, 0.0, 0.0]), STEP).await.unwrap();
    let e = next_event_with_code(&events, "VALIDATION_ERROR").await;
    assert!(e.message.contains("position_km") && e.message.contains("inside the Earth"), "{}", e.message);
    d.housekeeping_until(|hk| hk.commands_rejected == 1).await;
    // Not stored: a request that needs it finds no nav state for the vehicle.
    let ex = send(&d, &from_nav("inside-1", "sc9")).await;
    assert_eq!(ack_of(&ex).field.as_deref(), Some("vehicle"));
    assert_healthy(&d, "after-inside").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unknown_vehicle_is_a_validation_error_naming_vehicle() {
    let d = TestDaemon::start("vehicle", |_| {}).await;
    let ex = send(&d, &from_nav("who-1", "nobody")).await;
    let ack = ack_of(&ex);
    assert_eq!(ack.status, proto::AckStatus::ValidationError);
    assert_eq!(ack.field.as_deref(), Some("vehicle"));
    assert!(ack.message.contains("nobody"));
    d.housekeeping_until(|hk| hk.commands_rejected == 1).await;
    assert_healthy(&d, "after-vehicle").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn unreachable_target_is_aborted_with_an_execution_error() {
    let d = TestDaemon::start("unreachable", |_| {}).await;
    // A parking orbit coplanar with the Moon's orbit cannot reach a perilune at 60° latitude.
    let mut r = nominal_tli("far-1");
    if let proto::TargetSpec::Tli(t) = &mut r.spec {
        t.targets.latitude_deg = Some(60.0);
    }
    let ex = send(&d, &r).await;
    assert_eq!(ack_of(&ex).status, proto::AckStatus::Accepted);
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Aborted);
    assert!(result.message.starts_with("EXECUTION_ERROR"), "{}", result.message);
    assert!(ex.burn.is_none(), "no burn for a failed solve");
    d.housekeeping_until(|hk| hk.jobs_failed == 1).await;
    assert_healthy(&d, "after-unreachable").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn duplicate_request_id_is_answered_from_the_stored_result_without_rerunning() {
    let d = TestDaemon::start("duplicate", |_| {}).await;
    let first = send(&d, &nominal_tli("dup-1")).await;
    assert!(first.succeeded());
    let again = send(&d, &nominal_tli("dup-1")).await;
    assert_eq!(ack_of(&again).status, proto::AckStatus::Duplicate);
    assert!(again.telemetry.is_empty(), "not re-run");
    assert_eq!(again.result, first.result, "the stored result, byte for byte");
    assert!(again.burn.is_none(), "a burn command goes out once per request id: {:?}", again.burn);
    let hk = d.housekeeping_until(|hk| hk.commands_rejected >= 1).await;
    assert_eq!(hk.commands_rejected, 1, "one DUPLICATE: the client asks by query, it never resends");
    assert_eq!(hk.jobs_done, 1);
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_full_queue_answers_busy_and_every_accepted_request_finishes() {
    let d = TestDaemon::start("busy", |c| {
        c.workers = 1;
        c.queue_capacity = 1;
    })
    .await;
    // Follow all, then send all at once: one runs, one waits, the rest are BUSY.
    let mut followers = Vec::new();
    for i in 0..5 {
        followers.push(d.client.follow(&format!("busy-{i}"), "sc1").await.unwrap());
    }
    for i in 0..5 {
        let bytes = encode_request(&nominal_tli(&format!("busy-{i}")));
        d.client.put_when_matched(&d.client.keys.request(), bytes, STEP).await.unwrap();
    }
    let mut statuses = Vec::new();
    for f in &followers {
        let ex = f.collect(STEP, &mut |_| {}).await.unwrap();
        let status = ack_of(&ex).status;
        if status == proto::AckStatus::Accepted {
            assert!(ex.succeeded(), "accepted requests finish: {ex:?}");
        }
        statuses.push(status);
    }
    let busy = statuses.iter().filter(|s| **s == proto::AckStatus::Busy).count();
    let accepted = statuses.iter().filter(|s| **s == proto::AckStatus::Accepted).count();
    assert_eq!(busy + accepted, 5, "{statuses:?}");
    // One running and at most one waiting (whether the worker has taken the first job off the
    // queue when the second arrives is a race): the other three or four are BUSY.
    assert!((1..=2).contains(&accepted) && busy >= 3, "{statuses:?}");
    d.housekeeping_until(|hk| hk.commands_rejected == busy as u64 && hk.jobs_done == accepted as u64).await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_of_an_unknown_id_is_rejected_naming_request_id() {
    let d = TestDaemon::start("cancel-unknown", |_| {}).await;
    let follower = d.client.follow("ghost", "sc1").await.unwrap();
    d.client.publish_cancel(proto::CancelRequest { header: header(), request_id: "ghost".into() }, STEP).await.unwrap();
    let ex = follower.collect(STEP, &mut |_| {}).await.unwrap();
    let ack = ack_of(&ex);
    assert_eq!(ack.status, proto::AckStatus::ValidationError);
    assert_eq!(ack.field.as_deref(), Some("request_id"));
    d.housekeeping_until(|hk| hk.commands_rejected == 1).await;
    assert_healthy(&d, "after-cancel").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_deadline_already_past_is_an_execution_error_naming_deadline() {
    let d = TestDaemon::start("deadline", |_| {}).await;
    let mut r = nominal_tli("late-1");
    r.deadline_ns = Some(1_000_000_000); // 1970-01-01T00:00:01 in the wall clock
    let ex = send(&d, &r).await;
    let ack = ack_of(&ex);
    assert_eq!(ack.status, proto::AckStatus::ExecutionError);
    assert_eq!(ack.field.as_deref(), Some("deadline_ns"));
    d.housekeeping_until(|hk| hk.commands_rejected == 1).await;
    assert_healthy(&d, "after-deadline").await;
    d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_of_a_running_request_ends_it_canceled() {
    let d = TestDaemon::start("cancel", |c| c.queue_capacity = 4).await;
    let follower = d.client.follow("long-1", "sc1").await.unwrap();
    // The unreachable latitude keeps the solver busy long enough to cancel it mid-run.
    let mut r = nominal_tli("long-1");
    if let proto::TargetSpec::Tli(t) = &mut r.spec {
        t.targets.latitude_deg = Some(60.0);
    }
    d.client.put_when_matched(&d.client.keys.request(), encode_request(&r), STEP).await.unwrap();
    // Cancel once the first telemetry shows it running.
    let feedback = d.client.session.declare_subscriber(d.client.keys.feedback("long-1")).await.unwrap();
    tokio::time::timeout(STEP, feedback.recv_async()).await.expect("telemetry").unwrap();
    d.client
        .publish_cancel(proto::CancelRequest { header: header(), request_id: "long-1".into() }, STEP)
        .await
        .unwrap();
    let ex = follower.collect(STEP, &mut |_| {}).await.unwrap();
    let result = ex.result.expect("result");
    assert_eq!(result.state, proto::GoalState::Canceled, "{}", result.message);
    let dir = d.config.record.dir.clone();
    d.stop().await;
    // Replay meets the recorded cancel input before the job (it runs jobs at their finish): the
    // replayed solve must still stop where the live one did, not at once.
    assert_eq!(replay_session(&dir), (1, 0));
}

// Shutdown while jobs run and wait: every accepted request still gets a final result.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn shutdown_while_jobs_run_gives_every_accepted_request_a_final_result() {
    let d = TestDaemon::start("shutdown", |c| {
        c.workers = 1;
        c.queue_capacity = 8;
        c.drain_timeout_ms = 0;
    })
    .await;
    // Subscribed before the requests go out: the first job's telemetry can come before
    // intake has acked the fourth (its guess scans and stalled starts are quick).
    let feedback = d.client.session.declare_subscriber(d.client.keys.feedback("sd-0")).await.unwrap();
    let mut followers = Vec::new();
    for i in 0..4 {
        let rid = format!("sd-{i}");
        followers.push(d.client.follow(&rid, "sc1").await.unwrap());
        let mut r = nominal_tli(&rid);
        if let proto::TargetSpec::Tli(t) = &mut r.spec {
            t.targets.latitude_deg = Some(60.0); // long-running
        }
        d.client.put_when_matched(&d.client.keys.request(), encode_request(&r), STEP).await.unwrap();
    }
    d.housekeeping_until(|hk| hk.commands_accepted == 4).await;
    tokio::time::timeout(STEP, feedback.recv_async()).await.expect("first job running").unwrap();
    let client_session = d.client.session.clone();
    let keys = d.config.keys();
    let stop = tokio::spawn(d.stop());
    let mut finals = Vec::new();
    for f in &followers {
        let ex = f.collect(STEP, &mut |_| {}).await.expect("final result before the session closes");
        assert_eq!(ack_of(&ex).status, proto::AckStatus::Accepted);
        finals.push(ex.result.expect("final result").state);
    }
    let report = tokio::time::timeout(STEP, stop).await.unwrap().unwrap();
    assert!(!report.drained);
    assert!(report.canceled >= 3, "{report:?}");
    assert!(finals.iter().all(|s| *s == proto::GoalState::Canceled), "{finals:?}");
    drop((client_session, keys));
}

// Sim time: deadlines are in the rig's clock, set by ClockTick, not the wall clock.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn in_sim_time_a_deadline_is_judged_by_the_latest_clock_tick() {
    let d = TestDaemon::start("simclock", |c| c.clock = lunar_targeting::service::ClockMode::Sim).await;
    let tick = |t: i64| {
        proto::encode(&proto::ClockTickMsg::V1(proto::ClockTick { header: header(), sim_time_ns: t })).unwrap()
    };
    d.client.put_when_matched(&d.client.keys.clock(), tick(1_000), STEP).await.unwrap();
    let mut late = nominal_tli("sim-late");
    late.deadline_ns = Some(999);
    let ex = send(&d, &late).await;
    assert_eq!(ack_of(&ex).status, proto::AckStatus::ExecutionError);
    assert_eq!(ack_of(&ex).header.stamp_ns, 1_000, "stamps are sim time");
    // A deadline far in the sim future (the wall clock would call it past): accepted and solved.
    let mut fine = nominal_tli("sim-fine");
    fine.deadline_ns = Some(2_000);
    let ex = send(&d, &fine).await;
    assert!(ex.succeeded(), "{ex:?}");
    // A tick that goes back in time is ignored: the clock never runs backwards.
    d.client.put_when_matched(&d.client.keys.clock(), tick(10), STEP).await.unwrap();
    let mut again = nominal_tli("sim-late-2");
    again.deadline_ns = Some(500);
    assert_eq!(ack_of(&send(&d, &again).await).status, proto::AckStatus::ExecutionError);
    d.stop().await;
}

// Defect 9: late subscribers missed instant answers (the client used to resend after 10 s).
// (1) A result query sent before the request is held by the daemon and replied when the result
// is published. (2) After the fact, with nobody having subscribed, a query still gets the result,
// byte for byte the published one. (3) 200 resends of an answered id, each followed by the
// client's normal flow (subscriptions declared just before, ack held by query): every one gets
// DUPLICATE and the stored result, none waits for a timeout.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn answers_are_served_by_query_to_a_client_that_subscribed_late_or_not_at_all() {
    let d = TestDaemon::start("late", |_| {}).await;
    let keys = d.client.keys.clone();
    let held = d.client.session.get(keys.result("late-1")).timeout(STEP).await.unwrap();
    d.client.put_when_matched(&keys.request(), encode_request(&nominal_tli("late-1")), STEP).await.unwrap();
    let reply = tokio::time::timeout(STEP, held.recv_async()).await.expect("held query replied").unwrap();
    let first = reply.into_result().expect("a result sample").payload().to_bytes().into_owned();
    let proto::TargetingResultMsg::V1(r) = proto::decode(&first).unwrap();
    assert_eq!(r.state, proto::GoalState::Succeeded, "{}", r.message);

    let late = d.client.session.get(keys.result("late-1")).timeout(STEP).await.unwrap();
    let reply = tokio::time::timeout(STEP, late.recv_async()).await.expect("replied at once").unwrap();
    assert_eq!(reply.into_result().unwrap().payload().to_bytes().into_owned(), first);

    for i in 0..200 {
        let ex = tokio::time::timeout(STEP, d.client.request(&nominal_tli("late-1"), STEP, &mut |_| {}))
            .await
            .unwrap_or_else(|_| panic!("try {i}: no answer in time"))
            .unwrap();
        assert_eq!(ex.ack.as_ref().map(|a| a.status), Some(proto::AckStatus::Duplicate), "try {i}: {ex:?}");
        assert_eq!(ex.result.as_ref(), Some(&r), "try {i}");
    }
    let hk = d.housekeeping_until(|hk| hk.commands_rejected >= 200).await;
    assert_eq!(hk.commands_rejected, 200, "one DUPLICATE per resend: nothing was sent twice");
    assert_eq!(hk.jobs_done, 1);
    d.stop().await;
}

// Defect 10: no solve time on the wire. The ack is stamped at arrival, the result and burn at
// the end of the solve (both active-clock readings, recorded, so replay stays exact), and the
// result says how long the solve and the queue took.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_result_carries_the_solve_time_on_the_active_clock() {
    let d = TestDaemon::start("solve-time", |_| {}).await;
    let ex = send(&d, &nominal_tli("timed-1")).await;
    let (ack, result, burn) = (ack_of(&ex), ex.result.as_ref().unwrap(), ex.burn.as_ref().unwrap());
    assert!(result.header.stamp_ns > ack.header.stamp_ns, "a solve takes time on the wall clock");
    assert_eq!(burn.header.stamp_ns, result.header.stamp_ns);
    let solve_ms: f64 = result
        .message
        .split("solve ")
        .nth(1)
        .and_then(|t| t.split(" ms").next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no solve time in {:?}", result.message));
    let stamps_ms = (result.header.stamp_ns - ack.header.stamp_ns) as f64 * 1e-6;
    assert!(solve_ms > 0.0 && solve_ms <= stamps_ms, "solve {solve_ms} ms within arrival→end {stamps_ms} ms");
    d.stop().await;
}

// Issue 15, first slice: a DE421 free return over the bus. Ack, result and a TLI burn that is
// the engine's own, bit for bit: ignition at the free return's TLI epoch, the ΔV from the
// circular parking orbit, Earth-centred ICRF. Flown forward from the burn in the same model, the
// TLI state reaches the EEI the engine solved for. An epoch the ephemeris cannot cover with the
// free return's window is refused at intake, naming the field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_de421_free_return_request_is_answered_with_its_tli_burn() {
    use lunar_targeting::mission::free_return::ephemeris::{EphemerisModel, tli_burn};
    use lunar_targeting::mission::free_return::{EntryTarget, FlybyGeometry, Passage};
    let d = TestDaemon::start("free-return", |_| {}).await;
    let ex = send(&d, &free_return_request("fr-1")).await;
    assert_eq!(ack_of(&ex).status, proto::AckStatus::Accepted);
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Succeeded, "{}", result.message);
    assert!(result.message.contains("the closest approach is the perilune"), "{}", result.message);
    // The flyby point (h = 100 km, γ solved ≈ 0.02°) is within a few hundred metres of the
    // closest approach, flown from the burn in the TLI targeter's model: r_p ≈ 1737.4 + 100 km.
    let p = result.perilune.as_ref().expect("the closest approach");
    assert!((p.radius_km - 1837.4).abs() < 1.0, "r_p {}", p.radius_km);
    let burn = ex.burn.as_ref().expect("the TLI burn");

    let targeter = lunar_targeting::Targeter::embedded_de421();
    let epoch = lunar_targeting::astro::EpochTdb::from_tdb_seconds(BUS_FREE_RETURN_FLYBY_TDB_S).unwrap();
    let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
    let (tli, eei) = (EntryTarget::SEED_TLI, EntryTarget::APOLLO_EEI);
    let direct = targeter.ephemeris_free_return(epoch, &g, &tli, &eei, &mut Default::default()).unwrap();
    let expected = tli_burn(&direct.model, &direct.free_return).unwrap();
    assert_eq!(burn.ignition_epoch_tdb_s, expected.ignition_epoch.tdb_seconds());
    assert_eq!(burn.dv_icrf_km_s, <[f64; 3]>::from(expected.dv_icrf_km_s), "same inputs, same bytes");
    let dv = burn.dv_icrf_km_s.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!((dv - direct.free_return.tli_impulse_km_s(&direct.model)).abs() < 1e-9, "|ΔV| {dv}");
    let model: &EphemerisModel = &direct.model;
    let (miss_km, _) =
        lunar_targeting::mission::free_return::ephemeris::closure_at_eei(model, &direct.free_return).unwrap();
    assert!(miss_km < 1.0, "flown from the TLI state, EEI missed by {miss_km} km");

    let mut late = free_return_request("fr-late");
    if let proto::TargetSpec::FreeReturn(f) = &mut late.spec {
        f.flyby_epoch_tdb_s = 1_577_880_000.0; // 2050-01-01: its +10-day window leaves the subset
    }
    let a = ack_of(&send(&d, &late).await).clone();
    assert_eq!(a.status, proto::AckStatus::ValidationError, "{a:?}");
    assert_eq!(a.field.as_deref(), Some("spec.flyby_epoch_tdb_s"));
    let dir = d.config.record.dir.clone();
    d.stop().await;
    // The session replays with zero divergence: the free return is as deterministic as a TLI.
    assert_eq!(replay_session(&dir), (1, 0));
}

// A free return keeps the TLI path's guarantees: one telemetry message per corrector iteration
// of its estimate and continuation, and a cancel mid-solve ends it CANCELED with no burn. The
// session, canceled mid-continuation, replays with zero divergence.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_free_return_streams_telemetry_and_stops_at_a_cancel() {
    let d = TestDaemon::start("fr-cancel", |_| {}).await;
    let follower = d.client.follow("fr-long", "sc1").await.unwrap();
    // §3.7's flyby (15000 km, 50°, 280°): in DE421 reached only by continuation, long enough.
    let mut r = free_return_request("fr-long");
    if let proto::TargetSpec::FreeReturn(f) = &mut r.spec {
        f.flyby = proto::FlybySpec { altitude_km: 15_000.0, latitude_deg: 50.0, azimuth_deg: 280.0 };
    }
    d.client.put_when_matched(&d.client.keys.request(), encode_request(&r), STEP).await.unwrap();
    let feedback = d.client.session.declare_subscriber(d.client.keys.feedback("fr-long")).await.unwrap();
    tokio::time::timeout(STEP, feedback.recv_async()).await.expect("telemetry").unwrap();
    d.client
        .publish_cancel(proto::CancelRequest { header: header(), request_id: "fr-long".into() }, STEP)
        .await
        .unwrap();
    let ex = follower.collect(STEP, &mut |_| {}).await.unwrap();
    let result = ex.result.expect("result");
    assert_eq!(result.state, proto::GoalState::Canceled, "{}", result.message);
    assert!(ex.burn.is_none());
    assert!(!ex.telemetry.is_empty());
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (1, 0));
}

fn crtbp_free_return(request_id: &str, flyby: proto::CrtbpFlyby) -> proto::TargetRequest {
    proto::TargetRequest {
        header: header(),
        request_id: request_id.into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: proto::TargetSpec::CrtbpFreeReturn(proto::CrtbpFreeReturnSpec {
            flyby,
            eei: proto::EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
        }),
    }
}

// A CRTBP free return through the bus (seed-001 §3.5): a symmetric 1Ai at 100 km turned 10° out
// of the plane is answered with its TLI as a one-burn plan in the Earth-centred rotating axes (no
// calendar: no epoch, no BurnCommand), the ΔV the engine's own bit for bit: from the circular
// speed v_c = v − (§3.6's rotating-frame impulse) along the horizontal to the TLI speed v at the
// TLI flight-path angle γ (the EEI's −6° mirrored), |ΔV|² = v² + v_c² − 2 v v_c cos γ. A general
// free return (§3.7's 15000 km, 50°, 280°) streams telemetry through its continuation and stops
// at a cancel. Both requests replay with zero divergence.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_crtbp_free_return_is_answered_with_its_tli_plan_and_stops_at_a_cancel() {
    let d = TestDaemon::start("fr-crtbp", |_| {}).await;
    let symmetric =
        proto::CrtbpFlyby::Symmetric { free_return_type: "1Ai".into(), altitude_km: 100.0, out_of_plane_deg: 10.0 };
    let request = crtbp_free_return("frc-1", symmetric);
    let ex = send(&d, &request).await;
    assert_eq!(ack_of(&ex).status, proto::AckStatus::Accepted);
    let result = ex.result.as_ref().expect("result");
    assert_eq!(result.state, proto::GoalState::Succeeded, "{}", result.message);
    assert!(result.perilune.is_none() && ex.burn.is_none(), "no calendar: no perilune epoch, no BurnCommand");
    assert!(!ex.telemetry.is_empty());
    let plan = ex.plan.as_ref().expect("the TLI plan");
    assert_eq!((plan.burn_count, plan.burns[0].label.as_str()), (1, "TLI"));
    let tli = &plan.burns[0];
    assert_eq!(
        (tli.frame, tli.epoch_tdb_s, tli.time_from_tli_s),
        (proto::BurnFrame::CrtbpRotatingEarth, None, Some(0.0))
    );
    let targeter = lunar_targeting::Targeter::embedded_de421();
    let fr = targeter
        .symmetric_free_return(
            "1Ai".parse().unwrap(),
            100.0,
            10.0,
            &lunar_targeting::mission::free_return::EntryTarget::APOLLO_EEI,
            &mut SolveControl::default(),
        )
        .unwrap();
    let dv2 = tli.dv_km_s.iter().map(|x| x * x).sum::<f64>();
    let v = fr.tli.speed_km_s;
    let v_c = v - fr.tli_impulse_km_s(targeter.crtbp());
    let gamma = fr.tli.flight_path_deg.to_radians();
    assert!((fr.tli.flight_path_deg - 6.0).abs() < 1e-6, "γ_TLI {}", fr.tli.flight_path_deg);
    assert!((dv2 - (v * v + v_c * v_c - 2.0 * v * v_c * gamma.cos())).abs() < 1e-9, "|ΔV|² {dv2}");
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let direct = engine.solve(&request, None, &mut SolveControl::default()).unwrap();
    assert_eq!(tli.dv_km_s, direct.plan[0].dv_km_s, "same inputs, same bytes");

    let general = proto::CrtbpFlyby::General {
        flyby: proto::FlybySpec { altitude_km: 15_000.0, latitude_deg: 50.0, azimuth_deg: 280.0 },
        tli: proto::EntrySpec { altitude_km: 350.0, flight_path_angle_deg: 0.0 },
    };
    let follower = d.client.follow("frc-long", "sc1").await.unwrap();
    let feedback = d.client.session.declare_subscriber(d.client.keys.feedback("frc-long")).await.unwrap();
    d.client
        .put_when_matched(&d.client.keys.request(), encode_request(&crtbp_free_return("frc-long", general)), STEP)
        .await
        .unwrap();
    tokio::time::timeout(STEP, feedback.recv_async()).await.expect("telemetry").unwrap();
    d.client
        .publish_cancel(proto::CancelRequest { header: header(), request_id: "frc-long".into() }, STEP)
        .await
        .unwrap();
    let ex = follower.collect(STEP, &mut |_| {}).await.unwrap();
    let result = ex.result.expect("result");
    assert_eq!(result.state, proto::GoalState::Canceled, "{}", result.message);
    assert!(ex.plan.is_none());
    let dir = d.config.record.dir.clone();
    d.stop().await;
    assert_eq!(replay_session(&dir), (2, 0));
}
