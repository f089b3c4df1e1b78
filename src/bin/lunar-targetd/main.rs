//! `lunar-targetd`: the targeting daemon.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Parser;
use lunar_targeting::bus;
use lunar_targeting::service::config::LogFormat;
use lunar_targeting::service::{ClockMode, DaemonConfig};

#[derive(Parser)]
#[command(name = "lunar-targetd", version, about = "Translunar targeting daemon on a Zenoh bus")]
struct Cli {
    /// Without a subcommand the daemon runs.
    #[command(subcommand)]
    command: Option<Tool>,
    /// TOML configuration (every field has a default; see config/lunar-targetd.toml).
    #[arg(long, short)]
    config: Option<PathBuf>,
    /// Zenoh endpoint to listen on (repeatable; replaces the configured list).
    #[arg(long)]
    listen: Vec<String>,
    /// Zenoh endpoint to connect to (repeatable; replaces the configured list).
    #[arg(long)]
    connect: Vec<String>,
    /// Key prefix in front of the root (e.g. a rig name).
    #[arg(long)]
    namespace: Option<String>,
    #[arg(long)]
    instance: Option<String>,
    #[arg(long)]
    workers: Option<usize>,
    #[arg(long)]
    queue_capacity: Option<usize>,
    /// On SIGINT/SIGTERM, how long running and queued jobs may finish before they are canceled.
    #[arg(long)]
    drain_timeout_ms: Option<u64>,
    #[arg(long, value_parser = parse_clock)]
    clock: Option<ClockMode>,
    /// Directory of the session recording (replaces `[record] dir`).
    #[arg(long)]
    record_dir: Option<PathBuf>,
    /// Do not record this session.
    #[arg(long)]
    no_record: bool,
    /// The answered-request journal (replaces `[answers] path`): what a restart remembers.
    #[arg(long)]
    answers_journal: Option<PathBuf>,
    /// No answered-request journal: a restart forgets which ids were answered (and may burn a
    /// resent one again).
    #[arg(long)]
    no_answers_journal: bool,
    /// Serve the live view (Foxglove's WebSocket protocol) on this `host:port`, e.g.
    /// 127.0.0.1:8765; replaces `[live_view] address` and turns it on.
    #[arg(long, value_name = "ADDR")]
    live_view: Option<String>,
    /// JSON log lines instead of text.
    #[arg(long)]
    log_json: bool,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    print_config: bool,
}

#[derive(clap::Subcommand)]
enum Tool {
    /// Feed a recording's inputs through the service and engine (no Zenoh) and compare every
    /// output byte; exit status 1 on any divergence.
    Replay { file: PathBuf },
    /// Rewrite the `.part` of a crashed session as a valid MCAP file, keeping every complete
    /// message (default output: the name without `.part`).
    Recover { part: PathBuf, out: Option<PathBuf> },
    /// A session's requests, answers and burns as a table.
    Summary { file: PathBuf },
    /// Write a new Ed25519 burn-signing key (`[signing] key_file`): 32 random bytes from the
    /// OS as 64 hex digits, mode 600, never over an existing file. Prints the public key, which
    /// consumers verify burns with.
    Keygen { out: PathBuf },
    /// Print the public key of a signing key file.
    PublicKey { key_file: PathBuf },
    /// Rewrite a session with Foxglove's well-known schemas: a 3D scene of the Earth, the Moon,
    /// each solved arc and its burn; plottable telemetry and housekeeping; events as logs. The
    /// live view (`--live-view`) serves the same channels while a session runs.
    Export {
        file: PathBuf,
        out: PathBuf,
        /// Also draw each solved arc as DIR/<request id>.svg (the panels of `lunar-target tli
        /// --plot`).
        #[arg(long, value_name = "DIR")]
        pictures: Option<PathBuf>,
    },
    /// Republish a recording's inputs onto Zenoh with their recorded spacing, and a ClockTick
    /// stream on the recorded timeline, to drive a live daemon.
    Play {
        file: PathBuf,
        #[arg(long, default_value = "tcp/127.0.0.1:7447")]
        connect: Vec<String>,
        #[arg(long, default_value = "lunar")]
        root: String,
        /// Namespace of the live daemon (the recording's own is replaced).
        #[arg(long)]
        namespace: Option<String>,
        /// Playback speed (2 = twice as fast as recorded).
        #[arg(long, default_value_t = 1.0)]
        speed: f64,
        /// ClockTick messages per second of playback (0: none).
        #[arg(long, default_value_t = 10.0)]
        clock_hz: f64,
    },
}

