//! `request`, `cancel` and `nav`: a client of `lunar-targetd` on Zenoh.

use std::io::Write;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use lunar_proto::{self as proto, keys::Keys};
use lunar_targeting::bus::client::{Client, Exchange, Update};

use crate::common::{BranchArg, CentreArg, ForceModelArg, SteeredBurnsArg};
use crate::common::{parse_epoch, parse_vec3};
use lunar_targeting::solve::CorrectorMethod;

#[derive(Args, Clone)]
pub struct BusArgs {
    /// Zenoh endpoint of the daemon (or of a router).
    #[arg(long, default_value = "tcp/127.0.0.1:7447")]
    connect: Vec<String>,
    #[arg(long, default_value = "lunar")]
    root: String,
    #[arg(long)]
    namespace: Option<String>,
    /// How long to wait for the daemon, the ack and the result, seconds.
    #[arg(long, default_value_t = 120.0)]
    timeout_s: f64,
    /// A Zenoh JSON5 client config to use instead of --connect (e.g. a rig client's, with its
    /// user/password for the router of deploy/; a file holding a password must be chmod 600).
    #[arg(long)]
    zenoh_config: Option<PathBuf>,
    /// Send as this owner: requests and cancels on targeting/{request,cancel}/<owner>, answers
    /// under …/<owner>/<id> (proto/README.md, "Owners"). The router's ACL decides who may.
    #[arg(long)]
    owner: Option<String>,
}

