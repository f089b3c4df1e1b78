//! Intake without any transport: every input, however mangled, is accounted for exactly once
//! (accepted, or rejected with an event and, when it names a request id, an ack), and nothing
//! panics. Deterministic: every single-byte mutation of a request, then seeded random payloads
//! on each of the four inbound channels.

#[allow(dead_code)]
use crate::rng;

use std::sync::Arc;

use lunar_proto as proto;
use lunar_targeting::service::outbox::CollectingOutbox;
use lunar_targeting::service::{ActiveClock, ClockMode, DaemonConfig, Input, InputChannel, Service};
use rng::SplitMix64;

fn service(queue_capacity: usize) -> (Service, Arc<CollectingOutbox>) {
    let mut config = DaemonConfig { queue_capacity, result_cache: 64, ..DaemonConfig::default() };
    // Every rejection's event is checked here: no flood limit (its own test below).
    config.record.rejected_burst = u32::MAX;
    let outbox = Arc::new(CollectingOutbox::default());
    let shared =
        lunar_targeting::service::Shared::new(config, Arc::new(ActiveClock::new(ClockMode::Sim)), outbox.clone(), None);
    shared.mark_running();
    outbox.take();
    (Service::new(shared), outbox)
}

fn request_bytes() -> Vec<u8> {
    proto::encode(&proto::TargetRequestMsg::V1(proto::TargetRequest {
        header: proto::Header { proto_version: 1, sequence: 7, stamp_ns: 1_234_567_890, source: "rig-1".into() },
        request_id: "req-0001".into(),
        vehicle: "orion".into(),
        deadline_ns: Some(5_000_000_000),
        spec: proto::TargetSpec::Tli(proto::TliSpec {
            departure: proto::TliDeparture::Coplanar { epoch_tdb_s: 864_000.0, parking_altitude_km: 300.0 },
            targets: proto::PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None },
            model: proto::GravityModel::PointMass,
            corrector: proto::Corrector::Dogleg,
            branch: None,
        }),
    }))
    .unwrap()
}

/// Feeds one input and checks it was counted once and, if rejected, answered.
fn feed(service: &mut Service, outbox: &CollectingOutbox, input: &Input) {
    let stats = &service.shared().stats;
    let before = stats.inputs_accounted();
    let rejected_before = stats.commands_rejected.load(std::sync::atomic::Ordering::Acquire);
    service.handle(input);
    let stats = &service.shared().stats;
    assert_eq!(stats.inputs_accounted(), before + 1, "input counted exactly once: {input:?}");
    let outputs = outbox.take();
    if stats.commands_rejected.load(std::sync::atomic::Ordering::Acquire) > rejected_before {
        assert!(
            outputs.iter().any(|o| o.key.ends_with("/event")),
            "a rejection raises an event: {input:?} → {outputs:?}"
        );
    }
    for o in &outputs {
        assert!(o.payload.len() <= proto::MAX_MESSAGE_BYTES);
    }
}

#[test]
fn every_single_byte_mutation_of_a_request_is_accounted_for_exactly_once() {
    let (mut service, outbox) = service(8);
    let valid = request_bytes();
    let mut n = 0;
    for i in 0..valid.len() {
        for b in 0..=255u8 {
            let mut bytes = valid.clone();
            bytes[i] = b;
            feed(&mut service, &outbox, &Input { channel: InputChannel::Request, key: "k".into(), payload: bytes });
            n += 1;
        }
    }
    assert_eq!(n, valid.len() * 256);
    // The queue (no workers here) took at most its capacity; the rest were answered.
    assert!(service.shared().queue.len() <= 8);
}

