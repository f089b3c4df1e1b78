//! `lunar-targetd.toml`. Every field has a default, so the daemon runs with no file at all:
//! peer mode, listening on 127.0.0.1:7447 only, multicast and gossip scouting off.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use super::clock::ClockMode;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    #[error("cannot read {path}: {source}")]
    Read { path: PathBuf, source: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("config field {field}: {reason}")]
    Invalid { field: &'static str, reason: String },
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonConfig {
    /// This daemon's id: the `<instance>` chunk of its hk/event/alive keys and the `source` of
    /// its headers.
    pub instance: String,
    /// First chunk of every key (after the namespace).
    pub root: String,
    /// Optional key prefix in front of `root` (one or more chunks), to share a router.
    pub namespace: Option<String>,
    /// Solver threads.
    pub workers: usize,
    /// Jobs waiting for a worker; a request beyond this is answered BUSY.
    pub queue_capacity: usize,
    pub clock: ClockMode,
    pub housekeeping_period_ms: u64,
    /// On SIGINT/SIGTERM: how long queued and running jobs may finish before they are canceled.
    pub drain_timeout_ms: u64,
    /// How long closing the Zenoh session may take.
    pub close_timeout_ms: u64,
    /// Finished requests remembered for DUPLICATE answers (oldest forgotten first).
    pub result_cache: usize,
    pub log_format: LogFormat,
    pub nav: NavSection,
    pub answers: AnswersSection,
    pub zenoh: ZenohSection,
    pub engine: EngineSection,
    pub record: RecordSection,
    pub access: AccessSection,
    pub signing: SigningSection,
    pub live_view: LiveViewSection,
}

/// The live view (`bus::live_view`): the session drawn in Foxglove's schemas and served over
/// Foxglove's WebSocket protocol while it happens. Off by default; never recorded or replayed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LiveViewSection {
    pub enabled: bool,
    /// `host:port` the WebSocket server listens on (port 0: any free port, logged).
    pub address: String,
    /// Messages waiting for the view thread; beyond this they are dropped and counted (the
    /// view's `/housekeeping` `live_view_drops`, and the daemon's log).
    pub queue_capacity: usize,
    /// Messages waiting for one viewer's socket; beyond this the oldest are dropped (the
    /// `foxglove` server's backlog), so a viewer that stops reading costs no more than this.
    pub viewer_backlog: usize,
    /// The view has no authentication and shows every owner's requests and burns: an address
    /// other than loopback is refused unless this is set.
    pub allow_non_loopback: bool,
}

impl Default for LiveViewSection {
    fn default() -> Self {
        Self {
            enabled: false,
            address: "127.0.0.1:8765".into(),
            queue_capacity: 1024,
            viewer_backlog: 1024,
            allow_non_loopback: false,
        }
    }
}

/// Ed25519 signatures of published burns (`service::signing`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SigningSection {
    /// The private key: 64 hex digits on one line, mode 600 (`lunar-targetd keygen`); relative
    /// to the TOML's directory. Unset: burns go out unsigned. Only this path is recorded.
    pub key_file: Option<PathBuf>,
}

/// The contents of a file that holds a secret, which must exist and give group and others no
/// access (as ssh insists for its keys). `Err` names `what`, the path and the mode.
pub fn read_private_file(path: &Path, what: &str) -> Result<String, String> {
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(path).map_err(|e| format!("{what} {}: {e}", path.display()))?.permissions().mode();
    if mode & 0o077 != 0 {
        return Err(format!(
            "{what} {} has mode {:o}: a file with a secret must not be readable by group or others (chmod 600)",
            path.display(),
            mode & 0o777
        ));
    }
    std::fs::read_to_string(path).map_err(|e| format!("{what} {}: {e}", path.display()))
}

/// Who may command which vehicle. The owner of a request is the chunk after
/// `…/targeting/request/` that the router's ACL lets only that identity put on; this table is
/// the daemon's own rule on top: an owner commands only its listed vehicles, so a commander
/// cannot have the daemon burn another's spacecraft. Empty (the default): any vehicle, and
/// anonymous requests too (a bus without authentication).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AccessSection {
    /// Owner → the vehicles it may command. When set, anonymous requests are refused.
    pub vehicles: std::collections::BTreeMap<String, Vec<String>>,
}

