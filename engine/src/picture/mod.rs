//! Trajectory pictures: a path in the plane of the Earth–Moon orbit, drawn in panels side by
//! side like seed-001's trajectory figures, with the bodies to scale, the burn and event points
//! marked and labelled, axes in km. Hand-written SVG (ARCHITECTURE.md: no fonts or native
//! libraries needed). Used by `lunar-target … --plot` and `lunar-targetd export --pictures`;
//! [`ephemeris`] draws an Earth-centred ICRF path against an ephemeris Moon.
//!
//! Drawing only: it reads no clock, no file and no network, and takes every path as numbers.

pub mod ephemeris;

use std::fmt::Write as _;

/// A body drawn to scale.
pub struct Body {
    pub name: &'static str,
    pub centre_km: [f64; 2],
    pub radius_km: f64,
    pub colour: &'static str,
}

/// A labelled point on the path (a burn, the perilune, the entry interface).
pub struct Mark {
    pub label: String,
    pub at_km: [f64; 2],
    /// Label above the point (else below): two marks close together take one each.
    pub above: bool,
}

pub struct Panel {
    pub title: String,
    /// The path, in order; the panel's view fits it (or `view_km` when set).
    pub path_km: Vec<[f64; 2]>,
    pub bodies: Vec<Body>,
    pub marks: Vec<Mark>,
    /// A fixed view (centre, half width), for a zoomed panel.
    pub view_km: Option<([f64; 2], f64)>,
}

const SIZE: f64 = 420.0;
const MARGIN: f64 = 56.0;

fn xml(t: &str) -> String {
    t.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The panels side by side under one title. Equal scales on both axes of a panel.
pub fn panels(title: &str, panels: &[Panel]) -> String {
    let width = panels.len() as f64 * (SIZE + MARGIN) + MARGIN;
    let height = SIZE + 2.0 * MARGIN;
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{width:.0}\" height=\"{height:.0}\" viewBox=\"0 0 {width:.0} {height:.0}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{:.1}\" y=\"20\" text-anchor=\"middle\" font-size=\"14\">{}</text>\n",
        width / 2.0,
        xml(title)
    );
    for (k, p) in panels.iter().enumerate() {
        let x0 = MARGIN + k as f64 * (SIZE + MARGIN);
        draw_panel(&mut s, p, x0, MARGIN);
    }
    s += "</svg>\n";
    s
}

fn draw_panel(s: &mut String, p: &Panel, x0: f64, y0: f64) {
    let (centre, half) = p.view_km.unwrap_or_else(|| fit(p));
    let scale = SIZE / (2.0 * half);
    let px = |q: [f64; 2]| (x0 + (q[0] - centre[0] + half) * scale, y0 + (centre[1] + half - q[1]) * scale);
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" font-size=\"12\">{}</text>",
        x0 + SIZE / 2.0,
        y0 - 8.0,
        xml(&p.title)
    );
    let _ = writeln!(
        s,
        "<clipPath id=\"clip{x0:.0}\"><rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{SIZE}\" height=\"{SIZE}\"/></clipPath>"
    );
    let _ = writeln!(
        s,
        "<rect x=\"{x0:.1}\" y=\"{y0:.1}\" width=\"{SIZE}\" height=\"{SIZE}\" fill=\"none\" stroke=\"#444\"/>"
    );
    for t in nice_ticks(centre[0] - half, centre[0] + half) {
        let (x, _) = px([t, 0.0]);
        let _ = writeln!(
            s,
            "<line x1=\"{x:.1}\" y1=\"{:.1}\" x2=\"{x:.1}\" y2=\"{:.1}\" stroke=\"#eee\"/><text x=\"{x:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#444\">{}</text>",
            y0,
            y0 + SIZE,
            y0 + SIZE + 14.0,
            km_tick(t)
        );
    }
    for t in nice_ticks(centre[1] - half, centre[1] + half) {
        let (_, y) = px([0.0, t]);
        let _ = writeln!(
            s,
            "<line x1=\"{x0:.1}\" y1=\"{y:.1}\" x2=\"{:.1}\" y2=\"{y:.1}\" stroke=\"#eee\"/><text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"end\" fill=\"#444\">{}</text>",
            x0 + SIZE,
            x0 - 4.0,
            y + 4.0,
            km_tick(t)
        );
    }
    let _ = writeln!(
        s,
        "<text x=\"{:.1}\" y=\"{:.1}\" text-anchor=\"middle\" fill=\"#444\">x, km</text>",
        x0 + SIZE / 2.0,
        y0 + SIZE + 30.0
    );
    let _ = writeln!(s, "<g clip-path=\"url(#clip{x0:.0})\">");
    for b in &p.bodies {
        let (cx, cy) = px(b.centre_km);
        // To scale, but never below a pixel: a body is always visible.
        let r = (b.radius_km * scale).max(1.5);
        let _ = writeln!(
            s,
            "<circle class=\"body\" cx=\"{cx:.2}\" cy=\"{cy:.2}\" r=\"{r:.2}\" fill=\"{}\"><title>{}</title></circle>",
            b.colour, b.name
        );
        let _ = writeln!(
            s,
            "<text class=\"label\" {} y=\"{:.1}\" fill=\"#333\">{}</text>",
            label_x(cx + r + 3.0, x0, b.name),
            // High enough to clear a mark's label above a point at the body's limb.
            cy - r - 22.0,
            b.name
        );
    }
    let mut d = String::new();
    for (i, q) in p.path_km.iter().enumerate() {
        let (x, y) = px(*q);
        let _ = write!(d, "{}{x:.2},{y:.2}", if i == 0 { "M" } else { " L" });
    }
    let _ = writeln!(s, "<path class=\"trajectory\" d=\"{d}\" fill=\"none\" stroke=\"#1f77b4\" stroke-width=\"1.4\"/>");
    for m in &p.marks {
        let (x, y) = px(m.at_km);
        let y_label = if m.above { y - 6.0 } else { y + 14.0 };
        let _ = writeln!(
            s,
            "<circle class=\"mark\" cx=\"{x:.2}\" cy=\"{y:.2}\" r=\"3.5\" fill=\"#d62728\"/><text class=\"label\" {} y=\"{y_label:.1}\" fill=\"#d62728\">{}</text>",
            label_x(x + 5.0, x0, &m.label),
            xml(&m.label)
        );
    }
    s.push_str("</g>\n");
}