#[test]
fn seeded_random_payloads_on_every_inbound_channel_are_accounted_for() {
    let (mut service, outbox) = service(4);
    let mut rng = SplitMix64(0x5EED_0003);
    let channels = [InputChannel::NavState, InputChannel::Clock, InputChannel::Request, InputChannel::Cancel];
    for i in 0..40_000 {
        let len = (rng.next_u64() % 96) as usize;
        let mut payload: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        // Keep a valid-looking front half the time so decoding goes deep.
        if i % 2 == 0 && !payload.is_empty() {
            payload[0] = 0;
            if payload.len() > 1 {
                payload[1] = 1;
            }
        }
        let channel = channels[i % 4];
        let key = match channel {
            InputChannel::NavState => "lunar/v1/nav/state/orion",
            _ => "k",
        };
        feed(&mut service, &outbox, &Input { channel, key: key.into(), payload });
    }
    assert_eq!(service.shared().stats.inputs_accounted(), 40_000);
}

/// What intake can know before a request runs is checked there, with the engine's own checks:
/// a "parking orbit" of 1e9 km or a departure epoch in 1900 (outside DE421) is rejected with
/// VALIDATION_ERROR naming the field, not accepted and then aborted; so is a departure whose
/// 6-day transfer window runs past the end of the ephemeris. A good request is still accepted.
#[test]
fn requests_the_engine_would_refuse_are_refused_at_intake() {
    use lunar_targeting::astro::ephemeris::KernelSet;
    use lunar_targeting::service::config::EngineSection;
    use lunar_targeting::service::engine::Engine;
    let config = DaemonConfig { result_cache: 64, ..DaemonConfig::default() };
    let keys = config.keys();
    let outbox = Arc::new(CollectingOutbox::default());
    let shared =
        lunar_targeting::service::Shared::new(config, Arc::new(ActiveClock::new(ClockMode::Sim)), outbox.clone(), None);
    shared.mark_running();
    let engine = Arc::new(Engine::new(KernelSet::embedded_de421(), &EngineSection::default()));
    let mut service = Service::with_engine(shared, engine);
    let request = |id: &str, epoch_tdb_s: f64, parking_altitude_km: f64| {
        let msg = proto::TargetRequestMsg::V1(proto::TargetRequest {
            header: proto::Header { proto_version: 1, sequence: 1, stamp_ns: 0, source: "rig".into() },
            request_id: id.into(),
            vehicle: "sc1".into(),
            deadline_ns: None,
            spec: proto::TargetSpec::Tli(proto::TliSpec {
                departure: proto::TliDeparture::Coplanar { epoch_tdb_s, parking_altitude_km },
                targets: proto::PeriluneTargets {
                    radius_km: Some(2605.5),
                    latitude_deg: Some(3.0),
                    inclination_deg: None,
                },
                model: proto::GravityModel::PointMass,
                corrector: proto::Corrector::Dogleg,
                branch: None,
            }),
        });
        Input { channel: InputChannel::Request, key: keys.request(), payload: proto::encode(&msg).unwrap() }
    };
    let mut ack_of = |input: &Input, id: &str| -> proto::RequestAck {
        outbox.take();
        service.handle(input);
        let ack = outbox.take().into_iter().find(|o| o.key == keys.ack(id)).expect("an ack");
        let proto::RequestAckMsg::V1(a) = proto::decode(&ack.payload).unwrap();
        a
    };
    let year_1900 = -3_155_716_800.0;
    let end_of_2049 = 1_577_534_400.0; // 2049-12-27 12:00 TDB: 6 days later is past the subset's end
    for (id, epoch, altitude, field) in [
        ("high", 864_000.0, 1e9, "spec.departure.parking_altitude_km"),
        ("old", year_1900, 300.0, "spec.departure.epoch_tdb_s"),
        ("late", end_of_2049, 300.0, "spec.departure.epoch_tdb_s"),
    ] {
        let a = ack_of(&request(id, epoch, altitude), id);
        assert_eq!(a.status, proto::AckStatus::ValidationError, "{id}: {a:?}");
        assert_eq!(a.field.as_deref(), Some(field), "{id}: {}", a.message);
    }
    // Three perilune targets over-determine the wire's coplanar (ΔV, γ): refused at intake.
    let mut three = request("three", 864_000.0, 300.0);
    let proto::TargetRequestMsg::V1(mut r) = proto::decode(&three.payload).unwrap();
    if let proto::TargetSpec::Tli(t) = &mut r.spec {
        t.targets.inclination_deg = Some(6.9806);
    }
    three.payload = proto::encode(&proto::TargetRequestMsg::V1(r)).unwrap();
    let a = ack_of(&three, "three");
    assert_eq!((a.status, a.field.as_deref()), (proto::AckStatus::ValidationError, Some("spec.targets")), "{a:?}");
    let good = ack_of(&request("good", 864_000.0, 300.0), "good");
    assert_eq!(good.status, proto::AckStatus::Accepted, "{}", good.message);
}

