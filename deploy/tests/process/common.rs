//! Helpers of the process tests: run the `swarm` binary cargo built for
//! this test run, bounded in time, and read its run folders.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::sync::{Mutex, MutexGuard, PoisonError};
use std::time::Duration;

/// Serialises the tests that start whole deployments or benchmarks: on a
/// 2-core machine two of them at once would miss their real-time deadlines.
pub fn serial() -> MutexGuard<'static, ()> {
    static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());
    ONE_AT_A_TIME.lock().unwrap_or_else(PoisonError::into_inner)
}

/// Longest any single `swarm` invocation of a test may take.
pub const TIMEOUT: Duration = Duration::from_secs(120);

/// The `swarm` binary cargo built for this test run.
pub fn swarm_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_swarm"))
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

/// Runs `swarm COMMAND SCENARIO --out OUT EXTRA...`, bounded by [`TIMEOUT`].
pub fn swarm_on(command: &str, scenario: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![command, scenario.to_str().unwrap(), "--out", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    swarm(&args)
}

/// Runs `swarm COMMAND SCENARIO --out OUT EXTRA...`, asserts success, and
/// returns the parsed `summary.json`.
pub fn run_ok(command: &str, scenario: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let o = swarm_on(command, scenario, out, extra);
    assert!(
        o.status.success(),
        "swarm {command} {} --out {} {extra:?} failed: {}\n{}",
        scenario.display(),
        out.display(),
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
    summary(out)
}

/// Runs `swarm sim SCENARIO --out DIR EXTRA...`, asserts success, and
/// returns the parsed `summary.json`.
pub fn sim(scenario: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    run_ok("sim", scenario, out, extra)
}

/// `v` as a number; panics naming it otherwise.
/// Every sample of one robot's summary entry is accounted for: received +
/// gaps + unseen after its last = sent.
pub fn assert_accounted(robot: &serde_json::Value) {
    let m = &robot["messages"];
    let seen = f(&m["received"]) + f(&m["gaps"]) + f(&m["unseen_after_last"]);
    assert_eq!(seen, f(&m["sent"]), "robot {}: {m}", robot["id"]);
}

pub fn f(v: &serde_json::Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"))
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

/// The Python interpreter of the tests' virtual environment (`SWARM_PYTHON`,
/// set by scripts/test.sh), which holds the independent readers (`mcap`,
/// `jsonschema`, `websockets`, Foxglove's schemas). Fails the test naming
/// what is missing, never skips it.
pub fn python() -> PathBuf {
    let Some(python) = std::env::var_os("SWARM_PYTHON") else {
        panic!(
            "SWARM_PYTHON is not set: this test checks its output with Python's mcap / jsonschema / \
             websockets packages; run the tests with `bash scripts/test.sh` (it creates .venv), or \
             `eval \"$(bash scripts/test-setup.sh)\"` first"
        );
    };
    let python = PathBuf::from(python);
    assert!(
        python.exists(),
        "SWARM_PYTHON={} does not exist: rerun scripts/test-setup.sh",
        python.display()
    );
    python
}

/// Runs `scripts/<script>` with the tests' Python and `args`, bounded by
/// [`TIMEOUT`]; returns its output (the caller checks the status).
pub fn python_script(script: &str, args: &[&std::ffi::OsStr]) -> Output {
    let mut cmd = std::process::Command::new(python());
    cmd.arg(repo_root().join("scripts").join(script)).args(args);
    assert_cmd::Command::from_std(cmd).timeout(TIMEOUT).output().expect("start python")
}

/// A test's own iceoryx2 domain, named by the test binary's pid and a tag
/// unique among the tests. Dropping it cleans the domain (`Bus::clean`),
/// also when the test failed: a panicking test leaves nothing in /dev/shm.
/// Tests that check cleanliness call [`assert_clean`] before it drops.
pub struct TestDomain(String);

impl std::ops::Deref for TestDomain {
    type Target = String;

    fn deref(&self) -> &String {
        &self.0
    }
}

impl std::fmt::Display for TestDomain {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl Drop for TestDomain {
    fn drop(&mut self) {
        if let Err(e) = swarm_runtime::bus::Bus::clean(&self.0) {
            eprintln!("cleaning domain {}: {e}", self.0);
        }
    }
}

/// The test's own iceoryx2 domain (see [`TestDomain`]).
pub fn domain(tag: &str) -> TestDomain {
    TestDomain(format!("t{}{tag}", std::process::id()))
}

/// What most tests here start with: the one-at-a-time lock, a temporary
/// folder, the test's own domain and the run folder `run` inside it.
pub fn setup(tag: &str) -> (MutexGuard<'static, ()>, tempfile::TempDir, TestDomain, PathBuf) {
    let serial = serial();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    (serial, tmp, domain(tag), out)
}

/// Files iceoryx2 left for `domain` in /dev/shm or /tmp/iceoryx2.
fn leftovers(domain: &str) -> Vec<PathBuf> {
    let mut found = Vec::new();
    for dir in ["/dev/shm", "/tmp/iceoryx2"] {
        let Ok(walk) = std::fs::read_dir(dir) else { continue };
        let mut stack: Vec<PathBuf> = walk.flatten().map(|e| e.path()).collect();
        while let Some(p) = stack.pop() {
            if p.is_dir() {
                stack.extend(
                    std::fs::read_dir(&p).into_iter().flatten().flatten().map(|e| e.path()),
                );
            } else if p.to_string_lossy().contains(domain) {
                found.push(p);
            }
        }
    }
    found
}

/// Asserts that iceoryx2 left no file of `domain` in /dev/shm or /tmp/iceoryx2.
pub fn assert_clean(domain: &str) {
    let left = leftovers(domain);
    assert!(left.is_empty(), "domain {domain} left iceoryx2 files: {left:?}");
}
