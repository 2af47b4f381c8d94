//! Reads the iceoryx2 version from the workspace's `Cargo.lock` into
//! `SWARM_BENCH_ICEORYX2_VERSION`, so the reports name the version the
//! benchmark was built with. Fails the build if the lock file or the
//! package is missing.

use std::path::Path;

fn main() {
    let dir = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let lock = Path::new(&dir).join("../Cargo.lock");
    println!("cargo:rerun-if-changed={}", lock.display());
    let text = std::fs::read_to_string(&lock)
        .unwrap_or_else(|e| panic!("{}: {e}; the benchmarks need the lock file", lock.display()));
    let version = locked_version(&text, "iceoryx2")
        .unwrap_or_else(|| panic!("{}: no package iceoryx2", lock.display()));
    println!("cargo:rustc-env=SWARM_BENCH_ICEORYX2_VERSION={version}");
}

/// The `version` of the `[[package]]` named `name`.
fn locked_version<'a>(lock: &'a str, name: &str) -> Option<&'a str> {
    let wanted = format!("name = \"{name}\"");
    let mut lines = lock.lines();
    lines.find(|l| *l == wanted)?;
    lines.next()?.strip_prefix("version = \"")?.strip_suffix('"')
}
