//! Issue 16: only authorised parties command burns. The rig of deploy/ on one machine — a
//! router from deploy/zenohd.json5 (user/password authentication, ACL default deny), the daemon
//! as the client `lunar-targetd` from deploy/lunar-targetd.toml — with its endpoint moved to a
//! Unix socket and the credentials in a temp dictionary. The six attacks of the issue are replayed
//! by an unauthenticated session and by `hil-rig`, a commander of another identity, against the
//! commander `gnc-sim` (vehicle sc1); every one fails, and the daemon's housekeeping counts only
//! what reached it.
use crate::pki;
use crate::support;

use std::path::{Path, PathBuf};
use std::time::Duration;

use lunar_proto::{self as proto, keys::Keys};
use lunar_targeting::bus::client::{Client, Exchange};
use lunar_targeting::service::DaemonConfig;
use pki::{Pki, private, tls_client};
use support::*;
use tokio::sync::oneshot;

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

const USERS: [(&str, &str); 5] = [
    ("lunar-targetd", "pw-daemon"),
    ("gnc-sim", "pw-gnc"),
    ("hil-rig", "pw-hil"),
    ("nav", "pw-nav"),
    ("observer", "pw-observer"),
];

fn password(user: &str) -> &'static str {
    USERS.iter().find(|(u, _)| *u == user).map(|(_, p)| *p).expect("a user of the dictionary")
}

/// How long a refused message is given to (not) arrive. Refusals are decided at the router on
/// ingress, so each check is also closed by a later message that does arrive (see uses).
const REFUSED_WITHIN: Duration = Duration::from_millis(1500);

struct Rig {
    endpoint: String,
    /// The router's TLS endpoint (`tls/localhost:<port>`), when it has one.
    tls: Option<(String, Pki)>,
    keys: Keys,
    dir: PathBuf,
    router: zenoh::Session,
    stop: oneshot::Sender<()>,
    daemon: tokio::task::JoinHandle<
        Result<lunar_targeting::service::shutdown::ShutdownReport, lunar_targeting::bus::BusError>,
    >,
}

impl Rig {
    async fn start(tag: &str) -> Self {
        Self::start_with(tag, false).await
    }

    /// With `tls`, the router also listens on TLS with mutual authentication (the deploy
    /// config's, on a free loopback port with test certificates) and the daemon connects there.
    async fn start_with(tag: &str, tls: bool) -> Self {
        let _ = tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).try_init();
        let (endpoint, namespace) = unique(tag);
        let dir = std::env::temp_dir().join(format!("lt-sec-{namespace}"));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let dictionary = dir.join("credentials.txt");
        private(&dictionary, &USERS.iter().map(|(u, p)| format!("{u}:{p}\n")).collect::<String>());

        let mut router_conf = zenoh::Config::from_file(repo("deploy/zenohd.json5")).unwrap();
        assert_eq!(router_conf.get_json("transport/link/tls/enable_mtls").unwrap(), "true", "mutual TLS");
        let tls = tls.then(|| {
            let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
            (format!("tls/localhost:{port}"), Pki::new(&dir, "rig-ca"))
        });
        let mut listen = vec![endpoint.clone()];
        if let Some((tls_endpoint, pki)) = &tls {
            listen.push(tls_endpoint.clone());
            let (cert, key) = pki.issue("router");
            let json = |p: &Path| serde_json::to_string(p).unwrap();
            router_conf.insert_json5("transport/link/tls/root_ca_certificate", &json(&pki.ca_pem())).unwrap();
            router_conf.insert_json5("transport/link/tls/listen_certificate", &json(&cert)).unwrap();
            router_conf.insert_json5("transport/link/tls/listen_private_key", &json(&key)).unwrap();
        }
        router_conf.insert_json5("listen/endpoints", &serde_json::to_string(&listen).unwrap()).unwrap();
        router_conf
            .insert_json5("transport/auth/usrpwd/dictionary_file", &serde_json::to_string(&dictionary).unwrap())
            .unwrap();
        let router = tokio::time::timeout(STEP, zenoh::open(router_conf)).await.unwrap().expect("router opens");

