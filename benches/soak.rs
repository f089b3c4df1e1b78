//! Soak: the `lunar-targetd` binary, recording on, fed requests under distinct ids over
//! loopback for a long time, its resident memory sampled as it goes.
//!
//!     cargo bench --bench soak -- --minutes 10 --rate 20      # the 10-minute soak
//!     cargo bench --bench soak -- --requests 100000 --rate 0  # as fast as the daemon answers
//!     cargo bench --bench soak -- --requests 100000 --rate 0 --no-journal
//!
//! Each request is a mid-course correction from a state already on target (one propagation),
//! so the daemon's own bookkeeping — job table, answer journal, answer lookup, recording —
//! dominates what grows. Every result must arrive; at most 16 are in flight (the queue holds
//! 32, so nothing is answered BUSY). Printed: RSS (VmRSS of the daemon process) at every tenth
//! of the run, then RSS at 10 % against the end, the recording's size and channel count.
//!
//! Not criterion and not a test: one long run, a memory curve, no timed assertion.

use std::collections::HashSet;
use std::time::{Duration, Instant};

use lunar_proto::{self as proto, keys::Keys};
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::bus::client::Client;
use lunar_targeting::service::config::EngineSection;
use lunar_targeting::service::engine::Engine;

const STEP: Duration = Duration::from_secs(120);
const IN_FLIGHT: usize = 16;

#[path = "common/mod.rs"]
mod common;
use common::{header, on_target_midcourse};

fn rss_kib(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("VmRSS:"))
                .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        })
        .unwrap_or(0)
}

struct Args {
    requests: usize,
    rate_per_s: f64,
    /// `--no-journal`: the daemon without its answered-request journal (what the journal's
    /// synced appends cost).
    journal: bool,
}

fn args() -> Option<Args> {
    let argv: Vec<String> = std::env::args().collect();
    // `cargo bench` passes --bench; `cargo test --benches` runs this with no flag: do nothing then.
    if !argv.iter().any(|a| a == "--bench") {
        return None;
    }
    let value = |name: &str| argv.iter().position(|a| a == name).and_then(|i| argv.get(i + 1)).map(String::as_str);
    let rate_per_s: f64 = value("--rate").map_or(20.0, |v| v.parse().expect("--rate: requests per second"));
    let requests = match (value("--requests"), value("--minutes")) {
        (Some(n), _) => n.parse().expect("--requests: a count"),
        (None, Some(m)) => (m.parse::<f64>().expect("--minutes") * 60.0 * rate_per_s) as usize,
        (None, None) => (10.0 * 60.0 * rate_per_s) as usize,
    };
    Some(Args { requests, rate_per_s, journal: !argv.iter().any(|a| a == "--no-journal") })
}

