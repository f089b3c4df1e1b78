//! Issue 18: a trajectory picture renders. Headless Chromium (Debian's `chromium`, which
//! `.ci/run` installs) takes a screenshot of the 0Ai free return's SVG; the PNG (decoded by the
//! `png` crate) has the trajectory's colour along the path the SVG says, and white where the SVG
//! draws nothing. Without Chromium the test says so and passes, unless
//! `LUNAR_REQUIRE_CHROMIUM=1` (CI) makes the absence a failure.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn chromium() -> Option<PathBuf> {
    let candidates = [std::env::var_os("CHROMIUM").map(PathBuf::from), Some("/usr/bin/chromium".into())];
    candidates.into_iter().flatten().find(|p| p.is_file())
}

/// `chromium --headless --screenshot` of `svg` at its own size; the flags keep it off the
/// network (this machine's is closed) and out of the user's profile.
fn screenshot(chromium: &Path, svg: &Path, png: &Path, width: u32, height: u32) {
    let profile = std::env::temp_dir().join(format!("lt-chromium-profile-{}", std::process::id()));
    let mut child = Command::new(chromium)
        .args(["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run"])
        .args(["--disable-background-networking", "--disable-component-update", "--disable-sync"])
        .args(["--hide-scrollbars", "--force-device-scale-factor=1"])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg(format!("--window-size={width},{height}"))
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("file://{}", svg.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromium starts");
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait") {
            assert!(status.success(), "chromium exited {status}");
            break;
        }
        if started.elapsed() > Duration::from_secs(120) {
            let _ = child.kill();
            panic!("chromium took longer than 120 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = std::fs::remove_dir_all(&profile);
}

/// The vertices of an SVG path made of `M x,y L x,y …`, in pixels.
fn vertices(d: &str) -> Vec<(f64, f64)> {
    d.split(['M', 'L'])
        .filter_map(|p| p.trim().split_once(','))
        .filter_map(|(x, y)| Some((x.parse().ok()?, y.parse().ok()?)))
        .collect()
}

#[test]
fn a_free_return_picture_renders_in_headless_chromium_with_the_path_where_the_svg_draws_it() {
    let Some(chromium) = chromium() else {
        assert!(
            std::env::var("LUNAR_REQUIRE_CHROMIUM").is_err(),
            "LUNAR_REQUIRE_CHROMIUM is set but /usr/bin/chromium is missing (apt-get install chromium)"
        );
        eprintln!("skipped: no Chromium (apt-get install chromium, or set CHROMIUM)");
        return;
    };
    let dir = std::env::temp_dir().join(format!("lt-render-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let (svg_path, png_path) = (dir.join("free_return_0Ai.svg"), dir.join("free_return_0Ai.png"));
    let out = Command::new(env!("CARGO_BIN_EXE_lunar-target"))
        .args(["free-return", "symmetric", "--type", "0Ai", "--plot"])
        .arg(&svg_path)
        .output()
        .expect("lunar-target runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    let doc = roxmltree::Document::parse(&svg).unwrap();
    let size = |a: &str| doc.root_element().attribute(a).unwrap().parse::<u32>().unwrap();
    let (width, height) = (size("width"), size("height"));
    let path = doc
        .descendants()
        .find(|n| n.has_tag_name("path") && n.attribute("class") == Some("trajectory"))
        .expect("a trajectory");
    let points = vertices(path.attribute("d").unwrap());
    assert!(points.len() > 1000, "{}", points.len());

    screenshot(&chromium, &svg_path, &png_path, width, height);
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png_path).unwrap()));
    let mut reader = decoder.read_info().expect("a PNG");
    let mut pixels = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut pixels).expect("a frame");
    assert_eq!((info.width, info.height), (width, height), "the screenshot is the picture's size");
    let channels = info.line_size / info.width as usize;
    let rgb = |x: i64, y: i64| -> Option<[u8; 3]> {
        if x < 0 || y < 0 || x >= info.width as i64 || y >= info.height as i64 {
            return None;
        }
        let i = y as usize * info.line_size + x as usize * channels;
        Some([pixels[i], pixels[i + 1], pixels[i + 2]])
    };
    // The trajectory's stroke is #1f77b4: blue well above red, not white.
    let bluish = |p: [u8; 3]| p[2] as i32 - p[0] as i32 > 60 && p[0] < 180;
    let near_blue = |(x, y): (f64, f64)| {
        (-2..=2).any(|dx| (-2..=2).any(|dy| rgb(x.round() as i64 + dx, y.round() as i64 + dy).is_some_and(bluish)))
    };
    let step = points.len() / 200;
    let sampled: Vec<(f64, f64)> = points.iter().step_by(step).copied().collect();
    let hits = sampled.iter().filter(|p| near_blue(**p)).count();
    eprintln!("{hits} of {} sampled path vertices have the trajectory's colour within 2 px", sampled.len());
    assert!(hits as f64 >= 0.95 * sampled.len() as f64, "{hits} of {}", sampled.len());
    // Not a screen of one colour: the title row above the panels is white.
    let white = (0..width as i64).filter(|x| rgb(*x, 36) == Some([255, 255, 255])).count();
    assert!(white as f64 > 0.9 * width as f64, "the margin is blank: {white} of {width} white");
    let _ = std::fs::remove_dir_all(&dir);
}
