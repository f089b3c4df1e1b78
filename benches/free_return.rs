//! Free-return benchmarks: the minimum-time 0Ai free return in the CRTBP (target
//! ≤ 2 ms), a 200-member 0Ai family by continuation (≤ 0.5 s), and the DE421 free return from
//! its dilated CRTBP estimate (≤ 50 ms). Baselines in the same run: one flyby→EEI propagation,
//! without and with the STM, which is what every corrector iteration costs.

use criterion::{Criterion, criterion_group, criterion_main};
use lunar_targeting::SolveControl;
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::astro::ephemeris::{Ephemeris, KernelSet};
use lunar_targeting::mission::free_return::ephemeris::{
    DEFAULT_FREE_RETURN_EPOCH_TDB_S, EphemerisModel, dilated_estimate, solve_from_estimate,
};
use lunar_targeting::mission::free_return::flyby::{FreeReturnModel, shoot};
use lunar_targeting::mission::free_return::general::GeneralSteps;
use lunar_targeting::mission::free_return::symmetric::{
    altitude_family, default_corrector, planar_free_return, solve_symmetric,
};
use lunar_targeting::mission::free_return::{CrtbpModel, DAY_S, EntryTarget, FlybyGeometry, FreeReturnType, Passage};
use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

fn crtbp(c: &mut Criterion) {
    let m = CrtbpModel::default();
    let corr = default_corrector();
    let ty: FreeReturnType = "0Ai".parse().unwrap();
    let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
    let eei = EntryTarget::APOLLO_EEI;
    let exact = solve_symmetric(&m, ty, &g, &eei, 2.5, 2.8 * DAY_S, &corr, &mut SolveControl::default()).unwrap();
    let (v, t) = (exact.flyby_speed_km_s, exact.eei.time_from_flyby_s);
    for (label, gv, gt) in [("1% guess", v * 1.01, t * 1.01), ("crude guess 2.5 km/s 2.8 d", 2.5, 2.8 * DAY_S)] {
        let fr = solve_symmetric(&m, ty, &g, &eei, gv, gt, &corr, &mut SolveControl::default()).unwrap();
        eprintln!("min-time 0Ai from {label}: {} iterations, {} propagations", fr.iterations, fr.propagations);
    }
    let mut grp = c.benchmark_group("free_return_crtbp");
    let (x0, dx_dv, _) = m.flyby_state(&g, v).unwrap();
    grp.bench_function("baseline: flyby→EEI propagation", |b| b.iter(|| black_box(shoot(&m, &x0, t, &[]).unwrap())));
    grp.bench_function("baseline: flyby→EEI propagation with one tangent", |b| {
        b.iter(|| black_box(shoot(&m, &x0, t, &[dx_dv]).unwrap()))
    });
    grp.bench_function("baseline: flyby→EEI propagation with the full STM", |b| {
        b.iter(|| {
            black_box(
                lunar_targeting::propagate::propagate_with_stm(&m.crtbp, 0.0, &x0, t, &m.integrator, &mut []).unwrap(),
            )
        })
    });
    grp.bench_function("min-time 0Ai from 1% guess", |b| {
        b.iter(|| {
            black_box(
                solve_symmetric(&m, ty, &g, &eei, v * 1.01, t * 1.01, &corr, &mut SolveControl::default()).unwrap(),
            )
        })
    });
    grp.bench_function("min-time 0Ai from crude guess", |b| {
        b.iter(|| {
            black_box(solve_symmetric(&m, ty, &g, &eei, 2.5, 2.8 * DAY_S, &corr, &mut SolveControl::default()).unwrap())
        })
    });
    grp.sample_size(10).measurement_time(Duration::from_secs(20));
    grp.bench_function("min-time 0Ai from the two-body seed (base + continuation)", |b| {
        b.iter(|| {
            black_box(planar_free_return(&m, ty, 100.0, &eei, &corr, &mut SolveControl::default(), |_| {}).unwrap())
        })
    });
    let altitudes: Vec<f64> = (1..=200).map(|k| 100.0 * k as f64).collect();
    grp.bench_function("0Ai family, 200 members (100–20000 km, Δh = 100 km)", |b| {
        b.iter(|| {
            let (members, stop) = altitude_family(&m, ty, &exact, &altitudes, &eei, &corr, |_, _| {});
            assert!(stop.is_none() && members.len() == 200);
            black_box(members)
        })
    });
    grp.finish();
}

fn ephemeris(c: &mut Criterion) {
    let eph: Arc<dyn Ephemeris> = KernelSet::embedded_de421();
    let model = EphemerisModel::new(eph, EpochTdb::from_tdb_seconds(DEFAULT_FREE_RETURN_EPOCH_TDB_S).unwrap()).unwrap();
    let crtbp = CrtbpModel::default();
    let corr = default_corrector();
    let g = FlybyGeometry::planar(100.0, 270.0, Passage::Circumlunar);
    let (tli, eei) = (EntryTarget::SEED_TLI, EntryTarget::APOLLO_EEI);
    let est =
        dilated_estimate(&model, &crtbp, &g, &tli, &eei, GeneralSteps::default(), &corr, &mut SolveControl::default())
            .unwrap();
    let fr = solve_from_estimate(&model, &est, &g, &tli, &eei, &corr, &mut SolveControl::default()).unwrap();
    eprintln!(
        "DE421 free return from the dilated estimate: {} iterations, {} segment propagations",
        fr.iterations, fr.propagations
    );
    let mut grp = c.benchmark_group("free_return_de421");
    grp.sample_size(20);
    let (x0, dv, dg) = model.flyby_state(&g, fr.flyby_speed_km_s).unwrap();
    grp.bench_function("baseline: flyby→EEI propagation with two tangents", |b| {
        b.iter(|| black_box(shoot(&model, &x0, fr.eei.time_from_flyby_s, &[dv, dg]).unwrap()))
    });
    grp.bench_function("planar 100 km free return from the dilated CRTBP estimate", |b| {
        b.iter(|| {
            black_box(solve_from_estimate(&model, &est, &g, &tli, &eei, &corr, &mut SolveControl::default()).unwrap())
        })
    });
    grp.finish();
}

criterion_group!(benches, crtbp, ephemeris);
criterion_main!(benches);