impl BusArgs {
    async fn client(&self) -> Result<Client> {
        let keys = Keys::new(&self.root, self.namespace.as_deref()).map_err(|e| anyhow::anyhow!("{e}"))?;
        let client = match &self.zenoh_config {
            Some(path) => {
                let section = lunar_targeting::service::config::ZenohSection {
                    config_file: Some(path.clone()),
                    ..Default::default()
                };
                let config = lunar_targeting::bus::zconfig::zenoh_config(&section)?;
                let session = zenoh::open(config).await.map_err(|e| anyhow::anyhow!("zenoh: {e}"))?;
                Client { session, keys, owner: None, verify_key: None }
            }
            None => Client::connect(&self.connect, keys).await?,
        };
        if let Some(owner) = &self.owner {
            proto::validate::identifier("--owner", owner).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        let client = client.owned_by(self.owner.clone());
        client.wait_for_daemon(None, self.timeout()).await?;
        Ok(client)
    }
    fn timeout(&self) -> Duration {
        Duration::from_secs_f64(self.timeout_s.max(0.0))
    }
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum Kind {
    /// Seed-000's coplanar parking orbit at --epoch (needs --altitude-km).
    TliCoplanar,
    /// Onboard TLI from the vehicle's latest nav state.
    TliFromNav,
    /// Mid-course correction from the vehicle's latest nav state.
    Midcourse,
    /// A DE421 general free return with the flyby at --epoch (--flyby-*, --tli-*, --eei-*),
    /// answered with its TLI burn from the circular parking orbit.
    FreeReturn,
    /// A CRTBP free return: symmetric with --free-return-type (and --out-of-plane-deg), else
    /// general through --flyby-*; answered with its TLI as a one-burn plan (no calendar).
    FreeReturnCrtbp,
    /// The LOI sequence LOI-0 … LOI-3 into the LLO of --node-deg, --inclination-deg,
    /// --llo-altitude-km (--loi-model crtbp, or de421 with the flyby at --epoch), answered with
    /// its burn plan.
    Loi,
    /// The LOI over the (Ω, i) grid of --scan-nodes and --scan-inclinations (FIRST:STEP:COUNT,
    /// deg): in the CRTBP from --scan-free-return, or (--scan-model de421) the CRTBP scan from
    /// a general free return carried into DE421 with the flyby at --epoch; answered with a
    /// progress line per cell and the grid.
    Scan,
    /// The CRTBP feasibility map of general free returns at --flyby-altitude-km over the
    /// latitudes and azimuths of --map-latitudes and --map-azimuths (FIRST:STEP:COUNT, deg),
    /// leaving at --tli-* and returning at --eei-*; answered with a line per decided cell and
    /// the map (seed-001 Figs. 3.16–3.18).
    Map,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum ScanFreeReturnArg {
    /// The minimum-time 0Ai free return, unchanged (seed-001 §5.2, Fig. 5.9).
    Fixed,
    /// Any far-side free return within the Apollo TLI/EEI ranges (§5.4, Fig. 5.18).
    General,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum LoiModelArg {
    /// The Earth–Moon CRTBP (seed-001 §5.4): times from TLI, rotating axes.
    Crtbp,
    /// DE421 Earth + Moon + Sun (§6.1), the flyby pinned at --epoch.
    De421,
}

#[derive(Args)]
pub struct RequestArgs {
    #[command(flatten)]
    bus: BusArgs,
    /// Request id (default: derived from the process id and the time).
    #[arg(long)]
    id: Option<String>,
    #[arg(long, default_value = "sc1")]
    vehicle: String,
    /// The TargetSpec as a JSON or TOML file (serde form of proto's TargetSpec); replaces the
    /// flags below.
    #[arg(long)]
    spec: Option<PathBuf>,
    #[arg(long, value_enum, default_value_t = Kind::TliCoplanar)]
    kind: Kind,
    /// Departure epoch of the coplanar formulation; the flyby epoch of a free return; the
    /// free-return epoch of a DE421 LOI (default 2024-12-31T06:00:00 TDB, seed-001 §6.1.3).
    #[arg(long)]
    epoch: Option<String>,
    #[arg(long)]
    altitude_km: Option<f64>,
    #[arg(long)]
    rp_km: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    lat_deg: Option<f64>,
    #[arg(long)]
    inc_deg: Option<f64>,
    #[arg(long, value_enum, default_value_t = ForceModelArg::PointMass)]
    model: ForceModelArg,
    #[arg(long, default_value = "dogleg")]
    corrector: CorrectorMethod,
    #[arg(long, value_enum)]
    branch: Option<BranchArg>,
    /// Free return: flyby altitude above the Moon's surface, km.
    #[arg(long, default_value_t = 100.0)]
    flyby_altitude_km: f64,
    /// Free return: flyby latitude in the Earth–Moon frame, deg.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    flyby_latitude_deg: f64,
    /// Free return: flyby velocity azimuth east of north, deg (270 = due west, planar posigrade).
    #[arg(long, default_value_t = 270.0)]
    flyby_azimuth_deg: f64,
    /// Free return: TLI altitude, km, and flight-path angle, deg (seed-001 §3.7: 350 km, 0°).
    #[arg(long, default_value_t = 350.0)]
    tli_altitude_km: f64,
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    tli_fpa_deg: f64,
    /// Free return: EEI altitude, km, and flight-path angle, deg (§3.6: 121 km, −6°).
    #[arg(long, default_value_t = 121.0)]
    eei_altitude_km: f64,
    #[arg(long, default_value_t = -6.0, allow_hyphen_values = true)]
    eei_fpa_deg: f64,
    /// CRTBP free return: a symmetric type of seed-001 Table 3.1 ("0Ai" … "2Bii").
    #[arg(long)]
    free_return_type: Option<String>,
    /// CRTBP symmetric free return: the out-of-plane angle, deg (types 1 and 2).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    out_of_plane_deg: f64,
    /// LOI: the model.
    #[arg(long, value_enum, default_value_t = LoiModelArg::De421)]
    loi_model: LoiModelArg,
    /// LOI: the LLO's ascending node in the Earth–Moon frame, deg (seed-001's example: 225).
    #[arg(long, default_value_t = 225.0)]
    node_deg: f64,
    /// LOI: the LLO's inclination to the Earth–Moon plane, deg (seed-001's example: 120).
    #[arg(long, default_value_t = 120.0)]
    inclination_deg: f64,
    #[arg(long, default_value_t = 100.0)]
    llo_altitude_km: f64,
    /// LOI in DE421: Earth J2 and solar radiation pressure (seed-001 §6.1.6).
    #[arg(long)]
    j2: bool,
    #[arg(long)]
    srp: bool,
    /// LOI in DE421: convert each impulse into a finite burn of --thrust-n, --isp-s delivering
    /// --delivered-mass-kg into the LLO (seed-001 §6.2.1).
    #[arg(long)]
    finite_burns: bool,
    /// LOI in DE421: optimise linearly steered finite burns of --thrust-n, --isp-s for the
    /// least propellant (seed-001 §6.2.2; `one`: a single lunar burn, §6.2.5). Seconds of
    /// solving: give --timeout-s to match.
    #[arg(long, value_enum)]
    steered_burns: Option<SteeredBurnsArg>,
    #[arg(long, default_value_t = 35_000.0)]
    thrust_n: f64,
    #[arg(long, default_value_t = 320.0)]
    isp_s: f64,
    #[arg(long, default_value_t = 20_000.0)]
    delivered_mass_kg: f64,
    /// Map: flyby latitudes, FIRST:STEP:COUNT in deg.
    #[arg(long, default_value = "-15:5:7", allow_hyphen_values = true)]
    map_latitudes: String,
    /// Map: flyby azimuths east of north, FIRST:STEP:COUNT in deg.
    #[arg(long, default_value = "250:5:9")]
    map_azimuths: String,
    /// Scan: node longitudes, FIRST:STEP:COUNT in deg.
    #[arg(long, default_value = "0:10:36")]
    scan_nodes: String,
    /// Scan: inclinations, FIRST:STEP:COUNT in deg.
    #[arg(long, default_value = "0:10:19")]
    scan_inclinations: String,
    /// Scan: the CRTBP's fixed 0Ai (the default) or general free return; a DE421 scan starts
    /// from the general one.
    #[arg(long, value_enum)]
    scan_free_return: Option<ScanFreeReturnArg>,
    /// Scan: the model (de421 takes --epoch, --j2, --srp as `--kind loi` does).
    #[arg(long, value_enum, default_value_t = LoiModelArg::Crtbp)]
    scan_model: LoiModelArg,
    /// Deadline, nanoseconds of the daemon's active clock.
    #[arg(long)]
    deadline_ns: Option<i64>,
    /// Print the exchange as JSON on stdout.
    #[arg(long)]
    json: bool,
    /// The daemon's Ed25519 public key (64 hex digits, `lunar-targetd public-key`): wait for
    /// the signatures of the burns and verify them; exit status 3 if they do not verify.
    #[arg(long)]
    verify_key: Option<String>,
}

fn read_spec(path: &PathBuf) -> Result<proto::TargetSpec> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let spec = if path.extension().is_some_and(|e| e == "toml") {
        toml::from_str(&text).with_context(|| format!("{} is not a TargetSpec", path.display()))?
    } else {
        serde_json::from_str(&text).with_context(|| format!("{} is not a TargetSpec", path.display()))?
    };
    Ok(spec)
}

impl RequestArgs {
    fn spec(&self) -> Result<proto::TargetSpec> {
        if let Some(p) = &self.spec {
            return read_spec(p);
        }
        let targets =
            proto::PeriluneTargets { radius_km: self.rp_km, latitude_deg: self.lat_deg, inclination_deg: self.inc_deg };
        let model = match self.model {
            ForceModelArg::PointMass => proto::GravityModel::PointMass,
            ForceModelArg::J2j4 => proto::GravityModel::PointMassJ2J4,
        };
        let corrector = match self.corrector {
            CorrectorMethod::Broyden => proto::Corrector::Broyden,
            CorrectorMethod::GaussNewton => proto::Corrector::GaussNewton,
            CorrectorMethod::LevenbergMarquardt => proto::Corrector::LevenbergMarquardt,
            CorrectorMethod::Dogleg => proto::Corrector::Dogleg,
            // Wire v1 carries seed-000's four correctors; the hybrid is an engine-side method
            // of the free-return solvers.
            CorrectorMethod::Hybrid => anyhow::bail!(
                "--corrector hybrid is not in the wire protocol (v1 has broyden, gauss-newton, levenberg-marquardt, dogleg)"
            ),
        };
        let branch = self.branch.map(|b| match b {
            BranchArg::Front => proto::FlybyBranch::FrontSide,
            BranchArg::Back => proto::FlybyBranch::BackSide,
        });
        Ok(match self.kind {
            Kind::TliCoplanar => {
                let (Some(epoch), Some(alt)) = (&self.epoch, self.altitude_km) else {
                    bail!("--kind tli-coplanar needs --epoch and --altitude-km (or give --spec)");
                };
                let departure = proto::TliDeparture::Coplanar {
                    epoch_tdb_s: parse_epoch(epoch)?.tdb_seconds(),
                    parking_altitude_km: alt,
                };
                proto::TargetSpec::Tli(proto::TliSpec { departure, targets, model, corrector, branch })
            }
            Kind::TliFromNav => proto::TargetSpec::Tli(proto::TliSpec {
                departure: proto::TliDeparture::FromNavState,
                targets,
                model,
                corrector,
                branch,
            }),
            Kind::Midcourse => proto::TargetSpec::Midcourse(proto::MidcourseSpec { targets, model, corrector }),
            Kind::FreeReturn => {
                let Some(epoch) = &self.epoch else {
                    bail!("--kind free-return needs --epoch (the flyby's, in DE421)");
                };
                if self.rp_km.is_some() || self.lat_deg.is_some() || self.inc_deg.is_some() || self.branch.is_some() {
                    bail!("--rp-km, --lat-deg, --inc-deg and --branch are TLI targets: a free return takes --flyby-*");
                }
                if self.altitude_km.is_some() {
                    bail!("--altitude-km is the TLI parking orbit's: a free return takes --tli-altitude-km");
                }
                proto::TargetSpec::FreeReturn(proto::FreeReturnSpec {
                    flyby_epoch_tdb_s: parse_epoch(epoch)?.tdb_seconds(),
                    flyby: self.flyby_spec(),
                    tli: self.tli_spec(),
                    eei: self.eei_spec(),
                })
            }
            Kind::Loi => self.loi_spec()?,
            Kind::FreeReturnCrtbp => {
                if self.epoch.is_some() {
                    bail!("--epoch: the CRTBP has no calendar (use --kind free-return for DE421)");
                }
                if self.rp_km.is_some()
                    || self.lat_deg.is_some()
                    || self.inc_deg.is_some()
                    || self.altitude_km.is_some()
                {
                    bail!(
                        "--rp-km, --lat-deg, --inc-deg and --altitude-km are TLI targets: a free return takes --flyby-*"
                    );
                }
                let flyby = match &self.free_return_type {
                    Some(t) => proto::CrtbpFlyby::Symmetric {
                        free_return_type: t.clone(),
                        altitude_km: self.flyby_altitude_km,
                        out_of_plane_deg: self.out_of_plane_deg,
                    },
                    None => proto::CrtbpFlyby::General { flyby: self.flyby_spec(), tli: self.tli_spec() },
                };
                proto::TargetSpec::CrtbpFreeReturn(proto::CrtbpFreeReturnSpec { flyby, eei: self.eei_spec() })
            }
            Kind::Scan => self.scan_spec()?,
            Kind::Map => {
                if self.epoch.is_some() || self.free_return_type.is_some() {
                    bail!("--epoch and --free-return-type: a feasibility map is of general free returns in the CRTBP");
                }
                proto::TargetSpec::FeasibilityMap(proto::FeasibilityMapSpec {
                    flyby_altitude_km: self.flyby_altitude_km,
                    latitudes: grid_axis(&self.map_latitudes, "--map-latitudes")?,
                    azimuths: grid_axis(&self.map_azimuths, "--map-azimuths")?,
                    tli: self.tli_spec(),
                    eei: self.eei_spec(),
                })
            }
        })
    }

    fn scan_spec(&self) -> Result<proto::TargetSpec> {
        let (node_longitudes, inclinations) =
            (grid_axis(&self.scan_nodes, "--scan-nodes")?, grid_axis(&self.scan_inclinations, "--scan-inclinations")?);
        if self.finite_burns || self.steered_burns.is_some() {
            bail!(
                "--finite-burns and --steered-burns are options of one LOI (--kind loi): a scan's cells are impulsive"
            );
        }
        if self.scan_model == LoiModelArg::De421 {
            if self.scan_free_return == Some(ScanFreeReturnArg::Fixed) {
                bail!("--scan-free-return fixed: a DE421 scan starts from the CRTBP scan of the general free return");
            }
            return Ok(proto::TargetSpec::De421Scan(proto::De421ScanSpec {
                llo_altitude_km: self.llo_altitude_km,
                node_longitudes,
                inclinations,
                free_return_epoch_tdb_s: parse_epoch(self.epoch.as_deref().unwrap_or(SEED_FREE_RETURN_EPOCH))?
                    .tdb_seconds(),
                earth_j2: self.j2,
                solar_radiation_pressure: self.srp,
            }));
        }
        if self.epoch.is_some() || self.j2 || self.srp {
            bail!("--epoch, --j2 and --srp are DE421 options: drop them or use --scan-model de421");
        }
        Ok(proto::TargetSpec::Scan(proto::ScanSpec {
            llo_altitude_km: self.llo_altitude_km,
            node_longitudes,
            inclinations,
            free_return: match self.scan_free_return.unwrap_or(ScanFreeReturnArg::Fixed) {
                ScanFreeReturnArg::Fixed => proto::ScanFreeReturn::Fixed,
                ScanFreeReturnArg::General => proto::ScanFreeReturn::General,
            },
        }))
    }

    fn flyby_spec(&self) -> proto::FlybySpec {
        proto::FlybySpec {
            altitude_km: self.flyby_altitude_km,
            latitude_deg: self.flyby_latitude_deg,
            azimuth_deg: self.flyby_azimuth_deg,
        }
    }

    fn tli_spec(&self) -> proto::EntrySpec {
        proto::EntrySpec { altitude_km: self.tli_altitude_km, flight_path_angle_deg: self.tli_fpa_deg }
    }

    fn eei_spec(&self) -> proto::EntrySpec {
        proto::EntrySpec { altitude_km: self.eei_altitude_km, flight_path_angle_deg: self.eei_fpa_deg }
    }

    fn loi_spec(&self) -> Result<proto::TargetSpec> {
        if self.rp_km.is_some() || self.lat_deg.is_some() || self.inc_deg.is_some() || self.altitude_km.is_some() {
            bail!(
                "--rp-km, --lat-deg, --inc-deg and --altitude-km are TLI targets: an LOI takes --node-deg, --inclination-deg, --llo-altitude-km"
            );
        }
        let model = match self.loi_model {
            LoiModelArg::Crtbp => {
                if self.epoch.is_some() || self.j2 || self.srp || self.finite_burns || self.steered_burns.is_some() {
                    bail!(
                        "--epoch, --j2, --srp, --finite-burns and --steered-burns are DE421 options: drop them or use \
                         --loi-model de421"
                    );
                }
                proto::LoiModel::Crtbp
            }
            LoiModelArg::De421 => proto::LoiModel::De421 {
                free_return_epoch_tdb_s: parse_epoch(self.epoch.as_deref().unwrap_or(SEED_FREE_RETURN_EPOCH))?
                    .tdb_seconds(),
                earth_j2: self.j2,
                solar_radiation_pressure: self.srp,
            },
        };
        let llo = proto::LloSpec {
            altitude_km: self.llo_altitude_km,
            node_longitude_deg: self.node_deg,
            inclination_deg: self.inclination_deg,
        };
        let engine = proto::FiniteBurnSpec {
            thrust_n: self.thrust_n,
            specific_impulse_s: self.isp_s,
            delivered_mass_kg: self.delivered_mass_kg,
        };
        if let (Some(steered), proto::LoiModel::De421 { free_return_epoch_tdb_s, earth_j2, solar_radiation_pressure }) =
            (self.steered_burns, &model)
        {
            if self.finite_burns {
                bail!("--steered-burns optimises the finite burns of the conversion itself: drop --finite-burns");
            }
            return Ok(proto::TargetSpec::SteeredLoi(proto::SteeredLoiSpec {
                llo,
                free_return_epoch_tdb_s: *free_return_epoch_tdb_s,
                earth_j2: *earth_j2,
                solar_radiation_pressure: *solar_radiation_pressure,
                engine,
                lunar_burns: match steered {
                    SteeredBurnsArg::Three => proto::LunarBurnCount::Three,
                    SteeredBurnsArg::One => proto::LunarBurnCount::One,
                },
            }));
        }
        Ok(proto::TargetSpec::Loi(proto::LoiSpec { llo, model, finite_burns: self.finite_burns.then_some(engine) }))
    }
}

/// "FIRST:STEP:COUNT" (deg, deg, values).
fn grid_axis(text: &str, flag: &str) -> Result<proto::GridAxis> {
    let parts: Vec<&str> = text.split(':').collect();
    let [first, step, count] = parts.as_slice() else {
        bail!("{flag} {text:?}: expected FIRST:STEP:COUNT, e.g. 0:10:36");
    };
    Ok(proto::GridAxis {
        first_deg: first.trim().parse().with_context(|| format!("{flag}: FIRST {first:?}"))?,
        step_deg: step.trim().parse().with_context(|| format!("{flag}: STEP {step:?}"))?,
        count: count.trim().parse().with_context(|| format!("{flag}: COUNT {count:?}"))?,
    })
}

/// Seed-001 §6.1.3's free-return epoch, the default of `--kind loi --loi-model de421`.
const SEED_FREE_RETURN_EPOCH: &str = "2024-12-31T06:00:00 TDB";

fn header(sequence: u64) -> proto::Header {
    proto::Header {
        proto_version: proto::PROTO_VERSION,
        sequence,
        stamp_ns: lunar_targeting::service::clock::wall_now_ns(),
        source: format!("lunar-target-{}", std::process::id()),
    }
}

fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().context("async runtime")
}

/// Exit status: 0 succeeded, 1 failed (aborted, canceled, timed out), 2 rejected.
pub fn run_request(a: RequestArgs) -> Result<std::process::ExitCode> {
    let request = proto::TargetRequest {
        header: header(0),
        request_id: a.id.clone().unwrap_or_else(|| {
            format!("req-{}-{}", std::process::id(), lunar_targeting::service::clock::wall_now_ns() / 1_000_000)
        }),
        vehicle: a.vehicle.clone(),
        deadline_ns: a.deadline_ns,
        spec: a.spec()?,
    };
    let verify_key = match &a.verify_key {
        Some(hex) => Some(
            lunar_targeting::service::signing::unhex::<32>(hex.trim())
                .map_err(|e| anyhow::anyhow!("--verify-key: {e}"))?,
        ),
        None => None,
    };
    let rt = runtime()?;
    let exchange = rt.block_on(async {
        let mut client = a.bus.client().await?;
        client.verify_key = verify_key;
        let mut progress = |u: Update<'_>| {
            if a.json {
                return;
            }
            let _ = match u {
                Update::Telemetry(t) => writeln!(
                    std::io::stderr(),
                    "  iteration {:>3}: |F| = {:.3e}  tolerance ratio {:.2e}  step {:.2e}  {} evaluations",
                    t.iteration,
                    t.residual_norm,
                    t.tolerance_ratio,
                    t.step_norm,
                    t.function_evaluations
                ),
                Update::Cell(c) => writeln!(
                    std::io::stderr(),
                    "  cell {:>4}/{}: (Ω, i) = ({}°, {}°)  {}",
                    c.cell_index + 1,
                    c.cell_count,
                    c.node_longitude_deg,
                    c.inclination_deg,
                    match (c.total_dv_km_s, &c.failure) {
                        (Some(dv), _) => format!("Σ|ΔV| {:.3} m/s", dv * 1e3),
                        (None, Some(why)) => format!("failed: {why}"),
                        (None, None) => "failed".to_string(),
                    }
                ),
                Update::MapCell(c) => writeln!(
                    std::io::stderr(),
                    "  cell {:>4}/{}: (φ, θ) = ({}°, {}°)  {}",
                    c.cell_index + 1,
                    c.cell_count,
                    c.latitude_deg,
                    c.azimuth_deg,
                    crate::request_print::map_cell_text(&c.cell)
                ),
            };
        };
        let ex = client.request(&request, a.bus.timeout(), &mut progress).await;
        let _ = client.session.close().await;
        Ok::<_, anyhow::Error>(ex?)
    })?;
    crate::request_print::print_exchange(&request, &exchange, a.json)?;
    Ok(exit_code(&exchange))
}

fn exit_code(ex: &Exchange) -> std::process::ExitCode {
    if matches!(ex.verified, Some(Err(_))) {
        std::process::ExitCode::from(3)
    } else if !ex.accepted() {
        std::process::ExitCode::from(2)
    } else if ex.succeeded() {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    }
}

#[derive(Args)]
pub struct NavArgs {
    #[command(flatten)]
    bus: BusArgs,
    #[arg(long, default_value = "sc1")]
    vehicle: String,
    #[arg(long)]
    epoch: String,
    /// "x,y,z", km.
    #[arg(long, allow_hyphen_values = true)]
    position: String,
    /// "vx,vy,vz", km/s.
    #[arg(long, allow_hyphen_values = true)]
    velocity: String,
    /// Centre of the ICRF state.
    #[arg(long, value_enum, default_value_t = CentreArg::Earth)]
    centre: CentreArg,
}

pub fn run_nav(a: NavArgs) -> Result<std::process::ExitCode> {
    let r = parse_vec3(&a.position, "--position")?;
    let v = parse_vec3(&a.velocity, "--velocity")?;
    let nav = proto::NavState {
        header: header(0),
        vehicle: a.vehicle.clone(),
        epoch_tdb_s: parse_epoch(&a.epoch)?.tdb_seconds(),
        frame: match a.centre {
            CentreArg::Earth => proto::StateFrame::IcrfEarth,
            CentreArg::Moon => proto::StateFrame::IcrfMoon,
        },
        position_km: [r.x, r.y, r.z],
        velocity_km_s: [v.x, v.y, v.z],
    };
    runtime()?.block_on(async {
        let client = a.bus.client().await?;
        client.publish_nav(nav, a.bus.timeout()).await?;
        let _ = client.session.close().await;
        Ok::<_, anyhow::Error>(())
    })?;
    println!("nav state of {} published", a.vehicle);
    Ok(std::process::ExitCode::SUCCESS)
}

#[derive(Args)]
pub struct CancelArgs {
    #[command(flatten)]
    bus: BusArgs,
    /// The request to cancel.
    id: String,
}

pub fn run_cancel(a: CancelArgs) -> Result<std::process::ExitCode> {
    runtime()?.block_on(async {
        let client = a.bus.client().await?;
        client
            .publish_cancel(proto::CancelRequest { header: header(0), request_id: a.id.clone() }, a.bus.timeout())
            .await?;
        let _ = client.session.close().await;
        Ok::<_, anyhow::Error>(())
    })?;
    println!("cancel of {} published", a.id);
    Ok(std::process::ExitCode::SUCCESS)
}
