//! The two-body initial estimate (seed-001 §3.4, Eqs. 3.15–3.17) and the base free return.
//!
//! An Earth-centred ellipse with perigee at h_TLI on the far side from the Moon and apogee R_M
//! beyond the far-side lunar surface (circumlunar) or R_M short of the near-side surface
//! (cislunar), flown posigrade or retrograde, arrives at apogee when the Earth–Moon line points
//! at it. Moved into the rotating frame (the line turns by −ω t_f back to TLI; the velocity loses
//! ω × r) and flown in the CRTBP, it crosses the Earth–Moon line near the Moon. Holding the TLI
//! position and velocity direction, the TLI speed is then solved so that the crossing is
//! orthogonal; by the image theorem that is a symmetric free return (§3.4, step 7).
//!
//! Flown literally, the seed passes ~316 km from the Moon's centre (docs/seed-notes.md, pitfalls) and a 2 × 2
//! Broyden solve from there fails deep in the lunar potential, so the speed is bracketed first
//! (a scan on the required side of the Moon) and refined with a scalar root finder; the crossing
//! time comes from the event, not from a second unknown.

use super::flyby::{FlybyGeometry, FreeReturn, State6, split, stack};
use super::symmetric::solve_symmetric;
use super::{CrtbpModel, Departure, EntryTarget, FreeReturnError, FreeReturnType, Passage, Symmetry};
use crate::astro::forces::DynamicsError;
use crate::propagate::{Crossing, EventFunction, propagate_state};
use crate::solve::CorrectorOptions;
use crate::solve::SolveControl;
use nalgebra::{Rotation3, Vector3};

/// Eqs. (3.15)–(3.17).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HohmannSeed {
    pub perigee_radius_km: f64,
    pub apogee_radius_km: f64,
    /// Eq. (3.16), inertial.
    pub perigee_speed_km_s: f64,
    /// Eq. (3.17): perigee to apogee.
    pub flight_time_s: f64,
}

impl HohmannSeed {
    pub fn new(model: &CrtbpModel, tli_altitude_km: f64, passage: Passage) -> Self {
        let mu = model.crtbp.gm_earth_km3_s2;
        let r_p = model.earth_radius_km + tli_altitude_km;
        let r_a = model.crtbp.distance_km + passage.side() * 2.0 * model.moon_radius_km;
        let v = (2.0 * mu * (1.0 / r_p - 1.0 / (r_p + r_a))).sqrt();
        let a = 0.5 * (r_p + r_a);
        Self {
            perigee_radius_km: r_p,
            apogee_radius_km: r_a,
            perigee_speed_km_s: v,
            flight_time_s: std::f64::consts::PI * (a.powi(3) / mu).sqrt(),
        }
    }

    /// The TLI state in the CRTBP rotating frame with inertial perigee speed `speed_km_s` along
    /// the seed's direction: r = r_E + R₃(ω t_f)(−r_p î), v = R₃(ω t_f)(∓v ĵ) − ω × (r − r_E).
    pub fn rotating_state(&self, model: &CrtbpModel, departure: Departure, speed_km_s: f64) -> State6 {
        let w = model.crtbp.omega_rad_s();
        let rot = Rotation3::from_axis_angle(&Vector3::z_axis(), w * self.flight_time_s);
        let sense = match departure {
            Departure::Posigrade => -1.0,
            Departure::Retrograde => 1.0,
        };
        let r_rel = rot * Vector3::new(-self.perigee_radius_km, 0.0, 0.0);
        let v_in = rot * Vector3::new(0.0, sense * speed_km_s, 0.0);
        let v_rot = v_in - Vector3::new(0.0, 0.0, w).cross(&r_rel);
        stack(&(model.crtbp.earth_position_km() + r_rel), &v_rot)
    }
}

/// §3.4's stop condition: the Earth–Moon line (y = 0) crossed near the Moon, on the side the
/// passage requires.
struct MoonLineCrossing {
    moon_x_km: f64,
    side: f64,
    max_moon_distance_km: f64,
}

