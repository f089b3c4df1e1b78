//! Lunar-orbit insertion from a free return (seed-001 chapter 5) through the façade and the CLI.
//! The oracles themselves (Tables 5.1 and 5.2, oracles 2, 10, 23, 24 in docs/seed-notes.md) are
//! unit tests in `engine/src/mission/loi/estimate.rs`; here: the library's front door reaches the
//! same numbers, and the `loi estimate` command carries them and refuses bad input by name.

use lunar_targeting::{LoiError, LoiFreeReturn, LunarOrbit, SolveControl, Targeter};
use std::process::Command;

/// Through the façade, from the free return solved from the two-body seed alone: Table 5.1's
/// initial total 1735 m/s (oracle 23, ±3 m/s) and every burn time within 10 s.
#[test]
fn facade_estimate_reproduces_table_5_1() {
    let targeter = Targeter::embedded_de421();
    let fr = targeter.fixed_free_return().unwrap();
    let e = targeter.loi_two_body_estimate(&fr, &LunarOrbit::SEED_EXAMPLE, 10_000.0).unwrap();
    assert!((e.total_dv_km_s * 1e3 - 1735.29).abs() < 3.0, "{}", e.total_dv_km_s * 1e3);
    for (b, t) in e.burns.iter().zip([-101_715.0, -50_314.0, -27_510.0, -7_072.0]) {
        assert!((b.time_from_llo_epoch_s - t).abs() < 10.0, "{}: {}", b.label, b.time_from_llo_epoch_s);
    }
    // A posigrade or a retrograde LLO elsewhere on the grid still has an estimate, with LOI-3
    // the circularisation of oracle 10 (489.5 m/s) whatever the orientation.
    for (node, inclination) in [(0.0, 90.0), (90.0, 135.0), (180.0, 180.0), (315.0, 95.0)] {
        let llo = LunarOrbit { node_longitude_deg: node, inclination_deg: inclination, ..LunarOrbit::SEED_EXAMPLE };
        let e = targeter.loi_two_body_estimate(&fr, &llo, 10_000.0).unwrap();
        assert!((e.burns[3].dv_km_s.norm() - 0.4895).abs() < 1e-4, "({node}, {inclination})");
        assert!(e.burns.windows(2).all(|w| w[0].time_from_llo_epoch_s < w[1].time_from_llo_epoch_s));
    }
    let low = LunarOrbit { altitude_km: 20.0, ..LunarOrbit::SEED_EXAMPLE };
    assert!(matches!(
        targeter.loi_two_body_estimate(&fr, &low, 10_000.0),
        Err(LoiError::InvalidInput { field: "llo.altitude_km", .. })
    ));
}

