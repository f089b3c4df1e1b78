//! Core benchmarks: ephemeris queries (ours against ANISE on the same kernels, in the
//! same group) and a translunar propagation to perilune with and without the STM.

use anise::constants::frames::{EARTH_J2000, MOON_J2000, SUN_J2000};
use anise::prelude::Almanac;
use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use lunar_targeting::astro::ephemeris::{Ephemeris, KernelSet};
use lunar_targeting::astro::forces::{EphemerisGravity, ZonalHarmonics};
use lunar_targeting::astro::{Body, EpochTdb};
use lunar_targeting::mission::tli::CoplanarParkingOrbit;
use lunar_targeting::propagate::events::{MoonLocation, Perilune};
use lunar_targeting::propagate::{EventFunction, IntegratorOptions, propagate_state, propagate_with_stm};
use nalgebra::SVector;
use std::hint::black_box;

/// The full DE421 SPK for ANISE, found as the tests find it (`LUNAR_DE421_BSP` or the pinned
/// `skyfield-data` package).
#[path = "../tests/support/kernels.rs"]
mod kernels;

fn ephemeris(c: &mut Criterion) {
    let ours = KernelSet::embedded_de421();
    let almanac = Almanac::new(&kernels::de421_bsp().display().to_string()).expect("DE421 for the ANISE baseline");
    let t0 = EpochTdb::parse("2000-01-11T12:00:00 TDB").unwrap().tdb_seconds();
    let mut g = c.benchmark_group("geocentric_moon_sun");
    let mut k = 0u64;
    g.bench_function("ours_positions", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let t = EpochTdb::from_tdb_seconds(t0 + (k % 1000) as f64 * 613.0).unwrap();
            black_box(ours.geocentric_moon_sun(black_box(t)).unwrap())
        })
    });
    g.bench_function("ours_states", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let t = EpochTdb::from_tdb_seconds(t0 + (k % 1000) as f64 * 613.0).unwrap();
            black_box((ours.state(Body::Moon, Body::Earth, t).unwrap(), ours.state(Body::Sun, Body::Earth, t).unwrap()))
        })
    });
    g.bench_function("anise_states", |b| {
        b.iter(|| {
            k = k.wrapping_add(1);
            let e = hifitime::Epoch::from_et_seconds(t0 + (k % 1000) as f64 * 613.0);
            black_box((
                almanac.translate(MOON_J2000, EARTH_J2000, e, None).unwrap(),
                almanac.translate(SUN_J2000, EARTH_J2000, e, None).unwrap(),
            ))
        })
    });
    g.finish();
}

/// seed-000's nominal departure (Eqs. 17–25): 300 km circular LEO coplanar with the Moon at
/// 2000-01-11 12:00 TDB, γ = 124.4°, ΔV = 3.1034 km/s tangential.
fn translunar_state() -> (f64, SVector<f64, 6>) {
    let de = KernelSet::embedded_de421();
    let orbit =
        CoplanarParkingOrbit::new(EpochTdb::parse("2000-01-11T12:00:00 TDB").unwrap(), 300.0, de.as_ref()).unwrap();
    let s = orbit.departure_state(3.1034, 124.4f64.to_radians(), 0.0).unwrap();
    (orbit.epoch.tdb_seconds(), s.to_vector6())
}

fn propagation(c: &mut Criterion) {
    let de = KernelSet::embedded_de421();
    let (t0, y0) = translunar_state();
    let opts = IntegratorOptions::default(); // DOP853, rtol = atol = 1e-12
    let mut g = c.benchmark_group("translunar_to_perilune");
    for (label, model) in [
        ("point_mass", EphemerisGravity::earth_moon_sun(de.clone())),
        ("j2j4", EphemerisGravity::earth_moon_sun(de.clone()).with_earth_zonal(ZonalHarmonics::earth_egm96())),
    ] {
        // Report the work once, outside the timing loop.
        let mut p = Perilune { moon: MoonLocation::Ephemeris(de.as_ref()), terminal: true };
        let mut evs: [&mut dyn EventFunction; 1] = [&mut p];
        let sol = propagate_state(&model, t0, &y0, t0 + 10.0 * 86400.0, &opts, &mut evs).unwrap();
        eprintln!(
            "{label}: {} steps ({} rejected), {} force evaluations",
            sol.stats.accepted_steps, sol.stats.rejected_steps, sol.stats.function_evaluations
        );
        g.bench_with_input(BenchmarkId::new("state", label), &model, |b, m| {
            b.iter(|| {
                let mut p = Perilune { moon: MoonLocation::Ephemeris(de.as_ref()), terminal: true };
                let mut evs: [&mut dyn EventFunction; 1] = [&mut p];
                black_box(propagate_state(m, t0, &y0, t0 + 10.0 * 86400.0, &opts, &mut evs).unwrap())
            })
        });
        let mut p = Perilune { moon: MoonLocation::Ephemeris(de.as_ref()), terminal: true };
        let mut evs: [&mut dyn EventFunction; 1] = [&mut p];
        let (sol, _, _) = propagate_with_stm(&model, t0, &y0, t0 + 10.0 * 86400.0, &opts, &mut evs).unwrap();
        eprintln!(
            "{label} + STM: {} steps ({} rejected), {} force evaluations",
            sol.stats.accepted_steps, sol.stats.rejected_steps, sol.stats.function_evaluations
        );
        g.bench_with_input(BenchmarkId::new("state_and_stm", label), &model, |b, m| {
            b.iter(|| {
                let mut p = Perilune { moon: MoonLocation::Ephemeris(de.as_ref()), terminal: true };
                let mut evs: [&mut dyn EventFunction; 1] = [&mut p];
                black_box(propagate_with_stm(m, t0, &y0, t0 + 10.0 * 86400.0, &opts, &mut evs).unwrap())
            })
        });
        let six = IntegratorOptions { error_control_components: Some(6), ..opts };
        let mut p = Perilune { moon: MoonLocation::Ephemeris(de.as_ref()), terminal: true };
        let mut evs: [&mut dyn EventFunction; 1] = [&mut p];
        let (sol, _, _) = propagate_with_stm(&model, t0, &y0, t0 + 10.0 * 86400.0, &six, &mut evs).unwrap();
        eprintln!(
            "{label} + STM, state-only error control: {} steps ({} rejected), {} force evaluations",
            sol.stats.accepted_steps, sol.stats.rejected_steps, sol.stats.function_evaluations
        );
        g.bench_with_input(BenchmarkId::new("state_and_stm_state_error_control", label), &model, |b, m| {
            b.iter(|| {
                let mut p = Perilune { moon: MoonLocation::Ephemeris(de.as_ref()), terminal: true };
                let mut evs: [&mut dyn EventFunction; 1] = [&mut p];
                black_box(propagate_with_stm(m, t0, &y0, t0 + 10.0 * 86400.0, &six, &mut evs).unwrap())
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(3)).warm_up_time(std::time::Duration::from_secs(1));
    targets = ephemeris, propagation
}
criterion_main!(benches);
