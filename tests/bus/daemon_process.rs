//! The real `lunar-targetd` binary in its own process, driven by the Rust client, the
//! `lunar-target request` CLI and the independent Python client (eclipse-zenoh + a postcard
//! codec written from proto/README.md).
use crate::support;

use std::process::Stdio;
use std::time::Duration;

use lunar_proto as proto;
use lunar_proto::keys::Keys;
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::bus::client::Client;
use lunar_targeting::service::config::EngineSection;
use lunar_targeting::service::engine::Engine;
use support::*;
use tokio::process::{Child, Command};

struct DaemonProcess {
    child: Child,
    endpoint: String,
    namespace: String,
    client: Client,
}

impl DaemonProcess {
    async fn start(tag: &str, extra: &[&str]) -> Self {
        let (endpoint, namespace) = unique(tag);
        let _ = std::fs::remove_dir_all(state_dir(&namespace));
        Self::spawn(endpoint, namespace, extra).await
    }

    /// Starts the daemon on `endpoint` and `namespace`, with that namespace's recording and
    /// answered-request journal directories (kept across a restart).
    async fn spawn(endpoint: String, namespace: String, extra: &[&str]) -> Self {
        if let Some(socket) = endpoint.strip_prefix("unixsock-stream/") {
            // A killed daemon leaves its socket file behind.
            let _ = std::fs::remove_file(socket);
        }
        let child = Command::new(env!("CARGO_BIN_EXE_lunar-targetd"))
            .args(["--listen", &endpoint, "--namespace", &namespace, "--instance", "tdp"])
            .arg("--record-dir")
            .arg(std::env::temp_dir().join(format!("lt-rec-{namespace}")))
            .arg("--answers-journal")
            .arg(state_dir(&namespace).join("answers.journal"))
            .args(extra)
            .env("RUST_LOG", "info,zenoh=warn")
            .stdin(Stdio::null())
            .kill_on_drop(true)
            .spawn()
            .expect("lunar-targetd starts");
        let keys = Keys::new("lunar", Some(&namespace)).unwrap();
        let client = tokio::time::timeout(STEP, Client::connect(&[endpoint.clone()], keys))
            .await
            .expect("connect in time")
            .expect("connects");
        client.wait_for_daemon(Some("tdp"), STEP).await.expect("daemon process is alive");
        Self { child, endpoint, namespace, client }
    }

    /// SIGTERM, then the exit status.
    async fn terminate(mut self) -> std::process::ExitStatus {
        let pid = self.child.id().expect("running") as libc::pid_t;
        // SAFETY: signalling our own child process.
        assert_eq!(unsafe { libc::kill(pid, libc::SIGTERM) }, 0);
        tokio::time::timeout(STEP, self.child.wait()).await.expect("exits after SIGTERM").expect("status")
    }

    /// `tests/python/zenoh_client.py` against this daemon for `request_id`, with `args`, within
    /// `within`.
    async fn python_client(&self, request_id: &str, args: &[&str], within: Duration) -> std::process::Output {
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/zenoh_client.py");
        tokio::time::timeout(
            within,
            Command::new("python3")
                .args([script, "--connect", &self.endpoint, "--namespace", &self.namespace, "--request-id", request_id])
                .args(args)
                .output(),
        )
        .await
        .expect("python client in time")
        .expect("python3 runs (pip install -r tests/python/requirements.txt)")
    }
}

fn state_dir(namespace: &str) -> std::path::PathBuf {
    std::env::temp_dir().join(format!("lt-state-{namespace}"))
}

