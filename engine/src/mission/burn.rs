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

/// Standard gravity, for Isp → exhaust speed (seed-001 §6.2, NIST SP-330), km/s².
pub const STANDARD_GRAVITY_KM_S2: f64 = 9.806_65e-3;

/// A constant-thrust engine.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Engine {
    pub thrust_n: f64,
    pub specific_impulse_s: f64,
}

impl Engine {
    /// Seed-001 §6.2: 35 kN (Orion-class), Isp 320 s.
    pub const SEED001: Engine = Engine { thrust_n: 35_000.0, specific_impulse_s: 320.0 };

    /// c = Isp g₀ (3.138128 km/s for the seed's engine).
    pub fn exhaust_speed_km_s(&self) -> f64 {
        self.specific_impulse_s * STANDARD_GRAVITY_KM_S2
    }

    /// ṁ = T/c (11.1531 kg/s for the seed's engine).
    pub fn mass_flow_kg_s(&self) -> f64 {
        self.thrust_n / (self.exhaust_speed_km_s() * 1e3)
    }

    /// The ideal rocket equation (App. E): the propellant that gives Δv and leaves
    /// `final_mass_kg`, m_f (e^{Δv/c} − 1).
    pub fn rocket_equation_propellant_kg(&self, dv_km_s: f64, final_mass_kg: f64) -> f64 {
        final_mass_kg * (dv_km_s / self.exhaust_speed_km_s()).exp_m1()
    }

    /// Eq. (6.30): the burn time for Δv ending at `post_burn_mass_kg`, (c/T) m_B (e^{Δv/c} − 1).
    pub fn burn_time_s(&self, dv_km_s: f64, post_burn_mass_kg: f64) -> f64 {
        self.rocket_equation_propellant_kg(dv_km_s, post_burn_mass_kg) / self.mass_flow_kg_s()
    }
}

/// How a finite burn points its thrust. One law today; the optimal-control burns of seed-001
/// §6.3 (thrust along −λ_v, the primer vector) will be another variant, so a plan that carries
/// a [`FiniteBurn`] need not change.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "law")]
pub enum Steering {
    /// Eqs. (6.35)–(6.37): right ascension α and declination β in the burn's frame, each
    /// changing at a constant rate from the burn's start.
    Linear {
        right_ascension_rad: f64,
        declination_rad: f64,
        right_ascension_rate_rad_s: f64,
        declination_rate_rad_s: f64,
    },
}

impl Steering {
    /// û = (cos α cos β, sin α cos β, sin β) at `t_s` after the burn's start (Eq. 6.37).
    pub fn direction(&self, t_s: f64) -> Vector3<f64> {
        match *self {
            Steering::Linear {
                right_ascension_rad,
                declination_rad,
                right_ascension_rate_rad_s,
                declination_rate_rad_s,
            } => {
                let (sa, ca) = (right_ascension_rad + right_ascension_rate_rad_s * t_s).sin_cos();
                let (sb, cb) = (declination_rad + declination_rate_rad_s * t_s).sin_cos();
                Vector3::new(ca * cb, sa * cb, sb)
            }
        }
    }

    /// The linear law from [α, β, α̇, β̇] (rad, rad/s).
    pub fn linear(q: [f64; 4]) -> Self {
        Steering::Linear {
            right_ascension_rad: q[0],
            declination_rad: q[1],
            right_ascension_rate_rad_s: q[2],
            declination_rate_rad_s: q[3],
        }
    }

    /// [α, β, α̇, β̇] (rad, rad/s) of a linear law.
    pub fn linear_parameters(&self) -> [f64; 4] {
        match *self {
            Steering::Linear {
                right_ascension_rad,
                declination_rad,
                right_ascension_rate_rad_s,
                declination_rate_rad_s,
            } => [right_ascension_rad, declination_rad, right_ascension_rate_rad_s, declination_rate_rad_s],
        }
    }

    /// A linear law held along `direction` (no rates).
    pub fn fixed_along(direction: &Vector3<f64>) -> Self {
        let d = direction.normalize();
        Steering::Linear {
            right_ascension_rad: d.y.atan2(d.x),
            declination_rad: d.z.clamp(-1.0, 1.0).asin(),
            right_ascension_rate_rad_s: 0.0,
            declination_rate_rad_s: 0.0,
        }
    }
}

/// A finite burn as a plan carries it: when it starts and how long it runs, where it points and
/// how that changes, the engine, and the mass before and after.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FiniteBurn {
    pub label: String,
    pub start_epoch: EpochTdb,
    pub duration_s: f64,
    pub engine: Engine,
    /// In the axes of `frame` (ICRF axes for every burn today).
    pub steering: Steering,
    pub frame: crate::astro::frames::Frame,
    /// The body the burn's trajectory is integrated about.
    pub centre: crate::astro::forces::Centre,
    pub mass_before_kg: f64,
    pub mass_after_kg: f64,
}

impl FiniteBurn {
    pub fn propellant_kg(&self) -> f64 {
        self.mass_before_kg - self.mass_after_kg
    }