/// An outbox that, when a job's result is published, lets the test's intake handle a DUPLICATE
/// of that id before the worker goes on (waiting at most `GAP`): the exact window in which a
/// duplicate used to be told "its result will follow" after the result had already gone out.
struct ResultGate {
    inner: CollectingOutbox,
    result_prefix: String,
    at_result: std::sync::Mutex<Option<std::sync::mpsc::Sender<()>>>,
    duplicate_done: std::sync::Mutex<Option<std::sync::mpsc::Receiver<()>>>,
}

const GAP: std::time::Duration = std::time::Duration::from_millis(2);

impl lunar_targeting::service::Outbox for ResultGate {
    fn publish(&self, output: lunar_targeting::service::Output) {
        let is_result = output.key.starts_with(&self.result_prefix);
        self.inner.publish(output);
        if is_result {
            if let Some(tx) = self.at_result.lock().unwrap().take() {
                let _ = tx.send(());
            }
            if let Some(rx) = self.duplicate_done.lock().unwrap().take() {
                // Before the fix intake handled the duplicate here; now it waits for the order
                // lock this worker holds, and this wait runs out.
                let _ = rx.recv_timeout(GAP);
            }
        }
    }
}

/// Defect: a DUPLICATE that arrives as a job finishes must not lose its answer. 1000 tries, each
/// with the duplicate forced into the window between the result's publication and the job's
/// finish: every DUPLICATE that says the result will follow is followed by that result.
#[test]
fn a_duplicate_at_the_finish_never_loses_its_answer() {
    use lunar_targeting::astro::ephemeris::KernelSet;
    use lunar_targeting::service::config::EngineSection;
    use lunar_targeting::service::engine::Engine;
    use lunar_targeting::service::{CancelReason, workers::run_job};
    let config = DaemonConfig { result_cache: 2048, queue_capacity: 4, ..DaemonConfig::default() };
    let keys = config.keys();
    let gate = Arc::new(ResultGate {
        inner: CollectingOutbox::default(),
        result_prefix: keys.result(""),
        at_result: Default::default(),
        duplicate_done: Default::default(),
    });
    let shared =
        lunar_targeting::service::Shared::new(config, Arc::new(ActiveClock::new(ClockMode::Sim)), gate.clone(), None);
    shared.mark_running();
    let engine = Arc::new(Engine::new(KernelSet::embedded_de421(), &EngineSection::default()));
    let mut service = Service::new(shared.clone());
    let mut lost = Vec::new();
    for i in 0..1000 {
        // The same request under this try's id, of the same length (8 bytes) so that postcard's
        // layout holds.
        let rid = format!("r{i:07}");
        let mut bytes = request_bytes();
        let at = bytes.windows(8).position(|w| w == b"req-0001").unwrap();
        bytes[at..at + 8].copy_from_slice(rid.as_bytes());
        let input = Input { channel: InputChannel::Request, key: keys.request(), payload: bytes };
        service.handle(&input);
        let job = shared.queue.try_pop().expect("accepted and queued");
        // A job canceled before it starts finishes at once (no solve), through the same
        // publish-then-finish step as a solved one.
        job.cancel.raise(CancelReason::Requested);
        let (at_tx, at_rx) = std::sync::mpsc::channel();
        let (done_tx, done_rx) = std::sync::mpsc::channel();
        *gate.at_result.lock().unwrap() = Some(at_tx);
        *gate.duplicate_done.lock().unwrap() = Some(done_rx);
        let worker = {
            let (shared, engine) = (shared.clone(), engine.clone());
            std::thread::spawn(move || run_job(&shared, &engine, &job))
        };
        at_rx.recv_timeout(std::time::Duration::from_secs(10)).expect("the result is published");
        service.handle(&input); // the DUPLICATE, right at the finish
        let _ = done_tx.send(());
        worker.join().unwrap();
        let outputs = gate.inner.take();
        let acks: Vec<(usize, proto::RequestAck)> = outputs
            .iter()
            .enumerate()
            .filter(|(_, o)| o.key == keys.ack(&rid))
            .map(|(k, o)| {
                let proto::RequestAckMsg::V1(a) = proto::decode(&o.payload).unwrap();
                (k, a)
            })
            .collect();
        let (dup_at, dup) = acks.iter().find(|(_, a)| a.status == proto::AckStatus::Duplicate).expect("a DUPLICATE");
        let result_after = outputs[dup_at + 1..].iter().any(|o| o.key == keys.result(&rid));
        if !result_after {
            lost.push(format!("{rid}: {}", dup.message));
        }
    }
    assert!(lost.is_empty(), "{} of 1000 duplicates lost their answer, e.g. {:?}", lost.len(), lost.first());
}

