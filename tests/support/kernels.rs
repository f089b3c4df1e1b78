//! The full DE421 kernels the oracle tests read, found on any machine with the test
//! requirements installed, from the repository and the registries alone.
//!
//! The lunar PA binary PCK is committed in `tests/data/kernels/`; the Moon frame kernel is the
//! one the engine embeds (`engine/data/`, the same file).
//! The 16 MB SPK comes from `LUNAR_DE421_BSP` when set, else from the `skyfield_data` Python
//! package pinned in `tests/python/requirements.txt`, which ships JPL's `de421.bsp` unchanged.
//! Either way its sha256 must be JPL's file's, so a test never passes against other data.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// sha256 of JPL's `de421.bsp` (16 788 480 bytes), as in `tests/data/kernels/README.md`.
const DE421_BSP_SHA256: &str = "a20a7139da04cbc462454634918e9a9ca69127044e2cc9d4f9c16e238d2deedc";

/// Prints the SPK's path (the argument, else `skyfield_data/data/de421.bsp` in the installed
/// package) and its sha256, in Python's own hashlib (the test crates carry no sha256 of their
/// own): one process for both.
const LOCATE_PY: &str = r#"
import hashlib, importlib.util, os, sys
if len(sys.argv) > 1:
    path = sys.argv[1]
else:
    spec = importlib.util.find_spec("skyfield_data")
    if spec is None:
        sys.exit("the Python package skyfield-data is not installed (pip install -r tests/python/requirements.txt)")
    path = os.path.join(spec.submodule_search_locations[0], "data", "de421.bsp")
with open(path, "rb") as f:
    print(path)
    print(hashlib.sha256(f.read()).hexdigest())
"#;

/// `tests/data/kernels/<name>`.
pub fn committed(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests").join("data").join("kernels").join(name)
}

/// The lunar principal-axes orientation from DE421 (binary PCK).
pub fn moon_pa_bpc() -> PathBuf {
    committed("moon_pa_de421_1900-2050.bpc")
}

/// The Moon frame kernel (PA → ME), NAIF's `moon_080317.tf` as the engine embeds it.
pub fn moon_frame_kernel() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("engine").join("data").join("moon_080317.tf")
}

/// JPL's `de421.bsp`, located once per test binary and checked against its sha256.
pub fn de421_bsp() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let mut python = Command::new("python3");
        python.args(["-c", LOCATE_PY]);
        if let Some(p) = std::env::var_os("LUNAR_DE421_BSP") {
            python.arg(p);
        }
        let out = python.output().expect("python3 runs (it locates the DE421 SPK)");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr).trim());
        let text = String::from_utf8(out.stdout).expect("utf-8");
        let (path, digest) = text.trim().rsplit_once('\n').expect("a path and a digest");
        assert_eq!(digest, DE421_BSP_SHA256, "{path} is not JPL's de421.bsp");
        PathBuf::from(path)
    })
}