        let mut config = DaemonConfig::load(&repo("deploy/lunar-targetd.toml")).unwrap();
        assert_eq!(config.zenoh.user.as_deref(), Some("lunar-targetd"), "the deploy TOML authenticates");
        assert!(config.zenoh.password_file.is_some(), "from a file, not the TOML");
        let password_file = dir.join("zenoh-password");
        private(&password_file, password("lunar-targetd"));
        config.zenoh.password_file = Some(password_file);
        config.zenoh.connect = Some(vec![endpoint.clone()]);
        if let Some((tls_endpoint, pki)) = &tls {
            // The daemon's own client config: deploy's, plus its certificate (CN lunar-targetd).
            let mut c = zenoh::Config::from_file(repo("deploy/zenoh-client.json5")).unwrap();
            tls_client(&mut c, &pki.ca_pem(), &pki.issue("lunar-targetd"));
            let file = dir.join("zenoh-client-tls.json5");
            std::fs::write(&file, format!("{c}")).unwrap();
            config.zenoh.config_file = Some(file);
            config.zenoh.connect = Some(vec![tls_endpoint.clone()]);
        }
        config.namespace = Some(namespace.clone());
        config.housekeeping_period_ms = 100;
        assert_eq!(config.record.dir, Path::new("/var/lib/lunar-targetd"), "systemd's StateDirectory");
        assert_eq!(config.answers.path, Path::new("/var/lib/lunar-targetd/answers.journal"));
        config.record.dir = dir.join("rec");
        config.answers.path = dir.join("state/answers.journal");
        let (stop, stop_rx) = oneshot::channel::<()>();
        let daemon = tokio::spawn(lunar_targeting::bus::daemon::run(config.clone(), async move {
            let _ = stop_rx.await;
        }));
        let mut rig = Self { endpoint, tls, keys: config.keys(), dir, router, stop, daemon };
        let observer = rig.client("observer").await.expect("observer connects");
        tokio::select! {
            up = observer.wait_for_daemon(Some("targetd-rig"), STEP) => { up.expect("the daemon is up behind the router"); }
            ended = &mut rig.daemon => panic!("the daemon ended at start-up: {ended:?}"),
        }
        let _ = observer.session.close().await;
        rig
    }

    /// A session of the deploy client config as `user` (`None`: no credentials at all).
    async fn session(&self, user: Option<&str>, mode: &str) -> zenoh::Result<zenoh::Session> {
        let mut c = zenoh::Config::from_file(repo("deploy/zenoh-client.json5")).unwrap();
        c.insert_json5("mode", &format!("{mode:?}")).unwrap();
        c.insert_json5("connect/endpoints", &serde_json::to_string(&[&self.endpoint]).unwrap()).unwrap();
        c.insert_json5("listen/endpoints", "[]").unwrap();
        if let Some(u) = user {
            c.insert_json5("transport/auth/usrpwd/user", &format!("{u:?}")).unwrap();
            c.insert_json5("transport/auth/usrpwd/password", &format!("{:?}", password(u))).unwrap();
        }
        tokio::time::timeout(STEP, zenoh::open(c)).await.expect("open returns in time")
    }

    /// A commander or observer client, sending as its own identity.
    async fn client(&self, user: &str) -> zenoh::Result<Client> {
        let session = self.session(Some(user), "client").await?;
        Ok(Client { session, keys: self.keys.clone(), owner: Some(user.to_string()), verify_key: None })
    }

    async fn housekeeping(
        &self,
        observer: &Client,
        pred: impl Fn(&proto::Housekeeping) -> bool,
    ) -> proto::Housekeeping {
        let sub = observer.session.declare_subscriber(self.keys.housekeeping("targetd-rig")).await.unwrap();
        let wait = async {
            loop {
                let s = sub.recv_async().await.unwrap();
                let proto::HousekeepingMsg::V1(hk) = proto::decode(&s.payload().to_bytes()).unwrap();
                if pred(&hk) {
                    return hk;
                }
            }
        };
        tokio::time::timeout(STEP, wait).await.expect("housekeeping in time")
    }

    async fn stop(self) {
        let _ = self.stop.send(());
        let report = tokio::time::timeout(STEP, self.daemon).await.unwrap().unwrap().unwrap();
        assert!(report.drained);
        let _ = tokio::time::timeout(STEP, self.router.close()).await;
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

async fn request(client: &Client, r: &proto::TargetRequest) -> Exchange {
    client.request(r, STEP, &mut |_| {}).await.expect("exchange completes")
}

fn encode<T: serde::Serialize>(msg: &T) -> Vec<u8> {
    proto::encode(msg).unwrap()
}

fn cancel_bytes(request_id: &str) -> Vec<u8> {
    encode(&proto::CancelRequestMsg::V1(proto::CancelRequest { header: header(), request_id: request_id.into() }))
}

// An unauthenticated session is refused at the link: in client mode `open` fails; in peer mode it
// opens alone and nothing it puts reaches the daemon (its request is never acknowledged).
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unauthenticated_session_cannot_reach_the_daemon() {
    let rig = Rig::start("sec-anon").await;
    assert!(rig.session(None, "client").await.is_err(), "a client without credentials is refused");
    let wrong = {
        let mut c = zenoh::Config::from_file(repo("deploy/zenoh-client.json5")).unwrap();
        c.insert_json5("connect/endpoints", &serde_json::to_string(&[&rig.endpoint]).unwrap()).unwrap();
        c.insert_json5("transport/auth/usrpwd/user", "\"gnc-sim\"").unwrap();
        c.insert_json5("transport/auth/usrpwd/password", "\"guessed\"").unwrap();
        tokio::time::timeout(STEP, zenoh::open(c)).await.unwrap()
    };
    assert!(wrong.is_err(), "a wrong password is refused");

    let peer = rig.session(None, "peer").await.expect("a peer opens on its own");
    let anon = Client { session: peer, keys: rig.keys.clone(), owner: None, verify_key: None };
    let anon_request = nominal_tli("anon-1");
    let attempt = tokio::time::timeout(REFUSED_WITHIN, anon.request(&anon_request, REFUSED_WITHIN, &mut |_| {})).await;
    assert!(!matches!(attempt, Ok(Ok(ref ex)) if ex.ack.is_some()), "no answer reaches an unauthenticated peer");

    let observer = rig.client("observer").await.unwrap();
    let hk = rig.housekeeping(&observer, |_| true).await;
    assert_eq!((hk.commands_accepted, hk.commands_rejected), (0, 0), "nothing reached the daemon: {hk:?}");
    rig.stop().await;
}

// The five attacks by an authenticated client of another identity (hil-rig) on gnc-sim:
// forged burns, impersonated requests and cancels, reading another's answers, a cancel that
// would put a rejection on the victim's ack key, and squatting on the victim's request id.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn another_identity_can_neither_command_nor_read_nor_disturb_a_commander() {
    let rig = Rig::start("sec-other").await;
    let gnc = rig.client("gnc-sim").await.expect("gnc-sim authenticates");
    let hil = rig.client("hil-rig").await.expect("hil-rig authenticates");
    let observer = rig.client("observer").await.unwrap();
    let k = &rig.keys;

    // Everything that reaches hil-rig from the bus (not its own puts, which a session's own
    // subscribers see locally), from before the first attack to the end.
    let everything = format!("{}/**", k.request().split("/targeting").next().unwrap());
    let seen_by_hil =
        hil.session.declare_subscriber(everything).allowed_origin(zenoh::sample::Locality::Remote).await.unwrap();
    let burns_at_observer = observer.session.declare_subscriber(k.burn("sc1")).await.unwrap();
    let burns_at_gnc = gnc.session.declare_subscriber(k.burn("sc1")).await.unwrap();
    let acks_at_gnc =
        gnc.session.declare_subscriber(k.ack(&proto::keys::exchange_id(Some("gnc-sim"), "gnc-1"))).await.unwrap();

    // 1–2. Requests and cancels on gnc-sim's keys, and on the anonymous ones, and a forged burn on
    // sc1: refused by the router on ingress, so none reaches the daemon or a subscriber.
    let forged_burn = encode(&proto::BurnCommandMsg::V1(proto::BurnCommand {
        header: header(),
        request_id: "forged".into(),
        vehicle: "sc1".into(),
        ignition_epoch_tdb_s: BUS_TLI_EPOCH_TDB_S,
        dv_icrf_km_s: [3.0, 0.0, 0.0],
        dv_vnc_km_s: [3.0, 0.0, 0.0],
    }));
    let impersonated = encode(&proto::TargetRequestMsg::V1(nominal_tli("gnc-forged")));
    for (key, payload) in [
        (k.burn("sc1"), forged_burn.clone()),
        (k.plan("sc1"), forged_burn),
        (k.request_of(Some("gnc-sim")), impersonated.clone()),
        (k.request(), impersonated),
        (k.cancel_of(Some("gnc-sim")), cancel_bytes("gnc-1")),
        (k.cancel(), cancel_bytes("gnc-1")),
        (k.ack(&proto::keys::exchange_id(Some("gnc-sim"), "gnc-1")), cancel_bytes("gnc-1")),
    ] {
        hil.session.put(key, payload).await.unwrap();
    }

    // 5. A cancel of gnc-sim's next id before its request, from hil-rig's own key: its
    // rejection goes to hil-rig's ack key only. 6. hil-rig takes that id first for itself.
    // (From a second hil-rig session: an answer to one exchange can reach a later exchange's
    // subscriber of the same key in the same session, see the closing note of issue 16.)
    let hil_2 = rig.client("hil-rig").await.unwrap();
    let hil_cancel = hil_2.follow("gnc-1", "sc2").await.unwrap();
    hil_2.publish_cancel(proto::CancelRequest { header: header(), request_id: "gnc-1".into() }, STEP).await.unwrap();
    let early = hil_cancel.collect(STEP, &mut |_| {}).await.unwrap();
    drop(hil_cancel);
    let _ = hil_2.session.close().await;
    assert_eq!(early.ack.as_ref().map(|a| a.status), Some(proto::AckStatus::ValidationError), "unknown id: {early:?}");
    // hil-rig's request for gnc-sim's vehicle, on its own key: NOT_OWNER (access.vehicles).
    let mut hijack = nominal_tli("hil-hijack");
    hijack.vehicle = "sc1".into();
    let refused = request(&hil, &hijack).await;
    let ack = refused.ack.expect("answered on hil-rig's key");
    assert_eq!((ack.status, ack.field.as_deref()), (proto::AckStatus::NotOwner, Some("vehicle")), "{ack:?}");
    let mut squat = nominal_tli("gnc-1");
    squat.vehicle = "sc2".into();
    let squatted = request(&hil, &squat).await;
    assert!(squatted.succeeded(), "hil-rig's own gnc-1 is its own request: {squatted:?}");

    // gnc-sim's gnc-1 is its own, unaffected: accepted (not DUPLICATE), solved, its burn on sc1.
    let ex = request(&gnc, &nominal_tli("gnc-1")).await;
    assert_eq!(ex.ack.as_ref().unwrap().status, proto::AckStatus::Accepted, "{ex:?}");
    assert!(ex.succeeded(), "{ex:?}");
    let burn = ex.burn.expect("gnc-sim's burn");
    assert_eq!((burn.request_id.as_str(), burn.vehicle.as_str()), ("gnc-1", "sc1"));
    let s = tokio::time::timeout(STEP, acks_at_gnc.recv_async()).await.unwrap().unwrap();
    let proto::RequestAckMsg::V1(first_ack) =
        proto::decode(&s.payload().to_bytes()).expect("the daemon's ack, not hil-rig's bytes");
    assert_eq!(first_ack.status, proto::AckStatus::Accepted, "the first ack on gnc-sim's key is the daemon's");
    for sub in [&burns_at_gnc, &burns_at_observer] {
        let s = tokio::time::timeout(STEP, sub.recv_async()).await.unwrap().unwrap();
        let proto::BurnCommandMsg::V1(b) = proto::decode(&s.payload().to_bytes()).unwrap();
        assert_eq!(b, burn, "the first burn on sc1 is the daemon's, not the forged one");
    }

    // 3. A cancel of gnc-sim's running scan from hil-rig's key: NOT_OWNER on hil-rig's own ack
    // key; the scan runs on to its grid.
    let scan = scan_request("gnc-scan", axis(215.0, 10.0, 2), axis(110.0, 10.0, 1));
    let (started_tx, started_rx) = oneshot::channel();
    let mut started = Some(started_tx);
    let mut on_update = |_: lunar_targeting::bus::client::Update<'_>| {
        if let Some(tx) = started.take() {
            let _ = tx.send(());
        }
    };
    let scanning = gnc.request(&scan, STEP, &mut on_update);
    let foreign_cancel = async {
        tokio::time::timeout(STEP, started_rx).await.unwrap().unwrap();
        let foreign = hil.follow("gnc-scan", "sc2").await.unwrap();
        let cancel = proto::CancelRequest { header: header(), request_id: "gnc-scan".into() };
        hil.publish_cancel(cancel, STEP).await.unwrap();
        foreign.collect(STEP, &mut |_| {}).await.unwrap()
    };
    let (scanned, refused) = tokio::join!(scanning, foreign_cancel);
    let ack = refused.ack.expect("hil-rig's cancel is answered on its own key");
    assert_eq!((ack.status, ack.field.as_deref()), (proto::AckStatus::NotOwner, Some("request_id")), "{ack:?}");
    let scanned = scanned.unwrap();
    assert!(scanned.succeeded(), "{scanned:?}");
    let grid = scanned.grid.expect("grid");
    assert!(grid.cells.iter().all(|c| matches!(c, proto::CellOutcome::Solved { .. })), "{:?}", grid.cells);

    // 4. Of all gnc-sim's traffic, hil-rig saw nothing: only its own keys and the daemon's events.
    // (hil-rig's NOT_OWNER ack came after gnc-sim's answers on the daemon's one link.)
    let mut seen = Vec::new();
    while let Ok(Some(s)) = seen_by_hil.try_recv() {
        seen.push(s.key_expr().as_str().to_string());
    }
    let leaked: Vec<&String> = seen.iter().filter(|key| key.contains("/gnc-sim/") || key.ends_with("/sc1")).collect();
    assert!(leaked.is_empty(), "hil-rig read {leaked:?}");
    assert!(seen.iter().any(|key| key.contains("/ack/hil-rig/")), "hil-rig does see its own answers: {seen:?}");
    let probe = hil
        .session
        .get(k.result(&proto::keys::exchange_id(Some("gnc-sim"), "gnc-1")))
        .timeout(REFUSED_WITHIN)
        .await
        .unwrap();
    assert!(
        tokio::time::timeout(STEP, probe.recv_async()).await.unwrap().is_err(),
        "no reply to hil-rig's query of gnc-sim's result"
    );

    // The daemon saw: hil-rig's early cancel (rejected), its request for sc1 (NOT_OWNER), its
    // own gnc-1, gnc-sim's request, the scan, and the foreign cancel (NOT_OWNER). Nothing of the
    // puts the router refused.
    let hk = rig.housekeeping(&observer, |hk| hk.jobs_done == 3).await;
    assert_eq!((hk.commands_accepted, hk.commands_rejected), (3, 3), "{hk:?}");
    for c in [gnc, hil, observer] {
        let _ = c.session.close().await;
    }
    rig.stop().await;
}

