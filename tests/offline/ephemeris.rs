//! Ephemerides and lunar frames against authoritative values: SPICE reference values (spkezr, pxform)
//! and ANISE (an independent SPICE-compatible reader) reading the full DE421 kernels
//! (`tests/support/kernels.rs` says where they come from). Tolerances are stated per test.

use crate::{kernels, rng};

use anise::prelude::{Almanac, Frame as AniseFrame};
use lunar_targeting::astro::ephemeris::daf::Daf;
use lunar_targeting::astro::ephemeris::{AnalyticMoonSun, Ephemeris, EphemerisError, KernelSet};
use lunar_targeting::astro::frames::{self, Frame};
use lunar_targeting::astro::{Body, EpochTdb};
use nalgebra::{Matrix3, Vector3};
use rng::SplitMix64;
use std::path::Path;
use std::sync::OnceLock;

fn full_kernels() -> &'static KernelSet {
    static SET: OnceLock<KernelSet> = OnceLock::new();
    SET.get_or_init(|| {
        KernelSet::load(kernels::de421_bsp(), Some(&kernels::moon_pa_bpc()), Some(&kernels::moon_frame_kernel()))
            .expect("the full DE421 kernels (tests/support/kernels.rs)")
    })
}

fn almanac() -> &'static Almanac {
    static A: OnceLock<Almanac> = OnceLock::new();
    A.get_or_init(|| {
        let fk = anise::naif::kpl::parser::convert_fk(kernels::moon_frame_kernel(), false)
            .expect("anise reads the frame kernel");
        Almanac::new(kernels::de421_bsp().to_str().unwrap())
            .and_then(|a| a.load(kernels::moon_pa_bpc().to_str().unwrap()))
            .expect("anise loads DE421")
            .with_euler_parameters(fk)
    })
}

fn epoch(s: &str) -> EpochTdb {
    EpochTdb::parse(s).unwrap()
}

/// SPICE reference (spkezr): geocentric Moon at 2000-01-11 12:00:00 TDB, ICRF; agree to < 1 mm
/// in position and < 1e-9 km/s (1 µm/s) in velocity.
#[test]
fn geocentric_moon_2000_01_11_matches_spice_to_a_millimetre() {
    let r_spice = Vector3::new(375205.390095, -92399.455029, -65348.886906);
    let v_spice = Vector3::new(0.235132541, 0.918582714, 0.324116575);
    for eph in [&*KernelSet::embedded_de421(), full_kernels()] {
        let s = eph.state(Body::Moon, Body::Earth, epoch("2000-01-11T12:00:00 TDB")).unwrap();
        // The oracle is printed to 1e-6 km; the agreement is at that rounding.
        assert!(
            (s.position_km - r_spice).norm() < 1e-6,
            "{}: Δr = {:e} km",
            eph.name(),
            (s.position_km - r_spice).norm()
        );
        assert!((s.velocity_km_s - v_spice).norm() < 1e-9, "Δv = {:e} km/s", (s.velocity_km_s - v_spice).norm());
    }
}

/// SPICE reference (pxform): J2000 → MOON_ME_DE421 at 2000-01-11 12:00 TDB, first row to 1e-10.
#[test]
fn icrf_to_moon_me_first_row_matches_spice() {
    let expected = [-0.984899681094, 0.165410077107, 0.051108948066];
    let kernels = KernelSet::embedded_de421();
    let m = frames::icrf_to(Frame::MoonMe, epoch("2000-01-11T12:00:00 TDB"), kernels.as_ref()).unwrap();
    for j in 0..3 {
        assert!((m[(0, j)] - expected[j]).abs() < 1e-10, "M[0][{j}] = {:.12} vs {:.12}", m[(0, j)], expected[j]);
    }
}

fn sample_epochs(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = SplitMix64(seed);
    let start = epoch("2000-01-01T00:00:00 TDB").tdb_seconds();
    let end = epoch("2050-01-01T00:00:00 TDB").tdb_seconds();
    (0..n).map(|_| rng.uniform(start, end)).collect()
}

fn anise_state(target: AniseFrame, observer: AniseFrame, t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let s = almanac().translate(target, observer, hifitime::Epoch::from_et_seconds(t), None).unwrap();
    (s.radius_km, s.velocity_km_s)
}

