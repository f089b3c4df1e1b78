//! LOI benchmarks (seed-001 chapter 5): the two-body three-burn estimate from a solved free
//! return, one flight of the LOI sequence in the CRTBP (free return forward, LOI arcs backward),
//! the first feasible sequence from the estimate, and the optimal sequence (multiple shooting,
//! SQP) from the fixed and from a general free return (issue targets: ≤ 0.3 s and ≤ 1 s).
//! Baseline in the same run: the free return's TLI → SOI propagation, which every flight
//! repeats. In DE421 (§6.1): the optimum from the CRTBP one at (225°, 120°), four-body and with
//! J2 + SRP (issue target: ≤ 1 s), against the same TLI → SOI leg flown in DE421; its §6.2.1
//! conversion to finite burns (target: ≤ 1 s more), and the steered finite-burn optima of
//! §6.2.2 (three lunar burns, same LLO) and §6.2.5 (one burn at (130°, 90°)).

use criterion::{Criterion, criterion_group, criterion_main};
use lunar_targeting::astro::EpochTdb;
use lunar_targeting::mission::burn::Engine;
use lunar_targeting::mission::free_return::ephemeris::DEFAULT_FREE_RETURN_EPOCH_TDB_S;
use lunar_targeting::mission::loi::ephemeris::{
    EphemerisGoal, EphemerisLoiModel, ExtraForces, LunarBurns, convert_to_finite_burns, optimize_ephemeris_loi,
};
use lunar_targeting::mission::loi::{
    FreeReturnLimits, LoiFreeReturn, LoiLimits, LoiPlan, LoiSolveOptions, feasible_patch, fly, optimize_loi,
};
use lunar_targeting::propagate::propagate_state;
use lunar_targeting::{LunarOrbit, SolveControl, Targeter};
use std::hint::black_box;