/// Defect: a DUPLICATE must not re-publish the BurnCommand on the vehicle's burn key (a guidance
/// consumer there would take it for a second burn). The stored result goes again to the
/// requester's result key, byte for byte; the burn went out once.
#[test]
fn a_duplicate_gets_the_stored_result_and_never_a_second_burn() {
    use lunar_targeting::astro::ephemeris::KernelSet;
    use lunar_targeting::service::config::EngineSection;
    use lunar_targeting::service::engine::Engine;
    use lunar_targeting::service::workers::run_job;
    let (mut service, outbox) = service(4);
    let shared = service.shared().clone();
    let keys = shared.keys.clone();
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let input = Input { channel: InputChannel::Request, key: keys.request(), payload: request_bytes() };
    service.handle(&input);
    let job = shared.queue.try_pop().expect("accepted");
    run_job(&shared, &engine, &job);
    let first = outbox.take();
    let burn_key = keys.burn("orion");
    let burns = |outputs: &[lunar_targeting::service::Output]| outputs.iter().filter(|o| o.key == burn_key).count();
    assert_eq!(burns(&first), 1, "the solve's burn");
    let result = first.iter().find(|o| o.key == keys.result("req-0001")).expect("a result").clone();
    service.handle(&input);
    let again = outbox.take();
    assert_eq!(burns(&again), 0, "no second burn: {again:?}");
    assert!(again.contains(&result), "the stored result, byte for byte");
}

fn engine_service(config: DaemonConfig, clock: Arc<ActiveClock>) -> (Service, Arc<CollectingOutbox>) {
    use lunar_targeting::astro::ephemeris::KernelSet;
    use lunar_targeting::service::config::EngineSection;
    use lunar_targeting::service::engine::Engine;
    let outbox = Arc::new(CollectingOutbox::default());
    let shared = lunar_targeting::service::Shared::new(config, clock, outbox.clone(), None);
    shared.mark_running();
    outbox.take();
    let engine = Arc::new(Engine::new(KernelSet::embedded_de421(), &EngineSection::default()));
    (Service::with_engine(shared, engine), outbox)
}

fn nav_input(keys: &proto::keys::Keys, vehicle: &str, epoch_tdb_s: f64, position_km: [f64; 3]) -> Input {
    let msg = proto::NavStateMsg::V1(proto::NavState {
        header: proto::Header { proto_version: 1, sequence: 1, stamp_ns: 0, source: "rig".into() },
        vehicle: vehicle.into(),
        epoch_tdb_s,
        frame: proto::StateFrame::IcrfEarth,
        position_km,
        velocity_km_s: [0.0, 7.7, 0.0],
    });
    Input { channel: InputChannel::NavState, key: keys.nav_state(vehicle), payload: proto::encode(&msg).unwrap() }
}