// TLS with mutual authentication (issue 16 item 1): the router of deploy/ on TLS, the daemon and
// gnc-sim connecting with certificates from the rig's CA (and their passwords). The nominal burn
// comes back bit for bit the engine's. A client whose certificate another CA issued, or that
// shows none, is refused at the handshake.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn over_mutual_tls_a_commander_gets_the_nominal_burn_and_strangers_are_refused() {
    let rig = Rig::start_with("sec-tls", true).await;
    let (tls_endpoint, pki) = rig.tls.as_ref().expect("a TLS listener");
    let session = |user: &str, cert: Option<(PathBuf, PathBuf)>, ca: PathBuf| {
        let mut c = zenoh::Config::from_file(repo("deploy/zenoh-client.json5")).unwrap();
        c.insert_json5("connect/endpoints", &serde_json::to_string(&[tls_endpoint]).unwrap()).unwrap();
        c.insert_json5("transport/auth/usrpwd/user", &format!("{user:?}")).unwrap();
        c.insert_json5("transport/auth/usrpwd/password", &format!("{:?}", password(user))).unwrap();
        match &cert {
            Some(pair) => tls_client(&mut c, &ca, pair),
            None => {
                // A client that trusts the router but shows no certificate of its own.
                c.insert_json5("transport/link/tls/root_ca_certificate", &serde_json::to_string(&ca).unwrap()).unwrap()
            }
        }
        async move { tokio::time::timeout(STEP, zenoh::open(c)).await.expect("open returns in time") }
    };

    let gnc_session = session("gnc-sim", Some(pki.issue("gnc-sim")), pki.ca_pem()).await.expect("gnc-sim over mTLS");
    let gnc = Client { session: gnc_session, keys: rig.keys.clone(), owner: Some("gnc-sim".into()), verify_key: None };
    gnc.wait_for_daemon(Some("targetd-rig"), STEP).await.expect("the daemon, over TLS too");
    let ex = request(&gnc, &nominal_tli("tls-1")).await;
    assert!(ex.succeeded(), "{ex:?}");
    assert_eq!(ex.burn.expect("burn").dv_icrf_km_s, nominal_dv_from_the_engine(), "bit for bit");

    let rogue = Pki::new(&rig.dir, "rogue-ca");
    assert!(session("gnc-sim", Some(rogue.issue("gnc-sim")), pki.ca_pem()).await.is_err(), "another CA's certificate");
    assert!(session("gnc-sim", None, pki.ca_pem()).await.is_err(), "no client certificate");
    let _ = gnc.session.close().await;
    rig.stop().await;
}

