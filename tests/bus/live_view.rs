//! The live view (issue 18): a daemon in this process serves Foxglove's WebSocket protocol; the
//! independent Python viewer (`tests/python/foxglove_view_client.py`: `websockets`, and
//! `protobuf` built from the advertised FileDescriptorSet) connects, subscribes and decodes what
//! a nominal request draws, while a second viewer hangs without reading. The session's
//! recording replays with 0 divergences and holds nothing of the view.
use crate::support;

use std::process::Stdio;

use lunar_targeting::service::ClockMode;
use lunar_targeting::service::config::DaemonConfig;
use support::*;
use tokio::io::{AsyncBufReadExt, AsyncReadExt, BufReader};

const VIEWER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/foxglove_view_client.py");

fn free_loopback_port() -> u16 {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    l.local_addr().expect("addr").port()
}

/// A viewer process, once it has printed `ready` (connected and subscribed to every channel).
async fn viewer(url: &str, extra: &[&str]) -> (tokio::process::Child, BufReader<tokio::process::ChildStdout>) {
    let mut child = tokio::process::Command::new("python3")
        .arg(VIEWER)
        .args(["--url", url, "--timeout", "60"])
        .args(extra)
        .stdout(Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .expect("python3 runs (pip install -r tests/python/requirements.txt)");
    let mut out = BufReader::new(child.stdout.take().expect("stdout"));
    let mut line = String::new();
    tokio::time::timeout(STEP, out.read_line(&mut line)).await.expect("viewer ready in time").expect("read");
    assert_eq!(line.trim(), "ready", "the viewer connects and subscribes");
    (child, out)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_independent_foxglove_viewer_sees_the_nominal_arc_and_telemetry_and_the_session_replays_exactly() {
    let port = free_loopback_port();
    let d = TestDaemon::start("live-view", |c| {
        // seed-000's epoch is in the wall clock's past: a sim clock (unset) lets it burn.
        c.clock = ClockMode::Sim;
        c.live_view.enabled = true;
        c.live_view.address = format!("127.0.0.1:{port}");
        // The backlog is per viewer and drops the oldest: big enough for the one that reads to
        // get a whole request (~20 messages) even when it reads slowly (a backlog of 4 lost 10
        // of 13 telemetry messages under load), and the hung viewer keeps no one waiting.
        c.live_view.viewer_backlog = 256;
    })
    .await;
    let url = format!("ws://127.0.0.1:{port}");
    let (_hung, _hung_out) = viewer(&url, &["--stall"]).await;
    let (mut child, mut out) = viewer(&url, &["--entity", "request/lv-1"]).await;

    let ex = d.client.request(&seed_nominal_tli("lv-1"), STEP, &mut |_| {}).await.expect("exchange");
    assert!(ex.succeeded(), "{ex:?}");
    let mut summary = String::new();
    tokio::time::timeout(STEP, out.read_to_string(&mut summary)).await.expect("viewer done in time").expect("read");
    let _ = child.wait().await;
    let v: serde_json::Value = serde_json::from_str(&summary).expect("viewer prints JSON");
    assert_eq!(v["timed_out"], false, "{v}");
    assert_eq!(v["server_name"], "lunar-targetd");
    assert_eq!(v["subprotocol"], "foxglove.sdk.v1");

    // The channels and schemas of `lunar-targetd export`.
    let channel = |topic: &str| v["channels"].as_array().unwrap().iter().find(|c| c["topic"] == topic).cloned();
    let scene = channel("/scene").expect("/scene advertised");
    assert_eq!(
        (scene["encoding"].as_str(), scene["schemaName"].as_str()),
        (Some("protobuf"), Some("foxglove.SceneUpdate"))
    );
    let events = channel("/events").expect("/events advertised");
    assert_eq!(events["schemaName"], "foxglove.Log");
    for topic in ["/targeting/telemetry", "/housekeeping"] {
        let c = channel(topic).expect("advertised");
        assert_eq!(
            (c["encoding"].as_str(), c["schemaEncoding"].as_str()),
            (Some("json"), Some("jsonschema")),
            "{topic}"
        );
    }

    // The arc: the coast from the burn, re-propagated with the request's dynamics, ends at the
    // perilune the daemon answered (seed-000: r_p = 2605.5 km from the Moon's centre).
    let result = ex.result.as_ref().expect("result");
    let r_p = result.perilune.as_ref().expect("perilune").radius_km;
    let arc = &v["entities"]["request/lv-1"];
    assert_eq!(arc["frame_id"], "icrf_earth");
    let points = arc["lines"][0]["points"].as_array().expect("a line");
    assert_eq!(points.len(), 401);
    let xyz = |p: &serde_json::Value| [0, 1, 2].map(|i| p[i].as_f64().unwrap());
    let moon = &arc["spheres"][0];
    assert!((moon["diameter"].as_f64().unwrap() - 2.0 * 1737.4).abs() < 1.0, "the Moon to scale: {moon}");
    let (end, centre) = (xyz(points.last().unwrap()), xyz(&moon["centre"]));
    let distance = ((end[0] - centre[0]).powi(2) + (end[1] - centre[1]).powi(2) + (end[2] - centre[2]).powi(2)).sqrt();
    eprintln!("arc end − r_p = {:.3e} km; messages per topic {}", distance - r_p, v["messages_per_topic"]);
    assert!((distance - r_p).abs() < 1.0, "arc ends {distance} km from the Moon, r_p {r_p}");
    assert_eq!(arc["arrows"].as_array().map(Vec::len), Some(1), "the burn");
    assert!(v["entities"]["earth"].is_object(), "the Earth is drawn for a viewer that subscribed late too");

    // Every iteration's telemetry, plottable, with the bus's own numbers.
    let telemetry: Vec<&serde_json::Value> =
        v["telemetry"].as_array().unwrap().iter().filter(|t| t["request_id"] == "lv-1").collect();
    assert_eq!(telemetry.len(), ex.telemetry.len());
    for (json, bus) in telemetry.iter().zip(&ex.telemetry) {
        assert_eq!(json["iteration"].as_u64(), Some(bus.iteration as u64));
        assert_eq!(json["residual_norm"].as_f64(), Some(bus.residual_norm), "same number, bit for bit");
    }
    let hk = &v["housekeeping"];
    assert!(hk["jobs_done"].is_u64() && hk["live_view_drops"].is_u64(), "housekeeping counters: {hk}");

    let dir = d.config.record.dir.clone();
    d.stop().await;
    let (jobs, divergences) = replay_session(&dir);
    assert_eq!((jobs, divergences), (1, 0), "a session with the live view on replays exactly");
    let file = std::fs::read_dir(&dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"));
    let recording = lunar_targeting::record::replay::Recording::read(&std::fs::read(file.unwrap()).unwrap()).unwrap();
    assert!(recording.messages.iter().all(|m| !m.topic.starts_with('/')), "nothing of the view is recorded");
}

#[test]
fn the_live_view_stays_on_loopback_unless_told_otherwise() {
    let mut c = DaemonConfig::default();
    c.live_view.enabled = true;
    c.live_view.address = "0.0.0.0:8765".into();
    let e = c.validate().expect_err("no authentication: not on every interface by default");
    assert!(e.to_string().contains("live_view.address"), "{e}");
    c.live_view.allow_non_loopback = true;
    c.validate().expect("allowed when meant");
    c.live_view.address = "localhost:8765".into();
    assert!(c.validate().expect_err("an IP address").to_string().contains("live_view.address"));
    c.live_view.enabled = false;
    c.validate().expect("off: not checked");
}

// A view that is behind never makes the daemon wait: offers beyond the queue are dropped and
// counted. The committed session's 47 messages and 100 more go at once into a queue of 1; the
// view thread (SCHED_IDLE, and re-propagating an arc for a burn it takes) keeps up with at most
// a few of them. Measured: 147 offers in 26 µs, 146 dropped.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_view_that_is_behind_drops_and_counts_instead_of_waiting() {
    use lunar_targeting::bus::live_view::LiveView;
    use lunar_targeting::service::config::LiveViewSection;
    let options = LiveViewSection {
        enabled: true,
        address: "127.0.0.1:0".into(),
        queue_capacity: 1,
        ..LiveViewSection::default()
    };
    let eph = lunar_targeting::astro::ephemeris::KernelSet::embedded_de421();
    let view = tokio::time::timeout(STEP, LiveView::start(&options, eph)).await.expect("in time").expect("starts");
    assert_ne!(view.address().port(), 0, "the port chosen for 0");
    let src = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/session-nominal.mcap");
    let recording = lunar_targeting::record::replay::Recording::read(&std::fs::read(src).unwrap()).unwrap();
    let started = std::time::Instant::now();
    for m in &recording.messages {
        view.offer(&m.topic, &m.data);
    }
    for _ in 0..100 {
        view.offer("ns/lunar/v1/events/td", b"junk");
    }
    let offering = started.elapsed();
    eprintln!("{} offers in {offering:?}, {} dropped", recording.messages.len() + 100, view.dropped());
    assert!(view.dropped() >= 90, "dropped {} of the 100 offered while the view drew", view.dropped());
    tokio::time::timeout(STEP, view.stop(std::time::Duration::from_secs(5))).await.expect("stops in time");
}
