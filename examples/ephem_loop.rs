//! Tight loop over the geocentric Moon+Sun query, for instruction-level profiling
//! (`valgrind --tool=callgrind target/release/examples/ephem_loop`).
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::ephemeris::{Ephemeris, KernelSet};

fn main() {
    let k = KernelSet::embedded_de421();
    let t0 = EpochTdb::parse("2000-01-11T12:00:00 TDB").unwrap().tdb_seconds();
    let mut acc = 0.0;
    for i in 0..200_000u64 {
        let t = EpochTdb::from_tdb_seconds(t0 + (i % 1000) as f64 * 613.0).unwrap();
        let (m, s) = k.geocentric_moon_sun(t).unwrap();
        acc += m.x + s.y;
    }
    println!("{acc}");
}
