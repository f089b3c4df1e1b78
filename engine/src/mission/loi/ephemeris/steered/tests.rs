use super::super::tests::{model, optimum};
use super::*;
use crate::mission::free_return::ephemeris::DEFAULT_FREE_RETURN_EPOCH_TDB_S;
use crate::mission::loi::ephemeris::ExtraForces;
use crate::mission::loi::optimize::tests::assert_jacobian_matches_differences;
use crate::mission::loi::{LoiLimits, LunarOrbit};

/// The impulsive DE421 optimum into `llo` by the façade (the CLI's path: the CRTBP optimum
/// from a general free return, carried into DE421 at the seed's free-return epoch).
fn impulsive_into(llo: &LunarOrbit) -> (EphemerisLoiModel, EphemerisLoi) {
    let targeter = crate::Targeter::embedded_de421();
    let epoch = crate::astro::EpochTdb::from_tdb_seconds(DEFAULT_FREE_RETURN_EPOCH_TDB_S).unwrap();
    let o = targeter.ephemeris_loi(llo, epoch, ExtraForces::default(), &mut SolveControl::default()).unwrap();
    (model(ExtraForces::default()), o)
}

/// The steered optimum from `impulsive`: the seed's engine, 20000 kg in the LLO.
fn steered(model: &EphemerisLoiModel, impulsive: &EphemerisLoi, lunar: LunarBurns) -> SteeredLoi {
    let (goal, options) = (EphemerisGoal::default(), LoiSolveOptions::default());
    optimize_finite_burns(
        model,
        impulsive,
        lunar,
        Engine::SEED001,
        20_000.0,
        goal,
        &options,
        &mut SolveControl::default(),
    )
    .unwrap()
}

/// §4.2.2.1 for the steered problem: the Jacobian of `derivatives` (STMs of the coasts and
/// the free return, the epoch terms of a non-autonomous model, central differences of the
/// burn arcs alone, the masses' chain through every later duration) against central
/// differences of whole flights, Eq. 4.31's metric below 2.
#[test]
fn section_6_2_2_steered_jacobian_passes_the_eq_4_31_check() {
    let m = model(ExtraForces::default());
    let o = optimum(ExtraForces::default());
    for lunar in [LunarBurns::Three, LunarBurns::One] {
        let (mut problem, x0, _) =
            set_up(&m, &o, lunar, Engine::SEED001, 20_000.0, EphemerisGoal::default(), &mut SolveControl::default())
                .unwrap();
        assert_eq!(problem.n(), if lunar == LunarBurns::Three { 50 } else { 26 });
        let worst = assert_jacobian_matches_differences(&mut problem, &x0);
        eprintln!("{lunar:?}: worst Eq. 4.31 metric {:.3e} at ∂c_{}/∂x_{}", worst.0, worst.1, worst.2);
    }
}

/// Oracle 46 (§6.2.5, (130°, 90°)): the one-burn linearly steered insertion, 7047 kg ± 5 in
/// the seed. Measured here: 7100.9 kg, 53 kg (0.75 %) above the rocket equation for our
/// impulsive optimum's 947.31 m/s (7047.7 kg): the seed's 7047 kg would need no gravity loss
/// at all against our impulsive optimum, so the oracle is not reproduced (docs/loi.md). What
/// is held: the one-burn optimum costs less than its converted start, exceeds the rocket
/// equation by the seed's 0–1.04 % (item 45), and flown forward from TLI reaches the LLO (1 km,
/// 0.01°) and the EEI (item 46's re-flight).
#[test]
fn oracle_46_one_burn_insertion_at_130_90_is_cheaper_than_its_conversion_and_reaches_the_llo() {
    let llo = LunarOrbit { altitude_km: 100.0, node_longitude_deg: 130.0, inclination_deg: 90.0 };
    let (model, impulsive) = impulsive_into(&llo);
    // The impulsive optimum here is already one insertion (LOI-2 and LOI-3 a few mm/s).
    assert!(impulsive.burns[2].dv_km_s.norm() + impulsive.burns[3].dv_km_s.norm() < 1e-3);
    let s = steered(&model, &impulsive, LunarBurns::One);
    eprintln!(
        "one burn: {:.1} kg (converted {:.1}, rocket equation {:.1}, {:+.3} %), {} iterations, longest burn {:.1} s",
        s.propellant_kg,
        s.converted_propellant_kg,
        s.rocket_equation_propellant_kg,
        s.excess_over_rocket_equation_percent,
        s.iterations,
        s.longest_burn_s()
    );
    assert_eq!(s.burns.len(), 2);
    assert!(
        s.propellant_kg < s.converted_propellant_kg - 10.0,
        "{} against {}",
        s.propellant_kg,
        s.converted_propellant_kg
    );
    assert!((0.0..1.04).contains(&s.excess_over_rocket_equation_percent), "{}", s.excess_over_rocket_equation_percent);
    assert_reaches_the_llo(&s, 90.0);
}