fn events(outputs: &[lunar_targeting::service::Output]) -> Vec<proto::Event> {
    outputs
        .iter()
        .filter(|o| o.key.ends_with("/event"))
        .map(|o| {
            let proto::EventMsg::V1(e) = proto::decode(&o.payload).unwrap();
            e
        })
        .collect()
}

/// Defect 7: nav states taken on trust. A state at 1e9 km or at an epoch outside DE421 is
/// rejected with a named event and does not overwrite the good one; an older state does not
/// replace a newer one (and is counted); the table holds at most `nav.max_vehicles` vehicles.
#[test]
fn nav_states_are_checked_and_the_newest_by_epoch_is_kept() {
    let mut config = DaemonConfig::default();
    config.nav.max_vehicles = 2;
    let keys = config.keys();
    let (mut service, outbox) = engine_service(config, Arc::new(ActiveClock::new(ClockMode::Sim)));
    let leo = [6678.0, 0.0, 0.0];
    let mut feed = |input: Input| -> Vec<proto::Event> {
        service.handle(&input);
        events(&outbox.take())
    };
    assert!(feed(nav_input(&keys, "sc1", 864_000.0, leo)).is_empty(), "a good nav state is taken silently");
    assert!(feed(nav_input(&keys, "sc2", 864_000.0, leo)).is_empty(), "a second vehicle fits");
    let year_1900 = -3_155_716_800.0;
    for (input, needle) in [
        (nav_input(&keys, "sc1", 864_000.0 + 60.0, [1e9, 0.0, 0.0]), "position_km"),
        (nav_input(&keys, "sc1", year_1900, leo), "epoch_tdb_s"),
        (nav_input(&keys, "sc1", 864_000.0 - 60.0, leo), "not after the held nav state"),
        (nav_input(&keys, "sc1", 864_000.0, leo), "not after the held nav state"),
        (nav_input(&keys, "sc3", 864_000.0, leo), "nav.max_vehicles"),
    ] {
        let e = feed(input);
        assert_eq!(e.len(), 1, "{needle}: {e:?}");
        assert!(e[0].message.contains(needle), "{needle}: {}", e[0].message);
        assert!(matches!(e[0].code.as_str(), "VALIDATION_ERROR" | "NAV_STATE_STALE"), "{}", e[0].code);
    }
    assert!(feed(nav_input(&keys, "sc1", 864_060.0, leo)).is_empty(), "a newer state replaces the held one");
    let stats = &service.shared().stats;
    assert_eq!(stats.nav_states_stale.load(std::sync::atomic::Ordering::Acquire), 2);
    assert_eq!(stats.nav_states_accepted.load(std::sync::atomic::Ordering::Acquire), 3);
}

/// Defect 7: no staleness check. With the sim clock 30 days after the nav epoch, a request that
/// solves from that nav state ends with EXECUTION_ERROR naming `vehicle`, and nothing is queued.
#[test]
fn a_request_from_a_nav_state_older_than_max_age_is_an_execution_error() {
    let config = DaemonConfig::default();
    let keys = config.keys();
    let clock = Arc::new(ActiveClock::new(ClockMode::Sim));
    let (mut service, outbox) = engine_service(config, clock.clone());
    let nav_epoch_s = 864_000.0;
    service.handle(&nav_input(&keys, "sc1", nav_epoch_s, [6678.0, 0.0, 0.0]));
    let request = |id: &str| {
        let msg = proto::TargetRequestMsg::V1(proto::TargetRequest {
            header: proto::Header { proto_version: 1, sequence: 1, stamp_ns: 0, source: "rig".into() },
            request_id: id.into(),
            vehicle: "sc1".into(),
            deadline_ns: None,
            spec: proto::TargetSpec::Midcourse(proto::MidcourseSpec {
                targets: proto::PeriluneTargets {
                    radius_km: Some(2605.5),
                    latitude_deg: Some(3.0),
                    inclination_deg: None,
                },
                model: proto::GravityModel::PointMass,
                corrector: proto::Corrector::Dogleg,
            }),
        });
        Input { channel: InputChannel::Request, key: keys.request(), payload: proto::encode(&msg).unwrap() }
    };
    let ack = |outputs: Vec<lunar_targeting::service::Output>, id: &str| {
        let o = outputs.into_iter().find(|o| o.key == keys.ack(id)).expect("an ack");
        let proto::RequestAckMsg::V1(a) = proto::decode(&o.payload).unwrap();
        a
    };
    outbox.take();
    // Ten minutes after the nav epoch: fresh enough (max_age_s = 3600 by default).
    assert!(clock.set_ns(((nav_epoch_s + 600.0) * 1e9) as i64));
    service.handle(&request("fresh"));
    assert_eq!(ack(outbox.take(), "fresh").status, proto::AckStatus::Accepted);
    assert!(clock.set_ns(((nav_epoch_s + 30.0 * 86_400.0) * 1e9) as i64));
    service.handle(&request("stale"));
    let a = ack(outbox.take(), "stale");
    assert_eq!(a.status, proto::AckStatus::ExecutionError, "{a:?}");
    assert_eq!(a.field.as_deref(), Some("vehicle"));
    assert!(a.message.contains("nav.max_age_s"), "{}", a.message);
    assert_eq!(service.shared().queue.len(), 1, "only the fresh request was queued");
}