impl EventFunction for MoonLineCrossing {
    fn name(&self) -> &str {
        "Earth–Moon line crossing"
    }
    fn value(&mut self, _t: f64, s: &State6) -> Result<f64, DynamicsError> {
        Ok(s[1])
    }
    fn direction(&self) -> Crossing {
        Crossing::Either
    }
    fn terminal(&self) -> bool {
        true
    }
    fn accept(&mut self, _t: f64, s: &State6) -> Result<bool, DynamicsError> {
        let dx = s[0] - self.moon_x_km;
        Ok(dx * self.side > 0.0 && (dx * dx + s[2] * s[2]).sqrt() < self.max_moon_distance_km)
    }
}

/// The crossing for one TLI speed: time, state, and cos of the angle to the line's normal.
#[derive(Clone, Copy, Debug)]
struct CrossingSample {
    speed_km_s: f64,
    t_s: f64,
    state: State6,
    /// ẋ/|v|: zero for an orthogonal crossing.
    obliquity: f64,
}

fn crossing(
    model: &CrtbpModel,
    seed: &HohmannSeed,
    passage: Passage,
    departure: Departure,
    speed: f64,
) -> Option<CrossingSample> {
    let x0 = seed.rotating_state(model, departure, speed);
    let mut ev = MoonLineCrossing {
        moon_x_km: model.crtbp.moon_position_km().x,
        side: passage.side(),
        max_moon_distance_km: 0.25 * model.crtbp.distance_km,
    };
    let mut evs: [&mut dyn EventFunction; 1] = [&mut ev];
    let sol = propagate_state(&model.crtbp, 0.0, &x0, 3.0 * seed.flight_time_s, &model.integrator, &mut evs).ok()?;
    sol.stopped_by_event?;
    let (r, v) = split(&sol.y);
    let altitude = (r - model.crtbp.moon_position_km()).norm() - model.moon_radius_km;
    (altitude > 0.0).then_some(CrossingSample {
        speed_km_s: speed,
        t_s: sol.t_s,
        state: sol.y,
        obliquity: v.x / v.norm(),
    })
}

/// TLI altitude of the seed: the symmetric free return mirrors EEI, so the base departs at the
/// EEI altitude of §3.6 (reading A14 in docs/seed-notes.md: not stated; inferred).
pub const SEED_TLI_ALTITUDE_KM: f64 = 121.0;

/// Half-width and step (km/s) of the TLI-speed scan around the seed.
const SCAN_HALF_WIDTH_KM_S: f64 = 0.25;
const SCAN_STEP_KM_S: f64 = 0.005;

/// The type 0 free return the two-body seed leads to: at whatever flyby altitude the orthogonal
/// crossing falls, returning to the seed's perigee (121 km, γ = 0).
pub(crate) fn base_free_return(
    model: &CrtbpModel,
    passage: Passage,
    departure: Departure,
    corrector: &CorrectorOptions,
    control: &mut SolveControl<'_>,
) -> Result<FreeReturn, FreeReturnError> {
    let seed = HohmannSeed::new(model, SEED_TLI_ALTITUDE_KM, passage);
    let n = (SCAN_HALF_WIDTH_KM_S / SCAN_STEP_KM_S).round() as i64;
    let samples: Vec<Option<CrossingSample>> = (-n..=n)
        .map(|k| crossing(model, &seed, passage, departure, seed.perigee_speed_km_s + k as f64 * SCAN_STEP_KM_S))
        .collect();
    let mut brackets: Vec<(CrossingSample, CrossingSample)> = Vec::new();
    for w in samples.windows(2) {
        if let [Some(a), Some(b)] = w
            && a.obliquity.signum() != b.obliquity.signum()
            && (a.t_s - b.t_s).abs() < 0.2 * seed.flight_time_s
        {
            brackets.push((*a, *b));
        }
    }
    brackets.sort_by(|p, q| {
        let d = |s: &(CrossingSample, CrossingSample)| {
            (0.5 * (s.0.speed_km_s + s.1.speed_km_s) - seed.perigee_speed_km_s).abs()
        };
        d(p).total_cmp(&d(q))
    });
    let fr_type = FreeReturnType::new(Symmetry::Planar, passage, departure);
    let mut last_error =
        String::from("no orthogonal crossing of the Earth–Moon line within ±250 m/s of the seed speed");
    for (a, b) in brackets {
        let root = match refine(model, &seed, passage, departure, a, b) {
            Some(r) => r,
            None => continue,
        };
        let (r, v) = split(&root.state);
        let r_mp = r - model.crtbp.moon_position_km();
        let altitude_km = r_mp.norm() - model.moon_radius_km;
        // West (θ = 270°) when the flyby velocity opposes local east (passage.side()·ŷ).
        let azimuth = if v.y * passage.side() < 0.0 { 270.0 } else { 90.0 };
        let geometry = FlybyGeometry::planar(altitude_km, azimuth, passage);
        let target = EntryTarget { altitude_km: SEED_TLI_ALTITUDE_KM, flight_path_deg: 0.0 };
        match solve_symmetric(model, fr_type, &geometry, &target, v.norm(), root.t_s, corrector, control) {
            Ok(fr) => return Ok(fr),
            Err(e) => last_error = e.to_string(),
        }
    }
    Err(FreeReturnError::NoBaseFreeReturn(format!("{fr_type}: {last_error}")))
}

