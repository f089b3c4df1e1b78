//! Session recordings: written by the real daemon, replayed bit for bit, recovered after
//! kill -9, read by the independent Python `mcap` package with CRC validation.
use crate::support;

use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::Duration;

use lunar_proto as proto;
use lunar_targeting::record::replay::{Recording, replay};
use lunar_targeting::record::{channels, recover};
use lunar_targeting::service::ClockMode;
use support::*;

fn mcap_files(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.to_string_lossy().ends_with(ext)).collect())
        .unwrap_or_default();
    v.sort();
    v
}

fn clock_tick(t_ns: i64) -> Vec<u8> {
    proto::encode(&proto::ClockTickMsg::V1(proto::ClockTick { header: header(), sim_time_ns: t_ns })).unwrap()
}

/// A session with a bit of everything: a clock tick, the nominal TLI, its duplicate, a NaN
/// target, undecodable bytes, a cancel of an unknown id. Returns the finished recording.
async fn record_session(tag: &str, clock: ClockMode) -> PathBuf {
    let d = TestDaemon::start(tag, |c| c.clock = clock).await;
    let dir = d.config.record.dir.clone();
    d.client.put_when_matched(&d.client.keys.clock(), clock_tick(864_000_000_000_000), STEP).await.unwrap();
    let ex = d.client.request(&nominal_tli("rec-1"), STEP, &mut |_| {}).await.unwrap();
    assert!(ex.succeeded(), "{ex:?}");
    let again = d.client.request(&nominal_tli("rec-1"), STEP, &mut |_| {}).await.unwrap();
    assert_eq!(again.ack.unwrap().status, proto::AckStatus::Duplicate);
    let mut bad = nominal_tli("rec-2");
    if let proto::TargetSpec::Tli(t) = &mut bad.spec {
        t.targets.latitude_deg = Some(f64::NAN);
    }
    let ex = d.client.request(&bad, STEP, &mut |_| {}).await.unwrap();
    assert_eq!(ex.ack.unwrap().status, proto::AckStatus::ValidationError);
    d.client.put_when_matched(&d.client.keys.request(), vec![0xff, 0x00, 0x13], STEP).await.unwrap();
    let follower = d.client.follow("ghost", "sc1").await.unwrap();
    d.client.publish_cancel(proto::CancelRequest { header: header(), request_id: "ghost".into() }, STEP).await.unwrap();
    follower.collect(STEP, &mut |_| {}).await.unwrap();
    // The duplicate, the NaN target, the undecodable bytes, the unknown cancel: the client
    // never resends, so exactly these four.
    let hk = d.housekeeping_until(|hk| hk.commands_rejected >= 4).await;
    assert_eq!(hk.commands_rejected, 4);
    d.stop().await;
    let files = mcap_files(&dir, ".mcap");
    assert_eq!(files.len(), 1, "one file per session, renamed from .part: {files:?}");
    assert!(mcap_files(&dir, ".part").is_empty());
    files[0].clone()
}

/// A copy of `src` with one byte of the first message on `topic` flipped (re-encoded MCAP).
fn copy_with_one_byte_changed(src: &Path, dst: &Path, topic_suffix: &str, byte: usize) {
    let bytes = std::fs::read(src).unwrap();
    let mut w = mcap::WriteOptions::new().create(std::io::BufWriter::new(std::fs::File::create(dst).unwrap())).unwrap();
    let mut changed = false;
    let mut ids = std::collections::HashMap::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let id = *ids.entry(m.channel.id).or_insert_with(|| {
            let s = m.channel.schema.as_ref().unwrap();
            let sid = w.add_schema(&s.name, &s.encoding, &s.data).unwrap();
            w.add_channel(sid, &m.channel.topic, &m.channel.message_encoding, &Default::default()).unwrap()
        });
        let mut data = m.data.into_owned();
        if !changed && m.channel.topic.ends_with(topic_suffix) {
            data[byte] ^= 0x01;
            changed = true;
        }
        let h = mcap::records::MessageHeader {
            channel_id: id,
            sequence: m.sequence,
            log_time: m.log_time,
            publish_time: m.publish_time,
        };
        w.write_to_known_channel(&h, &data).unwrap();
    }
    for r in mcap::read::LinearReader::new(&bytes).unwrap() {
        match r.unwrap() {
            mcap::records::Record::Metadata(m) => w.write_metadata(&m).unwrap(),
            mcap::records::Record::Attachment { header, data, .. } => w
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .unwrap(),
            _ => {}
        }
    }
    w.finish().unwrap();
    assert!(changed, "no message on *{topic_suffix}");
}

