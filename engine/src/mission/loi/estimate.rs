//! The two-body three-burn LOI estimate of seed-001 §5.1 (Eqs. 5.1–5.64) and its patch
//! mismatch in the CRTBP (Table 5.2's initial column).
//!
//! The free return is flown in the CRTBP from TLI to the lunar sphere of influence; from there
//! the Earth is ignored and the Moon held still. The incoming hyperbola 𝒪⁰ is captured at the
//! line where its plane meets the LLO plane (LOI-1, into the ellipse 𝒪¹ with apolune r_a1 and
//! its perilune there), the plane is changed at apolune (LOI-2, into 𝒪² whose perilune is the LLO
//! radius), and the orbit is circularised at perilune (LOI-3). LOI-0 is zero in the estimate.

use super::{LoiError, LunarOrbit};
use crate::astro::StateVector;
use crate::astro::forces::Crtbp;
use crate::mission::free_return::{CrtbpModel, FreeReturn};
use crate::propagate::events::{MoonDistance, MoonLocation};
use crate::propagate::{Crossing, EventFunction, propagate_state};
use nalgebra::Vector3;
use serde::Serialize;
use std::f64::consts::PI;

/// One impulsive LOI maneuver.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LoiBurn {
    /// "LOI-0" … "LOI-3".
    pub label: &'static str,
    /// Time from the LLO epoch (the LLO ascending-node passage), negative before it.
    pub time_from_llo_epoch_s: f64,
    /// Moon-centred position at the burn, rotating axes.
    pub position_km: Vector3<f64>,
    /// ΔV in the rotating axes (an impulse is the same vector in the rotating and the
    /// instantaneously aligned inertial frame).
    pub dv_km_s: Vector3<f64>,
}

impl LoiBurn {
    /// ΔV in the axes of the Earth–Moon inertial frame that coincides with the rotating one at
    /// the LLO epoch: the rotating axes at time t have turned by ωt about ẑ since then.
    pub fn dv_inertial_km_s(&self, omega_rad_s: f64) -> Vector3<f64> {
        let (s, c) = (omega_rad_s * self.time_from_llo_epoch_s).sin_cos();
        let v = self.dv_km_s;
        Vector3::new(c * v.x - s * v.y, s * v.x + c * v.y, v.z)
    }
}

/// The two-body estimate: the burn plan, its cost and the SOI entry it starts from.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TwoBodyEstimate {
    pub llo: LunarOrbit,
    /// r_a1, the apolune radius of the capture ellipse 𝒪¹ (seed: 10000 km).
    pub capture_apolune_radius_km: f64,
    /// t_R: TLI to LOI-0 (here the SOI entry).
    pub tli_to_loi0_s: f64,
    /// The free return at SOI entry, barycentric rotating frame.
    pub soi_entry_rotating: StateVector,
    /// The same state Moon-centred, with the Moon-relative inertial velocity v_rot + ω × r_MP.
    pub soi_entry_moon_inertial: StateVector,
    /// e₀ of the incoming hyperbola and the true anomaly of LOI-1 on it.
    pub incoming_eccentricity: f64,
    pub loi1_true_anomaly_deg: f64,
    /// LOI-0 (zero), LOI-1, LOI-2, LOI-3.
    pub burns: [LoiBurn; 4],
    /// Σ|Δv_i| (km/s), the cost of Eq. (5.65).
    pub total_dv_km_s: f64,
}

/// The lunar sphere of influence of §5.1: r_EM (μ_M/μ_E)^(2/5) (oracle 2: 66167.8 km).
pub fn sphere_of_influence_km(crtbp: &Crtbp) -> f64 {
    crtbp.distance_km * (crtbp.gm_moon_km3_s2 / crtbp.gm_earth_km3_s2).powf(0.4)
}

/// Hyperbolic anomaly of true anomaly ν, with ν's sign (Eqs. 5.15–5.16).
fn hyperbolic_anomaly(e: f64, nu: f64) -> f64 {
    nu.signum() * ((e + nu.cos()) / (1.0 + e * nu.cos())).max(1.0).acosh()
}

/// The seed's sign function, with sign(0) = +1 so that a tie picks a definite branch.
fn sign(x: f64) -> f64 {
    if x < 0.0 { -1.0 } else { 1.0 }
}