fn loi(c: &mut Criterion) {
    let targeter = Targeter::embedded_de421();
    let m = targeter.crtbp();
    let fr = targeter.fixed_free_return().unwrap();
    let llo = LunarOrbit::SEED_EXAMPLE;
    let e = targeter.loi_two_body_estimate(&fr, &llo, 10_000.0).unwrap();
    let plan = LoiPlan::from_estimate(&e);
    let f = feasible_patch(m, &fr, &e, &mut SolveControl::default()).unwrap();
    eprintln!(
        "feasible patch: {} iterations, {} evaluations, {:.2} m/s",
        f.iterations,
        f.function_evaluations,
        f.total_dv_km_s * 1e3
    );
    let mut g = c.benchmark_group("loi_crtbp");
    let (t0, y0) = (fr.tli.time_s, fr.tli.state.to_vector6());
    g.bench_function("baseline: TLI → SOI propagation", |b| {
        b.iter(|| black_box(propagate_state(&m.crtbp, t0, &y0, t0 + e.tli_to_loi0_s, &m.integrator, &mut []).unwrap()))
    });
    g.bench_function("two-body estimate (Eqs. 5.1–5.64, with its TLI → SOI event)", |b| {
        b.iter(|| black_box(targeter.loi_two_body_estimate(&fr, &llo, 10_000.0).unwrap()))
    });
    g.bench_function("fly the sequence (Eq. 5.67 mismatch)", |b| b.iter(|| black_box(fly(m, &fr, &plan).unwrap())));
    g.bench_function("feasible patch from the estimate", |b| {
        b.iter(|| black_box(feasible_patch(m, &fr, &e, &mut SolveControl::default()).unwrap()))
    });
    let optimum = |kind: LoiFreeReturn| {
        optimize_loi(m, &fr, &e, kind, LoiLimits::default(), &LoiSolveOptions::default(), &mut SolveControl::default())
            .unwrap()
    };
    for (name, kind) in
        [("fixed", LoiFreeReturn::Fixed), ("general", LoiFreeReturn::General(FreeReturnLimits::default()))]
    {
        let o = optimum(kind);
        eprintln!(
            "optimum from the {name} free return: {:.2} m/s, {} iterations, {} evaluations + {} derivative evaluations",
            o.total_dv_km_s * 1e3,
            o.iterations,
            o.function_evaluations,
            o.derivative_evaluations
        );
    }
    g.sample_size(10);
    g.bench_function("optimal LOI from the fixed free return (§5.2, from the estimate)", |b| {
        b.iter(|| black_box(optimum(LoiFreeReturn::Fixed)))
    });
    g.bench_function("optimal LOI from a general free return (§5.4, from the estimate)", |b| {
        b.iter(|| black_box(optimum(LoiFreeReturn::General(FreeReturnLimits::default()))))
    });
    g.finish();

    let crtbp = optimum(LoiFreeReturn::General(FreeReturnLimits::default()));
    let epoch = EpochTdb::from_tdb_seconds(DEFAULT_FREE_RETURN_EPOCH_TDB_S).unwrap();
    let mut g = c.benchmark_group("loi_de421");
    g.sample_size(10);
    let four_body = EphemerisLoiModel::new(targeter.ephemeris().clone(), epoch, ExtraForces::default()).unwrap();
    let reference = optimize_ephemeris_loi(
        &four_body,
        m,
        &crtbp,
        EphemerisGoal::default(),
        &LoiSolveOptions::default(),
        &mut SolveControl::default(),
    )
    .unwrap();
    g.bench_function("baseline: TLI → LOI-0 propagation in DE421 (Earth, Moon, Sun)", |b| {
        let (t0, t1, y0) = (reference.tli.epoch_tdb_s, reference.burns[0].epoch_tdb_s, reference.tli.state);
        let (dynamics, options) = (&four_body.free_return.dynamics, &four_body.free_return.integrator);
        b.iter(|| black_box(propagate_state(dynamics, t0, &y0, t1, options, &mut []).unwrap()))
    });
    for (name, forces) in [("four-body", ExtraForces::default()), ("J2 + SRP", ExtraForces::seed_j2_and_srp())] {
        let model = EphemerisLoiModel::new(targeter.ephemeris().clone(), epoch, forces).unwrap();
        let solve = || {
            optimize_ephemeris_loi(
                &model,
                m,
                &crtbp,
                EphemerisGoal::default(),
                &LoiSolveOptions::default(),
                &mut SolveControl::default(),
            )
            .unwrap()
        };
        let o = solve();
        eprintln!("DE421 {name}: {:.3} m/s, {} iterations", o.total_dv_km_s * 1e3, o.iterations);
        g.bench_function(format!("optimal LOI in DE421, {name}, from the CRTBP optimum (§6.1)"), |b| {
            b.iter(|| black_box(solve()))
        });
    }
    g.bench_function("impulses → finite burns (§6.2.1), (225°, 120°)", |b| {
        b.iter(|| {
            black_box(
                convert_to_finite_burns(
                    &four_body,
                    &reference,
                    Engine::SEED001,
                    20_000.0,
                    &mut SolveControl::default(),
                )
                .unwrap(),
            )
        })
    });
    let one_burn_llo = LunarOrbit { altitude_km: 100.0, node_longitude_deg: 130.0, inclination_deg: 90.0 };
    let one_burn_impulsive =
        targeter.ephemeris_loi(&one_burn_llo, epoch, ExtraForces::default(), &mut SolveControl::default()).unwrap();
    for (name, impulsive, lunar) in [
        ("three lunar burns at (225°, 120°) (§6.2.2)", &reference, LunarBurns::Three),
        ("one burn at (130°, 90°) (§6.2.5)", &one_burn_impulsive, LunarBurns::One),
    ] {
        let solve =
            || targeter.steered_loi(impulsive, lunar, Engine::SEED001, 20_000.0, &mut SolveControl::default()).unwrap();
        let s = solve();
        eprintln!("steered, {name}: {:.1} kg, {} SQP runs", s.propellant_kg, s.solver_runs);
        g.bench_function(format!("steered finite burns from the impulsive optimum, {name}"), |b| {
            b.iter(|| black_box(solve()))
        });
    }
    g.finish();
}

criterion_group!(benches, loi);
criterion_main!(benches);
