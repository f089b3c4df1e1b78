//! Single LOI requests as a rig makes them (issue 32): one cold request for its own LLO, through
//! the façade, started from the embedded atlas of solved optima. The heavy sweep (≥ 200 random
//! LLOs, atlas against estimate) is `lunar-target loi robustness`; docs/loi.md has its numbers.

use crate::rng::SplitMix64;
use lunar_targeting::mission::loi::atlas::{AtlasKind, LoiAtlas, LoiStart};
use lunar_targeting::mission::loi::scan::ScanSetup;
use lunar_targeting::mission::loi::{FreeReturnLimits, LoiLimits, LoiSolveOptions};
use lunar_targeting::{LoiFreeReturn, LoiOptions, LunarOrbit, SolveControl, Targeter};

fn general() -> LoiFreeReturn {
    LoiFreeReturn::General(FreeReturnLimits::default())
}

/// Both embedded atlases parse, hold for the problem the façade, the CLI and the daemon solve
/// (the fixed 0Ai free return, 100 km, the seed's limits), and cover the seed's 10° grid but for
/// the cells the scan left unsolved (docs/loi.md lists them).
#[test]
fn the_embedded_atlases_serve_the_facades_problem() {
    let targeter = Targeter::embedded_de421();
    let free_return = targeter.fixed_free_return().unwrap();
    for (kind, loi_kind, at_least) in
        [(AtlasKind::Fixed, LoiFreeReturn::Fixed, 350), (AtlasKind::General, general(), 355)]
    {
        let atlas = LoiAtlas::embedded(kind).unwrap_or_else(|| panic!("the {kind:?} atlas is embedded and parses"));
        let setup = |altitude_km: f64, limits: LoiLimits| ScanSetup {
            model: targeter.crtbp(),
            free_return: &free_return,
            altitude_km,
            capture_apolune_radius_km: 10_000.0,
            kind: loi_kind,
            limits,
            options: LoiSolveOptions::default(),
        };
        assert!(atlas.serves(&setup(100.0, LoiLimits::default())), "{kind:?}");
        assert!(atlas.cells.len() >= at_least, "{kind:?}: {} cells", atlas.cells.len());
        // Not for another altitude or other limits: those optima are other optima.
        assert!(!atlas.serves(&setup(150.0, LoiLimits::default())));
        let limits = LoiLimits { min_free_return_s: 2.0 * 86_400.0, ..LoiLimits::default() };
        assert!(!atlas.serves(&setup(100.0, limits)));
    }
}

/// Issue 32's cells where a single request failed although the scan solved them, fixed free
/// return: (90°, 150°) ended in a QP failure at 1152.8 m/s, (210°, 110°) at the iteration limit.
/// From the atlas each is the scan's own optimum, feasible when re-flown from TLI.
#[test]
fn grid_llos_a_single_request_failed_get_the_scans_optimum() {
    let targeter = Targeter::embedded_de421();
    let free_return = targeter.fixed_free_return().unwrap();
    let atlas = LoiAtlas::embedded(AtlasKind::Fixed).unwrap();
    for (node, inclination) in [(90.0, 150.0), (210.0, 110.0)] {
        let llo = LunarOrbit { altitude_km: 100.0, node_longitude_deg: node, inclination_deg: inclination };
        let scan_cost = atlas.nearest(&llo, 1, 1e-6)[0].total_dv_km_s;
        let s = targeter
            .search_loi(&free_return, &llo, LoiFreeReturn::Fixed, &LoiOptions::default(), &mut SolveControl::default())
            .unwrap_or_else(|e| panic!("({node}°, {inclination}°): {e}"));
        assert_eq!(s.start, LoiStart::Atlas { node_longitude_deg: node, inclination_deg: inclination });
        assert!(
            s.optimum.total_dv_km_s <= scan_cost + 1e-7,
            "{} against the scan's {scan_cost}",
            s.optimum.total_dv_km_s
        );
        assert!(s.optimum.recheck.forward_llo_miss_km < 0.1, "{:?}", s.optimum.recheck);
        assert!(s.work.attempts >= 1 && s.work.iterations >= 1);
    }
}

/// Cold requests at LLOs drawn at random (seed 32; Ω in [0°, 360°), i in [90°, 180°]), general
/// free return as the daemon solves it: every one reaches an optimum that, re-flown forward from
/// TLI, arrives within 0.1 km of its LLO state (issue 32's acceptance; the 200-LLO sweep is the
/// CLI's), and costs no more than the atlas's nearest solved cell plus what the orientation
/// change can cost (a bound that fails when a request lands in a dearer family: 100 m/s).
#[test]
fn cold_requests_at_random_llos_are_solved() {
    let targeter = Targeter::embedded_de421();
    let free_return = targeter.fixed_free_return().unwrap();
    let atlas = LoiAtlas::embedded(AtlasKind::General).unwrap();
    let mut rng = SplitMix64(32);
    for _ in 0..3 {
        let llo = LunarOrbit {
            altitude_km: 100.0,
            node_longitude_deg: rng.uniform(0.0, 360.0),
            inclination_deg: rng.uniform(90.0, 180.0),
        };
        let s = targeter
            .search_loi(&free_return, &llo, general(), &LoiOptions::default(), &mut SolveControl::default())
            .unwrap_or_else(|e| panic!("{llo:?}: {e}"));
        assert!(s.optimum.recheck.forward_llo_miss_km < 0.1, "{llo:?}: {:?}", s.optimum.recheck);
        let nearest = atlas.nearest(&llo, 1, 15.0)[0].total_dv_km_s;
        assert!(s.optimum.total_dv_km_s < nearest + 0.1, "{llo:?}: {} against {nearest}", s.optimum.total_dv_km_s);
    }
}