impl AccessSection {
    /// `Err((field, reason))` when `owner` may not command `vehicle`.
    pub fn check(&self, owner: Option<&str>, vehicle: &str) -> Result<(), (&'static str, String)> {
        if self.vehicles.is_empty() {
            return Ok(());
        }
        let Some(owner) = owner else {
            return Err(("key", "anonymous requests are refused: access.vehicles names who may command".into()));
        };
        match self.vehicles.get(owner) {
            Some(list) if list.iter().any(|v| v == vehicle) => Ok(()),
            Some(_) => Err(("vehicle", format!("{owner} may not command vehicle {vehicle:?} (access.vehicles)"))),
            None => Err(("vehicle", format!("{owner} may command no vehicle (access.vehicles)"))),
        }
    }
}

/// Session recording (MCAP): one file per daemon session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RecordSection {
    pub enabled: bool,
    /// Where `<UTC stamp>_<session>.mcap` files go (relative to the TOML file's directory).
    pub dir: PathBuf,
    /// A chunk is closed and flushed to disk this often: what a crash can lose at most.
    pub flush_interval_ms: u64,
    /// Records waiting for the writer thread; beyond this they are dropped and counted.
    pub channel_capacity: usize,
    pub chunk_size_bytes: u64,
    /// Payload bytes one session may write; beyond this records are dropped and counted
    /// (housekeeping `recorder_drops`), so a recording can never fill the disk by itself.
    pub max_session_bytes: u64,
    /// Rejected inputs logged, published as events and recorded per second (token bucket);
    /// beyond this they are still answered, but only counted (`recorder_drops`).
    pub rejected_per_s: f64,
    /// The bucket's size: how many rejections in a burst are logged and recorded in full.
    pub rejected_burst: u32,
    /// Bytes of rejected inputs one session records at most (oversize inputs count as
    /// their recorded prefix).
    pub rejected_budget_bytes: u64,
}

impl Default for RecordSection {
    fn default() -> Self {
        Self {
            enabled: true,
            dir: PathBuf::from("recordings"),
            flush_interval_ms: 1000,
            channel_capacity: 65_536,
            chunk_size_bytes: 1 << 20,
            max_session_bytes: 4 << 30,
            rejected_per_s: 20.0,
            rejected_burst: 200,
            rejected_budget_bytes: 64 << 20,
        }
    }
}

/// The answered-request journal (`service::answers`): final answers synced to disk before
/// they are published, read back at start-up, so that a restart answers a resent id DUPLICATE.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AnswersSection {
    pub journal: bool,
    /// Relative to the TOML file's directory. The newest `result_cache` answers are kept.
    pub path: PathBuf,
}

impl Default for AnswersSection {
    fn default() -> Self {
        Self { journal: true, path: PathBuf::from("state/answers.journal") }
    }
}

/// What the daemon trusts a nav state for, against the active clock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NavSection {
    /// A request that solves from a nav state older than this on the active clock ends with
    /// EXECUTION_ERROR (field `vehicle`).
    pub max_age_s: f64,
    /// No burn is commanded with an ignition earlier than the active clock's now plus this:
    /// such a solve ends with EXECUTION_ERROR (field `ignition_epoch_tdb_s`) and no burn.
    pub min_ignition_lead_s: f64,
    /// Vehicles whose nav state is kept; a nav state for one more is rejected.
    pub max_vehicles: usize,
}

