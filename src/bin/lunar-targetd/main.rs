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
    /// JSON log lines instead of text.
    #[arg(long)]
    log_json: bool,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    print_config: bool,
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

fn main() -> Result<()> {
    let cli = Cli::parse();
    let config = effective_config(&cli)?;
    if cli.print_config {
        print!("{}", config.to_toml());
        return Ok(());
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
    Ok(())
}