// Defect 3: a restart forgot which ids were answered. Three requests answered (with burns),
// kill -9, restart on the same journal, the same three resent: each gets DUPLICATE and its
// original result, byte for byte, and no burn goes out; a new id after them still solves and
// burns, so the burn subscription was live all along.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn after_kill_9_a_restarted_daemon_answers_resent_ids_duplicate_with_no_new_burn() {
    let (endpoint, namespace) = unique("restart");
    let _ = std::fs::remove_dir_all(state_dir(&namespace));
    let mut first = DaemonProcess::spawn(endpoint.clone(), namespace.clone(), &[]).await;
    let mut originals = Vec::new();
    for i in 0..3 {
        let ex = first.client.request(&nominal_tli(&format!("rs-{i}")), STEP, &mut |_| {}).await.unwrap();
        assert!(ex.succeeded() && ex.burn.is_some(), "{ex:?}");
        originals.push(ex.result.unwrap());
    }
    first.child.start_kill().unwrap(); // SIGKILL: no drain, no orderly close
    let status = tokio::time::timeout(STEP, first.child.wait()).await.unwrap().unwrap();
    assert!(!status.success());

    let second = DaemonProcess::spawn(endpoint, namespace, &[]).await;
    let burns = second.client.session.declare_subscriber(second.client.keys.burn("sc1")).await.unwrap();
    for (i, original) in originals.iter().enumerate() {
        let ex = second.client.request(&nominal_tli(&format!("rs-{i}")), STEP, &mut |_| {}).await.unwrap();
        assert_eq!(ex.ack.as_ref().unwrap().status, proto::AckStatus::Duplicate, "{ex:?}");
        assert_eq!(ex.result.as_ref(), Some(original), "the original answer, restored from the journal");
        assert!(ex.telemetry.is_empty(), "nothing was solved again");
    }
    let fresh = second.client.request(&nominal_tli("rs-new"), STEP, &mut |_| {}).await.unwrap();
    assert!(fresh.succeeded());
    let mut seen = Vec::new();
    loop {
        let sample = tokio::time::timeout(STEP, burns.recv_async()).await.expect("the new id's burn").unwrap();
        let proto::BurnCommandMsg::V1(b) = proto::decode(&sample.payload().to_bytes()).unwrap();
        seen.push(b.request_id.clone());
        if b.request_id == "rs-new" {
            break;
        }
    }
    assert_eq!(seen, ["rs-new"], "0 burns for the resent ids");
    assert!(second.terminate().await.success());
}

