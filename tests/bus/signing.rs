//! Issue 16 item 4: burn authenticity end to end. A daemon with `[signing] key_file` signs the
//! exact bytes of each burn command and plan (Ed25519); the Rust client, the `lunar-target
//! request` CLI and the independent Python client verify them with their own copy of the public
//! key; an altered burn or another key fails; replay verifies the recorded signatures against
//! the replayed bytes (the key itself is never recorded).
use crate::support;

use std::process::Stdio;

use lunar_proto as proto;
use lunar_targeting::service::signing::{BurnSigner, hex};
use support::*;
use tokio::process::Command;

/// A key file as `lunar-targetd keygen` writes it (a fixed seed here: the test must be exact).
fn key_file(tag: &str, seed: u8) -> (std::path::PathBuf, [u8; 32]) {
    use std::os::unix::fs::PermissionsExt;
    let path = std::env::temp_dir().join(format!("lt-key-{tag}-{}", std::process::id()));
    std::fs::write(&path, format!("{}\n", hex(&[seed; 32]))).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).unwrap();
    (path, BurnSigner::from_seed([seed; 32]).public_key())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn signed_burns_verify_in_the_client_and_in_replay_and_altered_ones_do_not() {
    let (path, public_key) = key_file("inproc", 7);
    let mut d = TestDaemon::start("signing", |c| c.signing.key_file = Some(path.clone())).await;
    d.client.verify_key = Some(public_key);
    let ex = d.client.request(&nominal_tli("sig-1"), STEP, &mut |_| {}).await.unwrap();
    assert!(ex.succeeded(), "{ex:?}");
    assert_eq!(ex.verified, Some(Ok(2)), "the burn command and the plan");
    let keys = d.config.keys();
    let sig = ex.signatures.iter().find(|s| s.signed_key == keys.burn("sc1")).expect("the burn's signature");
    assert_eq!(
        (sig.public_key.as_slice(), sig.header.sequence),
        (&public_key[..], ex.plan.as_ref().unwrap().header.sequence + 1)
    );

    // An altered burn, another key, a missing signature: each refused, naming the key.
    let mut altered = ex.clone();
    altered.burn.as_mut().unwrap().dv_icrf_km_s[0] += 1e-9;
    let e = altered.verify_signatures(&keys, &public_key).unwrap_err();
    assert!(e.contains("guidance/burn/sc1") && e.contains("does not verify"), "{e}");
    let (_, other) = key_file("other", 8);
    assert!(ex.verify_signatures(&keys, &other).is_err());
    let mut unsigned = ex.clone();
    unsigned.signatures.retain(|s| s.signed_key != keys.plan("sc1"));
    assert!(unsigned.verify_signatures(&keys, &public_key).unwrap_err().contains("no signature"));

    let dir = d.config.record.dir.clone();
    d.stop().await;
    // Replay has no key: it checks both recorded signatures against the replayed bytes.
    assert_eq!(replay_session(&dir), (1, 0));
    let _ = std::fs::remove_file(path);
}

// A client that verifies, against a daemon that does not sign: the exchange ends soon after
// the burns, unverified and saying why (it used to wait for its whole deadline and time out).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_verifying_client_is_told_an_unsigning_daemon_signed_nothing() {
    let mut d = TestDaemon::start("unsigned", |_| {}).await;
    d.client.verify_key = Some(BurnSigner::from_seed([7; 32]).public_key());
    let started = std::time::Instant::now();
    let ex = d.client.request(&nominal_tli("unsigned-1"), STEP, &mut |_| {}).await.expect("no timeout");
    let waited = started.elapsed();
    assert!(ex.succeeded() && ex.burn.is_some() && ex.plan.is_some(), "{ex:?}");
    let e = ex.verified.clone().expect("verification attempted").unwrap_err();
    assert!(e.contains("no signature"), "{e}");
    assert!(waited < STEP / 2, "ended {waited:?} after sending, not at the deadline");
    d.stop().await;
}