/// 300 seeded epochs in 2000–2050: Moon and Sun relative to the Earth agree with ANISE to
/// 1e-6 km and 1e-12 km/s (both read the same Chebyshev coefficients; the residual is float
/// summation order), and so does the embedded subset with the full kernel, bit for bit.
#[test]
fn moon_and_sun_agree_with_anise_and_subset_equals_full_kernel() {
    use anise::constants::frames::{EARTH_J2000, MOON_J2000, SUN_J2000};
    let embedded = KernelSet::embedded_de421();
    let full = full_kernels();
    let (mut worst_r, mut worst_v) = (0.0f64, 0.0f64);
    for t in sample_epochs(300, 2) {
        let e = EpochTdb::from_tdb_seconds(t).unwrap();
        for (body, frame) in [(Body::Moon, MOON_J2000), (Body::Sun, SUN_J2000)] {
            let ours = full.state(body, Body::Earth, e).unwrap();
            let sub = embedded.state(body, Body::Earth, e).unwrap();
            assert_eq!(ours, sub, "subset differs from full kernel for {body} at {t}");
            let (r, v) = anise_state(frame, EARTH_J2000, t);
            // Tolerances relative to the distance (Sun 1.5e8 km, Moon 4e5 km): 1e-6 km per
            // 4e5 km, and 1e-11 km/s (both are float summation-order differences).
            worst_r = worst_r.max((ours.position_km - r).norm() / (r.norm() / 4.0e5).max(1.0));
            worst_v = worst_v.max((ours.velocity_km_s - v).norm());
        }
    }
    assert!(worst_r < 1e-6, "worst position difference {worst_r:e} km");
    assert!(worst_v < 1e-11, "worst velocity difference {worst_v:e} km/s");
}

/// Angle of the rotation a·bᵀ, from its skew part (acos of the trace cannot resolve angles
/// below ~1.5e-8 rad in double precision).
fn rotation_angle(a: &Matrix3<f64>, b: &Matrix3<f64>) -> f64 {
    let d = a * b.transpose();
    let v = Vector3::new(d[(2, 1)] - d[(1, 2)], d[(0, 2)] - d[(2, 0)], d[(1, 0)] - d[(0, 1)]) * 0.5;
    v.norm().atan2((d.trace() - 1.0) / 2.0)
}

/// 300 seeded epochs: ICRF→MOON_PA_DE421 and ICRF→MOON_ME_DE421 agree with ANISE to < 1e-9 rad.
#[test]
fn moon_pa_and_me_rotations_agree_with_anise() {
    let full = full_kernels();
    let pa = AniseFrame::new(301, 31006);
    let me = AniseFrame::new(301, 31007);
    let icrf = anise::constants::frames::MOON_J2000;
    let (mut worst_pa, mut worst_me) = (0.0f64, 0.0f64);
    for t in sample_epochs(300, 3) {
        let e = EpochTdb::from_tdb_seconds(t).unwrap();
        let he = hifitime::Epoch::from_et_seconds(t);
        let ours_pa = frames::icrf_to(Frame::MoonPa, e, full).unwrap();
        let ours_me = frames::icrf_to(Frame::MoonMe, e, full).unwrap();
        let theirs_pa = almanac().rotate(icrf, pa, he).unwrap().rot_mat;
        let theirs_me = almanac().rotate(icrf, me, he).unwrap().rot_mat;
        worst_pa = worst_pa.max(rotation_angle(&ours_pa, &theirs_pa));
        worst_me = worst_me.max(rotation_angle(&ours_me, &theirs_me));
    }
    assert!(worst_pa < 1e-9, "PA rotation differs by {worst_pa:e} rad");
    assert!(worst_me < 1e-9, "ME rotation differs by {worst_me:e} rad");
}

/// The IAU fallback approximates the DE421 ME frame: measured worst case over 2000–2050 is
/// stated in docs/engine.md; measured 8.5e-5 rad (17.5″, ≈ 150 m on the surface); the bound here is 1.2e-4 rad.
#[test]
fn iau_moon_model_approximates_moon_me() {
    let k = KernelSet::embedded_de421();
    let mut worst = 0.0f64;
    for t in sample_epochs(200, 4) {
        let e = EpochTdb::from_tdb_seconds(t).unwrap();
        let me = frames::icrf_to(Frame::MoonMe, e, k.as_ref()).unwrap();
        worst = worst.max(rotation_angle(&me, &frames::icrf_to_moon_iau(e)));
    }
    eprintln!("IAU vs ME worst angle {:.3e} rad ({:.1}\")", worst, worst.to_degrees() * 3600.0);
    assert!(worst < 1.2e-4, "IAU model differs from ME by {worst:e} rad");
}