/// The two-body estimate from a CRTBP free return (Eqs. 5.1–5.64).
///
/// Choices where the text is silent (docs/seed-notes.md): p̂₀ is the osculating eccentricity
/// vector's direction (the literal Eq. 5.11 is 0.12° off and does not reproduce Table 5.1);
/// the SOI state uses the Moon-relative inertial velocity (reading A3). The LLO epoch is the
/// first ascending-node passage *after* LOI-3, so when LOI-3 falls on the node itself (as it
/// does for a planar free return, whose plane meets the LLO's along the LLO's node line) the
/// epoch is one revolution later: Table 5.1's t₃ = −7072 s = −P_LLO.
pub fn two_body_estimate(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    llo: &LunarOrbit,
    capture_apolune_radius_km: f64,
) -> Result<TwoBodyEstimate, LoiError> {
    llo.validate()?;
    let mu = model.crtbp.gm_moon_km3_s2;
    let r_llo = llo.radius_km(model.moon_radius_km);
    if !(capture_apolune_radius_km.is_finite() && capture_apolune_radius_km > r_llo) {
        return Err(LoiError::InvalidInput {
            field: "capture_apolune_radius_km",
            reason: format!("{capture_apolune_radius_km} km: must exceed the LLO radius {r_llo} km"),
        });
    }

    // 1. The free return from TLI to the sphere of influence (root-found on the crossing).
    let soi_km = sphere_of_influence_km(&model.crtbp);
    let mut entry = MoonDistance {
        moon: MoonLocation::Fixed(model.crtbp.moon_position_km()),
        radius_km: soi_km,
        direction: Crossing::Falling,
        terminal: true,
        label: "sphere of influence".into(),
    };
    let mut events: [&mut dyn EventFunction; 1] = [&mut entry];
    let t_tli = free_return.tli.time_s;
    let sol = propagate_state(
        &model.crtbp,
        t_tli,
        &free_return.tli.state.to_vector6(),
        t_tli + free_return.round_trip_s(),
        &model.integrator,
        &mut events,
    )?;
    if sol.stopped_by_event.is_none() {
        return Err(LoiError::NoSphereOfInfluence { radius_km: soi_km });
    }
    let soi_entry_rotating = StateVector::from_slice(sol.y.as_slice());

    // 2. Moon-centred, with the inertial velocity (Eqs. 5.1–5.10).
    let omega = Vector3::new(0.0, 0.0, model.crtbp.omega_rad_s());
    let r_inf = soi_entry_rotating.position_km - model.crtbp.moon_position_km();
    let v_inf = soi_entry_rotating.velocity_km_s + omega.cross(&r_inf);
    let h_vec = r_inf.cross(&v_inf);
    let h_inf = h_vec.normalize(); // Eq. (5.1)
    let e_vec = v_inf.cross(&h_vec) / mu - r_inf.normalize(); // Eq. (5.10)
    let e0 = e_vec.norm();
    if !(e0 > 1.0) {
        return Err(LoiError::Geometry(format!(
            "the arc inside the sphere of influence is not hyperbolic (e = {e0:.4})"
        )));
    }
    let p0_hat = e_vec / e0;
    let q0_hat = h_inf.cross(&p0_hat); // Eq. (5.22)
    let a0 = -0.5 * mu / (0.5 * v_inf.norm_squared() - mu / r_inf.norm()); // Eq. (5.24)
    let p0 = a0 * (1.0 - e0 * e0); // Eq. (5.25)

    // 3. LOI-1 where 𝒪⁰ meets the LLO plane, on the periapsis side (Eqs. 5.12–5.20).
    let h3 = llo.normal();
    let node = h3.cross(&h_inf);
    let p1_hat = if node.norm() < 1e-12 {
        p0_hat // coplanar: capture at periapsis
    } else {
        sign(node.dot(&p0_hat)) * node.normalize() // Eqs. (5.12)–(5.13)
    };
    let xi = sign(p1_hat.dot(&q0_hat));
    let nu1 = xi * p0_hat.dot(&p1_hat).clamp(-1.0, 1.0).acos(); // Eq. (5.19)
    let nu_inf = -((p0 / r_inf.norm() - 1.0) / e0).clamp(-1.0, 1.0).acos(); // Eq. (5.18), inbound
    let (f1, f_inf) = (hyperbolic_anomaly(e0, nu1), hyperbolic_anomaly(e0, nu_inf));
    let soi_to_loi1_s = ((-a0).powi(3) / mu).sqrt() * ((e0 * f1.sinh() - f1) - (e0 * f_inf.sinh() - f_inf)); // Eq. (5.14)
    let v1_minus = (mu / p0).sqrt() * (-nu1.sin() * p0_hat + (e0 + nu1.cos()) * q0_hat); // Eq. (5.21)
    let r_p1 = p0 / (1.0 + e0 * nu1.cos());
    let r_a1 = capture_apolune_radius_km;
    if r_p1 >= r_a1 {
        return Err(LoiError::Geometry(format!(
            "LOI-1 at {r_p1:.0} km from the Moon is beyond the capture apolune {r_a1:.0} km"
        )));
    }
    let e1 = (r_a1 - r_p1) / (r_a1 + r_p1);
    let p1 = r_p1 * (1.0 + e1);
    let q1_hat = h_inf.cross(&p1_hat);
    let v1_plus = (mu / p1).sqrt() * (e1 + 1.0) * q1_hat; // Eq. (5.31)
    let t12 = PI * ((0.5 * (r_p1 + r_a1)).powi(3) / mu).sqrt(); // Eqs. (5.34)–(5.35)

    // 4. LOI-2 at apolune into the LLO plane (Eqs. 5.37–5.52).
    let v2_minus = (mu / p1).sqrt() * (e1 - 1.0) * q1_hat;
    let e2 = (r_a1 - r_llo) / (r_a1 + r_llo);
    let p2 = r_llo * (1.0 + e2);
    let q2_hat = h3.cross(&p1_hat);
    let v2_plus = (mu / p2).sqrt() * (e2 - 1.0) * q2_hat;
    let t23 = PI * ((0.5 * (r_llo + r_a1)).powi(3) / mu).sqrt();

    // 5. LOI-3 at perilune, circular (Eqs. 5.53–5.64).
    let v3_minus = (mu / p2).sqrt() * (e2 + 1.0) * q2_hat;
    let v3_plus = (mu / r_llo).sqrt() * q2_hat;

    // 6. Times from the LLO epoch: LOI-3 to the next ascending-node passage.
    let n_hat = llo.ascending_node();
    let mut to_node = p1_hat.cross(&n_hat).dot(&h3).atan2(p1_hat.dot(&n_hat));
    if to_node <= 1e-9 {
        to_node += 2.0 * PI;
    }
    let t3 = -to_node * (r_llo.powi(3) / mu).sqrt();
    let t2 = t3 - t23;
    let t1 = t2 - t12;
    let t0 = t1 - soi_to_loi1_s;

    let burn = |label, t, position_km, dv_km_s| LoiBurn { label, time_from_llo_epoch_s: t, position_km, dv_km_s };
    let burns = [
        burn("LOI-0", t0, r_inf, Vector3::zeros()),
        burn("LOI-1", t1, r_p1 * p1_hat, v1_plus - v1_minus),
        burn("LOI-2", t2, -r_a1 * p1_hat, v2_plus - v2_minus),
        burn("LOI-3", t3, r_llo * p1_hat, v3_plus - v3_minus),
    ];
    let total_dv_km_s = burns.iter().map(|b| b.dv_km_s.norm()).sum();
    Ok(TwoBodyEstimate {
        llo: *llo,
        capture_apolune_radius_km,
        tli_to_loi0_s: sol.t_s - t_tli,
        soi_entry_rotating,
        soi_entry_moon_inertial: StateVector::new(r_inf, v_inf),
        incoming_eccentricity: e0,
        loi1_true_anomaly_deg: nu1.to_degrees(),
        burns,
        total_dv_km_s,
    })
}