fn python_read(path: &Path) -> serde_json::Value {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/read_mcap.py");
    let out = std::process::Command::new("python3").arg(script).arg(path).output().expect("python3 runs");
    assert!(
        out.status.success(),
        "python mcap reader rejected {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON from read_mcap.py")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_recorded_session_replays_with_zero_divergence_and_one_changed_byte_is_named() {
    let file = record_session("replay", ClockMode::Wall).await;
    let recording = Recording::read(&std::fs::read(&file).unwrap()).unwrap();
    let report = replay(&recording).unwrap();
    assert_eq!(report.divergences, 0, "{report:?}");
    assert_eq!(report.jobs_run, 1);
    assert!(report.outputs_compared >= 10, "{report:?}");
    // Raw inputs are recorded exactly as received, rejected ones included.
    let requests: Vec<_> = recording
        .messages
        .iter()
        .filter(|m| channels::schema_for_topic(&m.topic) == channels::TARGET_REQUEST)
        .collect();
    assert!(requests.len() >= 4, "{}", requests.len());
    assert!(requests.iter().any(|m| m.data == [0xff, 0x00, 0x13]));
    assert_eq!(recording.metadata["proto_version"], "1");
    assert!(recording.config_toml.as_deref().unwrap().contains("queue_capacity"));

    if std::env::var_os("UPDATE_RECORDING").is_some() {
        std::fs::copy(&file, concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/session-nominal.mcap")).unwrap();
    }

    // One byte of the burn (inside dv_icrf_km_s[0]'s mantissa, 8 bytes from the end of the
    // header and ids) changed in a copy: replay fails and names the topic and the field.
    let copy = file.with_file_name("altered.mcap");
    let burn = recording.messages.iter().find(|m| m.key.ends_with("/guidance/burn/sc1")).unwrap();
    // Burns of every vehicle share one channel (the vehicle is in the payload).
    assert!(burn.topic.ends_with("/guidance/burn/*"), "{}", burn.topic);
    let at = burn.data.len() - 6 * 8; // first byte of dv_icrf_km_s[0]
    copy_with_one_byte_changed(&file, &copy, "/guidance/burn/*", at);
    let report = replay(&Recording::read(&std::fs::read(&copy).unwrap()).unwrap()).unwrap();
    let d = report.first_divergence.expect("a divergence");
    assert!(d.topic.ends_with("/guidance/burn/*"), "{d}");
    assert_eq!(d.field, "V1.dv_icrf_km_s[0]", "{d}");
    assert_eq!(d.request_id, "rec-1");
    // The CLI says the same and exits non-zero.
    let out =
        std::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd")).arg("replay").arg(&copy).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stdout).contains("V1.dv_icrf_km_s[0]"));
}

// A recording made by the daemon and committed: CI replays it with zero divergence, so any
// change to the engine's numbers or the service's answers shows up here. Regenerate with
// UPDATE_RECORDING=1 cargo test --test recording (and say why in the commit).
#[test]
fn the_committed_recording_replays_with_zero_divergence() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/session-nominal.mcap");
    let recording = Recording::read(&std::fs::read(path).unwrap()).unwrap();
    let report = replay(&recording).unwrap();
    assert_eq!(report.divergences, 0, "{:?}", report.first_divergence);
    assert_eq!(report.jobs_run, 1);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd")).args(["replay", path]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stdout));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd")).args(["summary", path]).output().unwrap();
    let table = String::from_utf8_lossy(&out.stdout);
    assert!(table.contains("rec-1") && table.contains("Succeeded") && table.contains("3.110530"), "{table}");
}