// The independent client: eclipse-zenoh (pinned to the Rust crate's 1.10.2) and a hand-written
// postcard codec. The burn it decodes equals the engine's, bit for bit.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn python_client_encodes_a_tli_request_by_hand_and_decodes_ack_telemetry_and_burn() {
    let d = DaemonProcess::start("py", &[]).await;
    let out = d.python_client("py-1", &["--timeout-s", "50"], STEP).await;
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "python client failed: {stderr}\n{}", String::from_utf8_lossy(&out.stdout));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the python client");
    assert_eq!(v["ack"]["status"], "Accepted");
    assert_eq!(v["ack"]["request_id"], "py-1");
    let telemetry = v["telemetry"].as_array().unwrap();
    assert!(!telemetry.is_empty());
    assert!(telemetry.last().unwrap()["tolerance_ratio"].as_f64().unwrap() < 1.0);
    assert_eq!(v["result"]["state"], "Succeeded");
    let rp = v["result"]["perilune"]["radius_km"].as_f64().unwrap();
    assert!((rp - 2605.5).abs() < 1e-2, "r_p {rp}");
    let dv: Vec<f64> = v["burn"]["dv_icrf_km_s"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    // JSON carries f64 exactly (shortest round-trip representation).
    assert_eq!(dv, nominal_dv_from_the_engine().to_vec());

    // A DE421 free return, encoded by hand from proto/README.md's FreeReturnSpec: the TLI burn
    // it decodes is the engine's own, bit for bit.
    let out = d.python_client("py-fr-1", &["--kind", "free-return", "--timeout-s", "50"], STEP).await;
    assert!(out.status.success(), "{}\n{}", String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the python client");
    assert_eq!(v["result"]["state"], "Succeeded", "{v}");
    let dv: Vec<f64> = v["burn"]["dv_icrf_km_s"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let direct =
        engine.solve(&free_return_request("direct"), None, &mut lunar_targeting::SolveControl::default()).unwrap();
    assert_eq!(dv, <[f64; 3]>::from(direct.command.as_ref().unwrap().dv_icrf_km_s).to_vec());

    // Defect 8, for the independent client: an unreadable id is recognised on the event
    // stream by the digest of the bytes sent (exit status 2), not by a timeout.
    let out = d.python_client("not/an/id", &["--timeout-s", "50"], STEP).await;
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the python client");
    assert_eq!(v["rejected_unread"]["code"], "VALIDATION_ERROR", "{v}");
    assert!(v["ack"].is_null());
    let status = d.terminate().await;
    assert!(status.success(), "exit status after SIGTERM: {status}");
}

// LOI through the daemon binary, for the independent client: an LOI request encoded by hand from
// proto/README.md's LoiSpec and the BurnPlan it answers with decoded the same way (plan only, no
// BurnCommand). The CRTBP plan (times from TLI, rotating axes) and the DE421 plan at seed-001's
// free-return epoch with finite burns (oracle 37: Σ|ΔV| 953.386 m/s ± 1) equal the engine's own,
// bit for bit; so does a 1 × 2 DE421 scan's grid. The 2024 epoch is in the wall clock's past:
// the daemon runs on a sim clock.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn python_client_encodes_loi_requests_by_hand_and_decodes_their_burn_plans_and_a_de421_grid() {
    let d = DaemonProcess::start("py-loi", &["--clock", "sim"]).await;
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    for (kind, model) in [
        ("loi-crtbp", proto::LoiModel::Crtbp),
        (
            "loi-de421",
            proto::LoiModel::De421 {
                free_return_epoch_tdb_s: SEED_LOI_FREE_RETURN_TDB_S,
                earth_j2: false,
                solar_radiation_pressure: false,
            },
        ),
    ] {
        let rid = format!("py-{kind}");
        let out = d.python_client(&rid, &["--kind", kind, "--timeout-s", "50"], STEP).await;
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(out.status.success(), "{kind}: {}\n{stdout}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the python client");
        assert_eq!(v["result"]["state"], "Succeeded", "{v}");
        assert!(v["burn"].is_null(), "{kind}: no BurnCommand for an LOI");
        let burns = v["plan"]["burns"].as_array().expect("the plan's burns");
        let mut request = loi_request(&rid, model);
        if kind == "loi-de421" {
            let total_m_s = v["plan_total_dv_km_s"].as_f64().unwrap() * 1e3;
            assert!((total_m_s - 953.386).abs() < 1.0, "Σ|ΔV| {total_m_s} m/s");
            if let proto::TargetSpec::Loi(l) = &mut request.spec {
                l.finite_burns = Some(proto::FiniteBurnSpec {
                    thrust_n: 35_000.0,
                    specific_impulse_s: 320.0,
                    delivered_mass_kg: 20_000.0,
                });
            }
        }
        let direct = engine.solve(&request, None, &mut lunar_targeting::SolveControl::default()).unwrap();
        assert_eq!(burns.len(), direct.plan.len());
        for (wire, own) in burns.iter().zip(&direct.plan) {
            let dv: Vec<f64> = wire["dv_km_s"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
            assert_eq!(dv, own.dv_km_s.to_vec(), "{kind} {}", own.label);
            assert_eq!(wire["label"], own.label.as_str());
            assert_eq!(wire["epoch_tdb_s"].as_f64(), own.epoch_tdb_s);
            let mass_after = wire["finite"]["mass_after_kg"].as_f64();
            assert_eq!(mass_after, own.finite.as_ref().map(|f| f.mass_after_kg), "{kind} {}", own.label);
        }
    }

    // A steered one-burn LOI (§6.2.5), encoded from proto/README.md's SteeredLoiSpec: the two
    // finite burns the client decodes are the engine's own, bit for bit.
    let out = d.python_client("py-loi-steered", &["--kind", "loi-steered", "--timeout-s", "100"], 2 * STEP).await;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the python client");
    assert_eq!(v["result"]["state"], "Succeeded", "{v}");
    assert!(v["burn"].is_null(), "no BurnCommand for a steered LOI");
    let burns = v["plan"]["burns"].as_array().expect("the plan's burns");
    let direct =
        engine.solve(&steered_loi_request("py-loi-steered"), None, &mut lunar_targeting::SolveControl::default());
    let direct = direct.expect("the engine solves the steered LOI");
    assert_eq!(burns.len(), 2);
    for (wire, own) in burns.iter().zip(&direct.plan) {
        let dv: Vec<f64> = wire["dv_km_s"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        assert_eq!(dv, own.dv_km_s.to_vec(), "steered {}", own.label);
        assert_eq!(wire["label"], own.label.as_str());
        let f = own.finite.as_ref().expect("finite");
        assert_eq!(wire["finite"]["duration_s"].as_f64(), Some(f.duration_s), "steered {}", own.label);
        assert_eq!(wire["finite"]["mass_before_kg"].as_f64(), Some(f.mass_before_kg));
    }

    // A DE421 scan (issue 15), 1 × 2 at Ω = 225°, encoded from proto/README.md's De421ScanSpec:
    // the grid the client decodes equals the engine's own, (225°, 120°) oracle 37's 953.386 m/s.
    // The scan's repair passes are silent and slow in a debug build: a longer wait.
    let out = d.python_client("py-scan-de421", &["--kind", "scan-de421", "--timeout-s", "250"], 5 * STEP).await;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the python client");
    assert_eq!(v["result"]["state"], "Succeeded", "{v}");
    let cells: Vec<Option<f64>> =
        v["grid"]["cells"].as_array().expect("the grid").iter().map(|c| c["solved_total_dv_km_s"].as_f64()).collect();
    let spec = proto::TargetSpec::De421Scan(proto::De421ScanSpec {
        llo_altitude_km: 100.0,
        node_longitudes: axis(225.0, 10.0, 1),
        inclinations: axis(110.0, 10.0, 2),
        free_return_epoch_tdb_s: SEED_LOI_FREE_RETURN_TDB_S,
        earth_j2: false,
        solar_radiation_pressure: false,
    });
    let never = std::sync::atomic::AtomicBool::new(false);
    let direct = engine.scan(&spec, 1, &never, &mut |_| {}).expect("the engine scans");
    let own: Vec<Option<f64>> = direct
        .grid
        .unwrap()
        .cells
        .iter()
        .map(|c| match c {
            proto::CellOutcome::Solved { total_dv_km_s } => Some(*total_dv_km_s),
            _ => None,
        })
        .collect();
    assert_eq!(cells, own, "the Python client's grid is the engine's");
    assert!(own[1].is_some_and(|dv| (dv * 1e3 - 953.386).abs() < 1.0), "{own:?} (oracle 37: 953.386 m/s)");
    assert!(d.terminate().await.success());
}

// A 5 × 5 feasibility map at a 100 km flyby (seed-001 Fig. 3.16) through the daemon binary, for
// the independent client (encoded and decoded from proto/README.md's FeasibilityMapSpec,
// MapProgress and FeasibilityGrid): every cell told once, and the map it decodes is the engine's
// own, bit for bit.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn python_client_encodes_a_feasibility_map_and_decodes_its_cells() {
    let d = DaemonProcess::start("py-map", &[]).await;
    let out = d.python_client("py-map", &["--kind", "map", "--timeout-s", "50"], STEP).await;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the python client");
    assert_eq!(v["result"]["state"], "Succeeded", "{v}");
    let told: std::collections::BTreeSet<u64> =
        v["map_progress"].as_array().unwrap().iter().map(|p| p["cell_index"].as_u64().unwrap()).collect();
    assert_eq!(told.len(), 25, "every cell told once: {told:?}");
    let cells: Vec<Option<f64>> = v["map"]["cells"]
        .as_array()
        .expect("the map")
        .iter()
        .map(|c| c["reached"]["tli_impulse_rotating_km_s"].as_f64())
        .collect();
    let spec = proto::FeasibilityMapSpec {
        flyby_altitude_km: 100.0,
        latitudes: axis(-20.0, 10.0, 5),
        azimuths: axis(250.0, 10.0, 5),
        tli: proto::EntrySpec { altitude_km: 350.0, flight_path_angle_deg: 0.0 },
        eei: proto::EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
    };
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let never = std::sync::atomic::AtomicBool::new(false);
    let own = engine.feasibility_map(&spec, &never, &mut |_| {}).expect("the engine maps").map.unwrap();
    let own: Vec<Option<f64>> = own
        .cells
        .iter()
        .map(|c| match c {
            proto::MapCell::Reached { tli_impulse_rotating_km_s, .. } => Some(*tli_impulse_rotating_km_s),
            _ => None,
        })
        .collect();
    assert_eq!(cells, own, "the Python client's map is the engine's");
    assert_eq!(own.iter().flatten().count(), 5, "{own:?}");
    assert!(d.terminate().await.success());
}

// A 10 × 10 scan through the daemon binary, for the independent client (encoded and decoded from
// proto/README.md's ScanSpec, ScanProgress and ScanGrid), canceled halfway: the cells told
// before the cancel keep their outcomes, every later one is Canceled, and the daemon's
// recording of the session replays with zero divergence.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn python_client_scans_a_10_by_10_grid_and_cancels_it_halfway() {
    let d = DaemonProcess::start("py-scan", &[]).await;
    let out = d
        .python_client("py-scan", &["--kind", "scan", "--cancel-after-cells", "50", "--timeout-s", "200"], 4 * STEP)
        .await;
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}\n{stdout}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON from the python client");
    assert_eq!(v["result"]["state"], "Canceled", "{}", v["result"]);
    let progress = v["progress"].as_array().unwrap();
    assert!(progress.len() >= 50, "{} progress messages", progress.len());
    for (k, p) in progress.iter().enumerate() {
        assert_eq!(p["cell_index"].as_u64(), Some(k as u64), "cells are told in order");
        assert_eq!(p["cell_count"].as_u64(), Some(100));
    }
    let cells = v["grid"]["cells"].as_array().expect("the grid");
    assert_eq!(cells.len(), 100);
    let told = progress.len();
    assert!(told < 100, "the cancel stopped the remaining cells");
    assert!(cells[..told].iter().all(|c| c != "canceled"), "{}", v["grid"]);
    assert!(cells[told..].iter().all(|c| c == "canceled"), "{}", v["grid"]);
    for (p, c) in progress.iter().zip(cells) {
        if let Some(dv) = p["total_dv_km_s"].as_f64() {
            assert_eq!(c["solved_total_dv_km_s"].as_f64(), Some(dv), "the grid keeps the told cell");
        }
    }
    let namespace = d.namespace.clone();
    assert!(d.terminate().await.success());
    assert_eq!(replay_session(&std::env::temp_dir().join(format!("lt-rec-{namespace}"))), (1, 0));
}

