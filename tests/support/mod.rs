//! Shared by the daemon tests: a daemon in this process on its own Unix socket and namespace,
//! a client connected to it, and request builders.
#![allow(dead_code)]

use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

use lunar_proto as proto;
use lunar_targeting::bus::client::Client;
use lunar_targeting::service::DaemonConfig;
use lunar_targeting::service::shutdown::ShutdownReport;
use tokio::sync::oneshot;
use tokio::task::JoinHandle;

/// Every await in these tests is bounded by this.
pub const STEP: Duration = Duration::from_secs(60);

static COUNTER: AtomicU32 = AtomicU32::new(0);

/// A socket path and namespace no other test (or test process) uses.
pub fn unique(tag: &str) -> (String, String) {
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let pid = std::process::id();
    let path = std::env::temp_dir().join(format!("lt-{tag}-{pid}-{n}.sock"));
    let _ = std::fs::remove_file(&path);
    (format!("unixsock-stream/{}", path.display()), format!("test-{tag}-{pid}-{n}"))
}

pub struct TestDaemon {
    pub endpoint: String,
    pub config: DaemonConfig,
    pub client: Client,
    stop: Option<oneshot::Sender<()>>,
    task: Option<JoinHandle<Result<ShutdownReport, lunar_targeting::bus::BusError>>>,
}

impl TestDaemon {
    /// Starts a daemon with `tweak` applied to a test config (1 worker unless changed, 100 ms
    /// housekeeping) and waits for its liveliness token.
    pub async fn start(tag: &str, tweak: impl FnOnce(&mut DaemonConfig)) -> Self {
        let (endpoint, namespace) = unique(tag);
        let namespace_for_dir = namespace.clone();
        let mut config = DaemonConfig::default();
        config.namespace = Some(namespace);
        config.instance = "td".into();
        config.workers = 1;
        config.housekeeping_period_ms = 100;
        config.drain_timeout_ms = 30_000;
        config.zenoh.listen = Some(vec![endpoint.clone()]);
        config.record.dir = std::env::temp_dir().join(format!("lt-rec-{namespace_for_dir}"));
        let state_dir = std::env::temp_dir().join(format!("lt-state-{namespace_for_dir}"));
        // A fresh namespace starts with no remembered answers (a recycled pid must not inherit
        // an old run's); a restart test points `answers.path` elsewhere in `tweak`.
        let _ = std::fs::remove_dir_all(&state_dir);
        config.answers.path = state_dir.join("answers.journal");
        tweak(&mut config);
        config.validate().expect("test config is valid");
        let (stop_tx, stop_rx) = oneshot::channel::<()>();
        let task = tokio::spawn(lunar_targeting::bus::daemon::run(config.clone(), async move {
            let _ = stop_rx.await;
        }));
        let client = tokio::time::timeout(STEP, Client::connect(&[endpoint.clone()], config.keys()))
            .await
            .expect("connect in time")
            .expect("client connects");
        client.wait_for_daemon(Some(&config.instance), STEP).await.expect("daemon is alive");
        Self { endpoint, config, client, stop: Some(stop_tx), task: Some(task) }
    }

    /// SIGTERM's equivalent; returns the daemon's shutdown report.
    pub async fn stop(mut self) -> ShutdownReport {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        let task = self.task.take().expect("running");
        tokio::time::timeout(STEP, task).await.expect("daemon stops in time").expect("task").expect("run")
    }

    /// Waits for a housekeeping message that satisfies `pred`.
    pub async fn housekeeping_until(&self, pred: impl Fn(&proto::Housekeeping) -> bool) -> proto::Housekeeping {
        let key = self.config.keys().housekeeping(&self.config.instance);
        let sub = self.client.session.declare_subscriber(key).await.expect("hk subscriber");
        let last = std::sync::Mutex::new(None);
        let wait = async {
            loop {
                let s = sub.recv_async().await.expect("hk sample");
                let proto::HousekeepingMsg::V1(hk) = proto::decode(&s.payload().to_bytes()).expect("hk decodes");
                if pred(&hk) {
                    return hk;
                }
                *last.lock().unwrap() = Some(hk);
            }
        };
        match tokio::time::timeout(STEP, wait).await {
            Ok(hk) => hk,
            Err(_) => panic!("no housekeeping in time met the condition; last: {:?}", last.lock().unwrap()),
        }
    }