/// Illinois false position on the crossing obliquity.
fn refine(
    model: &CrtbpModel,
    seed: &HohmannSeed,
    passage: Passage,
    departure: Departure,
    mut a: CrossingSample,
    mut b: CrossingSample,
) -> Option<CrossingSample> {
    let (mut fa, mut fb) = (a.obliquity, b.obliquity);
    let mut side = 0;
    for _ in 0..100 {
        let s = (a.speed_km_s * fb - b.speed_km_s * fa) / (fb - fa);
        let c = crossing(model, seed, passage, departure, s)?;
        if c.obliquity.abs() < 1e-13 || (b.speed_km_s - a.speed_km_s).abs() < 1e-14 {
            return Some(c);
        }
        if c.obliquity.signum() == fb.signum() {
            b = c;
            fb = c.obliquity;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = c.obliquity;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// oracle 9 (docs/seed-notes.md) (derived from Eqs. 3.15–3.17): h_TLI = 121 km gives |v_TLI| = 10.983788
    /// km/s and t_f = 435712.8 s; 350 km gives 10.792110 km/s and 436092.3 s.
    #[test]
    fn item_9_hohmann_seed_values() {
        let m = CrtbpModel::default();
        let s = HohmannSeed::new(&m, 121.0, Passage::Circumlunar);
        assert!((s.perigee_speed_km_s - 10.983788).abs() < 5e-7, "{}", s.perigee_speed_km_s);
        assert!((s.flight_time_s - 435_712.8).abs() < 0.1, "{}", s.flight_time_s);
        let s = HohmannSeed::new(&m, 350.0, Passage::Circumlunar);
        assert!((s.perigee_speed_km_s - 10.792110).abs() < 5e-7, "{}", s.perigee_speed_km_s);
        assert!((s.flight_time_s - 436_092.3).abs() < 0.1, "{}", s.flight_time_s);
    }

    #[test]
    fn the_seed_departs_in_the_requested_sense() {
        let m = CrtbpModel::default();
        for (d, sign) in [(Departure::Posigrade, 1.0), (Departure::Retrograde, -1.0)] {
            let s = HohmannSeed::new(&m, 121.0, Passage::Circumlunar);
            let y = s.rotating_state(&m, d, s.perigee_speed_km_s);
            let (r, v) = split(&y);
            let r_ep = r - m.crtbp.earth_position_km();
            let v_in = v + Vector3::new(0.0, 0.0, m.crtbp.omega_rad_s()).cross(&r_ep);
            assert!(r_ep.cross(&v_in).z * sign > 0.0);
            assert!((v_in.norm() - s.perigee_speed_km_s).abs() < 1e-12);
            assert!(r_ep.dot(&v_in).abs() < 1e-9, "perigee: velocity ⟂ position");
        }
    }
}
