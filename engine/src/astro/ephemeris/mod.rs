//! Ephemerides behind one trait: JPL DE kernels (SPK + binary PCK type 2), an analytic
//! low-precision Moon/Sun series, and the circular Earth–Moon model of the CRTBP.
//!
//! Every query outside a model's coverage is an error, never an extrapolation.

pub mod analytic;
pub mod chebyshev;
pub mod circular;
pub mod daf;
pub mod kernels;
pub mod subset;
pub mod text_kernel;

use crate::astro::{Body, EpochTdb, StateVector};
use nalgebra::{Matrix3, Vector3};

pub use analytic::AnalyticMoonSun;
pub use circular::CircularEarthMoon;
pub use kernels::KernelSet;

#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EphemerisError {
    #[error(
        "epoch {epoch} (TDB s {tdb_s}) is outside the coverage of {body} in {model}: {start_s} .. {end_s} TDB s past J2000"
    )]
    OutOfCoverage { model: String, body: String, tdb_s: f64, epoch: String, start_s: f64, end_s: f64 },
    #[error("{body} is not in the {model} ephemeris")]
    BodyNotInModel { model: String, body: String },
    #[error("the {model} ephemeris has no lunar orientation data")]
    NoLunarOrientation { model: String },
    #[error("epoch is not finite")]
    NonFiniteEpoch,
    #[error(transparent)]
    Kernel(#[from] daf::DafError),
    #[error(transparent)]
    TextKernel(#[from] text_kernel::TextKernelError),
}

/// Coverage of a model, TDB seconds past J2000 (inclusive).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Coverage {
    pub start_s: f64,
    pub end_s: f64,
}

/// Positions and velocities of the bodies, ICRF axes.
pub trait Ephemeris: Send + Sync {
    fn name(&self) -> &str;

    /// The span over which every body of the model can be queried.
    fn coverage(&self) -> Coverage;

    /// State of `target` relative to `center`, ICRF axes, km and km/s.
    fn state(&self, target: Body, center: Body, t: EpochTdb) -> Result<StateVector, EphemerisError>;

    /// Geocentric Moon and Sun positions (km): the hot path of Earth-centred force models.
    fn geocentric_moon_sun(&self, t: EpochTdb) -> Result<(Vector3<f64>, Vector3<f64>), EphemerisError> {
        let moon = self.state(Body::Moon, Body::Earth, t)?.position_km;
        let sun = self.state(Body::Sun, Body::Earth, t)?.position_km;
        Ok((moon, sun))
    }

    /// Geocentric Moon state (km, km/s): the hot path of perilune events.
    fn geocentric_moon_state(&self, t: EpochTdb) -> Result<StateVector, EphemerisError> {
        self.state(Body::Moon, Body::Earth, t)
    }

    /// Geocentric Moon position only (km).
    fn geocentric_moon(&self, t: EpochTdb) -> Result<Vector3<f64>, EphemerisError> {
        Ok(self.state(Body::Moon, Body::Earth, t)?.position_km)
    }

    /// Rotation taking ICRF components to Moon principal-axis (PA) components, if the model
    /// carries lunar librations.
    fn icrf_to_moon_pa(&self, _t: EpochTdb) -> Result<Matrix3<f64>, EphemerisError> {
        Err(EphemerisError::NoLunarOrientation { model: self.name().to_string() })
    }

    /// Constant rotation taking Moon PA components to Moon mean-Earth (ME) components, if known.
    fn moon_pa_to_me(&self) -> Option<Matrix3<f64>> {
        None
    }
}