/// The two-body estimate's cost over a grid of LLO orientations (Fig. 5.4): `cost[i][j]` at
/// (`inclinations_deg[i]`, `nodes_deg[j]`), `None` where the geometry has no estimate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EstimateMap {
    pub altitude_km: f64,
    pub nodes_deg: Vec<f64>,
    pub inclinations_deg: Vec<f64>,
    pub total_dv_km_s: Vec<Vec<Option<f64>>>,
}

impl EstimateMap {
    /// The largest and smallest costs with their (Ω, i).
    pub fn extremes(&self) -> Option<((f64, f64, f64), (f64, f64, f64))> {
        let cells = self
            .inclinations_deg
            .iter()
            .zip(&self.total_dv_km_s)
            .flat_map(|(&i, row)| self.nodes_deg.iter().zip(row).filter_map(move |(&o, c)| c.map(|dv| (o, i, dv))));
        let max = cells.clone().max_by(|a, b| a.2.total_cmp(&b.2))?;
        let min = cells.min_by(|a, b| a.2.total_cmp(&b.2))?;
        Some((max, min))
    }
}

/// The estimate over every (Ω, i) of the grid, from one free return.
pub fn estimate_map(
    model: &CrtbpModel,
    free_return: &FreeReturn,
    altitude_km: f64,
    nodes_deg: &[f64],
    inclinations_deg: &[f64],
    capture_apolune_radius_km: f64,
) -> EstimateMap {
    let total_dv_km_s = inclinations_deg
        .iter()
        .map(|&i| {
            nodes_deg
                .iter()
                .map(|&o| {
                    let llo = LunarOrbit { altitude_km, node_longitude_deg: o, inclination_deg: i };
                    two_body_estimate(model, free_return, &llo, capture_apolune_radius_km).ok().map(|e| e.total_dv_km_s)
                })
                .collect()
        })
        .collect();
    EstimateMap {
        altitude_km,
        nodes_deg: nodes_deg.to_vec(),
        inclinations_deg: inclinations_deg.to_vec(),
        total_dv_km_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mission::loi::fixed_free_return;

    /// Oracle 2: the sphere of influence of §5.1, 66167.8 km (±5 km).
    #[test]
    fn oracle_2_sphere_of_influence() {
        let r = sphere_of_influence_km(&Crtbp::default());
        assert!((r - 66_167.8).abs() < 5.0, "{r}");
    }

    /// Oracle 10: the 100 km LLO's period 7072.94 s and speed 1.632771 km/s; the half-period of
    /// 𝒪² (r_a = 10000 km) 20437.3 s; |Δv₃| = 489.5 m/s for any orientation.
    #[test]
    fn oracle_10_llo_and_transfer_timings() {
        let (m, fr) = fixed_free_return();
        let llo = LunarOrbit::SEED_EXAMPLE;
        let mu = m.crtbp.gm_moon_km3_s2;
        assert!((llo.period_s(mu, m.moon_radius_km) - 7072.94).abs() < 0.01);
        assert!((llo.circular_speed_km_s(mu, m.moon_radius_km) - 1.632771).abs() < 1e-6);
        for (node, inclination) in [(225.0, 120.0), (30.0, 90.0), (0.0, 150.0), (300.0, 170.0)] {
            let llo = LunarOrbit { altitude_km: 100.0, node_longitude_deg: node, inclination_deg: inclination };
            let e = two_body_estimate(&m, &fr, &llo, 10_000.0).unwrap();
            let t23 = e.burns[3].time_from_llo_epoch_s - e.burns[2].time_from_llo_epoch_s;
            assert!((t23 - 20_437.3).abs() < 0.1, "({node}, {inclination}): t23 = {t23}");
            assert!((e.burns[3].dv_km_s.norm() - 0.4895).abs() < 0.5e-4, "{}", e.burns[3].dv_km_s.norm());
        }
    }

    /// Oracle 23, Table 5.1's initial column at (Ω, i) = (225°, 120°), r_a1 = 10000 km: burns
    /// (0.226, 0.785, 0) / (0.186, −0.186, −0.338) / (−0.173, 0.173, −0.424) km/s (±0.003),
    /// total 1735 m/s (±3; 1735.29 with p̂₀ along the eccentricity vector), t₀…t₃ = −101715,
    /// −50314, −27510, −7072 s (±10 s), and t_R = 194976 s (oracle 15, ±30 s).
    #[test]
    fn oracle_23_two_body_estimate_matches_table_5_1() {
        let (m, fr) = fixed_free_return();
        let e = two_body_estimate(&m, &fr, &LunarOrbit::SEED_EXAMPLE, 10_000.0).unwrap();
        let table = [[0.0, 0.0, 0.0], [0.226, 0.785, 0.000], [0.186, -0.186, -0.338], [-0.173, 0.173, -0.424]];
        let times = [-101_715.0, -50_314.0, -27_510.0, -7_072.0];
        for (k, b) in e.burns.iter().enumerate() {
            let want = Vector3::from(table[k]);
            assert!((b.dv_km_s - want).amax() < 0.003, "{}: {:?} vs {want:?}", b.label, b.dv_km_s);
            assert!((b.time_from_llo_epoch_s - times[k]).abs() < 10.0, "{}: t = {}", b.label, b.time_from_llo_epoch_s);
        }
        assert!((e.total_dv_km_s * 1e3 - 1735.29).abs() < 3.0, "total {} m/s", e.total_dv_km_s * 1e3);
        assert!((e.tli_to_loi0_s - 194_976.0).abs() < 30.0, "t_R = {}", e.tli_to_loi0_s);
        // Tighter than the oracle: the independent reproduction's 1735.29 m/s and t₀…t₃ =
        // −101714.6, −50314.2, −27510.3, −7072.9 s (docs/seed-notes.md, pitfalls); every burn
        // component within half of Table 5.1's last printed digit.
        assert!((e.total_dv_km_s * 1e3 - 1735.29).abs() < 0.01, "total {} m/s", e.total_dv_km_s * 1e3);
        for (b, t) in e.burns.iter().zip([-101_714.6, -50_314.2, -27_510.3, -7_072.9]) {
            assert!((b.time_from_llo_epoch_s - t).abs() < 0.1, "{}: t = {}", b.label, b.time_from_llo_epoch_s);
        }
        for (b, want) in e.burns.iter().zip(table) {
            assert!((b.dv_km_s - Vector3::from(want)).amax() <= 0.0005, "{}: {:?}", b.label, b.dv_km_s);
        }
    }

    /// Bad orbits name their field; a capture apolune inside the LLO is refused.
    #[test]
    fn bad_input_names_the_field() {
        let (m, fr) = fixed_free_return();
        let field = |llo: LunarOrbit, ra: f64| match two_body_estimate(&m, &fr, &llo, ra) {
            Err(LoiError::InvalidInput { field, .. }) => field,
            other => panic!("{other:?}"),
        };
        let ok = LunarOrbit::SEED_EXAMPLE;
        assert_eq!(field(LunarOrbit { altitude_km: 50.0, ..ok }, 10_000.0), "llo.altitude_km");
        assert_eq!(field(LunarOrbit { altitude_km: f64::NAN, ..ok }, 10_000.0), "llo.altitude_km");
        assert_eq!(field(LunarOrbit { node_longitude_deg: 360.0, ..ok }, 10_000.0), "llo.node_longitude_deg");
        assert_eq!(field(LunarOrbit { inclination_deg: 181.0, ..ok }, 10_000.0), "llo.inclination_deg");
        assert_eq!(field(ok, 1_000.0), "capture_apolune_radius_km");
    }

    /// Oracle 34, Fig. 5.4: the Keplerian estimate on a 5° grid of retrograde LLOs (Ω 0–355°,
    /// i 90–180°) converges everywhere, with a maximum of 2630 m/s and minima near Ω = 10° and
    /// 190°, where LOI-1 is at perilune.
    #[test]
    fn oracle_34_estimate_map() {
        let (m, fr) = fixed_free_return();
        let nodes: Vec<f64> = (0..72).map(|k| 5.0 * k as f64).collect();
        let inclinations: Vec<f64> = (0..19).map(|k| 90.0 + 5.0 * k as f64).collect();
        let map = estimate_map(&m, &fr, 100.0, &nodes, &inclinations, 10_000.0);
        assert!(map.total_dv_km_s.iter().flatten().all(|c| c.is_some()), "every cell has an estimate");
        let ((o_max, i_max, max), _) = map.extremes().unwrap();
        eprintln!("max {:.1} m/s at ({o_max}, {i_max})", max * 1e3);
        assert!((max * 1e3 - 2630.0).abs() < 10.0, "max {:.1} m/s at ({o_max}, {i_max})", max * 1e3);
        // Along i = 90°, the cheapest nodes lie near 10° and 190°.
        let row = &map.total_dv_km_s[0];
        let cost = |o: usize| row[o].unwrap();
        let best_in =
            |lo: usize, hi: usize| (lo..hi).min_by(|&a, &b| cost(a).total_cmp(&cost(b))).unwrap() as f64 * 5.0;
        let (first, second) = (best_in(0, 36), best_in(36, 72));
        eprintln!("i = 90° minima at Ω = {first}°, {second}°");
        assert!((first - 10.0).abs() <= 10.0 && (second - 190.0).abs() <= 10.0, "minima at {first}°, {second}°");
    }
}