fn run_tool(tool: Tool) -> Result<std::process::ExitCode> {
    use lunar_targeting::record::{recover, replay, summary};
    use lunar_targeting::service::signing;
    let read = |p: &PathBuf| -> Result<replay::Recording> {
        let bytes = std::fs::read(p).with_context(|| format!("reading {}", p.display()))?;
        Ok(replay::Recording::read(&bytes).with_context(|| format!("{} is not a readable recording", p.display()))?)
    };
    match tool {
        Tool::Replay { file } => {
            let report = replay::replay(&read(&file)?)?;
            println!(
                "replayed {}: {} inputs, {} jobs run, {} outputs compared, {} not compared (housekeeping, events), {} unfinished jobs",
                file.display(),
                report.inputs,
                report.jobs_run,
                report.outputs_compared,
                report.outputs_not_compared,
                report.unfinished_jobs
            );
            match &report.first_divergence {
                None => {
                    println!("no divergence");
                    Ok(std::process::ExitCode::SUCCESS)
                }
                Some(d) => {
                    println!("{} divergences; first: {d}", report.divergences);
                    Ok(std::process::ExitCode::FAILURE)
                }
            }
        }
        Tool::Recover { part, out } => {
            let out = out.unwrap_or_else(|| {
                let s = part.to_string_lossy();
                PathBuf::from(s.strip_suffix(".part").map_or_else(|| format!("{s}.recovered.mcap"), str::to_string))
            });
            let r = recover::recover(&part, &out)?;
            println!(
                "recovered {} messages on {} channels into {}{}",
                r.messages,
                r.channels,
                out.display(),
                r.stopped_at.map(|s| format!(" (the .part ends in a torn record: {s})")).unwrap_or_default()
            );
            Ok(std::process::ExitCode::SUCCESS)
        }
        Tool::Play { file, connect, root, namespace, speed, clock_hz } => {
            let recording = read(&file)?;
            let keys = lunar_proto::keys::Keys::new(&root, namespace.as_deref()).map_err(|e| anyhow::anyhow!("{e}"))?;
            let runtime = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
            let report = runtime.block_on(async {
                let client = bus::client::Client::connect(&connect, keys.clone()).await?;
                client.wait_for_daemon(None, std::time::Duration::from_secs(60)).await?;
                let options = bus::play::PlayOptions { keys, speed, clock_hz };
                let report = bus::play::play(&recording, &client, &options).await;
                let _ = client.session.close().await;
                report
            })?;
            println!(
                "played {}: {} inputs, {} clock ticks",
                file.display(),
                report.inputs_published,
                report.clock_ticks
            );
            Ok(std::process::ExitCode::SUCCESS)
        }
        Tool::Export { file, out, pictures } => {
            let r = lunar_targeting::record::export::export(&read(&file)?, &out, pictures.as_deref())?;
            println!(
                "exported {} → {}: {} scene updates, {} telemetry messages, {} housekeeping, {} logs; arcs end within {:.3e} km of their recorded perilune radius",
                file.display(),
                out.display(),
                r.scene_updates,
                r.telemetry,
                r.housekeeping,
                r.logs,
                r.arc_perilune_error_km.iter().cloned().fold(0.0, f64::max)
            );
            for p in &r.pictures {
                println!("wrote {}", p.display());
            }
            Ok(std::process::ExitCode::SUCCESS)
        }
        Tool::Summary { file } => {
            print!("{}", summary::summary(&read(&file)?));
            Ok(std::process::ExitCode::SUCCESS)
        }
        Tool::Keygen { out } => {
            use std::io::{Read, Write};
            use std::os::unix::fs::OpenOptionsExt;
            let mut seed = [0u8; 32];
            std::fs::File::open("/dev/urandom")
                .and_then(|mut f| f.read_exact(&mut seed))
                .context("reading /dev/urandom")?;
            let mut file = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(&out)
                .with_context(|| format!("creating {} (an existing key is never overwritten)", out.display()))?;
            writeln!(file, "{}", signing::hex(&seed))?;
            println!("public key {}", signing::hex(&signing::BurnSigner::from_seed(seed).public_key()));
            Ok(std::process::ExitCode::SUCCESS)
        }
        Tool::PublicKey { key_file } => {
            let signer = signing::BurnSigner::load(&key_file)?;
            println!("public key {}", signing::hex(&signer.public_key()));
            Ok(std::process::ExitCode::SUCCESS)
        }
    }
}

