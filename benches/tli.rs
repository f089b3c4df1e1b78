//! TLI benchmarks: issue 17's targets against one propagation in the same run (`tli_targets`),
//! the nominal seed-000 solve from the four ±0.1 % corner guesses with each corrector, and the
//! automatic guess + solve from nothing.

use criterion::{Criterion, criterion_group, criterion_main};
use lunar_targeting::astro::{EpochTdb, StateVector};
use lunar_targeting::mission::tli::TliSolution;
use lunar_targeting::mission::tli::{
    CoplanarParkingOrbit, PeriluneTargets, Predictor, SeedSolveOptions, SeedVariables, solve_seed,
};
use lunar_targeting::propagate::propagate_state;
use lunar_targeting::solve::{CorrectorMethod, CorrectorOptions, JacobianSource, SolveControl};
use lunar_targeting::{CoplanarTli, ForceModel, Midcourse, OnboardTli, Targeter};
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

/// Issue 17's targets, in one group with their baseline: one propagation of the nominal
/// solution's coast to perilune at the predictor's own tolerance. A solve's
/// "propagation-equivalents" is its median over the baseline's, both from this run.
fn targets(c: &mut Criterion) {
    let targeter = Targeter::embedded_de421();
    let nominal = CoplanarTli::seed000_nominal();
    let p = targeter.predictor(nominal.model).clone();
    let from_seed_guess = CoplanarTli {
        options: SeedSolveOptions { initial_guess: Some(vec![3.1034, 124.4]), ..nominal.options.clone() },
        ..nominal.clone()
    };
    let solution = targeter.coplanar_tli(&from_seed_guess, &mut SolveControl::default()).unwrap();
    let (t0, post) = (solution.burn.ignition_epoch, solution.burn.post_burn_state());
    // The README's onboard case: the parking orbit at the nominal's ignition, no guess.
    let onboard = OnboardTli {
        model: nominal.model,
        nav_epoch: t0,
        nav_state: solution.burn.pre_burn_state,
        targets: nominal.targets.clone(),
        corrector: CorrectorOptions::default(),
        initial_guess: None,
    };
    // Mid-course: the nominal flown a day under J2–J4, its perilune restored in that model.
    let j2j4 = targeter.predictor(ForceModel::PointMassJ2J4);
    let day = propagate_state(
        &j2j4.dynamics,
        t0.tdb_seconds(),
        &post.to_vector6(),
        t0.tdb_seconds() + 86_400.0,
        &j2j4.integrator,
        &mut [],
    )
    .unwrap();
    let midcourse = Midcourse {
        model: ForceModel::PointMassJ2J4,
        epoch: EpochTdb::from_tdb_seconds(day.t_s).unwrap(),
        state: StateVector::from_slice(day.y.as_slice()),
        targets: nominal.targets.clone(),
        corrector: CorrectorOptions::default(),
    };
    let baseline = p.predict(t0, &post).unwrap().integration.function_evaluations;
    let work = |label: &str, s: &TliSolution| {
        eprintln!(
            "{label}: {} propagations ({} coarse), {} force evaluations = {:.1} × the baseline's {baseline}",
            s.propagations,
            s.coarse_propagations,
            s.force_evaluations,
            s.force_evaluations as f64 / baseline as f64
        )
    };
    work("nominal from the seed's guess", &solution);
    work("nominal from no guess", &targeter.coplanar_tli(&nominal, &mut SolveControl::default()).unwrap());
    work("onboard from a nav state", &targeter.onboard_tli(&onboard, &mut SolveControl::default()).unwrap());
    work("mid-course", &targeter.midcourse(&midcourse, &mut SolveControl::default()).unwrap());
    let mut g = c.benchmark_group("tli_targets");
    g.bench_function("baseline_one_propagation", |b| b.iter(|| black_box(p.predict(t0, &post).unwrap())));
    g.bench_function("nominal_from_seed_guess", |b| {
        b.iter(|| black_box(targeter.coplanar_tli(&from_seed_guess, &mut SolveControl::default()).unwrap()))
    });
    g.bench_function("nominal_from_no_guess", |b| {
        b.iter(|| black_box(targeter.coplanar_tli(&nominal, &mut SolveControl::default()).unwrap()))
    });
    g.bench_function("onboard_from_nav_state", |b| {
        b.iter(|| black_box(targeter.onboard_tli(&onboard, &mut SolveControl::default()).unwrap()))
    });
    g.bench_function("midcourse", |b| {
        b.iter(|| black_box(targeter.midcourse(&midcourse, &mut SolveControl::default()).unwrap()))
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(10).measurement_time(std::time::Duration::from_secs(5)).warm_up_time(std::time::Duration::from_secs(1));
    targets = targets, solves
}
criterion_main!(benches);
