//! TLI benchmarks: the nominal seed-000 solve from the four ±0.1 % corner guesses
//! with each corrector, and the automatic guess + solve from nothing.

use criterion::{Criterion, criterion_group, criterion_main};
use lunar_targeting::mission::tli::{
    CoplanarParkingOrbit, PeriluneTargets, Predictor, SeedSolveOptions, SeedVariables, solve_seed,
};
use lunar_targeting::solve::{CorrectorMethod, CorrectorOptions, JacobianSource, SolveControl};
use lunar_targeting::{CoplanarTli, Targeter};
use std::hint::black_box;

fn setup() -> (Predictor, CoplanarParkingOrbit, PeriluneTargets) {
    let nominal = CoplanarTli::seed000_nominal();
    let p = Targeter::embedded_de421().predictor(nominal.model).clone();
    let orbit = CoplanarParkingOrbit::new(nominal.epoch, nominal.parking_altitude_km, p.ephemeris()).unwrap();
    (p, orbit, nominal.targets)
}

const NOMINAL: (f64, f64) = (3.104093, 125.8484);
const CORNERS: [(f64, f64); 4] = [(-0.001, -0.001), (-0.001, 0.001), (0.001, -0.001), (0.001, 0.001)];

fn corner_options(method: CorrectorMethod, corner: (f64, f64), jacobian: JacobianSource) -> SeedSolveOptions {
    SeedSolveOptions {
        corrector: CorrectorOptions { method, jacobian, ..CorrectorOptions::default() },
        initial_guess: Some(vec![NOMINAL.0 * (1.0 + corner.0), NOMINAL.1 * (1.0 + corner.1)]),
        ..SeedSolveOptions::default()
    }
}

fn solves(c: &mut Criterion) {
    let (p, orbit, targets) = setup();
    let mut g = c.benchmark_group("tli_nominal_from_corners");
    let runs = CorrectorMethod::ALL
        .into_iter()
        .map(|m| (m, JacobianSource::FiniteDifference, m.name().to_string()))
        .chain(std::iter::once((CorrectorMethod::Dogleg, JacobianSource::Analytic, "dogleg-stm".to_string())));
    for (method, jacobian, label) in runs {
        // Work per solve, reported once outside the timing loop.
        let mut line = String::new();
        for corner in CORNERS {
            match solve_seed(
                &p,
                &orbit,
                &targets,
                SeedVariables::DvGamma,
                &corner_options(method, corner, jacobian),
                &mut SolveControl::default(),
            ) {
                Ok(s) => line += &format!(" {}{}", s.propagations, if s.converged { "" } else { "(NC)" }),
                Err(_) => line += " err",
            }
        }
        eprintln!("{label}: propagations per corner solve:{line}");
        g.bench_function(&label, |b| {
            b.iter(|| {
                for corner in CORNERS {
                    let _ = black_box(solve_seed(
                        &p,
                        &orbit,
                        &targets,
                        SeedVariables::DvGamma,
                        &corner_options(method, corner, jacobian),
                        &mut SolveControl::default(),
                    ));
                }
            })
        });
    }
    g.finish();
    let mut g = c.benchmark_group("tli_automatic");
    let s = solve_seed(
        &p,
        &orbit,
        &targets,
        SeedVariables::DvGamma,
        &SeedSolveOptions::default(),
        &mut SolveControl::default(),
    )
    .unwrap();
    eprintln!("automatic guess + solve: {} propagations", s.propagations);
    g.bench_function("guess_and_solve", |b| {
        b.iter(|| {
            black_box(
                solve_seed(
                    &p,
                    &orbit,
                    &targets,
                    SeedVariables::DvGamma,
                    &SeedSolveOptions::default(),
                    &mut SolveControl::default(),
                )
                .unwrap(),
            )
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(5)).warm_up_time(std::time::Duration::from_secs(1));
    targets = solves
}
criterion_main!(benches);
