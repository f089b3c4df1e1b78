//! `lunar-target`: the command-line face of the engine.
//!
//! Each subcommand prints a human-readable report, or JSON with `--json` (units in key names,
//! epochs both as ISO strings and as TDB seconds past J2000).

mod common;
mod ephem;
mod free_return;
mod integrators;
mod integrators_heyoka;
mod loi;
mod map;
mod propagate;
#[cfg(feature = "bus")]
mod request;
#[cfg(feature = "bus")]
mod request_print;
mod svg;
mod tables;
mod tli;
mod tli_picture;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(name = "lunar-target", version, about = "Translunar targeting engine: ephemerides, frames, propagation")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// State of a body relative to a centre at an epoch (ICRF axes).
    Ephem(ephem::EphemArgs),
    /// Rotation matrix between two frames at an epoch.
    Frame(ephem::FrameArgs),
    /// Propagate a state to a stop condition.
    Propagate(propagate::PropagateArgs),
    /// Write the small DE421 kernel subset the binary embeds.
    EphemSubset(ephem::SubsetArgs),
    /// Error of the analytic Moon/Sun model against DE421 over a span.
    EphemAccuracy(ephem::AccuracyArgs),
    /// Error versus work of every integrator: the Earth–Moon two-body problem (seed-000 Figs. 4–8), or against heyoka: the CRTBP free return (`--problem crtbp-free-return`) and the Earth–Moon–Sun translunar coast (`--problem translunar-coast`).
    Integrators(integrators::IntegratorsArgs),
    /// Translunar-injection targeting: seed-000's coplanar formulation (--altitude-km) or the
    /// onboard one from a nav state (--nav-position/--nav-velocity).
    Tli(tli::TliArgs),
    /// Mid-course correction: the ΔV at a coast state that restores the perilune targets.
    Midcourse(tli::MidcourseArgs),
    /// seed-000 Tables 1–4: every corrector over a grid of initial-guess deviations.
    TliTables(tables::TablesArgs),
    /// seed-000 Figs. 10–14: perilune radius, latitude, inclination over (ΔV, γ), CSV + SVG.
    TliMap(map::MapArgs),
    /// seed-000 Fig. 9: error of the sphere-of-influence shortcut against full integration.
    TliSoiError(map::SoiErrorArgs),
    /// Earth–Moon–Earth free returns (seed-001 ch. 3): symmetric, general, DE421; families,
    /// feasibility maps, largest out-of-plane angles.
    FreeReturn(free_return::FreeReturnArgs),
    /// Lunar-orbit insertion from a free return (seed-001 chapters 5–6): estimate, optimum, scans, robustness.
    Loi(loi::LoiArgs),
    /// Send a targeting request to lunar-targetd and follow it: ack, convergence, result, burn.
    /// Exit status 0 = succeeded, 1 = failed or timed out, 2 = rejected.
    #[cfg(feature = "bus")]
    Request(request::RequestArgs),
    /// Publish a vehicle's nav state to lunar-targetd.
    #[cfg(feature = "bus")]
    Nav(request::NavArgs),
    /// Cancel a request.
    #[cfg(feature = "bus")]
    Cancel(request::CancelArgs),
}

fn main() -> std::process::ExitCode {
    // Behave like a Unix filter: `lunar-target … | head` ends quietly instead of panicking on
    // a closed pipe.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        #[cfg(feature = "bus")]
        Command::Request(a) => return exit(request::run_request(a)),
        #[cfg(feature = "bus")]
        Command::Nav(a) => return exit(request::run_nav(a)),
        #[cfg(feature = "bus")]
        Command::Cancel(a) => return exit(request::run_cancel(a)),
        Command::Ephem(a) => ephem::run_ephem(a),
        Command::Frame(a) => ephem::run_frame(a),
        Command::Propagate(a) => propagate::run(a),
        Command::EphemSubset(a) => ephem::run_subset(a),
        Command::EphemAccuracy(a) => ephem::run_accuracy(a),
        Command::Integrators(a) => integrators::run(a),
        Command::Tli(a) => tli::run_tli(a),
        Command::Midcourse(a) => tli::run_midcourse(a),
        Command::TliTables(a) => tables::run(a),
        Command::TliMap(a) => map::run_map(a),
        Command::TliSoiError(a) => map::run_soi_error(a),
        Command::FreeReturn(a) => free_return::run(a),
        Command::Loi(a) => loi::run(a),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

#[cfg(feature = "bus")]
fn exit(r: anyhow::Result<std::process::ExitCode>) -> std::process::ExitCode {
    r.unwrap_or_else(|e| {
        eprintln!("error: {e:#}");
        std::process::ExitCode::FAILURE
    })
}
