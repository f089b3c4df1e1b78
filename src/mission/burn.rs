//! Impulsive burns: what every targeting problem answers with.

use crate::astro::frames::icrf_to_vnc;
use crate::astro::{EpochTdb, StateVector};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A burn: ignition epoch and the impulsive ΔV, Earth-centred ICRF.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ImpulsiveBurn {
    pub ignition_epoch: EpochTdb,
    pub pre_burn_state: StateVector,
    pub dv_icrf_km_s: Vector3<f64>,
    /// [V, N, C] components (see [`icrf_to_vnc`]).
    pub dv_vnc_km_s: Vector3<f64>,
}

impl ImpulsiveBurn {
    pub fn post_burn_state(&self) -> StateVector {
        StateVector::new(self.pre_burn_state.position_km, self.pre_burn_state.velocity_km_s + self.dv_icrf_km_s)
    }

    pub fn from_icrf(ignition_epoch: EpochTdb, pre_burn_state: StateVector, dv_icrf_km_s: Vector3<f64>) -> Self {
        let dv_vnc_km_s = icrf_to_vnc(&pre_burn_state) * dv_icrf_km_s;
        Self { ignition_epoch, pre_burn_state, dv_icrf_km_s, dv_vnc_km_s }
    }
}