// The README quick start: `lunar-target request` against the daemon binary; exit 0 with a burn,
// exit 2 with the field named on a rejection.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn lunar_target_request_cli_prints_the_burn_and_exits_2_on_rejection() {
    // The README's seed-000 epoch is in the wall clock's past: the daemon runs on a sim clock
    // (unset: no ignition guard yet), as a rig replaying history would.
    let d = DaemonProcess::start("cli", &["--clock", "sim"]).await;
    let run = |args: Vec<String>| async move {
        tokio::time::timeout(STEP, Command::new(env!("CARGO_BIN_EXE_lunar-target")).args(args).output())
            .await
            .expect("cli in time")
            .expect("cli runs")
    };
    let base = |id: &str, rp: &str| -> Vec<String> {
        [
            "request",
            "--connect",
            &d.endpoint,
            "--namespace",
            &d.namespace,
            "--id",
            id,
            "--timeout-s",
            "50",
            "--epoch",
            "2000-01-11T12:00:00 TDB",
            "--altitude-km",
            "300",
            "--rp-km",
            rp,
            "--lat-deg",
            "3",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect()
    };
    let ok = run(base("cli-1", "2605.5")).await;
    let stdout = String::from_utf8_lossy(&ok.stdout);
    assert!(ok.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&ok.stderr));
    assert!(stdout.contains("ack     cli-1: Accepted"), "{stdout}");
    assert!(stdout.contains("result  Succeeded"), "{stdout}");
    assert!(stdout.contains("|ΔV| 3.104093 km/s"), "{stdout}");
    assert!(String::from_utf8_lossy(&ok.stderr).contains("iteration"), "live convergence on stderr");

    let rejected = run(base("cli-2", "100")).await;
    let stdout = String::from_utf8_lossy(&rejected.stdout);
    assert_eq!(rejected.status.code(), Some(2), "{stdout}");
    assert!(stdout.contains("ValidationError [spec.targets.radius_km]"), "{stdout}");

    // Defect 8: an id the daemon cannot use as a key chunk gets no ack; the CLI recognises its
    // own bytes in the rejection event and says so, instead of waiting for its timeout.
    let unread = run(base("not/an/id", "2605.5")).await;
    let stdout = String::from_utf8_lossy(&unread.stdout);
    assert_eq!(unread.status.code(), Some(2), "{stdout}\n{}", String::from_utf8_lossy(&unread.stderr));
    assert!(stdout.contains("rejected before an id could be read: VALIDATION_ERROR"), "{stdout}");

    // `--kind loi` prints the whole plan; a DE421-only option with the CRTBP is refused.
    let loi = |id: &str, extra: &[&str]| -> Vec<String> {
        ["request", "--connect", &d.endpoint, "--namespace", &d.namespace, "--id", id, "--timeout-s", "50"]
            .iter()
            .chain(["--kind", "loi", "--loi-model", "crtbp"].iter())
            .chain(extra)
            .map(|s| s.to_string())
            .collect()
    };
    let plan = run(loi("cli-loi", &[])).await;
    let stdout = String::from_utf8_lossy(&plan.stdout);
    assert!(plan.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&plan.stderr));
    assert!(stdout.contains("plan    sc1: 4 of 4 burns"), "{stdout}");
    for label in ["LOI-0", "LOI-1", "LOI-2", "LOI-3"] {
        assert!(stdout.contains(label), "{label}: {stdout}");
    }
    assert!(stdout.contains("no calendar (CRTBP)"), "{stdout}");
    let refused = run(loi("cli-loi-2", &["--finite-burns"])).await;
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("DE421 options"), "{refused:?}");
    let refused = run(loi("cli-loi-3", &["--steered-burns", "one"])).await;
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--steered-burns"), "{refused:?}");
    let mut both = loi("cli-loi-4", &["--steered-burns", "three", "--finite-burns"]);
    both.retain(|a| a != "--loi-model" && a != "crtbp");
    let refused = run(both).await;
    assert!(!refused.status.success());
    assert!(String::from_utf8_lossy(&refused.stderr).contains("drop --finite-burns"), "{refused:?}");

    // `--kind map` (issue 15) prints a line per decided cell and the map as a table: at a
    // 100 km flyby the planar posigrade centre is reached and ±20° of latitude is not (item 21).
    let map: Vec<String> =
        ["request", "--connect", &d.endpoint, "--namespace", &d.namespace, "--id", "cli-map", "--timeout-s", "50"]
            .iter()
            .chain(["--kind", "map", "--map-latitudes=-20:20:3", "--map-azimuths", "260:10:3"].iter())
            .map(|s| s.to_string())
            .collect();
    let printed = run(map).await;
    let stdout = String::from_utf8_lossy(&printed.stdout);
    assert!(printed.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&printed.stderr));
    assert!(stdout.contains("CRTBP feasibility map 3 × 3"), "{stdout}");
    assert_eq!(String::from_utf8_lossy(&printed.stderr).matches("  cell ").count(), 9, "a line per cell");
    let row = |lat: &str| stdout.lines().find(|l| l.split_whitespace().next() == Some(lat)).expect("a map row");
    assert_eq!(row("-20").split_whitespace().skip(1).collect::<Vec<_>>(), [".", ".", "."], "{stdout}");
    let centre: f64 = row("0").split_whitespace().nth(2).and_then(|v| v.parse().ok()).expect("reached");
    assert!((centre - 3103.4).abs() < 0.05, "{centre} m/s at (0°, 270°)");

    // `--kind scan --scan-model de421` (issue 15): one cell at seed-001's (225°, 120°) with the
    // flyby at its 2024-12-31 06:00, oracle 37's 953.386 m/s in the printed grid; a DE421 scan
    // from the fixed free return is refused before anything is sent.
    let scan = |id: &str, extra: &[&str]| -> Vec<String> {
        ["request", "--connect", &d.endpoint, "--namespace", &d.namespace, "--id", id, "--timeout-s", "120"]
            .iter()
            .chain(["--kind", "scan", "--scan-model", "de421", "--scan-nodes", "225:10:1"].iter())
            .chain(["--scan-inclinations", "120:10:1"].iter())
            .chain(extra)
            .map(|s| s.to_string())
            .collect()
    };
    let grid = run(scan("cli-scan-de421", &[])).await;
    let stdout = String::from_utf8_lossy(&grid.stdout);
    assert!(grid.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&grid.stderr));
    assert!(stdout.contains("DE421 LOI scan 1 × 1"), "{stdout}");
    let row = stdout.lines().find(|l| l.trim_start().starts_with("120 ")).expect("the grid's row");
    let dv: f64 = row.split_whitespace().nth(1).and_then(|v| v.parse().ok()).expect("a solved cell");
    assert!((dv - 953.386).abs() < 1.0, "{dv} m/s (oracle 37: 953.386)");
    let fixed = run(scan("cli-scan-de421-2", &["--scan-free-return", "fixed"])).await;
    assert!(!fixed.status.success());
    assert!(String::from_utf8_lossy(&fixed.stderr).contains("general free return"), "{fixed:?}");
    assert!(d.terminate().await.success());
}

