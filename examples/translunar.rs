//! One translunar coast to perilune, repeated, for instruction-level profiling
//! (`valgrind --tool=callgrind target/release/examples/translunar`).
use lunar_targeting::astro::constants::de421::GM_EARTH_KM3_S2;
use lunar_targeting::astro::ephemeris::{Ephemeris, KernelSet};
use lunar_targeting::astro::forces::EphemerisGravity;
use lunar_targeting::astro::{Body, EpochTdb};
use lunar_targeting::propagate::events::{MoonLocation, Perilune};
use lunar_targeting::propagate::{EventFunction, IntegratorOptions, propagate_state_recorded};
use nalgebra::SVector;

fn main() {
    let de = KernelSet::embedded_de421();
    let t0 = EpochTdb::parse("2000-01-11T12:00:00 TDB").unwrap();
    let m = de.state(Body::Moon, Body::Earth, t0).unwrap();
    let h = m.position_km.cross(&m.velocity_km_s).normalize();
    let u = m.position_km.normalize();
    let radius = 6378.1363 + 300.0;
    let g = 124.4f64.to_radians();
    let r_hat = u * g.cos() - h.cross(&u) * g.sin();
    let r = r_hat * radius;
    let v = h.cross(&r_hat) * ((GM_EARTH_KM3_S2 / radius).sqrt() + 3.1034);
    let y0 = SVector::<f64, 6>::from([r.x, r.y, r.z, v.x, v.y, v.z]);
    let model = EphemerisGravity::earth_moon_sun(de.clone());
    let repeats: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(20);
    for i in 0..repeats {
        let mut p = Perilune { moon: MoonLocation::Ephemeris(de.as_ref()), terminal: true };
        let mut evs: [&mut dyn EventFunction; 1] = [&mut p];
        let (sol, traj) = propagate_state_recorded(
            &model,
            t0.tdb_seconds(),
            &y0,
            t0.tdb_seconds() + 10.0 * 86400.0,
            &IntegratorOptions::default(),
            &mut evs,
        )
        .unwrap();
        if i == 0 {
            println!(
                "--position={:.6},{:.6},{:.6} --velocity={:.9},{:.9},{:.9}",
                y0[0], y0[1], y0[2], y0[3], y0[4], y0[5]
            );
            println!("{:?}", sol.stats);
            let hs: Vec<String> = traj.steps.iter().map(|s| format!("{:.0}", s.h_s)).collect();
            println!("steps (s): {}", hs.join(" "));
        }
    }
}