async fn soak(a: Args) {
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let (nav, spec) = on_target_midcourse(&engine);
    let l = std::net::TcpListener::bind("127.0.0.1:0").expect("bind");
    let endpoint = format!("tcp/127.0.0.1:{}", l.local_addr().expect("addr").port());
    drop(l);
    let namespace = format!("soak-{}", std::process::id());
    let dir = std::env::temp_dir().join(format!("lt-{namespace}"));
    let _ = std::fs::remove_dir_all(&dir);
    let mut child = tokio::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd"))
        .args(["--listen", &endpoint, "--namespace", &namespace, "--workers", "2", "--queue-capacity", "32"])
        // The nav state is at seed-000's 2000 epoch: on a sim clock that never ticks, the age
        // and ignition guards have nothing to compare with.
        .args(["--clock", "sim"])
        .arg("--record-dir")
        .arg(dir.join("recordings"))
        .arg("--answers-journal")
        .arg(dir.join("answers.journal"))
        .args(if a.journal { &[][..] } else { &["--no-answers-journal"][..] })
        .env("RUST_LOG", "error")
        .kill_on_drop(true)
        .spawn()
        .expect("daemon process");
    let pid = child.id().expect("pid");
    let keys = Keys::new("lunar", Some(&namespace)).expect("keys");
    let client = Client::connect(&[endpoint], keys.clone()).await.expect("connect");
    client.wait_for_daemon(None, STEP).await.expect("daemon");
    client.publish_nav(nav.clone(), STEP).await.expect("nav");
    let results = client.session.declare_subscriber(keys.result("*")).await.expect("sub");
    let publisher = client.session.declare_publisher(keys.request()).await.expect("publisher");
    // Wait until the daemon's request subscriber matches.
    while !publisher.matching_status().await.expect("matching").matching() {
        tokio::time::sleep(Duration::from_millis(10)).await;
    }

    println!(
        "soak: {} requests at {}, recording on, journal {}, 2 workers, daemon pid {pid}",
        a.requests,
        if a.journal { "on" } else { "off" },
        if a.rate_per_s > 0.0 { format!("{} /s", a.rate_per_s) } else { "full speed".into() }
    );
    println!("{:>10} {:>10} {:>12}", "answered", "elapsed s", "VmRSS KiB");
    let t0 = Instant::now();
    let (mut sent, mut answered, mut succeeded) = (0usize, 0usize, 0usize);
    let mut outstanding: HashSet<String> = HashSet::new();
    let mut samples: Vec<(usize, f64, u64)> = vec![(0, 0.0, rss_kib(pid))];
    let tenth = (a.requests / 10).max(1);
    while answered < a.requests {
        let due =
            if a.rate_per_s > 0.0 { (t0.elapsed().as_secs_f64() * a.rate_per_s) as usize + 1 } else { usize::MAX };
        while sent < a.requests && sent < due && outstanding.len() < IN_FLIGHT {
            let id = format!("soak-{sent:07}");
            let bytes = proto::encode(&proto::TargetRequestMsg::V1(proto::TargetRequest {
                header: header(),
                request_id: id.clone(),
                vehicle: "sc1".into(),
                deadline_ns: None,
                spec: spec.clone(),
            }))
            .expect("encode");
            publisher.put(bytes).await.expect("put");
            outstanding.insert(id);
            sent += 1;
        }
        let wait = if a.rate_per_s > 0.0 && outstanding.is_empty() {
            Duration::from_secs_f64(1.0 / a.rate_per_s)
        } else {
            STEP
        };
        match tokio::time::timeout(wait, results.recv_async()).await {
            Ok(Ok(sample)) => {
                let proto::TargetingResultMsg::V1(r) = proto::decode(&sample.payload().to_bytes()).expect("result");
                if outstanding.remove(&r.request_id) {
                    answered += 1;
                    succeeded += usize::from(r.state == proto::GoalState::Succeeded);
                    if answered % tenth == 0 {
                        let s = (answered, t0.elapsed().as_secs_f64(), rss_kib(pid));
                        println!("{:>10} {:>10.1} {:>12}", s.0, s.1, s.2);
                        samples.push(s);
                    }
                }
            }
            Ok(Err(e)) => panic!("result subscription: {e}"),
            Err(_) if a.rate_per_s > 0.0 && outstanding.is_empty() => {}
            Err(_) => panic!("no result within {STEP:?} ({answered} answered, {} in flight)", outstanding.len()),
        }
    }
    let elapsed = t0.elapsed().as_secs_f64();
    let at_tenth = samples.get(1).map_or(0, |s| s.2);
    let at_end = samples.last().map_or(0, |s| s.2);
    println!(
        "{answered} answered ({succeeded} succeeded) in {elapsed:.1} s ({:.1} /s); VmRSS at {} requests {at_tenth} KiB, \
         at {answered} {at_end} KiB: {:+.1} %",
        answered as f64 / elapsed,
        samples.get(1).map_or(0, |s| s.0),
        (at_end as f64 / at_tenth.max(1) as f64 - 1.0) * 100.0
    );
    // SAFETY: signalling our own child process.
    unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) };
    let status = tokio::time::timeout(STEP, child.wait()).await.expect("exits").expect("status");
    let recordings: Vec<_> = std::fs::read_dir(dir.join("recordings")).expect("recordings").flatten().collect();
    for r in recordings {
        let bytes = std::fs::read(r.path()).expect("read recording");
        let channels = mcap::Summary::read(&bytes).ok().flatten().map_or(0, |s| s.channels.len());
        println!("recording {}: {} bytes, {channels} channels; exit {status}", r.path().display(), bytes.len());
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn main() {
    let Some(a) = args() else { return };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
    rt.block_on(soak(a));
}