    /// Subscribes to this daemon's events (before triggering them).
    pub async fn events(
        &self,
    ) -> zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>> {
        let key = self.config.keys().event(&self.config.instance);
        self.client.session.declare_subscriber(key).await.expect("event subscriber")
    }
}

pub async fn next_event_with_code(
    sub: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    code: &str,
) -> proto::Event {
    let wait = async {
        loop {
            let s = sub.recv_async().await.expect("event sample");
            let proto::EventMsg::V1(e) = proto::decode(&s.payload().to_bytes()).expect("event decodes");
            if e.code == code {
                return e;
            }
        }
    };
    tokio::time::timeout(STEP, wait).await.expect("event in time")
}

pub fn header() -> proto::Header {
    proto::Header { proto_version: proto::PROTO_VERSION, sequence: 0, stamp_ns: 0, source: "test".into() }
}

/// seed-000's nominal case: 2000-01-11 12:00 TDB, 300 km parking orbit, r_p = 2605.5 km
/// (1.5 lunar radii), latitude 3°, point masses, dogleg.
/// 2030-01-13T00:00:00 TDB: the departure epoch of the bus tests' TLI. After today's wall clock,
/// so that the daemon's ignition guard (no burn before the active clock's now) lets its burn
/// out; seed-000's own nominal epoch (2000-01-11) is 26 years in the wall clock's past. The
/// Moon's declination there lets a coplanar departure reach latitude 3° at r_p = 2605.5 km
/// (6 dogleg iterations).
pub const BUS_TLI_EPOCH_TDB_S: f64 = 947_764_800.0;

/// A TLI request like seed-000's nominal case (r_p = 2605.5 km, latitude 3°, 300 km parking
/// orbit), departing at [`BUS_TLI_EPOCH_TDB_S`].
pub fn nominal_tli(request_id: &str) -> proto::TargetRequest {
    proto::TargetRequest {
        header: header(),
        request_id: request_id.into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: proto::TargetSpec::Tli(proto::TliSpec {
            departure: proto::TliDeparture::Coplanar { epoch_tdb_s: BUS_TLI_EPOCH_TDB_S, parking_altitude_km: 300.0 },
            targets: proto::PeriluneTargets { radius_km: Some(2605.5), latitude_deg: Some(3.0), inclination_deg: None },
            model: proto::GravityModel::PointMass,
            corrector: proto::Corrector::Dogleg,
            branch: None,
        }),
    }
}

/// 2030-01-20T00:00:00 TDB: the flyby epoch of the bus tests' free return (its TLI, about 3
/// days earlier, is still after the wall clock).
pub const BUS_FREE_RETURN_FLYBY_TDB_S: f64 = 948_369_600.0;

/// A DE421 free return through the bus: a planar 100 km circumlunar flyby (seed-001's 0Ai-like
/// case), TLI at 350 km and 0°, EEI at 121 km and −6° (§3.6–3.7).
pub fn free_return_request(request_id: &str) -> proto::TargetRequest {
    proto::TargetRequest {
        header: header(),
        request_id: request_id.into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: proto::TargetSpec::FreeReturn(proto::FreeReturnSpec {
            flyby_epoch_tdb_s: BUS_FREE_RETURN_FLYBY_TDB_S,
            flyby: proto::FlybySpec { altitude_km: 100.0, latitude_deg: 0.0, azimuth_deg: 270.0 },
            tli: proto::EntrySpec { altitude_km: 350.0, flight_path_angle_deg: 0.0 },
            eei: proto::EntrySpec { altitude_km: 121.0, flight_path_angle_deg: -6.0 },
        }),
    }
}

/// seed-000's nominal case itself (departure 2000-01-11T12:00:00 TDB): for a daemon on a sim
/// clock, where the ignition guard compares with sim time, not the wall clock.
pub fn seed_nominal_tli(request_id: &str) -> proto::TargetRequest {
    let mut r = nominal_tli(request_id);
    if let proto::TargetSpec::Tli(t) = &mut r.spec {
        t.departure = proto::TliDeparture::Coplanar { epoch_tdb_s: 10.0 * 86_400.0, parking_altitude_km: 300.0 };
    }
    r
}