// SIGTERM with a job running and others queued: each accepted request gets its final result
// before the process exits, and the exit is clean.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn sigterm_with_jobs_running_publishes_every_final_result_then_exits_zero() {
    let d = DaemonProcess::start("sigterm", &["--workers", "1", "--drain-timeout-ms", "0"]).await;
    // Subscribed before the requests go out, so the first job's first telemetry cannot be missed.
    let feedback = d.client.session.declare_subscriber(d.client.keys.feedback("term-0")).await.unwrap();
    let mut followers = Vec::new();
    for i in 0..3 {
        let rid = format!("term-{i}");
        let mut r = nominal_tli(&rid);
        if let proto::TargetSpec::Tli(t) = &mut r.spec {
            t.targets.latitude_deg = Some(60.0); // unreachable: the solver searches for a while
        }
        followers.push(d.client.follow(&rid, "sc1").await.unwrap());
        d.client.put_when_matched(&d.client.keys.request(), encode_request(&r), STEP).await.unwrap();
    }
    tokio::time::timeout(STEP, feedback.recv_async()).await.expect("first job running").unwrap();
    let session = d.client.session.clone();
    // No drain time: the running job and the queued ones are canceled, each with a result.
    let status = d.terminate().await;
    assert!(status.success(), "{status}");
    for f in &followers {
        let ex = f.collect(Duration::from_secs(5), &mut |_| {}).await.expect("result arrived before exit");
        assert_eq!(ex.ack.as_ref().unwrap().status, proto::AckStatus::Accepted);
        let r = ex.result.expect("final result");
        assert_eq!(r.state, proto::GoalState::Canceled, "{r:?}");
    }
    drop(session);
}
