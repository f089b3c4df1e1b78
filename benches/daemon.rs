//! lunar-targetd under load, over loopback TCP (run with `cargo bench --bench daemon`).
//!
//! 0. Topologies compared in the same run: peer to peer, through a plain router, and through the
//!    router of deploy/ (mutual TLS, user/password, ACL, owner keys, access.vehicles); and peer
//!    to peer with the live view on and a Foxglove viewer connected that never reads (issue 18:
//!    the view must not delay a burn).
//!
//! 1. Latency overhead: request published → burn received, minus the engine's own solve time
//!    for the same request measured in this process right after. The request is a mid-course
//!    correction from a state already on target (one propagation), so the solve is short and
//!    its run-to-run noise does not hide the service's overhead.
//! 2. Burst: 1000 requests at once into a daemon process with a queue of 32 and 2 workers: each
//!    must get exactly one ack (ACCEPTED or BUSY); throughput and the process's peak RSS.
//!
//! Not criterion: these are distributions (p50/p99) and counts over one real session each.

use lunar_targeting::SolveControl;
use std::collections::HashMap;
use std::time::{Duration, Instant};

use lunar_proto::{self as proto, keys::Keys};
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::bus::client::Client;
use lunar_targeting::service::DaemonConfig;
use lunar_targeting::service::config::EngineSection;
use lunar_targeting::service::engine::Engine;
use tokio::sync::oneshot;

const STEP: Duration = Duration::from_secs(120);

#[path = "common/mod.rs"]
mod common;
#[path = "../tests/support/pki.rs"]
mod pki;
use common::{header, on_target_midcourse};

fn free_loopback_endpoint() -> String {
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let port = l.local_addr().expect("addr").port();
    drop(l);
    format!("tcp/127.0.0.1:{port}")
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i]
}

fn summary(name: &str, mut v: Vec<f64>) {
    v.sort_by(f64::total_cmp);
    println!(
        "{name:<28} n={:<4} p50 {:>8.3} ms  p90 {:>8.3} ms  p99 {:>8.3} ms  max {:>8.3} ms",
        v.len(),
        percentile(&v, 0.5),
        percentile(&v, 0.9),
        percentile(&v, 0.99),
        v[v.len() - 1]
    );
}

type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Where the daemon and the client meet.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Topology {
    /// Client and daemon peers over loopback TCP (the default config).
    Peer,
    /// Both clients of a router, over plain TCP, no authentication, no ACL.
    Router,
    /// The router of deploy/zenohd.json5: TLS with mutual authentication, user/password, the ACL;
    /// the client sends as owner gnc-sim, the daemon checks access.vehicles.
    SecuredRouter,
}

/// The live view during a latency run.
#[derive(Clone, Copy, Debug, PartialEq)]
enum View {
    Off,
    NoViewer,
    HungViewer,
}

