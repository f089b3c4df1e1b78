//! Astrodynamics foundations: time, bodies and constants, ephemerides, frames, force models.
//!
//! Units everywhere in the engine: km, km/s, s; epochs are TDB seconds past J2000.

pub mod body;
pub mod conic;
pub mod constants;
pub mod dual;
pub mod ephemeris;
pub mod forces;
pub mod frames;
pub mod state;
pub mod time;

pub use body::Body;
pub use state::StateVector;
pub use time::EpochTdb;