impl Default for NavSection {
    fn default() -> Self {
        Self { max_age_s: 3600.0, min_ignition_lead_s: 0.0, max_vehicles: 64 }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LogFormat {
    Text,
    Json,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ZenohSection {
    /// A Zenoh JSON5 config; relative paths are taken from the TOML file's directory. The
    /// fields below override it when set. Without a file, the built-in default is peer mode,
    /// listening on `tcp/127.0.0.1:7447`, multicast and gossip scouting off.
    pub config_file: Option<PathBuf>,
    /// `peer` or `client`.
    pub mode: Option<String>,
    pub listen: Option<Vec<String>>,
    pub connect: Option<Vec<String>>,
    /// Zenoh user/password authentication (a router with a credentials dictionary,
    /// `deploy/zenohd.json5`): the user this daemon authenticates as; its identity in the
    /// router's ACL.
    pub user: Option<String>,
    /// The password, as the only line of this file, which must not be readable by group or
    /// others (relative to the TOML's directory). Unset: the environment variable
    /// `LUNAR_TARGETD_ZENOH_PASSWORD`. Never in the TOML itself, so never in a recording.
    pub password_file: Option<PathBuf>,
}

/// Where the daemon listens when nothing else is configured (loopback only).
pub const DEFAULT_LISTEN_ENDPOINT: &str = "tcp/127.0.0.1:7447";

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngineSection {
    pub max_iterations: usize,
    pub max_evaluations: usize,
    /// A type-2 SPK to use instead of the embedded DE421 2000–2050 subset.
    pub spk: Option<PathBuf>,
    pub pck: Option<PathBuf>,
    pub frame_kernel: Option<PathBuf>,
}

impl Default for DaemonConfig {
    fn default() -> Self {
        Self {
            instance: "targetd".into(),
            root: "lunar".into(),
            namespace: None,
            workers: 2,
            queue_capacity: 32,
            clock: ClockMode::Wall,
            housekeeping_period_ms: 1000,
            drain_timeout_ms: 10_000,
            close_timeout_ms: 3_000,
            result_cache: 1024,
            log_format: LogFormat::Text,
            nav: NavSection::default(),
            answers: AnswersSection::default(),
            zenoh: ZenohSection::default(),
            engine: EngineSection::default(),
            record: RecordSection::default(),
            access: AccessSection::default(),
            signing: SigningSection::default(),
            live_view: LiveViewSection::default(),
        }
    }
}

impl Default for ZenohSection {
    fn default() -> Self {
        Self { config_file: None, mode: None, listen: None, connect: None, user: None, password_file: None }
    }
}

impl Default for EngineSection {
    fn default() -> Self {
        Self { max_iterations: 50, max_evaluations: 500, spk: None, pck: None, frame_kernel: None }
    }
}

impl DaemonConfig {
    /// Reads and checks a TOML file; relative paths inside it become relative to its directory.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text =
            std::fs::read_to_string(path).map_err(|source| ConfigError::Read { path: path.to_path_buf(), source })?;
        let mut config = Self::from_toml(&text).map_err(|e| match e {
            ConfigError::Parse { message, .. } => ConfigError::Parse { path: path.to_path_buf(), message },
            other => other,
        })?;
        let base = path.parent().unwrap_or(Path::new("."));
        let rebase = |p: &mut Option<PathBuf>| {
            if let Some(q) = p.as_mut().filter(|q| q.is_relative()) {
                *q = base.join(&*q);
            }
        };
        rebase(&mut config.zenoh.config_file);
        rebase(&mut config.zenoh.password_file);
        rebase(&mut config.signing.key_file);
        rebase(&mut config.engine.spk);
        rebase(&mut config.engine.pck);
        rebase(&mut config.engine.frame_kernel);
        for dir in [&mut config.record.dir, &mut config.answers.path] {
            if dir.is_relative() {
                *dir = base.join(&*dir);
            }
        }
        Ok(config)
    }

    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let config: Self =
            toml::from_str(text).map_err(|e| ConfigError::Parse { path: PathBuf::new(), message: e.to_string() })?;
        config.validate()?;
        Ok(config)
    }

    /// The effective configuration, as TOML (what a recording attaches).
    pub fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|e| format!("# cannot render the config: {e}\n"))
    }

    pub fn validate(&self) -> Result<(), ConfigError> {
        let invalid = |field, reason: String| Err(ConfigError::Invalid { field, reason });
        if let Err(e) = lunar_proto::validate::identifier("instance", &self.instance) {
            return invalid("instance", e.reason);
        }
        if let Err(e) = lunar_proto::keys::Keys::new(&self.root, self.namespace.as_deref()) {
            return invalid(if e.field == "root" { "root" } else { "namespace" }, e.reason);
        }
        if self.workers == 0 || self.workers > 64 {
            return invalid("workers", format!("{} is not in 1..=64", self.workers));
        }
        if self.queue_capacity == 0 {
            return invalid("queue_capacity", "must be at least 1".into());
        }
        for (owner, vehicles) in &self.access.vehicles {
            if let Some(e) =
                std::iter::once(owner).chain(vehicles).find_map(|id| lunar_proto::validate::identifier("", id).err())
            {
                return invalid("access.vehicles", format!("{owner}: {}", e.reason));
            }
        }
        if self.live_view.enabled {
            let lv = &self.live_view;
            let addr: std::net::SocketAddr = lv.address.parse().map_err(|e| ConfigError::Invalid {
                field: "live_view.address",
                reason: format!("{:?} is not an IP address and port: {e}", lv.address),
            })?;
            if !addr.ip().is_loopback() && !lv.allow_non_loopback {
                return invalid(
                    "live_view.address",
                    format!(
                        "{addr} is not loopback: the live view has no authentication and shows every owner's \
                         burns (set live_view.allow_non_loopback to mean it)"
                    ),
                );
            }
            if lv.queue_capacity == 0 || lv.viewer_backlog == 0 {
                return invalid("live_view", "queue_capacity and viewer_backlog must be at least 1".into());
            }
        }
        if self.housekeeping_period_ms == 0 {
            return invalid("housekeeping_period_ms", "must be at least 1".into());
        }
        if let Some(mode) = &self.zenoh.mode
            && !matches!(mode.as_str(), "peer" | "client")
        {
            return invalid("zenoh.mode", format!("{:?} is not peer or client", self.zenoh.mode));
        }
        if self.record.flush_interval_ms == 0 || self.record.channel_capacity == 0 {
            return invalid("record", "flush_interval_ms and channel_capacity must be at least 1".into());
        }
        if !(self.record.rejected_per_s.is_finite() && self.record.rejected_per_s >= 0.0) {
            return invalid(
                "record.rejected_per_s",
                format!("{} is not a finite rate >= 0", self.record.rejected_per_s),
            );
        }
        if !(self.nav.max_age_s.is_finite() && self.nav.max_age_s > 0.0) {
            return invalid("nav.max_age_s", format!("{} is not a finite age > 0", self.nav.max_age_s));
        }
        if !(self.nav.min_ignition_lead_s.is_finite() && self.nav.min_ignition_lead_s >= 0.0) {
            return invalid(
                "nav.min_ignition_lead_s",
                format!("{} is not finite and >= 0", self.nav.min_ignition_lead_s),
            );
        }
        if self.nav.max_vehicles == 0 {
            return invalid("nav.max_vehicles", "must be at least 1".into());
        }
        if self.engine.max_iterations == 0 {
            return invalid("engine.max_iterations", "must be at least 1".into());
        }
        Ok(())
    }

    pub fn keys(&self) -> lunar_proto::keys::Keys {
        // validate() has checked root and namespace.
        lunar_proto::keys::Keys::new(&self.root, self.namespace.as_deref())
            .unwrap_or_else(|_| lunar_proto::keys::Keys::new("lunar", None).expect("the default root is valid"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_empty_file_is_the_default_config() {
        assert_eq!(DaemonConfig::from_toml("").unwrap(), DaemonConfig::default());
    }

    #[test]
    fn unknown_fields_and_bad_values_are_named() {
        let e = DaemonConfig::from_toml("wokers = 3").unwrap_err();
        assert!(e.to_string().contains("wokers"), "{e}");
        let e = DaemonConfig::from_toml("workers = 0").unwrap_err();
        assert!(matches!(e, ConfigError::Invalid { field: "workers", .. }), "{e}");
        let e = DaemonConfig::from_toml("namespace = \"a b\"").unwrap_err();
        assert!(matches!(e, ConfigError::Invalid { field: "namespace", .. }), "{e}");
        let e = DaemonConfig::from_toml("[zenoh]\nmode = \"router\"").unwrap_err();
        assert!(matches!(e, ConfigError::Invalid { field: "zenoh.mode", .. }), "{e}");
    }

    #[test]
    fn the_effective_config_round_trips_through_toml() {
        let mut c = DaemonConfig::default();
        c.namespace = Some("rig/a".into());
        c.clock = ClockMode::Sim;
        assert_eq!(DaemonConfig::from_toml(&c.to_toml()).unwrap(), c);
    }
}
