//! Cartesian state vectors.

use nalgebra::{SVector, Vector3};
use serde::{Deserialize, Serialize};

/// Position and velocity, km and km/s. The frame and centre are the caller's to know; functions
/// that return one say which.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateVector {
    pub position_km: Vector3<f64>,
    pub velocity_km_s: Vector3<f64>,
}

impl StateVector {
    pub fn new(position_km: Vector3<f64>, velocity_km_s: Vector3<f64>) -> Self {
        Self { position_km, velocity_km_s }
    }

    pub fn from_array(y: &[f64; 6]) -> Self {
        Self { position_km: Vector3::new(y[0], y[1], y[2]), velocity_km_s: Vector3::new(y[3], y[4], y[5]) }
    }

    pub fn to_vector6(&self) -> SVector<f64, 6> {
        let p = &self.position_km;
        let v = &self.velocity_km_s;
        SVector::<f64, 6>::from([p.x, p.y, p.z, v.x, v.y, v.z])
    }

    pub fn from_slice(y: &[f64]) -> Self {
        Self { position_km: Vector3::new(y[0], y[1], y[2]), velocity_km_s: Vector3::new(y[3], y[4], y[5]) }
    }

    pub fn is_finite(&self) -> bool {
        self.position_km.iter().chain(self.velocity_km_s.iter()).all(|x| x.is_finite())
    }
}

impl std::ops::Sub for StateVector {
    type Output = StateVector;
    fn sub(self, rhs: StateVector) -> StateVector {
        StateVector::new(self.position_km - rhs.position_km, self.velocity_km_s - rhs.velocity_km_s)
    }
}

impl std::ops::Add for StateVector {
    type Output = StateVector;
    fn add(self, rhs: StateVector) -> StateVector {
        StateVector::new(self.position_km + rhs.position_km, self.velocity_km_s + rhs.velocity_km_s)
    }
}
