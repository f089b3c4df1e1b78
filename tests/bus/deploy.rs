//! config/ and deploy/ are parsed and used here, so they cannot rot: every JSON5 file is a
//! valid Zenoh config, the TOML files load, the systemd unit's command line is accepted by the
//! binary (the router topology of deploy/ is exercised in tests/bus/security.rs).
use std::path::{Path, PathBuf};

use lunar_targeting::bus::zconfig::zenoh_config;
use lunar_targeting::service::DaemonConfig;
use lunar_targeting::service::config::DEFAULT_LISTEN_ENDPOINT;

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

// The router topology of deploy/ (router, the daemon as its client, commanders) carries real
// requests end to end in tests/bus/security.rs, with its authentication and access control.

// Issue 16: a config that asks for protection this build cannot give stops the daemon binary at
// start-up, exit status non-zero, with the key named; so does a password file others can read.
#[test]
fn the_daemon_refuses_to_start_with_protection_it_cannot_enforce() {
    use std::os::unix::fs::PermissionsExt;
    let dir = std::env::temp_dir().join(format!("lt-unenforceable-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let zenoh = dir.join("zenoh.json5");
    std::fs::write(&zenoh, r#"{ mode: "peer", transport: { auth: { pubkey: { public_key_pem: "x" } } } }"#).unwrap();
    let password = dir.join("zenoh-password");
    std::fs::write(&password, "s3cret\n").unwrap();
    std::fs::set_permissions(&password, std::fs::Permissions::from_mode(0o644)).unwrap();
    for (toml, named) in [
        (format!("[zenoh]\nconfig_file = {:?}\n", zenoh.display().to_string()), "transport/auth/pubkey/public_key_pem"),
        (
            format!("[zenoh]\nuser = \"lunar-targetd\"\npassword_file = {:?}\n", password.display().to_string()),
            "mode 644",
        ),
    ] {
        let file = dir.join("lunar-targetd.toml");
        std::fs::write(&file, format!("{toml}[record]\nenabled = false\n[answers]\njournal = false\n")).unwrap();
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_lunar-targetd"))
            .args(["--config", file.to_str().unwrap()])
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{stderr}");
        assert!(stderr.contains(named), "{named}: {stderr}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
