//! The session recorder: one MCAP file per daemon session.
//!
//! Callers hand raw bytes to a bounded channel and never wait: when the channel is full the
//! record is dropped and counted (housekeeping's `recorder_drops`, and an event). A writer
//! thread owns the file: `<dir>/<UTC stamp>_<session>.mcap.part`, zstd chunks, one channel per
//! kind of key created on first use
//! ([`channels::channel_topic`]: the request id or vehicle is in the payload, so the channel
//! table stays bounded however many requests a session sees), a chunk closed and flushed to disk every `flush_interval` so a
//! crash loses at most that much; `finish` writes the summary and renames to `.mcap`.

use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::channels::{self, MESSAGE_ENCODING, SCHEMA_ENCODING};
use super::{CONFIG_ATTACHMENT, METADATA_NAME, OBSERVATION_TOPIC, RecordError, fnv1a64};
use crate::service::{Observation, SessionLog};

#[derive(Clone, Debug)]
pub struct RecorderOptions {
    pub dir: PathBuf,
    pub flush_interval: Duration,
    /// Records waiting for the writer before new ones are dropped.
    pub channel_capacity: usize,
    pub chunk_size_bytes: u64,
    /// Payload bytes this session may record; later records are dropped and counted.
    pub max_session_bytes: u64,
}

/// What the metadata record and the attachment say about the session.
#[derive(Clone, Debug)]
pub struct SessionInfo {
    pub session_id: String,
    pub clock_mode: String,
    /// The effective configuration (TOML), attached verbatim.
    pub config_toml: String,
    pub started_unix_ns: i64,
}

enum Command {
    Message { topic: String, sequence: u32, log_time: u64, payload: Vec<u8> },
    Finish,
}

pub struct Recorder {
    tx: SyncSender<Command>,
    sequence: AtomicU64,
    dropped: AtomicU64,
    /// Payload bytes handed to the writer so far, against `max_session_bytes`.
    bytes_recorded: AtomicU64,
    max_session_bytes: u64,
    part_path: PathBuf,
    thread: Mutex<Option<JoinHandle<Result<PathBuf, RecordError>>>>,
}

/// `20261213T113342Z` from Unix ns.
pub fn utc_stamp(unix_ns: i64) -> String {
    let e = hifitime::Epoch::from_unix_seconds(unix_ns as f64 * 1e-9);
    let (y, mo, d, h, mi, s, _) = e.to_gregorian_utc();
    format!("{y:04}{mo:02}{d:02}T{h:02}{mi:02}{s:02}Z")
}

impl Recorder {
    /// Creates the `.part` file, writes the metadata and config attachment, starts the writer.
    pub fn start(options: &RecorderOptions, info: &SessionInfo) -> Result<Arc<Self>, RecordError> {
        std::fs::create_dir_all(&options.dir).map_err(|e| RecordError::io(&options.dir, e))?;
        let name = format!("{}_{}.mcap.part", utc_stamp(info.started_unix_ns), info.session_id);
        let part_path = options.dir.join(name);
        let file = File::create(&part_path).map_err(|e| RecordError::io(&part_path, e))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .chunk_size(Some(options.chunk_size_bytes))
            .profile("lunar-targetd")
            .library(concat!("lunar-targetd ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))?;
        writer.write_metadata(&metadata(info))?;
        writer.attach(&mcap::Attachment {
            log_time: info.started_unix_ns.max(0) as u64,
            create_time: info.started_unix_ns.max(0) as u64,
            name: CONFIG_ATTACHMENT.into(),
            media_type: "application/toml".into(),
            data: std::borrow::Cow::Borrowed(info.config_toml.as_bytes()),
        })?;
        // Metadata and attachment reach the disk before the first message.
        writer.flush()?;
        let (tx, rx) = sync_channel(options.channel_capacity);
        let flush_interval = options.flush_interval;
        let path = part_path.clone();
        let thread = std::thread::Builder::new()
            .name("recorder".into())
            .spawn(move || write_loop(writer, &rx, flush_interval, &path))
            .map_err(|e| RecordError::io(&part_path, e))?;
        Ok(Arc::new(Self {
            tx,
            sequence: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            bytes_recorded: AtomicU64::new(0),
            max_session_bytes: options.max_session_bytes,
            part_path,
            thread: Mutex::new(Some(thread)),
        }))
    }

    /// Records one message; returns its sequence (the global arrival counter). Never blocks.
    /// Beyond the session's byte budget, or with the writer's channel full, the record is
    /// dropped and counted (its sequence number is still spent, so replay sees the gap).
    pub fn record(&self, topic: &str, log_time_ns: Option<i64>, payload: &[u8]) -> u64 {
        let sequence = self.sequence.fetch_add(1, Ordering::AcqRel);
        let len = payload.len() as u64;
        if self.bytes_recorded.fetch_add(len, Ordering::AcqRel).saturating_add(len) > self.max_session_bytes {
            self.bytes_recorded.fetch_sub(len, Ordering::AcqRel);
            self.dropped.fetch_add(1, Ordering::AcqRel);
            return sequence;
        }
        let cmd = Command::Message {
            topic: topic.to_string(),
            // MCAP's sequence is 32 bits: it wraps after 4.29e9 records.
            sequence: sequence as u32,
            log_time: log_time_ns.unwrap_or(0).max(0) as u64,
            payload: payload.to_vec(),
        };
        match self.tx.try_send(cmd) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.dropped.fetch_add(1, Ordering::AcqRel);
            }
        }
        sequence
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Acquire)
    }

    pub fn part_path(&self) -> &Path {
        &self.part_path
    }

    /// Writes everything queued, the summary, and renames `.part` to `.mcap`.
    pub fn finish(&self) -> Result<PathBuf, RecordError> {
        let _ = self.tx.send(Command::Finish);
        let handle = self.thread.lock().unwrap_or_else(|p| p.into_inner()).take();
        match handle {
            Some(h) => h.join().map_err(|_| RecordError::Invalid("the recorder thread panicked".into()))?,
            None => Err(RecordError::Invalid("the recorder was already finished".into())),
        }
    }
}