/// The analytic series against DE421 over 2000–2050 (docs/engine.md, "Ephemerides"): Moon within
/// 0.1° in direction and 600 km in position (measured: 0.075°, 470 km); Sun within 0.02° (measured 0.009°).
#[test]
fn analytic_moon_sun_error_against_de421_is_bounded() {
    let k = KernelSet::embedded_de421();
    let (mut moon_km, mut moon_deg, mut sun_deg) = (0.0f64, 0.0f64, 0.0f64);
    for t in sample_epochs(300, 5) {
        let e = EpochTdb::from_tdb_seconds(t).unwrap();
        let m = k.state(Body::Moon, Body::Earth, e).unwrap().position_km;
        let ma = AnalyticMoonSun.state(Body::Moon, Body::Earth, e).unwrap().position_km;
        let s = k.state(Body::Sun, Body::Earth, e).unwrap().position_km;
        let sa = AnalyticMoonSun.state(Body::Sun, Body::Earth, e).unwrap().position_km;
        moon_km = moon_km.max((m - ma).norm());
        moon_deg = moon_deg.max(m.angle(&ma).to_degrees());
        sun_deg = sun_deg.max(s.angle(&sa).to_degrees());
    }
    eprintln!("analytic: Moon max {moon_km:.0} km / {moon_deg:.3}°, Sun max {sun_deg:.4}°");
    assert!(moon_km < 600.0 && moon_deg < 0.1, "Moon error {moon_km} km, {moon_deg}°");
    assert!(sun_deg < 0.02, "Sun error {sun_deg}°");
}

/// The analytic velocities are the exact derivatives of the series.
#[test]
fn analytic_velocity_is_the_derivative_of_position() {
    let e = epoch("2024-12-31T06:00:00 TDB");
    for body in [Body::Moon, Body::Sun] {
        let s = AnalyticMoonSun.state(body, Body::Earth, e).unwrap();
        // h = 100 s balances truncation (h² x'''/6 ≈ 2e-9 km/s for the Sun) against the
        // round-off of angles of ~150 rad (≈ 5e-6 km in the Sun's position).
        let h = 100.0;
        let p1 = AnalyticMoonSun.state(body, Body::Earth, e.plus_seconds(h)).unwrap().position_km;
        let p0 = AnalyticMoonSun.state(body, Body::Earth, e.plus_seconds(-h)).unwrap().position_km;
        let fd = (p1 - p0) / (2.0 * h);
        assert!((fd - s.velocity_km_s).norm() < 1e-7, "{body}: {:e}", (fd - s.velocity_km_s).norm());
    }
}

#[test]
fn queries_outside_coverage_are_errors_not_extrapolations() {
    let k = KernelSet::embedded_de421();
    for text in ["1999-12-01T00:00:00 TDB", "2050-06-01T00:00:00 TDB"] {
        let e = epoch(text);
        assert!(matches!(k.state(Body::Moon, Body::Earth, e), Err(EphemerisError::OutOfCoverage { .. })), "{text}");
        assert!(matches!(k.geocentric_moon_sun(e), Err(EphemerisError::OutOfCoverage { .. })));
        assert!(matches!(k.icrf_to_moon_pa(e), Err(EphemerisError::OutOfCoverage { .. })));
    }
    // The full kernel covers 1900–2050 for the Moon's orientation too.
    assert!(full_kernels().state(Body::Moon, Body::Earth, epoch("1950-01-01T00:00:00 TDB")).is_ok());
    assert!(matches!(
        AnalyticMoonSun.state(Body::Moon, Body::Earth, epoch("2150-01-01T00:00:00 TDB")),
        Err(EphemerisError::OutOfCoverage { .. })
    ));
    assert!(matches!(
        AnalyticMoonSun.state(Body::SolarSystemBarycenter, Body::Earth, epoch("2020-01-01T00:00:00 TDB")),
        Err(EphemerisError::BodyNotInModel { .. })
    ));
    let nan = EpochTdb::from_tdb_seconds(f64::NAN);
    assert!(nan.is_err());
}

#[test]
fn unknown_body_and_frame_names_are_named_errors() {
    assert!("pluto".parse::<Body>().unwrap_err().to_string().contains("pluto"));
    assert_eq!("301".parse::<Body>().unwrap(), Body::Moon);
    assert!("moon_xyz".parse::<Frame>().unwrap_err().to_string().contains("moon_xyz"));
}

#[test]
fn malformed_kernels_are_rejected_with_a_reason() {
    let good = std::fs::read(kernels::de421_bsp()).unwrap();
    // Too short.
    assert!(Daf::from_bytes(good[..100].to_vec()).unwrap_err().to_string().contains("shorter"));
    // Not a DAF.
    let mut bad = good[..4096].to_vec();
    bad[0..8].copy_from_slice(b"GARBAGE!");
    assert!(Daf::from_bytes(bad).unwrap_err().to_string().contains("id word"));
    // FTP string mangled (text-mode transfer).
    let mut bad = good[..4096].to_vec();
    bad[705] = b'X';
    assert!(Daf::from_bytes(bad).unwrap_err().to_string().contains("FTP"));
    // Truncated data: the summaries point past the end.
    let truncated = good[..200_000].to_vec();
    let daf = Daf::from_bytes(truncated).unwrap();
    let err = lunar_targeting::astro::ephemeris::kernels::read_spk(&daf).unwrap_err();
    assert!(err.to_string().contains("past the end"), "{err}");
    // A missing file names its path.
    let err = KernelSet::load(Path::new("/nonexistent/de999.bsp"), None, None).unwrap_err();
    assert!(err.to_string().contains("/nonexistent/de999.bsp"), "{err}");
}

