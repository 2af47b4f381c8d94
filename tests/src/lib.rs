//! Helpers for the process-level tests: find the `swarm` binary built by the
//! same `cargo test --workspace` run, run it bounded in time, read its run
//! folders.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::Duration;

/// Longest any single `swarm` invocation of a test may take.
pub const TIMEOUT: Duration = Duration::from_secs(120);

/// The `swarm` binary next to this test executable (`target/<profile>/swarm`).
///
/// `cargo test --workspace` builds it because `swarm-deploy` has integration
/// tests; running only this crate needs `cargo build -p swarm-deploy` first.
pub fn swarm_bin() -> PathBuf {
    let exe = std::env::current_exe().expect("current exe");
    let dir = exe.parent().and_then(Path::parent).expect("target/<profile>/deps");
    let bin = dir.join(format!("swarm{}", std::env::consts::EXE_SUFFIX));
    assert!(
        bin.exists(),
        "{} is missing: run `cargo test --workspace` (or `cargo build -p swarm-deploy`) first",
        bin.display()
    );
    bin
}

/// Repository root (for scenario files).
pub fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("workspace root").to_path_buf()
}

/// A shipped scenario, e.g. `scenario("paper")`.
pub fn scenario(name: &str) -> PathBuf {
    repo_root().join("deploy/scenarios").join(format!("{name}.toml"))
}

/// Runs `swarm` with `args`, bounded by [`TIMEOUT`].
pub fn swarm(args: &[&str]) -> Output {
    let mut cmd = assert_cmd::Command::new(swarm_bin());
    cmd.args(args).timeout(TIMEOUT);
    cmd.output().expect("swarm runs")
}

/// Runs `swarm sim SCENARIO --out DIR EXTRA...`, asserts success, and
/// returns the parsed `summary.json`.
pub fn sim(scenario: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["sim", scenario.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    let o = swarm(&args);
    assert!(
        o.status.success(),
        "swarm {args:?} failed: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    summary(out)
}

/// The parsed `summary.json` of a run folder.
pub fn summary(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json parses")
}

/// Robot `id`'s entry (1-based) of a summary.
pub fn robot(summary: &serde_json::Value, id: u64) -> &serde_json::Value {
    summary["robots"]
        .as_array()
        .expect("robots array")
        .iter()
        .find(|r| r["id"] == id)
        .unwrap_or_else(|| panic!("robot {id} in summary"))
}

/// Episodes of a robot entry.
pub fn episodes(robot: &serde_json::Value) -> &Vec<serde_json::Value> {
    robot["episodes"].as_array().expect("episodes array")
}