fn metadata(info: &SessionInfo) -> mcap::records::Metadata {
    let mut m = BTreeMap::new();
    m.insert("daemon_version".into(), env!("CARGO_PKG_VERSION").into());
    m.insert("proto_version".into(), lunar_proto::PROTO_VERSION.to_string());
    m.insert("session_id".into(), info.session_id.clone());
    m.insert("clock_mode".into(), info.clock_mode.clone());
    m.insert("started_unix_ns".into(), info.started_unix_ns.to_string());
    m.insert("config_hash_fnv1a64".into(), format!("{:016x}", fnv1a64(info.config_toml.as_bytes())));
    for s in channels::ALL {
        m.insert(format!("schema_hash_fnv1a64/{}", s.name), format!("{:016x}", fnv1a64(s.description.as_bytes())));
    }
    mcap::records::Metadata { name: METADATA_NAME.into(), metadata: m }
}

struct Channels {
    schema_ids: HashMap<&'static str, u16>,
    channel_ids: HashMap<String, u16>,
}

impl Channels {
    fn id<W: std::io::Write + std::io::Seek>(
        &mut self,
        writer: &mut mcap::Writer<W>,
        key: &str,
    ) -> Result<u16, RecordError> {
        let topic = channels::channel_topic(key);
        if let Some(id) = self.channel_ids.get(topic.as_ref()) {
            return Ok(*id);
        }
        let schema = channels::schema_for_topic(&topic);
        let schema_id = match self.schema_ids.get(schema.name) {
            Some(id) => *id,
            None => {
                let id = writer.add_schema(schema.name, SCHEMA_ENCODING, schema.description.as_bytes())?;
                self.schema_ids.insert(schema.name, id);
                id
            }
        };
        let id = writer.add_channel(schema_id, &topic, MESSAGE_ENCODING, &BTreeMap::new())?;
        self.channel_ids.insert(topic.into_owned(), id);
        Ok(id)
    }
}

fn write_loop(
    mut writer: mcap::Writer<BufWriter<File>>,
    rx: &Receiver<Command>,
    flush_interval: Duration,
    part_path: &Path,
) -> Result<PathBuf, RecordError> {
    let mut channels = Channels { schema_ids: HashMap::new(), channel_ids: HashMap::new() };
    let mut last_flush = Instant::now();
    let mut dirty = false;
    loop {
        let wait = flush_interval.saturating_sub(last_flush.elapsed());
        match rx.recv_timeout(wait) {
            Ok(Command::Message { topic, sequence, log_time, payload }) => {
                let channel_id = channels.id(&mut writer, &topic)?;
                let header = mcap::records::MessageHeader { channel_id, sequence, log_time, publish_time: log_time };
                writer.write_to_known_channel(&header, &payload)?;
                dirty = true;
            }
            Ok(Command::Finish) | Err(RecvTimeoutError::Disconnected) => break,
            Err(RecvTimeoutError::Timeout) => {}
        }
        if dirty && last_flush.elapsed() >= flush_interval {
            writer.flush()?;
            dirty = false;
            last_flush = Instant::now();
        }
        if !dirty && last_flush.elapsed() >= flush_interval {
            last_flush = Instant::now();
        }
    }
    writer.finish()?;
    drop(writer);
    let final_path = part_path.with_extension("");
    std::fs::rename(part_path, &final_path).map_err(|e| RecordError::io(part_path, e))?;
    Ok(final_path)
}

impl SessionLog for Recorder {
    fn input(&self, key: &str, clock_ns: Option<i64>, payload: &[u8]) -> u64 {
        self.record(key, clock_ns, payload)
    }

    fn output(&self, key: &str, clock_ns: Option<i64>, payload: &[u8]) {
        self.record(key, clock_ns, payload);
    }

    /// On the observation channel, postcard-encoded.
    fn observation(&self, observation: &Observation, clock_ns: Option<i64>) {
        match postcard::to_stdvec(observation) {
            Ok(bytes) => {
                self.record(OBSERVATION_TOPIC, clock_ns, &bytes);
            }
            Err(e) => tracing::error!("cannot encode an observation: {e}"),
        }
    }

    fn dropped(&self) -> u64 {
        Recorder::dropped(self)
    }
}