/// A label's x, anchored at its end when it would run past the panel's right edge and fits to
/// the left (at about 6.2 px a character of the 11 px sans-serif).
fn label_x(x: f64, x0: f64, text: &str) -> String {
    let width = 6.2 * text.chars().count() as f64;
    // Moved up a line as well, clear of a label to the point's left at the same height.
    if x + width > x0 + SIZE && x - 10.0 - width >= x0 {
        format!("x=\"{:.1}\" dy=\"-14\" text-anchor=\"end\"", x - 10.0)
    } else {
        format!("x=\"{x:.1}\"")
    }
}

/// A square view around the path and the bodies, with a margin.
fn fit(p: &Panel) -> ([f64; 2], f64) {
    let points = p.path_km.iter().copied().chain(p.bodies.iter().map(|b| b.centre_km));
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for q in points {
        for k in 0..2 {
            lo[k] = lo[k].min(q[k]);
            hi[k] = hi[k].max(q[k]);
        }
    }
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    let half = ((hi[0] - lo[0]).max(hi[1] - lo[1]) / 2.0 * 1.08).max(1.0);
    (centre, half)
}

fn km_tick(v: f64) -> String {
    if v.abs() >= 1e5 { format!("{:.0}k", v / 1e3) } else { format!("{v:.0}") }
}

/// A labelled sample of the path.
pub struct Event {
    pub label: String,
    pub index: usize,
    pub above: bool,
}

/// One path seen three ways, for the three panels every trajectory picture has.
pub struct EarthMoonPath {
    /// Earth-centred, in rotating axes (x towards the Moon).
    pub rotating: Vec<[f64; 2]>,
    /// Earth-centred, in inertial axes described by `inertial_title`.
    pub inertial: Vec<[f64; 2]>,
    pub inertial_title: &'static str,
    /// Moon-centred in the rotating axes, shifted to where the Moon is drawn (`[moon_distance_km, 0]`).
    pub moon_centred: Vec<[f64; 2]>,
    pub moon_distance_km: f64,
    pub earth_radius_km: f64,
    pub moon_radius_km: f64,
}

/// The rotating frame, the inertial axes and the flyby around the Moon (a view of
/// max(4 r, 8 R_M), r = `flyby_radius_km`), with `events` marked and `events[flyby]` in the zoom.
pub fn earth_moon_panels(
    title: &str,
    p: EarthMoonPath,
    events: &[Event],
    flyby: usize,
    flyby_radius_km: f64,
) -> String {
    let d = p.moon_distance_km;
    let zoom_half_km = (4.0 * flyby_radius_km).max(8.0 * p.moon_radius_km);
    let marks = |path: &[[f64; 2]]| -> Vec<Mark> {
        events
            .iter()
            .filter_map(|e| Some(Mark { label: e.label.clone(), at_km: *path.get(e.index)?, above: e.above }))
            .collect()
    };
    let near = |q: &[f64; 2]| (q[0] - d).abs() < 1.5 * zoom_half_km && q[1].abs() < 1.5 * zoom_half_km;
    let inside = |q: &[f64; 2]| (q[0] - d).abs() < zoom_half_km && q[1].abs() < zoom_half_km;
    // The flyby, and every other event the zoomed view holds (an LOI's burns at the Moon).
    let zoom_marks: Vec<Mark> = events
        .iter()
        .enumerate()
        .filter_map(|(k, e)| {
            let at_km = *p.moon_centred.get(e.index)?;
            match k == flyby {
                true => Some(Mark { label: e.label.clone(), at_km, above: false }),
                false => inside(&at_km).then(|| Mark { label: e.label.clone(), at_km, above: e.above }),
            }
        })
        .collect();
    let earth = || Body { name: "Earth", centre_km: [0.0, 0.0], radius_km: p.earth_radius_km, colour: "#3a7bd5" };
    let moon = || Body { name: "Moon", centre_km: [d, 0.0], radius_km: p.moon_radius_km, colour: "#888" };
    panels(
        title,
        &[
            Panel {
                title: "Earth–Moon rotating frame, Earth-centred".into(),
                marks: marks(&p.rotating),
                path_km: p.rotating.clone(),
                bodies: vec![earth(), moon()],
                view_km: None,
            },
            Panel {
                title: p.inertial_title.into(),
                marks: marks(&p.inertial),
                path_km: p.inertial.clone(),
                bodies: vec![earth(), moon()],
                view_km: None,
            },
            Panel {
                title: "around the Moon, rotating frame".into(),
                marks: zoom_marks,
                path_km: p.moon_centred.iter().copied().filter(near).collect(),
                bodies: vec![moon()],
                view_km: Some(([d, 0.0], zoom_half_km)),
            },
        ],
    )
}

/// Round tick values (1, 2 or 5 × 10ⁿ apart, about six of them) inside [lo, hi].
pub fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let raw = (hi - lo) / 6.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0].iter().map(|m| m * mag).find(|s| *s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}