/// Defect 7: a burn in the past. The sim clock stands a day after seed-000's nominal departure:
/// the solve converges, but its ignition is before the clock's now, so the result is an
/// EXECUTION_ERROR naming `ignition_epoch_tdb_s` and no burn command goes out. With the clock
/// before the departure the same request burns.
#[test]
fn no_burn_is_commanded_for_an_ignition_before_the_active_clocks_now() {
    use lunar_targeting::astro::ephemeris::KernelSet;
    use lunar_targeting::service::config::EngineSection;
    use lunar_targeting::service::engine::Engine;
    use lunar_targeting::service::workers::run_job;
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    for (clock_tdb_s, burns) in [(864_000.0 + 86_400.0, false), (864_000.0 - 60.0, true)] {
        let config = DaemonConfig::default();
        let keys = config.keys();
        let clock = Arc::new(ActiveClock::new(ClockMode::Sim));
        let (mut service, outbox) = engine_service(config, clock.clone());
        assert!(clock.set_ns((clock_tdb_s * 1e9) as i64));
        // request_bytes() without its deadline (5 s past J2000: long gone on this clock).
        let proto::TargetRequestMsg::V1(mut request) = proto::decode(&request_bytes()).unwrap();
        request.deadline_ns = None;
        let bytes = proto::encode(&proto::TargetRequestMsg::V1(request)).unwrap();
        service.handle(&Input { channel: InputChannel::Request, key: keys.request(), payload: bytes });
        let job = service.shared().queue.try_pop().expect("accepted");
        run_job(service.shared(), &engine, &job);
        let outputs = outbox.take();
        let result = outputs.iter().find(|o| o.key == keys.result("req-0001")).expect("a result");
        let proto::TargetingResultMsg::V1(r) = proto::decode(&result.payload).unwrap();
        let burn = outputs.iter().any(|o| o.key == keys.burn("orion"));
        assert_eq!(burn, burns, "{}", r.message);
        if !burns {
            assert_eq!(r.state, proto::GoalState::Aborted);
            assert!(r.message.starts_with("EXECUTION_ERROR: ignition_epoch_tdb_s"), "{}", r.message);
        } else {
            assert_eq!(r.state, proto::GoalState::Succeeded, "{}", r.message);
        }
    }
}

