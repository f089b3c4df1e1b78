//! One translunar coast to perilune, repeated, for instruction-level profiling
//! (`valgrind --tool=callgrind target/release/examples/translunar`).
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::ephemeris::KernelSet;
use lunar_targeting::astro::forces::EphemerisGravity;
use lunar_targeting::mission::tli::CoplanarParkingOrbit;
use lunar_targeting::propagate::events::{MoonLocation, Perilune};
use lunar_targeting::propagate::{EventFunction, IntegratorOptions, propagate_state_recorded};

fn main() {
    let de = KernelSet::embedded_de421();
    // seed-000's nominal departure (Eqs. 17–25): γ = 124.4°, ΔV = 3.1034 km/s.
    let orbit =
        CoplanarParkingOrbit::new(EpochTdb::parse("2000-01-11T12:00:00 TDB").unwrap(), 300.0, de.as_ref()).unwrap();
    let t0 = orbit.epoch;
    let y0 = orbit.departure_state(3.1034, 124.4f64.to_radians(), 0.0).unwrap().to_vector6();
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