// The independent client (Python eclipse-zenoh, codec from proto/README.md) against the deploy
// router: as gnc-sim, with its password from a file and its owner chunk, it gets the nominal burn
// bit for bit the engine's; as hil-rig asking for gnc-sim's vehicle it is answered NOT_OWNER.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_python_client_commands_as_its_own_identity_through_the_router() {
    let rig = Rig::start("sec-py").await;
    let namespace = rig.keys.request().split("/lunar/").next().unwrap().to_string();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/zenoh_client.py");
    let python = |user: &str, id: &str| {
        let password_file = rig.dir.join(format!("{user}.password"));
        private(&password_file, password(user));
        let mut c = tokio::process::Command::new("python3");
        c.args([script, "--connect", &rig.endpoint, "--namespace", &namespace, "--request-id", id])
            .args(["--mode", "client", "--user", user, "--owner", user, "--timeout-s", "30"])
            .arg("--password-file")
            .arg(password_file);
        c
    };
    let ok = tokio::time::timeout(STEP, python("gnc-sim", "py-gnc-1").output()).await.unwrap().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&ok.stdout).expect("JSON from the python client");
    assert!(ok.status.success(), "{v}\n{}", String::from_utf8_lossy(&ok.stderr));
    let dv: Vec<f64> = v["burn"]["dv_icrf_km_s"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert_eq!(dv, nominal_dv_from_the_engine().to_vec());

    let refused = tokio::time::timeout(STEP, python("hil-rig", "py-hil-1").output()).await.unwrap().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&refused.stdout).expect("JSON from the python client");
    assert_eq!(refused.status.code(), Some(1), "{v}");
    assert_eq!((v["ack"]["status"].as_str(), v["ack"]["field"].as_str()), (Some("NotOwner"), Some("vehicle")), "{v}");
    rig.stop().await;
}