pub fn encode_request(r: &proto::TargetRequest) -> Vec<u8> {
    proto::encode(&proto::TargetRequestMsg::V1(r.clone())).expect("encodes")
}

/// 2024-12-31T06:00:00 TDB, seed-001 §6.1.3's free-return epoch (2024-12-31 06:00).
pub const SEED_LOI_FREE_RETURN_TDB_S: f64 = 788_896_800.0;

/// Seed-001 §6.2.5's steered one-burn LOI (oracle 46): 100 km at (130°, 90°), the flyby at the
/// seed's free-return epoch, no J2 or SRP, 35 kN at Isp 320 s delivering 20000 kg.
pub fn steered_loi_request(request_id: &str) -> proto::TargetRequest {
    proto::TargetRequest {
        header: header(),
        request_id: request_id.into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: proto::TargetSpec::SteeredLoi(proto::SteeredLoiSpec {
            llo: proto::LloSpec { altitude_km: 100.0, node_longitude_deg: 130.0, inclination_deg: 90.0 },
            free_return_epoch_tdb_s: SEED_LOI_FREE_RETURN_TDB_S,
            earth_j2: false,
            solar_radiation_pressure: false,
            engine: proto::FiniteBurnSpec {
                thrust_n: 35_000.0,
                specific_impulse_s: 320.0,
                delivered_mass_kg: 20_000.0,
            },
            lunar_burns: proto::LunarBurnCount::One,
        }),
    }
}

/// An LOI into seed-001's example LLO, 100 km at (Ω, i) = (225°, 120°) (§5.1).
pub fn loi_request(request_id: &str, model: proto::LoiModel) -> proto::TargetRequest {
    proto::TargetRequest {
        header: header(),
        request_id: request_id.into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: proto::TargetSpec::Loi(proto::LoiSpec {
            llo: proto::LloSpec { altitude_km: 100.0, node_longitude_deg: 225.0, inclination_deg: 120.0 },
            model,
            finite_burns: None,
        }),
    }
}

/// (jobs run, divergences) of the one session recorded in `dir`, replayed offline.
pub fn replay_session(dir: &std::path::Path) -> (usize, usize) {
    let file = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "mcap"))
        .expect("the session's recording");
    let recording = lunar_targeting::record::replay::Recording::read(&std::fs::read(&file).unwrap()).unwrap();
    let report = lunar_targeting::record::replay::replay(&recording).unwrap();
    if let Some(d) = &report.first_divergence {
        eprintln!("first divergence: {d}");
    }
    (report.jobs_run, report.divergences)
}

/// A CRTBP LOI scan from the fixed free return over `nodes` × `inclinations`, vehicle sc1.
pub fn scan_request(request_id: &str, nodes: proto::GridAxis, inclinations: proto::GridAxis) -> proto::TargetRequest {
    proto::TargetRequest {
        header: header(),
        request_id: request_id.into(),
        vehicle: "sc1".into(),
        deadline_ns: None,
        spec: proto::TargetSpec::Scan(proto::ScanSpec {
            llo_altitude_km: 100.0,
            node_longitudes: nodes,
            inclinations,
            free_return: proto::ScanFreeReturn::Fixed,
        }),
    }
}

pub fn axis(first_deg: f64, step_deg: f64, count: u32) -> proto::GridAxis {
    proto::GridAxis { first_deg, step_deg, count }
}

/// The ΔV of [`nominal_tli`] as the engine solves it directly, without the bus.
pub fn nominal_dv_from_the_engine() -> [f64; 3] {
    use lunar_targeting::astro::ephemeris::KernelSet;
    use lunar_targeting::service::{config::EngineSection, engine::Engine};
    let engine = Engine::new(KernelSet::embedded_de421(), &EngineSection::default());
    let sol = engine.solve(&nominal_tli("direct"), None, &mut lunar_targeting::SolveControl::default()).unwrap();
    sol.command.unwrap().dv_icrf_km_s.into()
}
