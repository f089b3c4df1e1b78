//! config/ and deploy/ are parsed and used here, so they cannot rot: every JSON5 file is a
//! valid Zenoh config, the TOML files load, the systemd unit's command line is accepted by the
//! binary, and the router topology of deploy/ carries a real request end to end.
#![cfg(feature = "bus")]

mod support;

use std::path::{Path, PathBuf};

use lunar_proto::keys::Keys;
use lunar_targeting::bus::client::Client;
use lunar_targeting::bus::zconfig::zenoh_config;
use lunar_targeting::service::DaemonConfig;
use lunar_targeting::service::config::DEFAULT_LISTEN_ENDPOINT;
use support::*;
use tokio::sync::oneshot;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

#[test]
fn every_zenoh_json5_in_config_and_deploy_is_a_valid_zenoh_config() {
    let mut n = 0;
    for dir in ["config", "deploy"] {
        for entry in std::fs::read_dir(repo(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "json5") {
                zenoh::Config::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
                n += 1;
            }
        }
    }
    assert_eq!(n, 4, "config/zenoh.json5 and deploy/{{zenohd,zenoh-client,zenoh-peer}}.json5");
}

#[test]
fn config_lunar_targetd_toml_documents_exactly_the_built_in_defaults() {
    let mut c = DaemonConfig::load(&repo("config/lunar-targetd.toml")).unwrap();
    // Relative paths are taken from the file's directory.
    assert_eq!(c.record.dir, repo("config/recordings"));
    c.record.dir = DaemonConfig::default().record.dir;
    assert_eq!(c.answers.path, repo("config/state/answers.journal"));
    c.answers.path = DaemonConfig::default().answers.path;
    assert_eq!(c, DaemonConfig::default());
    // The commented zenoh.json5 beside it is the built-in Zenoh default written out.
    let from_file = zenoh::Config::from_file(repo("config/zenoh.json5")).unwrap();
    let built_in = zenoh_config(&c.zenoh).unwrap();
    for key in
        ["mode", "listen/endpoints", "connect/endpoints", "scouting/multicast/enabled", "scouting/gossip/enabled"]
    {
        assert_eq!(from_file.get_json(key).unwrap(), built_in.get_json(key).unwrap(), "{key}");
    }
    assert!(built_in.get_json("listen/endpoints").unwrap().contains(DEFAULT_LISTEN_ENDPOINT));
}

#[test]
fn the_systemd_unit_runs_the_daemon_with_a_command_line_it_accepts() {
    let unit = std::fs::read_to_string(repo("deploy/lunar-targetd.service")).unwrap();
    let exec = unit.lines().find_map(|l| l.strip_prefix("ExecStart=")).expect("ExecStart");
    let mut words = exec.split_whitespace();
    assert_eq!(words.next(), Some("/usr/local/bin/lunar-targetd"));
    let args: Vec<&str> = words.collect();
    assert_eq!(args, ["--config", "/etc/lunar-targetd/lunar-targetd.toml"]);
    assert!(unit.contains("KillSignal=SIGTERM"), "SIGTERM starts the graceful shutdown");
    // The same arguments with the config installed from deploy/ (what `make install` would copy).
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd"))
        .args(["--config", repo("deploy/lunar-targetd.toml").to_str().unwrap(), "--print-config"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let printed = DaemonConfig::from_toml(&String::from_utf8_lossy(&out.stdout)).unwrap();
    assert_eq!(printed.instance, "targetd-rig");
    assert!(printed.zenoh.config_file.unwrap().ends_with("zenoh-client.json5"));
    // TimeoutStopSec must exceed drain + close, or systemd kills the daemon mid-shutdown.
    let stop_s: u64 = unit.lines().find_map(|l| l.strip_prefix("TimeoutStopSec=")).unwrap().parse().unwrap();
    assert!(stop_s * 1000 > printed.drain_timeout_ms + printed.close_timeout_ms);
}

// The multi-host rig of deploy/ on one machine: a router from deploy/zenohd.json5, the daemon
// as a client from deploy/lunar-targetd.toml + zenoh-client.json5, and a client host — each
// with only its endpoint moved to a Unix socket.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_router_topology_of_deploy_carries_a_request_end_to_end() {
    let (endpoint, namespace) = unique("router");
    let mut router_conf = zenoh::Config::from_file(repo("deploy/zenohd.json5")).unwrap();
    router_conf.insert_json5("listen/endpoints", &serde_json::to_string(&[&endpoint]).unwrap()).unwrap();
    let router = tokio::time::timeout(STEP, zenoh::open(router_conf)).await.unwrap().expect("router opens");

    let mut daemon_conf = DaemonConfig::load(&repo("deploy/lunar-targetd.toml")).unwrap();
    assert_eq!(zenoh_config(&daemon_conf.zenoh).unwrap().get_json("mode").unwrap(), "\"client\"");
    daemon_conf.zenoh.connect = Some(vec![endpoint.clone()]);
    daemon_conf.namespace = Some(namespace.clone());
    assert_eq!(daemon_conf.record.dir, Path::new("/var/lib/lunar-targetd"), "systemd's StateDirectory");
    daemon_conf.record.dir = std::env::temp_dir().join(format!("lt-rec-{namespace}"));
    assert_eq!(daemon_conf.answers.path, Path::new("/var/lib/lunar-targetd/answers.journal"));
    daemon_conf.answers.path = std::env::temp_dir().join(format!("lt-state-{namespace}/answers.journal"));
    let (stop_tx, stop_rx) = oneshot::channel::<()>();
    let daemon = tokio::spawn(lunar_targetd_run(daemon_conf.clone(), stop_rx));

    let mut client_conf = zenoh::Config::from_file(repo("deploy/zenoh-client.json5")).unwrap();
    client_conf.insert_json5("connect/endpoints", &serde_json::to_string(&[&endpoint]).unwrap()).unwrap();
    let session = tokio::time::timeout(STEP, zenoh::open(client_conf)).await.unwrap().unwrap();
    let client = Client { session, keys: Keys::new("lunar", Some(&namespace)).unwrap(), owner: None };
    client.wait_for_daemon(Some("targetd-rig"), STEP).await.unwrap();
    let ex = client.request(&nominal_tli("via-router"), STEP, &mut |_| {}).await.unwrap();
    assert!(ex.succeeded(), "{ex:?}");
    assert!(ex.burn.is_some());

    stop_tx.send(()).unwrap();
    let report = tokio::time::timeout(STEP, daemon).await.unwrap().unwrap().unwrap();
    assert!(report.drained);
    let _ = tokio::time::timeout(STEP, client.session.close()).await;
    let _ = tokio::time::timeout(STEP, router.close()).await;
}

async fn lunar_targetd_run(
    config: DaemonConfig,
    stop: oneshot::Receiver<()>,
) -> Result<lunar_targeting::service::shutdown::ShutdownReport, lunar_targeting::bus::BusError> {
    lunar_targeting::bus::daemon::run(config, async move {
        let _ = stop.await;
    })
    .await
}