fn parse_clock(s: &str) -> Result<ClockMode, String> {
    match s {
        "wall" => Ok(ClockMode::Wall),
        "sim" => Ok(ClockMode::Sim),
        _ => Err(format!("{s:?} is not wall or sim")),
    }
}

fn effective_config(cli: &Cli) -> Result<DaemonConfig> {
    let mut c = match &cli.config {
        Some(p) => DaemonConfig::load(p)?,
        None => DaemonConfig::default(),
    };
    if !cli.listen.is_empty() {
        c.zenoh.listen = Some(cli.listen.clone());
    }
    if !cli.connect.is_empty() {
        c.zenoh.connect = Some(cli.connect.clone());
    }
    if let Some(ns) = &cli.namespace {
        c.namespace = Some(ns.clone());
    }
    if let Some(i) = &cli.instance {
        c.instance = i.clone();
    }
    if let Some(w) = cli.workers {
        c.workers = w;
    }
    if let Some(q) = cli.queue_capacity {
        c.queue_capacity = q;
    }
    if let Some(t) = cli.drain_timeout_ms {
        c.drain_timeout_ms = t;
    }
    if let Some(clock) = cli.clock {
        c.clock = clock;
    }
    if let Some(d) = &cli.record_dir {
        c.record.dir = d.clone();
    }
    if cli.no_record {
        c.record.enabled = false;
    }
    if let Some(p) = &cli.answers_journal {
        c.answers.path = p.clone();
    }
    if cli.no_answers_journal {
        c.answers.journal = false;
    }
    if let Some(addr) = &cli.live_view {
        c.live_view.enabled = true;
        c.live_view.address = addr.clone();
    }
    if cli.log_json {
        c.log_format = LogFormat::Json;
    }
    c.validate()?;
    Ok(c)
}

fn init_logging(format: LogFormat) {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info,zenoh=warn"));
    let builder = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr);
    match format {
        LogFormat::Json => builder.json().init(),
        LogFormat::Text => builder.init(),
    }
}

/// Resolves on SIGINT or SIGTERM.
async fn termination_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let mut term = match signal(SignalKind::terminate()) {
        Ok(s) => s,
        Err(e) => {
            tracing::error!("cannot listen for SIGTERM: {e}");
            let _ = tokio::signal::ctrl_c().await;
            return;
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => tracing::info!("SIGINT"),
        _ = term.recv() => tracing::info!("SIGTERM"),
    }
}

fn main() -> Result<std::process::ExitCode> {
    let mut cli = Cli::parse();
    if let Some(tool) = cli.command.take() {
        return run_tool(tool);
    }
    let config = effective_config(&cli)?;
    if cli.print_config {
        print!("{}", config.to_toml());
        return Ok(std::process::ExitCode::SUCCESS);
    }
    init_logging(config.log_format);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    let report = runtime.block_on(bus::daemon::run(config, termination_signal()))?;
    tracing::info!(
        drained = report.drained,
        canceled = report.canceled,
        elapsed_ms = report.elapsed.as_millis() as u64,
        "exit"
    );
    Ok(std::process::ExitCode::SUCCESS)
}