/// The daemon and a commanding client in `topology`: (client, request key, what to keep alive).
async fn rig(
    topology: Topology,
    nav: &proto::NavState,
    record: bool,
    live_view_port: Option<u16>,
) -> (Client, String, oneshot::Sender<()>, tokio::task::JoinHandle<()>, Option<zenoh::Session>) {
    let dir = std::env::temp_dir().join(format!("lt-bench-latency-{}-{topology:?}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let mut config = DaemonConfig::default();
    config.record.enabled = record;
    config.record.dir = dir.join("rec");
    config.answers.path = dir.join("answers.journal");
    // The nav state is at seed-000's 2000 epoch: a sim clock (never ticked) leaves the age and
    // ignition guards nothing to compare with, as a rig replaying history would run it.
    config.clock = lunar_targeting::service::ClockMode::Sim;
    config.namespace = Some(format!("bench-{}-{topology:?}", std::process::id()));
    config.workers = 1;
    if let Some(port) = live_view_port {
        config.live_view.enabled = true;
        config.live_view.address = format!("127.0.0.1:{port}");
    }
    let keys = config.keys();
    let (mut router, mut nav_conf) = (None, None);
    let client_conf: zenoh::Config;
    match topology {
        Topology::Peer => {
            let endpoint = free_loopback_endpoint();
            config.zenoh.listen = Some(vec![endpoint.clone()]);
            client_conf = lunar_targeting::bus::zconfig::connect_only(&[endpoint]).expect("client config");
        }
        Topology::Router | Topology::SecuredRouter => {
            let secured = topology == Topology::SecuredRouter;
            let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
            let endpoint = if secured { format!("tls/localhost:{port}") } else { format!("tcp/127.0.0.1:{port}") };
            let deploy = |f: &str| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("deploy").join(f);
            let mut r = zenoh::Config::from_file(deploy("zenohd.json5")).expect("router config");
            r.insert_json5("listen/endpoints", &serde_json::to_string(&[&endpoint]).unwrap()).unwrap();
            let client = |user: &str, pki: Option<&pki::Pki>| {
                let mut c = zenoh::Config::from_file(deploy("zenoh-client.json5")).expect("client config");
                c.insert_json5("connect/endpoints", &serde_json::to_string(&[&endpoint]).unwrap()).unwrap();
                if let Some(pki) = pki {
                    pki::tls_client(&mut c, &pki.ca_pem(), &pki.issue(user));
                    c.insert_json5("transport/auth/usrpwd/user", &format!("{user:?}")).unwrap();
                    c.insert_json5("transport/auth/usrpwd/password", &format!("{:?}", format!("pw-{user}"))).unwrap();
                }
                c
            };
            let daemon_conf = if secured {
                let pki = pki::Pki::new(&dir, "bench-ca");
                let dictionary = dir.join("credentials.txt");
                pki::private(&dictionary, "lunar-targetd:pw-lunar-targetd\ngnc-sim:pw-gnc-sim\nnav:pw-nav\n");
                let (cert, key) = pki.issue("router");
                let json = |p: &std::path::Path| serde_json::to_string(p).unwrap();
                r.insert_json5("transport/auth/usrpwd/dictionary_file", &json(&dictionary)).unwrap();
                r.insert_json5("transport/link/tls/root_ca_certificate", &json(&pki.ca_pem())).unwrap();
                r.insert_json5("transport/link/tls/listen_certificate", &json(&cert)).unwrap();
                r.insert_json5("transport/link/tls/listen_private_key", &json(&key)).unwrap();
                client_conf = client("gnc-sim", Some(&pki));
                nav_conf = Some(client("nav", Some(&pki)));
                let mut d = client("lunar-targetd", Some(&pki));
                d.remove("transport/auth/usrpwd/password").ok();
                let password = dir.join("zenoh-password");
                pki::private(&password, "pw-lunar-targetd\n");
                config.zenoh.user = Some("lunar-targetd".into());
                config.zenoh.password_file = Some(password);
                config.access.vehicles.insert("gnc-sim".into(), vec!["sc1".into()]);
                d
            } else {
                // The same router without its protection: the deploy file's ACL and auth removed.
                r = zenoh::Config::default();
                r.insert_json5("mode", "\"router\"").unwrap();
                r.insert_json5("listen/endpoints", &serde_json::to_string(&[&endpoint]).unwrap()).unwrap();
                r.insert_json5("scouting/multicast/enabled", "false").unwrap();
                r.insert_json5("scouting/gossip/enabled", "false").unwrap();
                client_conf = client("gnc-sim", None);
                client("lunar-targetd", None)
            };
            router = Some(zenoh::open(r).await.expect("router opens"));
            let file = dir.join("daemon-zenoh.json5");
            pki::private(&file, &format!("{daemon_conf}"));
            config.zenoh.config_file = Some(file);
        }
    }
    let (stop_tx, stop_rx) = oneshot::channel::<()>();
    let daemon = tokio::spawn(async move {
        lunar_targeting::bus::daemon::run(config, async move {
            let _ = stop_rx.await;
        })
        .await
        .expect("daemon runs");
    });
    let session = zenoh::open(client_conf).await.expect("client opens");
    let owner = (topology != Topology::Peer).then(|| "gnc-sim".to_string());
    let client = Client { session, keys: keys.clone(), owner: owner.clone(), verify_key: None };
    client.wait_for_daemon(None, STEP).await.expect("daemon");
    match nav_conf {
        Some(c) => {
            let nav_client = Client {
                session: zenoh::open(c).await.expect("nav opens"),
                keys: keys.clone(),
                owner: None,
                verify_key: None,
            };
            nav_client.publish_nav(nav.clone(), STEP).await.expect("nav");
            let _ = nav_client.session.close().await;
        }
        None => client.publish_nav(nav.clone(), STEP).await.expect("nav"),
    }
    let request_key = keys.request_of(owner.as_deref());
    (client, request_key, stop_tx, daemon, router)
}

async fn latency(
    engine: &Engine,
    nav: &proto::NavState,
    spec: &proto::TargetSpec,
    topology: Topology,
    record: bool,
    view: View,
) -> f64 {
    let port =
        (view != View::Off).then(|| std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port());
    let (client, request_key, stop_tx, daemon, router) = rig(topology, nav, record, port).await;
    let _viewer = match (view, port) {
        (View::HungViewer, Some(port)) => Some(hung_viewer_on(port).await),
        _ => None,
    };
    let keys = client.keys.clone();
    let burns: Sub = client.session.declare_subscriber(keys.burn("sc1")).await.expect("sub");
    let publisher = client.session.declare_publisher(request_key).await.expect("publisher");
    let matching = publisher.matching_listener().await.expect("listener");
    while !publisher.matching_status().await.expect("status").matching() {
        let _ = tokio::time::timeout(STEP, matching.recv_async()).await.expect("the daemon's subscription");
    }

    let (mut end_to_end, mut engine_only, mut overhead) = (Vec::new(), Vec::new(), Vec::new());
    let n = 300;
    for i in 0..n + 20 {
        let request = proto::TargetRequest {
            header: header(),
            request_id: format!("lat-{i}"),
            vehicle: "sc1".into(),
            deadline_ns: None,
            spec: spec.clone(),
        };
        let bytes = proto::encode(&proto::TargetRequestMsg::V1(request.clone())).expect("encode");
        let t0 = Instant::now();
        publisher.put(bytes).await.expect("put");
        let burn = tokio::time::timeout(STEP, burns.recv_async()).await.expect("burn in time").expect("sample");
        let e = t0.elapsed().as_secs_f64() * 1e3;
        let proto::BurnCommandMsg::V1(b) = proto::decode(&burn.payload().to_bytes()).expect("burn decodes");
        assert_eq!(b.request_id, request.request_id);
        let t1 = Instant::now();
        engine.solve(&request, Some(nav), &mut SolveControl::default()).expect("solve");
        let s = t1.elapsed().as_secs_f64() * 1e3;
        if i >= 20 {
            // The first 20 warm caches and the session's routes.
            end_to_end.push(e);
            engine_only.push(s);
            overhead.push(e - s);
        }
    }
    println!(
        "latency, {topology:?} (mid-course from an on-target state, 1 worker, recording {}{}):",
        if record { "on" } else { "off" },
        match view {
            View::Off => "",
            View::NoViewer => ", live view on, nobody connected",
            View::HungViewer => ", live view on with a viewer that never reads",
        }
    );
    let mut sorted = end_to_end.clone();
    sorted.sort_by(f64::total_cmp);
    let median = percentile(&sorted, 0.5);
    summary("request → burn", end_to_end);
    summary("engine solve (same request)", engine_only);
    summary("overhead (difference)", overhead);
    let _ = stop_tx.send(());
    let _ = tokio::time::timeout(STEP, daemon).await;
    let _ = client.session.close().await;
    if let Some(r) = router {
        let _ = r.close().await;
    }
    median
}

/// A Foxglove viewer that connects with a 4 KiB receive buffer, subscribes to every channel and
/// then never reads: its socket fills at once and the server's backlog for it soon after.
async fn hung_viewer_on(port: u16) -> impl Sized {
    use futures_util::{SinkExt, StreamExt};
    use tokio_tungstenite::tungstenite::{Message, client::IntoClientRequest};
    let socket = tokio::net::TcpSocket::new_v4().expect("socket");
    socket.set_recv_buffer_size(4096).expect("small receive buffer");
    let stream = socket.connect(([127, 0, 0, 1], port).into()).await.expect("viewer connects");
    let mut request = format!("ws://127.0.0.1:{port}").into_client_request().expect("request");
    request.headers_mut().insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
    let (mut ws, _) = tokio_tungstenite::client_async(request, stream).await.expect("handshake");
    let mut ids = Vec::new();
    while ids.len() < 4 {
        let Some(Ok(Message::Text(text))) = ws.next().await else { continue };
        let msg: serde_json::Value = serde_json::from_str(&text).expect("JSON");
        if msg["op"] == "advertise" {
            ids.extend(msg["channels"].as_array().unwrap().iter().map(|c| c["id"].as_u64().unwrap()));
        }
    }
    let subscriptions: Vec<_> =
        ids.iter().enumerate().map(|(i, id)| serde_json::json!({ "id": i + 1, "channelId": id })).collect();
    let subscribe = serde_json::json!({ "op": "subscribe", "subscriptions": subscriptions });
    ws.send(Message::text(subscribe.to_string())).await.expect("subscribe");
    ws
}

fn peak_rss_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

async fn burst(nav: &proto::NavState, spec: &proto::TargetSpec) {
    let endpoint = free_loopback_endpoint();
    let namespace = format!("burst-{}", std::process::id());
    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd"))
        .args(["--listen", &endpoint, "--namespace", &namespace, "--workers", "2", "--queue-capacity", "32"])
        .args(["--clock", "sim"])
        .arg("--record-dir")
        .arg(std::env::temp_dir().join(format!("lt-bench-{namespace}")))
        .arg("--answers-journal")
        .arg(std::env::temp_dir().join(format!("lt-bench-{namespace}/answers.journal")))
        .env("RUST_LOG", "error")
        .kill_on_drop(true)
        .spawn()
        .expect("daemon process");
    let pid = child.id().expect("pid");
    let keys = Keys::new("lunar", Some(&namespace)).expect("keys");
    let client = Client::connect(&[endpoint], keys.clone()).await.expect("connect");
    client.wait_for_daemon(None, STEP).await.expect("daemon");
    client.publish_nav(nav.clone(), STEP).await.expect("nav");
    let rss_idle = peak_rss_kib(pid);
    let acks: Sub = client.session.declare_subscriber(keys.ack("*")).await.expect("sub");
    let results: Sub = client.session.declare_subscriber(keys.result("*")).await.expect("sub");
    let publisher = client.session.declare_publisher(keys.request()).await.expect("publisher");

    let n = 1000;
    let payloads: Vec<Vec<u8>> = (0..n)
        .map(|i| {
            proto::encode(&proto::TargetRequestMsg::V1(proto::TargetRequest {
                header: header(),
                request_id: format!("burst-{i}"),
                vehicle: "sc1".into(),
                deadline_ns: None,
                spec: spec.clone(),
            }))
            .expect("encode")
        })
        .collect();
    let t0 = Instant::now();
    for p in payloads {
        publisher.put(p).await.expect("put");
    }
    let sent = t0.elapsed();
    let mut ack_count: HashMap<String, (usize, proto::AckStatus)> = HashMap::new();
    let mut results_seen = 0usize;
    let collect = async {
        loop {
            let accepted = ack_count.values().filter(|(_, s)| *s == proto::AckStatus::Accepted).count();
            if ack_count.len() == n && results_seen == accepted {
                return;
            }
            tokio::select! {
                biased;
                s = acks.recv_async() => {
                    let proto::RequestAckMsg::V1(a) = proto::decode(&s.expect("ack").payload().to_bytes()).expect("ack decodes");
                    ack_count.entry(a.request_id).and_modify(|e| e.0 += 1).or_insert((1, a.status));
                }
                s = results.recv_async() => {
                    let _ = s.expect("result");
                    results_seen += 1;
                }
            }
        }
    };
    tokio::time::timeout(STEP, collect).await.expect("all acks and results in time");
    let elapsed = t0.elapsed();
    let accepted = ack_count.values().filter(|(_, s)| *s == proto::AckStatus::Accepted).count();
    let busy = ack_count.values().filter(|(_, s)| *s == proto::AckStatus::Busy).count();
    let once = ack_count.values().all(|(c, _)| *c == 1);
    let rss_peak = peak_rss_kib(pid);
    println!("burst: {n} requests at once, queue 32, 2 workers, daemon in its own process:");
    println!(
        "  acks {} (exactly one each: {once}), accepted {accepted}, busy {busy}, results {results_seen}",
        ack_count.len()
    );
    println!(
        "  published in {:.1} ms; all answered in {:.1} ms: {:.0} acks/s, {:.0} solves/s",
        sent.as_secs_f64() * 1e3,
        elapsed.as_secs_f64() * 1e3,
        n as f64 / elapsed.as_secs_f64(),
        results_seen as f64 / elapsed.as_secs_f64()
    );
    println!("  daemon peak RSS: idle {:?} KiB, after the burst {:?} KiB", rss_idle, rss_peak);
    let _ = child.start_kill();
    let _ = child.wait().await;
    let _ = client.session.close().await;
    assert!(once && ack_count.len() == n, "every request gets exactly one ack");
}

fn main() {
    // `cargo bench` passes --bench; `cargo test --benches` runs this with no flag: do nothing then.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let (nav, spec) = on_target_midcourse(&engine);
    if std::env::args().any(|a| a == "live-view") {
        // `cargo bench --bench daemon -- live-view`: the three live-view cases interleaved, three
        // rounds, so that drift between daemon sessions falls on all three alike.
        let mut medians: HashMap<&str, Vec<f64>> = HashMap::new();
        for _ in 0..3 {
            for (name, view) in [("off", View::Off), ("nobody", View::NoViewer), ("hung", View::HungViewer)] {
                medians.entry(name).or_default().push(rt.block_on(latency(
                    &engine,
                    &nav,
                    &spec,
                    Topology::Peer,
                    false,
                    view,
                )));
            }
        }
        let mid = |name: &str| {
            let mut v = medians[name].clone();
            v.sort_by(f64::total_cmp);
            v[1]
        };
        println!("medians per round (ms): {medians:?}");
        println!(
            "the live view's effect on the median request → burn latency (median of 3 rounds): nobody connected {:+.1} %, a viewer that never reads {:+.1} % ({:.3} → {:.3} / {:.3} ms)",
            (mid("nobody") / mid("off") - 1.0) * 100.0,
            (mid("hung") / mid("off") - 1.0) * 100.0,
            mid("off"),
            mid("nobody"),
            mid("hung")
        );
        return;
    }
    let off = rt.block_on(latency(&engine, &nav, &spec, Topology::Peer, false, View::Off));
    let on = rt.block_on(latency(&engine, &nav, &spec, Topology::Peer, true, View::Off));
    println!(
        "recording's effect on the median request → burn latency: {:+.1} % ({off:.3} → {on:.3} ms)",
        (on / off - 1.0) * 100.0
    );
    let unwatched = rt.block_on(latency(&engine, &nav, &spec, Topology::Peer, false, View::NoViewer));
    let hung = rt.block_on(latency(&engine, &nav, &spec, Topology::Peer, false, View::HungViewer));
    println!(
        "the live view's effect on the median request → burn latency: nobody connected {:+.1} %, a viewer that never reads {:+.1} % ({off:.3} → {unwatched:.3} / {hung:.3} ms)",
        (unwatched / off - 1.0) * 100.0,
        (hung / off - 1.0) * 100.0
    );
    let plain = rt.block_on(latency(&engine, &nav, &spec, Topology::Router, false, View::Off));
    let secured = rt.block_on(latency(&engine, &nav, &spec, Topology::SecuredRouter, false, View::Off));
    println!(
        "security's effect on the median request → burn latency through a router: {:+.1} % (plain TCP {plain:.3} → TLS + usrpwd + ACL {secured:.3} ms; peer-to-peer {off:.3} ms)",
        (secured / plain - 1.0) * 100.0
    );
    rt.block_on(burst(&nav, &spec));
}
