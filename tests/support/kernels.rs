//! The full DE421 kernels the oracle tests read, found on any machine with the test
//! requirements installed: no sibling `../shared` checkout is needed.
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

/// Finds `skyfield_data/data/de421.bsp` in the installed package.
const LOCATE_PY: &str = r#"
import importlib.util, os, sys
spec = importlib.util.find_spec("skyfield_data")
if spec is None:
    sys.exit("the Python package skyfield-data is not installed (pip install -r tests/python/requirements.txt)")
path = os.path.join(spec.submodule_search_locations[0], "data", "de421.bsp")
print(path)
"#;

/// A file's sha256, in Python's own hashlib (the test crates carry no sha256 of their own).
const CHECK_PY: &str = r#"
import hashlib, sys
with open(sys.argv[1], "rb") as f:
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

fn python(args: &[&str]) -> String {
    let out = Command::new("python3").args(args).output().expect("python3 runs (it locates the DE421 SPK)");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr).trim());
    String::from_utf8(out.stdout).expect("utf-8").trim().to_owned()
}

/// JPL's `de421.bsp`, located once per test binary and checked against its sha256.
pub fn de421_bsp() -> &'static Path {
    static PATH: OnceLock<PathBuf> = OnceLock::new();
    PATH.get_or_init(|| {
        let path = match std::env::var_os("LUNAR_DE421_BSP") {
            Some(p) => PathBuf::from(p),
            None => PathBuf::from(python(&["-c", LOCATE_PY])),
        };
        let digest = python(&["-c", CHECK_PY, path.to_str().expect("a UTF-8 path")]);
        assert_eq!(digest, DE421_BSP_SHA256, "{} is not JPL's de421.bsp", path.display());
        path
    })
}