fn assert_reaches_the_llo(s: &SteeredLoi, inclination_deg: f64) {
    let r = &s.recheck;
    assert!((r.forward_llo_altitude_km - 100.0).abs() < 1.0, "{}", r.forward_llo_altitude_km);
    assert!((r.forward_llo_inclination_deg - inclination_deg).abs() < 0.01, "{}", r.forward_llo_inclination_deg);
    assert!(r.forward_llo_miss_km < 1.0, "{}", r.forward_llo_miss_km);
    assert!((r.forward_eei_altitude_km - s.eei.altitude_km).abs() < 0.1);
    assert!((r.forward_eei_flight_path_deg - s.eei.flight_path_deg).abs() < 0.01);
    assert!(s.on_free_return_s >= LoiLimits::default().min_free_return_s - 1.0);
    let total: f64 = s.burns.iter().map(|b| b.propellant_kg()).sum();
    assert!((total - s.propellant_kg).abs() < 1e-6);
    assert_eq!(s.burns.last().map(|b| b.mass_after_kg), Some(20_000.0));
}

/// §6.2.2 at (225°, 120°): the three lunar burns optimised from their §6.2.1 conversion
/// (7125.0 kg). Measured: 7114.0 kg, +0.196 % over the rocket equation (7100.1 kg); the seed's
/// linearly steered value here is ≈ 7127 kg (item 11, derived from its optimal-control 7117 kg
/// + 10), so ours is 13 kg lower and flown forward it reaches the LLO. Solved through the
/// scan's `steered_pass` on two workers, next to a cell with no impulsive optimum, which stays
/// empty.
#[test]
fn section_6_2_2_three_steered_burns_at_225_120_cost_less_than_their_conversion() {
    use crate::mission::loi::scan::{EphemerisCell, steered_pass};
    let m = model(ExtraForces::default());
    let o = optimum(ExtraForces::default());
    let cells = vec![vec![
        EphemerisCell { outcome: Ok(o), from_neighbour: false },
        EphemerisCell { outcome: Err("no CRTBP optimum".into()), from_neighbour: false },
    ]];
    let told = std::sync::atomic::AtomicUsize::new(0);
    let tell = |_: usize, total: usize| {
        assert_eq!(total, 2);
        told.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    };
    let options = LoiSolveOptions::default();
    let mut grid =
        steered_pass(&m, &cells, Engine::SEED001, 20_000.0, EphemerisGoal::default(), &options, 2, None, &tell);
    assert_eq!(told.into_inner(), 2);
    assert!(grid[0][1].is_none());
    let s = grid[0][0].take().unwrap().unwrap();
    eprintln!(
        "three burns: {:.1} kg (converted {:.1}, rocket equation {:.1}, {:+.3} %), {} iterations, longest {:.1} s",
        s.propellant_kg,
        s.converted_propellant_kg,
        s.rocket_equation_propellant_kg,
        s.excess_over_rocket_equation_percent,
        s.iterations,
        s.longest_burn_s()
    );
    assert_eq!(s.burns.len(), 4);
    assert!(
        s.propellant_kg < s.converted_propellant_kg - 5.0,
        "{} against {}",
        s.propellant_kg,
        s.converted_propellant_kg
    );
    assert!((0.0..1.04).contains(&s.excess_over_rocket_equation_percent), "{}", s.excess_over_rocket_equation_percent);
    assert!((s.incoming_perilune_altitude_km - 100.0).abs() < 1e-2, "{}", s.incoming_perilune_altitude_km);
    assert_reaches_the_llo(&s, 120.0);
}

/// Fig. 6.18's minimum (§6.2.4): ≈ 6300 kg of propellant at i = 180° with linearly steered
/// burns, where the impulsive optimum is ≈ 858 m/s (oracle 38; the seed's cross-check: the
/// rocket equation gives 6288.8 kg). Measured at (0°, 180°): 857.700 m/s impulsive, 6298.8 kg
/// steered (converted 6338.4). The seed's figure is a map read to three figures, so ± 15 kg.
#[test]
fn fig_6_18_minimum_propellant_at_i_180_is_6300_kg() {
    let llo = LunarOrbit { altitude_km: 100.0, node_longitude_deg: 0.0, inclination_deg: 180.0 };
    let (model, impulsive) = impulsive_into(&llo);
    assert!((impulsive.total_dv_km_s * 1e3 - 858.0).abs() < 3.0, "{}", impulsive.total_dv_km_s * 1e3);
    let s = steered(&model, &impulsive, LunarBurns::Three);
    eprintln!(
        "i = 180°: {:.1} kg (converted {:.1}), {} SQP runs",
        s.propellant_kg, s.converted_propellant_kg, s.solver_runs
    );
    assert!((s.propellant_kg - 6300.0).abs() < 15.0, "{}", s.propellant_kg);
    assert!(s.propellant_kg < s.converted_propellant_kg);
    assert!((0.0..1.04).contains(&s.excess_over_rocket_equation_percent), "{}", s.excess_over_rocket_equation_percent);
    assert_reaches_the_llo(&s, 180.0);
}