    /// The thrust's own velocity change over the burn, ∫₀^d (T/m(t)) û(t) dt with gravity left
    /// out, in the burn's axes: what an impulse standing in for the burn would be. Held along
    /// one direction it is c ln(m₀/m_f) û, the rocket equation. Gauss–Legendre, 5 points on each
    /// of 16 panels: the integrand is smooth and turns slowly (a few degrees over a burn).
    pub fn thrust_dv_km_s(&self) -> Vector3<f64> {
        const NODES: [f64; 5] =
            [0.0, -0.538_469_310_105_683_1, 0.538_469_310_105_683_1, -0.906_179_845_938_664, 0.906_179_845_938_664];
        const WEIGHTS: [f64; 5] = [
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
            0.236_926_885_056_189_1,
        ];
        const PANELS: usize = 16;
        let panel_s = self.duration_s / PANELS as f64;
        let flow_kg_s = self.engine.mass_flow_kg_s();
        let mut dv = Vector3::zeros();
        for k in 0..PANELS {
            let mid_s = (k as f64 + 0.5) * panel_s;
            for (x, w) in NODES.iter().zip(WEIGHTS) {
                let t_s = mid_s + 0.5 * panel_s * x;
                let mass_kg = self.mass_before_kg - flow_kg_s * t_s;
                dv += self.steering.direction(t_s) * (w * 0.5 * panel_s * self.engine.thrust_n / mass_kg / 1e3);
            }
        }
        dv
    }
}

/// A constant-thrust arc: `gravity` plus (T/m(t)) û(t), the mass falling linearly from
/// `start_mass_kg` at `start_epoch_s` (Eqs. 6.35–6.37 with the mass and steering states
/// integrated in closed form).
pub struct ThrustArc<'a> {
    pub gravity: &'a dyn crate::astro::forces::Dynamics,
    pub engine: Engine,
    pub steering: Steering,
    pub start_epoch_s: f64,
    pub start_mass_kg: f64,
}

impl ThrustArc<'_> {
    fn thrust_acceleration_km_s2(&self, t_s: f64) -> Vector3<f64> {
        let dt = t_s - self.start_epoch_s;
        let mass_kg = self.start_mass_kg - self.engine.mass_flow_kg_s() * dt;
        self.steering.direction(dt) * (self.engine.thrust_n / mass_kg / 1e3)
    }
}

impl crate::astro::forces::Dynamics for ThrustArc<'_> {
    fn acceleration(
        &self,
        t_s: f64,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Result<Vector3<f64>, crate::astro::forces::DynamicsError> {
        Ok(self.gravity.acceleration(t_s, r, v)? + self.thrust_acceleration_km_s2(t_s))
    }
    fn acceleration_jacobian(
        &self,
        t_s: f64,
        r: &Vector3<f64>,
        v: &Vector3<f64>,
    ) -> Result<crate::astro::forces::AccelerationJacobian, crate::astro::forces::DynamicsError> {
        let mut j = self.gravity.acceleration_jacobian(t_s, r, v)?;
        j.acceleration_km_s2 += self.thrust_acceleration_km_s2(t_s);
        Ok(j)
    }
    fn central_gm_km3_s2(&self) -> f64 {
        self.gravity.central_gm_km3_s2()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::astro::forces::Centre;
    use crate::astro::frames::Frame;

    fn burn(steering: Steering) -> FiniteBurn {
        let engine = Engine::SEED001;
        let duration_s = 600.0;
        let mass_before_kg = 27_000.0;
        FiniteBurn {
            label: "LOI-3".into(),
            start_epoch: EpochTdb::from_tdb_seconds(7.9e8).unwrap(),
            duration_s,
            engine,
            steering,
            frame: Frame::Icrf,
            centre: Centre::Moon,
            mass_before_kg,
            mass_after_kg: mass_before_kg - engine.mass_flow_kg_s() * duration_s,
        }
    }

    /// Held along one direction, the thrust's ΔV is the rocket equation's c ln(m₀/m_f)
    /// (App. E), to 1e-13 relative.
    #[test]
    fn a_fixed_direction_burn_gives_the_rocket_equation() {
        let b = burn(Steering::fixed_along(&Vector3::new(1.0, -2.0, 0.5)));
        let rocket_km_s = b.engine.exhaust_speed_km_s() * (b.mass_before_kg / b.mass_after_kg).ln();
        let dv = b.thrust_dv_km_s();
        assert!((dv.norm() - rocket_km_s).abs() < 1e-13 * rocket_km_s, "{} vs {rocket_km_s}", dv.norm());
        assert!((dv.normalize() - Vector3::new(1.0, -2.0, 0.5).normalize()).norm() < 1e-14);
    }

    /// A turning burn (10× the steered optimum's 0.036 °/s): the quadrature against a
    /// 200000-step midpoint sum of the same integrand, to 1e-9 km/s (the midpoint rule's own
    /// error is about 1e-11 here).
    #[test]
    fn a_turning_burn_integrates_its_direction() {
        let b = burn(Steering::linear([0.3, -0.2, 0.36f64.to_radians(), -0.1f64.to_radians()]));
        let n = 200_000;
        let h = b.duration_s / n as f64;
        let mut midpoint = Vector3::zeros();
        for k in 0..n {
            let t = (k as f64 + 0.5) * h;
            let m = b.mass_before_kg - b.engine.mass_flow_kg_s() * t;
            midpoint += b.steering.direction(t) * (h * b.engine.thrust_n / m / 1e3);
        }
        let dv = b.thrust_dv_km_s();
        assert!((dv - midpoint).norm() < 1e-9, "{dv} vs {midpoint}");
        let rocket_km_s = b.engine.exhaust_speed_km_s() * (b.mass_before_kg / b.mass_after_kg).ln();
        assert!(dv.norm() < rocket_km_s, "turning costs: {} < {rocket_km_s}", dv.norm());
    }
}