/// Defects 4 and 5: memory and disk. 100 oversize (4 MiB) payloads and 1000 requests under
/// distinct ids, recorded by the real recorder: the file holds the first `rejected_burst`
/// oversize inputs as 256-byte prefixes (length and digest in their observation), the rest are
/// answered and counted but not recorded; 1000 request ids make no more channels than one;
/// and the file replays with zero divergence.
#[test]
fn an_oversize_flood_is_recorded_within_its_budget_on_a_bounded_set_of_channels() {
    use lunar_targeting::record::replay::{Recording, replay};
    use lunar_targeting::record::{Recorder, RecorderOptions, SessionInfo};
    let dir = std::env::temp_dir().join(format!("lt-flood-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let mut config = DaemonConfig { queue_capacity: 2000, result_cache: 2000, ..DaemonConfig::default() };
    config.record.rejected_per_s = 0.0;
    config.record.rejected_burst = 50;
    let keys = config.keys();
    let options = RecorderOptions {
        dir: dir.clone(),
        flush_interval: std::time::Duration::from_millis(100),
        channel_capacity: 1 << 16,
        chunk_size_bytes: 1 << 20,
        max_session_bytes: 1 << 30,
    };
    let info = SessionInfo {
        session_id: "flood".into(),
        clock_mode: "sim".into(),
        config_toml: config.to_toml(),
        started_unix_ns: 0,
    };
    let recorder = Recorder::start(&options, &info).unwrap();
    let outbox = Arc::new(CollectingOutbox::default());
    let log: Arc<dyn lunar_targeting::service::SessionLog> = recorder.clone();
    let shared = lunar_targeting::service::Shared::new(
        config,
        Arc::new(ActiveClock::new(ClockMode::Sim)),
        outbox.clone(),
        Some(log),
    );
    shared.mark_running();
    let mut service = Service::new(shared.clone());

    let mut rng = SplitMix64(0x0F10_0D00);
    let mut big: Vec<u8> = (0..4 << 20).map(|_| rng.next_u64() as u8).collect();
    for i in 0..100u8 {
        big[0] = i; // 100 different payloads, each 4 MiB
        service.handle(&Input { channel: InputChannel::Request, key: keys.request(), payload: big.clone() });
    }
    let template = request_bytes();
    let at = template.windows(8).position(|w| w == b"req-0001").unwrap();
    for i in 0..1000 {
        let mut bytes = template.clone();
        bytes[at..at + 8].copy_from_slice(format!("q{i:07}").as_bytes());
        service.handle(&Input { channel: InputChannel::Request, key: keys.request(), payload: bytes });
    }
    // Issue 16: requests under 200 made-up owners, and on 100 keys below the owner layout
    // (refused by name), add one channel, not 300.
    for i in 0..300 {
        let key = if i < 200 { keys.request_of(Some(&format!("o{i}"))) } else { format!("{}/x/{i}", keys.request()) };
        service.handle(&Input { channel: InputChannel::Request, key, payload: template.clone() });
    }
    let stats = &shared.stats;
    assert_eq!(stats.commands_accepted.load(std::sync::atomic::Ordering::Acquire), 1200);
    // The 50 oversize inputs past the burst, and the 100 refused keys after them.
    assert_eq!(stats.rejections_suppressed.load(std::sync::atomic::Ordering::Acquire), 150);
    assert!(shared.housekeeping().recorder_drops >= 50, "withheld records are reported");
    let path = recorder.finish().unwrap();

    let bytes = std::fs::read(&path).unwrap();
    // 50 prefixes of 256 bytes + 1000 requests and acks: far below one 4 MiB payload.
    assert!(bytes.len() < 1 << 20, "recording is {} bytes", bytes.len());
    let recording = Recording::read(&bytes).unwrap();
    let oversize: Vec<_> =
        recording.messages.iter().filter(|m| m.topic == keys.request() && m.data.len() == 256).collect();
    assert_eq!(oversize.len(), 50, "the burst's oversize inputs, as prefixes");
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    assert!(summary.channels.len() <= 12, "{} channels for 1000 request ids", summary.channels.len());
    let report = replay(&recording).unwrap();
    assert_eq!(report.divergences, 0, "{:?}", report.first_divergence);
    assert_eq!(
        report.inputs,
        1050 + 200,
        "the owned requests replayed (the refused keys are withheld, past the burst)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 16 item 3: with `access.vehicles` set, an owner commands only its own vehicles and
/// anonymous requests are refused, each with NOT_OWNER naming the field on the sender's own ack
/// key; and one request id from two owners is two requests, neither a DUPLICATE of the other.
#[test]
fn owners_command_only_their_vehicles_and_their_ids_are_their_own() {
    let (mut service, outbox) = service(8);
    let (mut config, shared) = (service.shared().config.clone(), service.shared().clone());
    config.access.vehicles.insert("gnc-sim".into(), vec!["orion".into()]);
    config.access.vehicles.insert("hil-rig".into(), vec!["sc2".into()]);
    let shared = lunar_targeting::service::Shared::new(config, shared.clock.clone(), outbox.clone(), None);
    shared.mark_running();
    outbox.take();
    service = Service::new(shared);
    let keys = service.shared().keys.clone();
    let request_from = |owner: Option<&str>| Input {
        channel: InputChannel::Request,
        key: keys.request_of(owner),
        payload: request_bytes(),
    };
    let ack_on = |outputs: &[lunar_targeting::service::outbox::Output], key: &str| {
        let o = outputs.iter().find(|o| o.key == key).unwrap_or_else(|| panic!("no ack on {key}: {outputs:?}"));
        let proto::RequestAckMsg::V1(a) = proto::decode(&o.payload).unwrap();
        a
    };
    let x = |owner| proto::keys::exchange_id(Some(owner), "req-0001");

    service.handle(&request_from(Some("hil-rig")));
    let a = ack_on(&outbox.take(), &keys.ack(&x("hil-rig")));
    assert_eq!((a.status, a.field.as_deref()), (proto::AckStatus::NotOwner, Some("vehicle")), "{a:?}");
    service.handle(&request_from(None));
    let a = ack_on(&outbox.take(), &keys.ack("req-0001"));
    assert_eq!((a.status, a.field.as_deref()), (proto::AckStatus::NotOwner, Some("key")), "{a:?}");
    service.handle(&request_from(Some("mallory")));
    assert_eq!(ack_on(&outbox.take(), &keys.ack(&x("mallory"))).status, proto::AckStatus::NotOwner);

    service.handle(&request_from(Some("gnc-sim")));
    let outputs = outbox.take();
    assert_eq!(ack_on(&outputs, &keys.ack(&x("gnc-sim"))).status, proto::AckStatus::Accepted);
    assert!(outputs.iter().all(|o| !o.key.contains("/hil-rig/") && !o.key.ends_with("/ack/req-0001")));
    // The same id from gnc-sim again is its DUPLICATE; nobody else's.
    service.handle(&request_from(Some("gnc-sim")));
    assert_eq!(ack_on(&outbox.take(), &keys.ack(&x("gnc-sim"))).status, proto::AckStatus::Duplicate);
    // hil-rig cancelling gnc-sim's id: NOT_OWNER on hil-rig's key; gnc-sim's job not canceled.
    let cancel = proto::encode(&proto::CancelRequestMsg::V1(proto::CancelRequest {
        header: proto::Header { proto_version: 1, sequence: 1, stamp_ns: 0, source: "hil".into() },
        request_id: "req-0001".into(),
    }))
    .unwrap();
    service.handle(&Input { channel: InputChannel::Cancel, key: keys.cancel_of(Some("hil-rig")), payload: cancel });
    let a = ack_on(&outbox.take(), &keys.ack(&x("hil-rig")));
    assert_eq!((a.status, a.field.as_deref()), (proto::AckStatus::NotOwner, Some("request_id")), "{a:?}");
    let job = service.shared().queue.try_pop().expect("gnc-sim's job is queued");
    assert_eq!(job.exchange, x("gnc-sim"));
    assert!(!job.cancel.is_raised(), "another identity's cancel does not touch it");
    // A key outside the owner layout is refused without an ack.
    let deep =
        Input { channel: InputChannel::Request, key: format!("{}/a/b", keys.request()), payload: request_bytes() };
    let rejected = service.shared().stats.commands_rejected.load(std::sync::atomic::Ordering::Acquire);
    service.handle(&deep);
    assert_eq!(service.shared().stats.commands_rejected.load(std::sync::atomic::Ordering::Acquire), rejected + 1);
    assert!(outbox.take().iter().all(|o| !o.key.contains("/ack/")), "no ack for a key with no owner chunk to answer");
}
