//! Options shared by the subcommands.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::ephemeris::{AnalyticMoonSun, CircularEarthMoon, Ephemeris, KernelSet};
use lunar_targeting::mission::loi::ephemeris::LunarBurns;
use lunar_targeting::{FlybyBranch, ForceModel};
use nalgebra::Vector3;
use serde_json::{Value, json};
use std::path::PathBuf;
use std::sync::Arc;

/// `--model` of the commands that fly the ephemeris force model.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum ForceModelArg {
    /// Earth, Moon, Sun point masses.
    PointMass,
    /// Point masses plus Earth J2–J4 (EGM96).
    J2j4,
}

impl From<ForceModelArg> for ForceModel {
    fn from(m: ForceModelArg) -> Self {
        match m {
            ForceModelArg::PointMass => ForceModel::PointMass,
            ForceModelArg::J2j4 => ForceModel::PointMassJ2J4,
        }
    }
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum BranchArg {
    Front,
    Back,
}

impl From<BranchArg> for FlybyBranch {
    fn from(b: BranchArg) -> Self {
        match b {
            BranchArg::Front => FlybyBranch::FrontSide,
            BranchArg::Back => FlybyBranch::BackSide,
        }
    }
}

/// The body a state is relative to.
#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum CentreArg {
    Earth,
    Moon,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum EphemerisModel {
    /// JPL DE421 (embedded 2000–2050 subset unless --spk is given).
    De421,
    /// Montenbruck & Gill low-precision Moon/Sun series.
    Analytic,
    /// Circular Earth–Moon model of the CRTBP (no Sun).
    Circular,
}

#[derive(Args, Clone, Debug)]
pub struct EphemerisArgs {
    #[arg(long, value_enum, default_value_t = EphemerisModel::De421)]
    pub ephemeris: EphemerisModel,
    /// A type-2 SPK to use instead of the embedded DE421 subset.
    #[arg(long)]
    pub spk: Option<PathBuf>,
    /// A binary PCK with lunar PA librations (used with --spk).
    #[arg(long)]
    pub pck: Option<PathBuf>,
    /// A frame kernel defining the lunar ME frame relative to PA (used with --pck).
    #[arg(long)]
    pub frame_kernel: Option<PathBuf>,
}

impl EphemerisArgs {
    pub fn load(&self) -> Result<Arc<dyn Ephemeris>> {
        Ok(match self.ephemeris {
            EphemerisModel::De421 => match &self.spk {
                Some(spk) => Arc::new(
                    KernelSet::load(spk, self.pck.as_deref(), self.frame_kernel.as_deref())
                        .with_context(|| format!("loading {}", spk.display()))?,
                ),
                None => KernelSet::embedded_de421(),
            },
            EphemerisModel::Analytic => Arc::new(AnalyticMoonSun),
            EphemerisModel::Circular => Arc::new(CircularEarthMoon::default()),
        })
    }
}

/// A date with its time scale, or a plain number: TDB seconds past J2000.
pub fn parse_epoch(text: &str) -> Result<EpochTdb> {
    if let Ok(seconds) = text.trim().parse::<f64>() {
        return EpochTdb::from_tdb_seconds(seconds).with_context(|| format!("epoch {text:?} (TDB seconds past J2000)"));
    }
    EpochTdb::parse(text).with_context(|| format!("epoch {text:?}"))
}

pub fn parse_vec3(text: &str, what: &str) -> Result<Vector3<f64>> {
    let parts: Vec<f64> = text
        .split(',')
        .map(|p| p.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .with_context(|| format!("{what}: expected three comma-separated numbers, got {text:?}"))?;
    if parts.len() != 3 || parts.iter().any(|x| !x.is_finite()) {
        anyhow::bail!("{what}: expected three finite numbers, got {text:?}");
    }
    Ok(Vector3::new(parts[0], parts[1], parts[2]))
}

pub fn epoch_json(t: EpochTdb) -> Value {
    json!({ "tdb_iso": t.iso_tdb(), "utc_iso": t.iso_utc(), "tdb_s_past_j2000": t.tdb_seconds() })
}

pub fn vec_json(v: &Vector3<f64>) -> Value {
    json!([v.x, v.y, v.z])
}

/// `--steered-burns`: the lunar burns of a steered finite-burn LOI (seed-001 §6.2.2, §6.2.5).
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum SteeredBurnsArg {
    /// LOI-0 … LOI-3.
    Three,
    /// LOI-0 and one lunar burn.
    One,
}

impl SteeredBurnsArg {
    pub fn lunar_burns(self) -> LunarBurns {
        match self {
            SteeredBurnsArg::Three => LunarBurns::Three,
            SteeredBurnsArg::One => LunarBurns::One,
        }
    }
}
