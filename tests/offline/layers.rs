//! ARCHITECTURE.md's engine invariants, checked on the sources so they cannot rot: the engine
//! crate's manifest names only numerical dependencies (never a transport, runtime, recording or
//! wire format), and its code reads no wall clock, no environment and no unseeded randomness.

use std::path::{Path, PathBuf};

fn repo(p: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(p)
}

/// The only crates `lunar-engine` may depend on (normal dependencies). Adding one is a decision
/// to write down in ARCHITECTURE.md, not an accident of a `use`.
const ENGINE_DEPENDENCIES: &[&str] =
    &["hifitime", "nalgebra", "serde", "sqp-craft", "sqp-craft-activeset", "sqp-craft-solver", "thiserror"];

#[test]
fn the_engine_crate_depends_on_numerics_only() {
    let text = std::fs::read_to_string(repo("engine/Cargo.toml")).expect("engine/Cargo.toml");
    let manifest: toml::Table = text.parse().expect("engine/Cargo.toml is TOML");
    let deps = manifest.get("dependencies").and_then(|d| d.as_table()).expect("[dependencies]");
    let mut names: Vec<&str> = deps.keys().map(String::as_str).collect();
    names.sort_unstable();
    assert_eq!(names, ENGINE_DEPENDENCIES, "lunar-engine's dependencies changed");
    // Nor through a target-specific or build table.
    for table in ["build-dependencies", "target"] {
        assert!(manifest.get(table).is_none(), "engine/Cargo.toml has [{table}]");
    }
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("readable source directory") {
        let path = entry.expect("directory entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// Same inputs ⇒ same bits: no code path of the engine may read the clock, the environment or
/// an entropy source. (`sqp-craft` reads `Instant` for its own report; ARCHITECTURE.md says why
/// no answer depends on it.)
#[test]
fn the_engine_reads_no_clock_environment_or_entropy() {
    let mut files = Vec::new();
    rust_files(&repo("engine/src"), &mut files);
    assert!(files.len() > 50, "found the engine's sources ({} files)", files.len());
    let forbidden =
        ["Instant", "SystemTime", "std::env", "env::var", "thread_rng", "getrandom", "zenoh", "tokio", "mcap"];
    let mut hits = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).expect("readable source");
        for (n, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for word in forbidden {
                if code.contains(word) {
                    hits.push(format!("{}:{}: {word}", f.display(), n + 1));
                }
            }
        }
    }
    assert!(hits.is_empty(), "the engine reads outside its inputs:\n{}", hits.join("\n"));
}