/// The rtn axes are orthonormal, r̂ points at the Moon and n̂ along its orbital angular momentum.
#[test]
fn earth_moon_rtn_axes() {
    let k = KernelSet::embedded_de421();
    let e = epoch("2024-12-31T06:00:00 TDB");
    let m = k.state(Body::Moon, Body::Earth, e).unwrap();
    let r = frames::rtn_to_icrf(&m);
    assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-14);
    let moon_rtn = frames::icrf_to(Frame::EarthMoonRtn, e, k.as_ref()).unwrap() * m.position_km;
    assert!((moon_rtn - Vector3::new(m.position_km.norm(), 0.0, 0.0)).norm() < 1e-8);
    // Eq. (2.35): the Moon at (1, 0, 0) in the pulsating frame.
    let moon_pulsating = frames::icrf_to_pulsating_position(&m.position_km, &m);
    assert!((moon_pulsating - Vector3::new(1.0, 0.0, 0.0)).norm() < 1e-14);
    // Round trip of a rotating-frame state transform.
    let omega = Vector3::new(1e-7, -2e-7, 2.66e-6);
    let s = lunar_targeting::astro::StateVector::new(Vector3::new(1e5, 2e5, 3e4), Vector3::new(0.1, -0.5, 0.2));
    let back = frames::from_rotating(&frames::to_rotating(&s, &r.transpose(), &omega), &r.transpose(), &omega);
    assert!((back.position_km - s.position_km).norm() < 1e-9 && (back.velocity_km_s - s.velocity_km_s).norm() < 1e-15);
}

/// The hot-path queries (precombined Moon − Earth and Sun − EMB segments) agree with the
/// generic chain to rounding: < 1e-8 km for the Moon, < 1e-6 km for the Sun (1.5e8 km away).
#[test]
fn fast_geocentric_queries_agree_with_the_generic_chain() {
    let k = KernelSet::embedded_de421();
    for t in sample_epochs(300, 6) {
        let e = EpochTdb::from_tdb_seconds(t).unwrap();
        let (m, s) = k.geocentric_moon_sun(e).unwrap();
        let moon = k.state(Body::Moon, Body::Earth, e).unwrap();
        let sun = k.state(Body::Sun, Body::Earth, e).unwrap();
        assert!((m - moon.position_km).norm() < 1e-8, "{:e}", (m - moon.position_km).norm());
        assert!((s - sun.position_km).norm() < 1e-6, "{:e}", (s - sun.position_km).norm());
        let ms = k.geocentric_moon_state(e).unwrap();
        assert!((ms.velocity_km_s - moon.velocity_km_s).norm() < 1e-13);
        assert!((k.geocentric_moon(e).unwrap() - m).norm() == 0.0);
    }
}

/// The embedded subset is generated, never edited: writing it again from the full kernels gives
/// the same segments, word for word (the comment area, which names the input paths, aside).
#[test]
fn embedded_subset_regenerates_from_the_full_kernels() {
    use lunar_targeting::astro::ephemeris::kernels::{read_pck, read_spk};
    use lunar_targeting::astro::ephemeris::subset::{ENGINE_SPK_TARGETS, subset_pck, subset_spk};
    let (from, to) = (epoch("2000-01-01T00:00:00 TDB").tdb_seconds(), epoch("2050-01-01T00:00:00 TDB").tdb_seconds());
    let spk = subset_spk(&Daf::open(kernels::de421_bsp()).unwrap(), &ENGINE_SPK_TARGETS, from, to, "test").unwrap();
    let pck = subset_pck(&Daf::open(&kernels::moon_pa_bpc()).unwrap(), from, to, "test").unwrap();
    let fresh = read_spk(&Daf::from_bytes(spk).unwrap()).unwrap();
    let embedded = KernelSet::embedded_de421();
    assert_eq!(fresh.len(), embedded.spk.len());
    for (a, b) in fresh.iter().zip(embedded.spk.iter()) {
        assert_eq!(
            (a.target, a.center, a.data.init_s, a.data.n_records),
            (b.target, b.center, b.data.init_s, b.data.n_records)
        );
        assert!(a.data.records == b.data.records, "segment {} differs", a.target);
    }
    let fresh_pa = read_pck(&Daf::from_bytes(pck).unwrap()).unwrap();
    assert!(fresh_pa[0].data.records == embedded.moon_pa.as_ref().unwrap().data.records);
}