// Same request stream, same clock readings (sim clock), two daemon runs: the same bytes.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_same_request_stream_recorded_twice_gives_identical_output_bytes() {
    let a = Recording::read(&std::fs::read(record_session("det-a", ClockMode::Sim).await).unwrap()).unwrap();
    let b = Recording::read(&std::fs::read(record_session("det-b", ClockMode::Sim).await).unwrap()).unwrap();
    let answers = |r: &Recording| -> Vec<(String, Vec<u8>)> {
        let mut v: Vec<(String, Vec<u8>)> = r
            .messages
            .iter()
            .filter(|m| {
                let s = channels::schema_for_topic(&m.topic);
                [channels::REQUEST_ACK, channels::TELEMETRY, channels::RESULT, channels::BURN, channels::PLAN]
                    .contains(&s)
            })
            // Topics differ only by the test namespace.
            .map(|m| (m.topic.split("/lunar/").nth(1).unwrap_or(&m.topic).to_string(), m.data.clone()))
            .collect();
        v.sort();
        // The DUPLICATE is answered with the stored result: the same bytes again.
        v.dedup();
        v
    };
    let (x, y) = (answers(&a), answers(&b));
    assert!(x.len() >= 10);
    assert_eq!(x, y, "per-request output bytes are identical across runs");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn kill_9_mid_session_then_recover_keeps_every_flushed_message_and_replays() {
    let (endpoint, namespace) = unique("kill9");
    let dir = std::env::temp_dir().join(format!("lt-rec-{namespace}"));
    let config = dir.with_extension("toml");
    std::fs::create_dir_all(&dir).unwrap();
    let journal = dir.join("answers.journal");
    std::fs::write(&config, format!("[record]\nflush_interval_ms = 100\n[answers]\npath = {:?}\n", journal)).unwrap();
    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd"))
        .arg("--config")
        .arg(&config)
        .args(["--listen", &endpoint, "--namespace", &namespace, "--instance", "k9"])
        .arg("--record-dir")
        .arg(&dir)
        .stdin(Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let keys = proto::keys::Keys::new("lunar", Some(&namespace)).unwrap();
    let client = lunar_targeting::bus::client::Client::connect(&[endpoint], keys).await.unwrap();
    client.wait_for_daemon(Some("k9"), STEP).await.unwrap();
    let ex = client.request(&nominal_tli("k9-1"), STEP, &mut |_| {}).await.unwrap();
    assert!(ex.succeeded());
    let part = mcap_files(&dir, ".part").pop().expect("a .part while running");
    // Wait (bounded) until the burn has been flushed: recover the live .part until it shows.
    let scratch = dir.join("probe.mcap");
    let deadline = std::time::Instant::now() + STEP;
    loop {
        if let Ok(r) = recover::recover(&part, &scratch) {
            let rec = Recording::read(&std::fs::read(&scratch).unwrap()).unwrap();
            if rec.messages.iter().any(|m| m.key.ends_with("/guidance/burn/sc1")) && r.messages > 0 {
                break;
            }
        }
        assert!(std::time::Instant::now() < deadline, "the burn never reached the disk");
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    child.start_kill().unwrap(); // SIGKILL
    let status = tokio::time::timeout(STEP, child.wait()).await.unwrap().unwrap();
    assert!(!status.success());
    assert!(part.exists(), "a crash leaves the .part");

    let out = part.with_extension("").with_extension("recovered.mcap");
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd"))
        .arg("recover")
        .arg(&part)
        .arg(&out)
        .output()
        .unwrap();
    assert!(cli.status.success(), "{}", String::from_utf8_lossy(&cli.stderr));
    let rec = Recording::read(&std::fs::read(&out).unwrap()).unwrap();
    let on = |suffix: &str| rec.messages.iter().filter(|m| m.key.ends_with(suffix)).count();
    assert_eq!(on("/targeting/request"), 1);
    assert_eq!(on("/targeting/ack/k9-1"), 1);
    assert_eq!(on("/targeting/result/k9-1"), 1);
    assert_eq!(on("/guidance/burn/sc1"), 1);
    assert_eq!(on("/targeting/feedback/k9-1"), ex.telemetry.len());
    let report = replay(&rec).unwrap();
    assert_eq!(report.divergences, 0, "{:?}", report.first_divergence);
    assert_eq!(report.jobs_run, 1);
    // And the independent reader validates the recovered file's CRCs.
    let py = python_read(&out);
    assert_eq!(py["messages"].as_u64().unwrap() as usize, rec.messages.len());
    let _ = client.session.close().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn python_mcap_reads_a_recording_with_crc_validation() {
    let file = record_session("python", ClockMode::Wall).await;
    let ours = Recording::read(&std::fs::read(&file).unwrap()).unwrap();
    let py = python_read(&file);
    assert_eq!(py["messages"].as_u64().unwrap() as usize, ours.messages.len());
    assert_eq!(py["statistics_message_count"].as_u64().unwrap() as usize, ours.messages.len());
    assert_eq!(py["message_encodings"], serde_json::json!(["postcard"]));
    assert_eq!(py["schemas"]["lunar_proto::TargetRequestMsg"], "lunar-proto-text");
    assert_eq!(py["metadata"]["lunar-targetd"]["proto_version"], "1");
    assert!(py["config_toml"].as_str().unwrap().contains("[record]"));
    assert_eq!(py["sequences_unique"], true, "sequence is a global arrival counter");
}

// `play`: the recorded inputs drive a second, live daemon, which answers them the same way
// (its stamps are its own clock's; the numbers are the engine's).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn play_republishes_a_recording_into_a_live_daemon_that_answers_the_same() {
    let file = record_session("play-src", ClockMode::Wall).await;
    let recording = Recording::read(&std::fs::read(&file).unwrap()).unwrap();
    let recorded_burn = recording.messages.iter().find(|m| m.key.ends_with("/guidance/burn/sc1")).unwrap();
    let proto::BurnCommandMsg::V1(recorded_burn) = proto::decode(&recorded_burn.data).unwrap();

    let live = TestDaemon::start("play-dst", |_| {}).await;
    let follower = live.client.follow("rec-1", "sc1").await.unwrap();
    let options =
        lunar_targeting::bus::play::PlayOptions { keys: live.client.keys.clone(), speed: 20.0, clock_hz: 5.0 };
    let report = lunar_targeting::bus::play::play(&recording, &live.client, &options).await.unwrap();
    assert_eq!(report.inputs_published, 6, "{report:?}");
    let ex = follower.collect(STEP, &mut |_| {}).await.unwrap();
    assert_eq!(ex.ack.unwrap().status, proto::AckStatus::Accepted);
    let burn = ex.burn.expect("burn");
    assert_eq!(burn.dv_icrf_km_s, recorded_burn.dv_icrf_km_s);
    live.housekeeping_until(|hk| hk.commands_rejected >= 4 && hk.jobs_done == 1).await;
    live.stop().await;
}

// Export to Foxglove's schemas: the file validates in the independent reader, carries the
// well-known schemas, and the arc drawn is the one solved (it ends at the recorded perilune);
// with --pictures, the same arc as an SVG of the three trajectory panels (issue 18).
#[test]
fn export_writes_foxglove_schemas_and_the_drawn_arc_ends_at_the_recorded_perilune() {
    let src = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/session-nominal.mcap");
    let out = std::env::temp_dir().join(format!("lt-export-{}.mcap", std::process::id()));
    let pictures = std::env::temp_dir().join(format!("lt-export-pictures-{}", std::process::id()));
    let _ = std::fs::remove_file(&out);
    let _ = std::fs::remove_dir_all(&pictures);
    let recording = Recording::read(&std::fs::read(src).unwrap()).unwrap();
    let report = lunar_targeting::record::export::export(&recording, &out, Some(&pictures)).unwrap();
    assert_eq!(report.pictures.len(), 1, "one picture per solved request: {report:?}");
    let svg = std::fs::read_to_string(&report.pictures[0]).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("the picture is XML");
    let class = |c: &str| doc.descendants().filter(|n| n.attribute("class") == Some(c)).count();
    assert_eq!(class("trajectory"), 3, "rotating, inertial, around the Moon");
    let labels: Vec<&str> =
        doc.descendants().filter(|n| n.attribute("class") == Some("label")).filter_map(|n| n.text()).collect();
    assert!(labels.iter().any(|l| l.starts_with("perilune (r_p 2605.5 km")), "{labels:?}");
    let burn = recording
        .messages
        .iter()
        .filter(|m| channels::schema_for_topic(&m.topic) == channels::BURN)
        .find_map(|m| proto::decode::<proto::BurnCommandMsg>(&m.data).ok())
        .map(|proto::BurnCommandMsg::V1(b)| b)
        .expect("the recorded burn");
    let dv = burn.dv_icrf_km_s.iter().map(|x| x * x).sum::<f64>().sqrt();
    assert!(labels.contains(&format!("burn (|ΔV| {dv:.4} km/s)").as_str()), "{labels:?}");
    let _ = std::fs::remove_dir_all(&pictures);
    assert_eq!(report.scene_updates, 2, "the Earth, and the one succeeded request");
    assert_eq!(report.telemetry, 6);
    assert!(report.logs >= 4, "{report:?}");
    assert_eq!(report.arc_perilune_error_km.len(), 1);
    assert!(report.arc_perilune_error_km[0] < 1.0, "{report:?}");
    let py = python_read(&out);
    assert_eq!(py["schemas"]["foxglove.SceneUpdate"], "protobuf");
    assert_eq!(py["schemas"]["foxglove.Log"], "protobuf");
    assert_eq!(py["schemas"]["lunar.ConvergenceTelemetry"], "jsonschema");
    assert_eq!(py["topics"]["/targeting/telemetry"], 6);
    assert_eq!(py["topics"]["/housekeeping"].as_u64(), Some(report.housekeeping as u64));
    let _ = std::fs::remove_file(&out);
}