/// `loi estimate --json` gives the burn plan with its frame named; a bad inclination exits 1
/// and names the field.
#[test]
fn cli_loi_estimate() {
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let out = Command::new(bin).args(["loi", "estimate", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((v["total_dv_km_s"].as_f64().unwrap() - 1.73529).abs() < 1e-4);
    assert_eq!(v["burns"].as_array().unwrap().len(), 4);
    assert_eq!(v["burns"][1]["label"], "LOI-1");
    assert_eq!(v["burns"][1]["dv_rotating_km_s"].as_array().unwrap().len(), 3);
    assert!(v["frame"].as_str().unwrap().contains("rotating"));
    let miss = &v["patch_mismatch"]["position_km"];
    assert!((miss[0].as_f64().unwrap() - 7603.826).abs() < 1.0, "{miss}");

    let bad = Command::new(bin).args(["loi", "estimate", "--inclination-deg", "200"]).output().unwrap();
    assert_eq!(bad.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("llo.inclination_deg"));
}

/// `loi map` writes the Fig. 5.4 grid as CSV and SVG, every cell solved, its extremes printed.
#[test]
fn cli_loi_map() {
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let dir = std::env::temp_dir().join(format!("loi-map-{}", std::process::id()));
    let stem = dir.join("map");
    let out = Command::new(bin).args(["loi", "map", "--step-deg", "30", "--out"]).arg(&stem).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("map.csv")).unwrap();
    // Ω 0..330 (12) × i 90..180 (4), plus the header.
    assert_eq!(csv.lines().count(), 1 + 12 * 4, "{csv}");
    assert!(csv.lines().skip(1).all(|l| l.split(',').nth(2).is_some_and(|v| v.parse::<f64>().is_ok())));
    let svg = std::fs::read_to_string(dir.join("map.svg")).unwrap();
    assert!(svg.starts_with("<svg") || svg.starts_with("<?xml"), "{}", &svg[..40.min(svg.len())]);
    assert!(String::from_utf8_lossy(&out.stdout).contains("48 of 48 orientations"));
    let _ = std::fs::remove_dir_all(dir);
}

/// The optimum through the façade in three lines, at the extremes of the fixed-free-return scan
/// (oracle 27, Fig. 5.9, ± 5 m/s): the maximum 1351 m/s at (30°, 90°) and (210°, 90°), the
/// minimum 925 m/s at i = 180°. Ours: 1348.72, 1351.42, 925.29 m/s. Every optimum is feasible
/// when re-flown forward from TLI.
#[test]
fn oracle_27_scan_extremes_through_the_facade() {
    let targeter = Targeter::embedded_de421();
    let fr = targeter.fixed_free_return().unwrap();
    for (node, inclination, want) in [(30.0, 90.0, 1351.0), (210.0, 90.0, 1351.0), (0.0, 180.0, 925.0)] {
        let llo = LunarOrbit { node_longitude_deg: node, inclination_deg: inclination, ..LunarOrbit::SEED_EXAMPLE };
        let o = targeter.optimal_loi(&fr, &llo, LoiFreeReturn::Fixed, &mut SolveControl::default()).unwrap();
        let got = o.total_dv_km_s * 1e3;
        assert!((got - want).abs() < 5.0, "({node}, {inclination}): {got} m/s, the seed {want}");
        assert!(o.recheck.forward_llo_miss_km < 1e-3, "({node}, {inclination}): {:?}", o.recheck);
    }
}

/// `loi optimize --json` carries the plan in both frames, the constraints with their
/// multipliers and the re-checks; `--model de421` and a bad inclination are refused by name.
#[test]
fn cli_loi_optimize_de421_with_finite_burns() {
    // Oracle 37 through the CLI (953.386 m/s ± 1, seed §6.1.6.2) and the §6.2.1 conversion
    // (oracle 11: 0–1.04 % above the rocket equation).
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let dir = std::env::temp_dir().join(format!("lt-loi-de421-{}", std::process::id()));
    let stem = dir.join("flight");
    let stem_text = stem.to_str().unwrap();
    let args = [
        "loi",
        "optimize",
        "--model",
        "de421",
        "--free-return",
        "general",
        "--finite-burns",
        "--json",
        "--plot",
        stem_text,
    ];
    let out = Command::new(bin).args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let total = v["total_dv_km_s"].as_f64().unwrap() * 1e3;
    assert!((total - 953.386).abs() < 1.0, "{total}");
    assert_eq!(v["model"], "de421");
    assert!((v["recheck"]["forward_llo_altitude_km"].as_f64().unwrap() - 100.0).abs() < 1.0);
    assert!((v["recheck"]["forward_llo_inclination_deg"].as_f64().unwrap() - 120.0).abs() < 0.01);
    let f = &v["finite_burns"];
    let excess = f["excess_over_rocket_equation_percent"].as_f64().unwrap();
    assert!((0.0..=1.04).contains(&excess), "{excess}");
    let burns = f["burns"].as_array().unwrap();
    assert_eq!(burns.len(), 4);
    assert_eq!(burns[3]["burn"]["mass_after_kg"].as_f64().unwrap(), 20_000.0);
    assert_eq!(burns[0]["burn"]["steering"]["law"], "linear");
    for suffix in [".svg", "-moon.svg"] {
        let svg = std::fs::read_to_string(format!("{stem_text}{suffix}")).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("LOI-3 → LLO epoch"), "{suffix}");
    }
    // The trajectory panels (issue 18): three paths against the ephemeris Moon, every burn marked.
    let panels = std::fs::read_to_string(format!("{stem_text}-panels.svg")).unwrap();
    let doc = roxmltree::Document::parse(&panels).expect("well-formed XML");
    assert_eq!(doc.descendants().filter(|n| n.attribute("class") == Some("trajectory")).count(), 3);
    let labels: Vec<&str> =
        doc.descendants().filter(|n| n.attribute("class") == Some("label")).filter_map(|n| n.text()).collect();
    for burn in ["TLI", "LOI-0 (", "LOI-1 (", "LOI-2 (", "LOI-3 ("] {
        assert!(labels.iter().any(|l| l.starts_with(burn)), "{burn}: {labels:?}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// `--steered-burns one` (seed-001 §6.2.5) through the CLI: the JSON carries the optimised
/// burns next to the conversion, LOI-0 and one lunar burn, the last ending at 20000 kg, cheaper
/// than the conversion and re-flown into the LLO (oracle 46's case; the number is in the
/// library test and docs/loi.md).
#[test]
fn cli_loi_optimize_de421_steered_one_burn() {
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let args = [
        "loi",
        "optimize",
        "--model",
        "de421",
        "--free-return",
        "general",
        "--node-deg",
        "130",
        "--inclination-deg",
        "90",
        "--steered-burns",
        "one",
        "--json",
    ];
    let out = Command::new(bin).args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let s = &v["steered_burns"];
    assert_eq!(s["lunar_burns"], "one");
    let burns = s["burns"].as_array().unwrap();
    let labels: Vec<&str> = burns.iter().map(|b| b["label"].as_str().unwrap()).collect();
    assert_eq!(labels, ["LOI-0", "LOI-3"]);
    assert_eq!(burns[1]["mass_after_kg"].as_f64().unwrap(), 20_000.0);
    assert_eq!(burns[1]["steering"]["law"], "linear");
    assert!(s["propellant_kg"].as_f64().unwrap() < s["converted_propellant_kg"].as_f64().unwrap());
    assert!((s["recheck"]["forward_llo_inclination_deg"].as_f64().unwrap() - 90.0).abs() < 0.01);
    assert!(v["steered_solve_time_s"].as_f64().unwrap() > 0.0);
}

/// `loi scan --model de421` at i = 180° on a 90° grid (five cells): every CSV row has the
/// header's fields (the steered columns are appended to every row, solved or not), and the
/// summary is printed.
#[test]
fn cli_loi_scan_de421_rows_have_the_header_fields() {
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let dir = std::env::temp_dir().join(format!("lt-loi-scan-de421-{}", std::process::id()));
    let stem = dir.join("scan");
    let args = [
        "loi",
        "scan",
        "--model",
        "de421",
        "--free-return",
        "general",
        "--step-deg",
        "90",
        "--inclination-min-deg",
        "180",
        "--quiet",
        "--out",
        stem.to_str().unwrap(),
    ];
    let out = Command::new(bin).args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("LLOs optimised in DE421"));
    let csv = std::fs::read_to_string(stem.with_extension("csv")).unwrap();
    // Fields of a CSV line, commas inside quotes not counted.
    let fields = |line: &str| 1 + line.split('"').step_by(2).map(|outside| outside.matches(',').count()).sum::<usize>();
    let mut lines = csv.lines();
    let header = fields(lines.next().unwrap());
    assert!(header >= 19);
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), 5);
    for row in rows {
        assert_eq!(fields(row), header, "{row}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn cli_loi_epochs_writes_the_sweep() {
    // Oracle 42's range (945–970 m/s) on two free-return epochs a day apart, through the CLI.
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let dir = std::env::temp_dir().join(format!("lt-loi-epochs-{}", std::process::id()));
    let stem = dir.join("sweep");
    let args = [
        "loi",
        "epochs",
        "--from",
        "2025-01-16T06:00:00 TDB",
        "--to",
        "2025-01-17T06:00:00 TDB",
        "--step-days",
        "1",
        "--out",
        stem.to_str().unwrap(),
    ];
    let out = Command::new(bin).args(args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let csv = std::fs::read_to_string(dir.join("sweep.csv")).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{csv}");
    for row in rows {
        let dv: f64 = row.split(',').nth(1).unwrap().parse().unwrap();
        assert!((945.0..=970.0).contains(&dv), "{row}");
    }
    assert!(std::fs::read_to_string(dir.join("sweep.svg")).unwrap().starts_with("<svg"));
    std::fs::remove_dir_all(&dir).ok();
}

/// Oracle 26 (§5.2.4, Table 5.1: the fixed-free-return optimum 1206 m/s at (225°, 120°)) from
/// the seed's own start, `--start estimate`: 1206.17 m/s. The default start, the atlas, may only
/// do as well or better there.
#[test]
fn cli_loi_optimize() {
    let bin = env!("CARGO_BIN_EXE_lunar-target");
    let json = |args: &[&str]| -> serde_json::Value {
        let out = Command::new(bin).args(args).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).unwrap()
    };
    let atlas = json(&["loi", "optimize", "--json"]);
    assert_eq!(atlas["start"]["start"], "atlas", "{}", atlas["start"]);
    assert!(atlas["search"]["attempts"].as_u64().unwrap() >= 1);
    let v = json(&["loi", "optimize", "--json", "--start", "estimate"]);
    assert_eq!(v["start"]["start"], "estimate");
    let total = v["total_dv_km_s"].as_f64().unwrap() * 1e3;
    assert!((total - 1206.17).abs() < 0.05, "{total}");
    let from_atlas = atlas["total_dv_km_s"].as_f64().unwrap() * 1e3;
    assert!(from_atlas < total + 0.05, "the atlas start {from_atlas} m/s, the estimate's {total}");
    let burns = v["burns"].as_array().unwrap();
    assert_eq!(burns.len(), 4);
    for b in burns {
        let norm =
            |key: &str| b[key].as_array().unwrap().iter().map(|c| c.as_f64().unwrap().powi(2)).sum::<f64>().sqrt();
        // The same impulse in either axes.
        assert!((norm("dv_rotating_km_s") - norm("dv_inertial_at_llo_epoch_km_s")).abs() < 1e-12);
    }
    let active: Vec<&str> = v["inequalities"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["active"].as_bool().unwrap())
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(active.len(), 3, "{active:?}");
    assert!(v["recheck"]["forward_llo_miss_km"].as_f64().unwrap() < 1e-3);
    for (args, needle) in [
        (vec!["loi", "optimize", "--model", "de421"], "use --free-return general"),
        (
            vec![
                "loi",
                "optimize",
                "--model",
                "de421",
                "--free-return",
                "general",
                "--free-return-epoch",
                "2060-01-01",
            ],
            "epoch",
        ),
        (vec!["loi", "optimize", "--inclination-deg", "200"], "llo.inclination_deg"),
        (vec!["loi", "optimize", "--steered-burns", "one"], "--steered-burns is a DE421 option"),
        (vec!["loi", "scan", "--steered-burns"], "--steered-burns is a DE421 option"),
    ] {
        let out = Command::new(bin).args(&args).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
