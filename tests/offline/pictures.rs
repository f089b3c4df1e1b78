//! Issue 18 item 2 (first slice): `lunar-target free-return … --plot FILE.svg` draws the path.
//! The file parses as XML (roxmltree, an independent parser) and holds what a reader of
//! seed-001's figures looks for: three panels (rotating frame, Earth-centred inertial, around
//! the Moon), the Earth and the Moon to scale, and the TLI, perilune and EEI marked.

use std::process::Command;

fn plot(args: &[&str], tag: &str) -> (String, std::process::Output) {
    let path = std::env::temp_dir().join(format!("lt-plot-{tag}-{}.svg", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_lunar-target"))
        .args(["free-return"])
        .args(args)
        .arg("--plot")
        .arg(&path)
        .output()
        .expect("lunar-target runs");
    let svg = std::fs::read_to_string(&path).unwrap_or_default();
    let _ = std::fs::remove_file(&path);
    (svg, out)
}

#[test]
fn a_crtbp_free_return_is_drawn_in_three_panels_with_its_bodies_and_events() {
    let (svg, out) = plot(&["symmetric", "--type", "0Ai"], "0ai");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = roxmltree::Document::parse(&svg).expect("the picture is well-formed XML");
    let root = doc.root_element();
    assert_eq!(root.tag_name().name(), "svg");
    let class = |n: &roxmltree::Node, c: &str| n.attribute("class") == Some(c);
    let paths: Vec<_> = doc.descendants().filter(|n| n.has_tag_name("path") && class(n, "trajectory")).collect();
    assert_eq!(paths.len(), 3, "rotating, inertial, around the Moon");
    // 5.714 days at two minutes: thousands of points in the whole-path panels.
    let points = |n: &roxmltree::Node| n.attribute("d").unwrap().matches(" L").count() + 1;
    assert!(points(&paths[0]) > 4000 && points(&paths[1]) == points(&paths[0]), "{}", points(&paths[0]));
    let bodies: Vec<String> = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle") && class(n, "body"))
        .map(|n| n.children().find(|c| c.has_tag_name("title")).and_then(|t| t.text()).unwrap_or("").to_string())
        .collect();
    assert_eq!(bodies, ["Earth", "Moon", "Earth", "Moon", "Moon"]);
    let labels: Vec<&str> = doc.descendants().filter(|n| class(n, "label")).filter_map(|n| n.text()).collect();
    for wanted in ["TLI (h 121 km)", "perilune (h 100 km)", "EEI (h 121 km)"] {
        assert_eq!(
            labels.iter().filter(|l| **l == wanted).count(),
            if wanted.starts_with("perilune") { 3 } else { 2 },
            "{wanted}: {labels:?}"
        );
    }
    // To scale: the zoomed panel is 420 px across 2 × max(4 r_p, 8 R_M) = 27808 km, so the
    // Moon's 1738 km radius is 26.25 px.
    let moon_r: f64 = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle") && class(n, "body"))
        .last()
        .and_then(|n| n.attribute("r"))
        .unwrap()
        .parse()
        .unwrap();
    assert!((moon_r - 1738.0 * 420.0 / (2.0 * 8.0 * 1738.0)).abs() < 0.01, "{moon_r}");
}

// A DE421 free return (§3.7's flyby at seed-001's epoch) is drawn against the ephemeris Moon:
// three panels, the TLI, the flyby point (not the perilune: γ ≠ 0) and the EEI labelled.
#[test]
fn a_de421_free_return_is_drawn_against_the_ephemeris_moon() {
    let (svg, out) = plot(&["general", "--model", "de421"], "de421");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = roxmltree::Document::parse(&svg).expect("well-formed XML");
    let class = |n: &roxmltree::Node, c: &str| n.attribute("class") == Some(c);
    assert_eq!(doc.descendants().filter(|n| n.has_tag_name("path") && class(n, "trajectory")).count(), 3);
    let labels: Vec<&str> = doc.descendants().filter(|n| class(n, "label")).filter_map(|n| n.text()).collect();
    for wanted in ["TLI (h 350 km)", "flyby point (h 15000 km, γ -6.8°)", "EEI (h 121 km)"] {
        assert!(labels.contains(&wanted), "{wanted}: {labels:?}");
    }
    assert!(
        !labels.iter().any(|l| l.starts_with("perilune")),
        "the flyby point of a general free return is no perilune"
    );
}

// seed-000's nominal TLI, drawn: the zoomed panel's last point (the perilune) lies r_p from the
// Moon's centre, read back from the SVG's own coordinates (panel 3: 420 px across
// 2 × max(4 r_p, 8 R_M) km; projected on the Moon's orbit plane: 2605.45 km of r_p = 2605.5 km).
#[test]
fn the_nominal_tli_is_drawn_and_its_perilune_sits_r_p_from_the_moon() {
    let path = std::env::temp_dir().join(format!("lt-plot-tli-{}.svg", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_lunar-target"))
        .args(["tli", "--epoch", "2000-01-11T12:00:00 TDB", "--altitude-km", "300", "--rp-km", "2605.5"])
        .args(["--lat-deg", "3", "--plot"])
        .arg(&path)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let doc = roxmltree::Document::parse(&svg).expect("well-formed XML");
    let class = |n: &roxmltree::Node, c: &str| n.attribute("class") == Some(c);
    let paths: Vec<_> = doc.descendants().filter(|n| n.has_tag_name("path") && class(n, "trajectory")).collect();
    assert_eq!(paths.len(), 3);
    let last_point = |d: &str| -> (f64, f64) {
        let p = d.rsplit(['L', 'M']).next().unwrap().trim();
        let (x, y) = p.split_once(',').unwrap();
        (x.parse().unwrap(), y.parse().unwrap())
    };
    let (px, py) = last_point(paths[2].attribute("d").unwrap());
    let moon = doc.descendants().filter(|n| n.has_tag_name("circle") && class(n, "body")).last().unwrap();
    let (cx, cy): (f64, f64) =
        (moon.attribute("cx").unwrap().parse().unwrap(), moon.attribute("cy").unwrap().parse().unwrap());
    let km_per_px = 2.0 * (4.0f64 * 2605.5).max(8.0 * 1737.4) / 420.0;
    let r_km = ((px - cx).powi(2) + (py - cy).powi(2)).sqrt() * km_per_px;
    assert!((2590.0..2606.0).contains(&r_km), "the perilune is drawn {r_km:.1} km from the Moon's centre");
    let labels: Vec<&str> = doc.descendants().filter(|n| class(n, "label")).filter_map(|n| n.text()).collect();
    assert!(labels.iter().any(|l| l.starts_with("burn (|ΔV| 3.1041 km/s)")), "{labels:?}");
    assert!(labels.iter().any(|l| l.starts_with("perilune (r_p 2605.5 km, lat +3.00°)")), "{labels:?}");
}

// `loi optimize --plot STEM` also draws STEM-panels.svg (issue 18): the CRTBP flight from TLI to
// the LLO epoch in the three panels, TLI and LOI-0 … LOI-3 marked with their |ΔV|, and the
// optimum's Σ|ΔV| (Table 5.2: 1206 m/s) in the title.
#[test]
fn the_crtbp_loi_is_drawn_in_the_trajectory_panels_with_its_four_burns() {
    let dir = std::env::temp_dir().join(format!("lt-plot-loi-{}", std::process::id()));
    let stem = dir.join("loi");
    let out = Command::new(env!("CARGO_BIN_EXE_lunar-target"))
        .args(["loi", "optimize", "--plot"])
        .arg(&stem)
        .output()
        .expect("lunar-target runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(dir.join("loi-panels.svg")).expect("the panels");
    let _ = std::fs::remove_dir_all(&dir);
    let doc = roxmltree::Document::parse(&svg).expect("well-formed XML");
    let class = |n: &roxmltree::Node, c: &str| n.attribute("class") == Some(c);
    assert_eq!(doc.descendants().filter(|n| n.has_tag_name("path") && class(n, "trajectory")).count(), 3);
    let labels: Vec<&str> = doc.descendants().filter(|n| class(n, "label")).filter_map(|n| n.text()).collect();
    assert_eq!(labels.iter().filter(|l| **l == "TLI").count(), 2, "{labels:?}");
    for burn in ["LOI-0 (", "LOI-1 (", "LOI-2 (", "LOI-3 ("] {
        assert!(labels.iter().any(|l| l.starts_with(burn) && l.ends_with(" m/s)")), "{burn}: {labels:?}");
    }
    let title = doc.descendants().find(|n| n.has_tag_name("text")).and_then(|n| n.text()).unwrap();
    assert!(title.contains("Σ|ΔV| 1206."), "{title}");
}

// `propagate --plot`: seed-000's departure coasted past its perilune (docs/engine.md: 2085.697
// km from the Moon's centre with Earth, Moon and Sun point masses), the start, the closest
// approach and the stop marked in the three panels.
#[test]
fn a_propagation_is_drawn_with_its_closest_approach_to_the_moon() {
    let path = std::env::temp_dir().join(format!("lt-plot-propagate-{}.svg", std::process::id()));
    let out = Command::new(env!("CARGO_BIN_EXE_lunar-target"))
        .args(["propagate", "--epoch", "2000-01-11T12:00:00 TDB"])
        .args(["--position=-5146.304636,-4107.773048,-1113.217688", "--velocity=6.851238513,-7.655325577,-3.424505815"])
        .args(["--stop", "duration", "--duration-s", "864000", "--plot"])
        .arg(&path)
        .output()
        .expect("lunar-target runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(&path).unwrap();
    let _ = std::fs::remove_file(&path);
    let doc = roxmltree::Document::parse(&svg).expect("well-formed XML");
    let class = |n: &roxmltree::Node, c: &str| n.attribute("class") == Some(c);
    assert_eq!(doc.descendants().filter(|n| n.has_tag_name("path") && class(n, "trajectory")).count(), 3);
    let labels: Vec<&str> = doc.descendants().filter(|n| class(n, "label")).filter_map(|n| n.text()).collect();
    for wanted in ["start", "closest to the Moon (2085.7 km)", "stop: duration"] {
        assert!(labels.contains(&wanted), "{wanted}: {labels:?}");
    }
}