// The daemon binary with a key from `lunar-targetd keygen`; the Python client and the CLI each
// verify with the public key `lunar-targetd public-key` prints.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_python_client_and_the_cli_verify_the_daemons_signatures() {
    let (endpoint, namespace) = unique("sigp");
    let dir = std::env::temp_dir().join(format!("lt-sigp-{namespace}"));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let key = dir.join("burn-signing.key");
    let daemon_bin = env!("CARGO_BIN_EXE_lunar-targetd");
    let keygen = Command::new(daemon_bin).arg("keygen").arg(&key).output().await.unwrap();
    assert!(keygen.status.success(), "{keygen:?}");
    let printed = String::from_utf8_lossy(&keygen.stdout).trim().strip_prefix("public key ").unwrap().to_string();
    let again = Command::new(daemon_bin).arg("public-key").arg(&key).output().await.unwrap();
    assert_eq!(String::from_utf8_lossy(&again.stdout).trim(), format!("public key {printed}"));
    assert!(
        !Command::new(daemon_bin).arg("keygen").arg(&key).output().await.unwrap().status.success(),
        "never over a key"
    );

    let toml = format!(
        "instance = \"tds\"\nnamespace = \"{namespace}\"\n[zenoh]\nlisten = [\"{endpoint}\"]\n[record]\ndir = \"rec\"\n\
         [answers]\npath = \"state/answers.journal\"\n[signing]\nkey_file = \"burn-signing.key\"\n"
    );
    std::fs::write(dir.join("lunar-targetd.toml"), toml).unwrap();
    let mut child = Command::new(daemon_bin)
        .arg("--config")
        .arg(dir.join("lunar-targetd.toml"))
        .env("RUST_LOG", "info,zenoh=warn")
        .stdin(Stdio::null())
        .kill_on_drop(true)
        .spawn()
        .unwrap();
    let keys = proto::keys::Keys::new("lunar", Some(&namespace)).unwrap();
    let client = lunar_targeting::bus::client::Client::connect(&[endpoint.clone()], keys).await.unwrap();
    client.wait_for_daemon(Some("tds"), STEP).await.unwrap();

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/zenoh_client.py");
    let python = |id: &str, extra: &[&str]| {
        let mut c = Command::new("python3");
        c.args([script, "--connect", &endpoint, "--namespace", &namespace, "--request-id", id, "--timeout-s", "50"])
            .args(["--verify-key", &printed])
            .args(extra);
        c
    };
    let ok = tokio::time::timeout(STEP, python("py-sig-1", &[]).output()).await.unwrap().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).expect("JSON");
    assert!(ok.status.success(), "{v}\n{}", String::from_utf8_lossy(&ok.stderr));
    assert_eq!(v["verified"], "2 messages");
    // One flipped bit in the ΔV's bytes (offset 40 is inside dv_icrf_km_s): exit 3.
    let bad =
        tokio::time::timeout(STEP, python("py-sig-2", &["--alter-burn-byte", "40"]).output()).await.unwrap().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&bad.stdout).expect("JSON");
    assert_eq!(bad.status.code(), Some(3), "{v}");
    assert!(v["verified"].as_str().unwrap().contains("does not verify"), "{v}");

    let cli = |id: &str, key: &str| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_lunar-target"));
        c.args(["request", "--connect", &endpoint, "--namespace", &namespace, "--id", id, "--timeout-s", "50"])
            .args(["--epoch", "2030-01-13T00:00:00 TDB", "--altitude-km", "300", "--rp-km", "2605.5", "--lat-deg", "3"])
            .args(["--verify-key", key]);
        c
    };
    let ok = tokio::time::timeout(STEP, cli("cli-sig-1", &printed).output()).await.unwrap().unwrap();
    let stdout = String::from_utf8_lossy(&ok.stdout);
    assert!(ok.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&ok.stderr));
    assert!(stdout.contains("signed  2 messages verified"), "{stdout}");
    let other = hex(&BurnSigner::from_seed([9; 32]).public_key());
    let bad = tokio::time::timeout(STEP, cli("cli-sig-2", &other).output()).await.unwrap().unwrap();
    let stdout = String::from_utf8_lossy(&bad.stdout);
    assert_eq!(bad.status.code(), Some(3), "{stdout}");
    assert!(stdout.contains("NOT VERIFIED"), "{stdout}");

    let _ = client.session.close().await;
    // SAFETY: signalling our own child process.
    assert_eq!(unsafe { libc::kill(child.id().unwrap() as libc::pid_t, libc::SIGTERM) }, 0);
    assert!(tokio::time::timeout(STEP, child.wait()).await.unwrap().unwrap().success());
    // The recording holds the key's path, never the key; replay verifies the four signatures.
    let recording = std::fs::read_dir(dir.join("rec"))
        .unwrap()
        .flatten()
        .find(|e| e.path().extension().is_some_and(|x| x == "mcap"));
    let bytes = std::fs::read(recording.expect("a recording").path()).unwrap();
    let seed_hex = std::fs::read_to_string(&key).unwrap();
    assert!(!bytes.windows(64).any(|w| w == seed_hex.trim().as_bytes()), "the private key is not in the recording");
    assert_eq!(replay_session(&dir.join("rec")), (4, 0));
    let _ = std::fs::remove_dir_all(&dir);
}
