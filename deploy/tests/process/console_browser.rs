//! The web console in a real browser: Debian's Chromium, driven by
//! deploy/tests/browser/console.mjs (playwright-core) through the page's test
//! hooks only. Needs `SWARM_CHROMIUM` and `SWARM_BROWSER_DIR`, which
//! scripts/test-setup.sh exports; a test without them fails naming them,
//! never skips. Each test has its own domain and loopback ports, runs under
//! the one-at-a-time lock, bounds every process in time and checks that its
//! domain left nothing in shared memory. The screenshots and numbers are
//! kept in `target/console-artifacts/` (they outlive the temporary folder).

use std::fs::{self, File};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::common::{assert_clean, f, repo_root, scenario, setup, summary, swarm_bin};
use serde_json::{Value, json};
use swarm_launcher::supervisor::{NextLine, Stream, Supervised};
use swarm_runtime::Scenario;
use swarm_runtime::clock::now_ns;
use swarm_station::alerts::{WaypointProblem, WaypointRules};

/// Longest the alert-mode browser script may take (it needs ~20 s).
const BROWSER: Duration = Duration::from_secs(150);
/// How long a console's HTTP server may take to accept connections.
const LISTENS: Duration = Duration::from_secs(30);
/// How long a deployment or console may take to end once the browser is done.
const END: Duration = Duration::from_secs(90);
/// Wall time between starting the processes and the common start.
pub const SETUP_NS: u64 = 5_000_000_000;
/// The same for 64 robot processes on a small machine.
const SETUP_64_NS: u64 = 10_000_000_000;
/// Speed of the alert test's deployment (`--speed`).
const ALERT_SPEED: &str = "0.5";
/// The line the browser script prints to have bob's console restarted
/// (`RESTART_B` in console.mjs).
const RESTART_B: &str = "console.mjs: restart B";
/// How far past the safety distance the test's waypoint lies: a click lands
/// on a pixel, which is a few centimetres of arena away from the exact point.
const CLICK_MARGIN: f64 = 0.25;

/// A common start instant `setup_ns` ahead.
pub fn start_at(setup_ns: u64) -> String {
    (now_ns() + setup_ns).to_string()
}

/// The path an environment variable names; fails the test naming it.
fn required(var: &str, what: &str) -> PathBuf {
    let Some(value) = std::env::var_os(var) else {
        panic!(
            "{var} is not set ({what}): run the tests with `bash scripts/test.sh`, or \
             `eval \"$(bash scripts/test-setup.sh)\"` first"
        );
    };
    let path = PathBuf::from(value);
    assert!(path.exists(), "{var}={} does not exist: rerun scripts/test-setup.sh", path.display());
    path
}

/// Chromium and the folder of console.mjs (with its node_modules).
fn browser_env() -> (PathBuf, PathBuf) {
    let chromium = required("SWARM_CHROMIUM", "the Chromium the browser test drives");
    let dir = required("SWARM_BROWSER_DIR", "deploy/tests/browser with playwright-core installed");
    assert!(
        dir.join("node_modules/playwright-core").is_dir(),
        "{} has no node_modules/playwright-core: rerun scripts/test-setup.sh (npm ci)",
        dir.display()
    );
    (chromium, dir)
}

/// A loopback port nothing listens on right now.
pub fn free_port() -> u16 {
    let l = TcpListener::bind("127.0.0.1:0").expect("bind a loopback port");
    l.local_addr().expect("its address").port()
}

/// Where the kept screenshots and numbers go.
fn kept_artifacts() -> PathBuf {
    let dir = repo_root().join("target/console-artifacts");
    fs::create_dir_all(&dir).expect("create target/console-artifacts");
    dir
}

/// Robot 2's waypoint for the test: the scenario's scripted one if a person
/// may pick it, else that point pushed radially out of the obstacle it is
/// too close to. (The paper's (14, 9) is 1.41 m from (13, 8), inside the
/// 1.5 m safety distance: the station vets a suggested point by its author's
/// word but a picked one by the rule, and the page checks the same rule.)
fn picked_waypoint(s: &Scenario) -> [f64; 2] {
    let scripted = s.human_task(2, 1).expect("the paper scenario scripts robot 2's task").waypoint;
    let rules = WaypointRules::new(s);
    let point = match rules.check(scripted) {
        Ok(()) => scripted,
        Err(WaypointProblem::NearObstacle { centre, distance, safety_distance, .. }) => {
            let k = (safety_distance + CLICK_MARGIN) / distance;
            let p = [
                centre[0] + (scripted[0] - centre[0]) * k,
                centre[1] + (scripted[1] - centre[1]) * k,
            ];
            [(p[0] * 100.0).round() / 100.0, (p[1] * 100.0).round() / 100.0]
        }
        Err(other) => panic!("robot 2's scripted waypoint cannot be picked: {other}"),
    };
    if let Err(problem) = rules.check(point) {
        panic!("the test's waypoint {point:?} would be refused: {problem}");
    }
    point
}

/// `swarm COMMAND SCENARIO --domain D --start-at START EXTRA...` under the
/// supervisor, its stderr in `log`.
pub fn spawn_swarm(
    command: &str,
    scenario: &Path,
    domain_start: [&str; 2],
    extra: &[&str],
    log: &Path,
) -> Supervised {
    let mut cmd = Command::new(swarm_bin());
    cmd.arg(command)
        .arg(scenario)
        .args(["--domain", domain_start[0], "--start-at", domain_start[1]])
        .args(extra);
    cmd.stdin(Stdio::null()).stdout(Stdio::null());
    cmd.stderr(File::create(log).expect("create a log file"));
    let label = format!("swarm {command} {}", extra.join(" "));
    Supervised::spawn(&label, cmd).unwrap_or_else(|e| panic!("{label} starts: {e}"))
}

/// The end of a log file, for failure messages.
pub fn tail(log: &Path) -> String {
    let text = fs::read_to_string(log).unwrap_or_default();
    let lines: Vec<&str> = text.lines().collect();
    lines[lines.len().saturating_sub(40)..].join("\n")
}

/// Waits until `port` on loopback accepts connections; fails early if
/// `child` ends first.
pub fn wait_listening(child: &mut Supervised, port: u16, log: &Path) {
    let addr = format!("127.0.0.1:{port}");
    let ready = child
        .wait_ready(&format!("listen on {addr}"), LISTENS, || TcpStream::connect(&addr).is_ok());
    if let Err(e) = ready {
        panic!("{e}; its log:\n{}", tail(log));
    }
}

/// Runs `node console.mjs ARGS` in `dir`, bounded by `timeout` (SIGINT,
/// then SIGKILL), echoing its progress and handing each line to `on_line`
/// (the script asks the harness for things that way); returns how it ended.
fn run_browser(
    dir: &Path,
    args: &[String],
    timeout: Duration,
    on_line: &mut dyn FnMut(&str),
) -> ExitStatus {
    let mut cmd = Command::new("node");
    cmd.current_dir(dir).arg("console.mjs").args(args);
    cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
    let mut node =
        Supervised::spawn("node console.mjs", cmd).expect("node starts (Debian's nodejs)");
    let until = Instant::now() + timeout;
    loop {
        match node.next_line(Stream::Stderr, Duration::from_millis(200)) {
            NextLine::Line(l) => {
                eprintln!("{l}");
                on_line(&l);
            }
            NextLine::TimedOut => {}
            NextLine::Closed => match node.wait_timeout(Duration::from_secs(5)).unwrap() {
                Some(status) => return status,
                None => break,
            },
        }
        if Instant::now() >= until {
            break;
        }
    }
    let status = node.stop(Duration::from_secs(5)).expect("stop node");
    panic!("node console.mjs {args:?} did not end within {timeout:?} ({status})");
}

/// Copies the browser's artifacts (screenshots, result.json) to `to`.
fn keep(from: &Path, to: &Path) -> Vec<String> {
    let mut kept = Vec::new();
    for entry in fs::read_dir(from).into_iter().flatten().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let target =
            to.join(if name == "result.json" { "alert-result.json" } else { name.as_str() });
        if fs::copy(entry.path(), &target).is_ok() {
            kept.push(name);
        }
    }
    kept.sort();
    kept
}

/// Waits for `child` to end by itself, successfully.
pub fn finish(child: &mut Supervised, log: &Path) {
    let Some(status) = child.wait_timeout(END).unwrap() else {
        let _ = child.kill();
        panic!("{} did not end within {END:?}; its log:\n{}", child.label(), tail(log));
    };
    assert!(status.success(), "{} ended with {status}; its log:\n{}", child.label(), tail(log));
}

/// The rows of `events.csv` of the run folder `out`.
pub fn events(out: &Path) -> Vec<String> {
    let text = fs::read_to_string(out.join("events.csv")).expect("events.csv");
    text.lines().skip(1).map(str::to_owned).collect()
}

/// The rows of `events` of robot `robot` and `kind`.
pub fn rows<'a>(events: &'a [String], robot: u32, kind: &str) -> Vec<&'a str> {
    let key = format!(",{robot},{kind},");
    events.iter().map(String::as_str).filter(|l| l.contains(&key)).collect()
}

/// The point `(x, y)` a `command_sent` row's "intervene to (x, y)" names.
fn intervene_point(row: &str) -> Option<[f64; 2]> {
    let rest = row.split("intervene to (").nth(1)?;
    let (x, rest) = rest.split_once(',')?;
    let y = rest.split(')').next()?;
    Some([x.trim().parse().ok()?, y.trim().parse().ok()?])
}

/// Robot 2 ran the task alice picked in her browser, and only that.
fn check_alice_answered(out: &Path, waypoint: [f64; 2]) {
    let events = events(out);
    let responded = rows(&events, 2, "alert_responded");
    assert_eq!(responded.len(), 1, "{events:#?}");
    assert!(responded[0].contains("by alice"), "not alice's answer: {}", responded[0]);
    assert_eq!(rows(&events, 2, "alert_claimed").len(), 1, "{events:#?}");
    let sent = rows(&events, 2, "command_sent");
    assert_eq!(sent.len(), 1, "{events:#?}");
    let to = intervene_point(sent[0]).unwrap_or_else(|| panic!("no intervene point: {}", sent[0]));
    let off = (to[0] - waypoint[0]).hypot(to[1] - waypoint[1]);
    assert!(off < 0.2, "robot 2 was sent to {to:?}, {off} m from the clicked {waypoint:?}");
    assert_eq!(rows(&events, 2, "command_applied").len(), 1, "{events:#?}");
    assert_eq!(rows(&events, 2, "human_task_started").len(), 1, "{events:#?}");
    let s = summary(out);
    let alerts = s["alerts"].as_array().expect("summary has alerts");
    let alert = alerts.iter().find(|a| a["id"]["robot"] == 2).expect("robot 2's alert");
    assert_eq!(alerts[0]["responded_by"], "alice", "{alerts:?}");
    assert_eq!(alert["outcome"], "responded", "{alert}");
    assert!(f(&alert["time_to_claim"]) < f(&alert["time_to_respond"]), "claimed first: {alert}");
}

#[test]
fn two_browsers_claim_and_answer_the_paper_alert() {
    let (chromium, dir) = browser_env();
    let (_g, tmp, d, out) = setup("cb-alert");
    let paper = scenario("paper");
    let waypoint = picked_waypoint(&Scenario::load(&paper).expect("paper.toml loads"));
    let (pa, pb) = (free_port(), free_port());
    let start = start_at(SETUP_NS);
    let out_s = out.to_str().unwrap();
    let (up_log, bob_log) = (tmp.path().join("up.log"), tmp.path().join("bob.log"));
    let (a, b) = (format!("127.0.0.1:{pa}"), format!("127.0.0.1:{pb}"));
    // Half speed (60 s of wall time for the 30 s run): a loaded machine's
    // browser steps must not outlast robot 2's alert.
    let speed = ["--speed", ALERT_SPEED];
    let up_extra =
        [&speed[..], &["--out", out_s, "--no-plots", "--console", &a, "--operator", "alice"]]
            .concat();
    let mut up = spawn_swarm("up", &paper, [&d, &start], &up_extra, &up_log);
    let bob_extra = [&speed[..], &["--listen", &b, "--name", "bob"]].concat();
    let mut bob = spawn_swarm("console", &paper, [&d, &start], &bob_extra, &bob_log);
    wait_listening(&mut up, pa, &up_log);
    wait_listening(&mut bob, pb, &bob_log);

    let artifacts = tmp.path().join("artifacts");
    let args = [
        "--a".into(),
        format!("http://{a}/"),
        "--b".into(),
        format!("http://{b}/"),
        "--waypoint".into(),
        format!("{},{}", waypoint[0], waypoint[1]),
        "--artifacts".into(),
        artifacts.display().to_string(),
    ];
    let began = Instant::now();
    let bob_log2 = tmp.path().join("bob-restarted.log");
    let mut restart_bob = |line: &str| {
        if line.trim_end() == RESTART_B {
            let status = bob.stop(Duration::from_secs(10)).expect("stop bob's console");
            eprintln!("harness: bob's console stopped ({status}); starting it again");
            bob = spawn_swarm("console", &paper, [&d, &start], &bob_extra, &bob_log2);
        }
    };
    let status = run_browser(&dir, &args, BROWSER, &mut restart_bob);
    let kept = keep(&artifacts, &kept_artifacts());
    eprintln!("browser ({}) took {:?}; kept {kept:?}", chromium.display(), began.elapsed());
    assert!(status.success(), "the browser script failed ({status}): see its FAILED line above");
    finish(&mut bob, &bob_log2);
    finish(&mut up, &up_log);
    check_alice_answered(&out, waypoint);
    assert_clean(&d);
}

/// Seconds of CPU (user + system, all threads) process `pid` has used, from
/// /proc/PID/stat; `None` once it is gone.
fn cpu_seconds(pid: u32, tick: f64) -> Option<f64> {
    let stat = fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command name: state is field 3, utime 14, stime 15.
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let utime: f64 = fields.get(11)?.parse().ok()?;
    let stime: f64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) / tick)
}

/// Clock ticks per second of /proc's CPU times.
fn clock_tick() -> f64 {
    let o = Command::new("getconf").arg("CLK_TCK").output().expect("getconf runs");
    let text = String::from_utf8_lossy(&o.stdout);
    text.trim().parse().unwrap_or_else(|_| panic!("getconf CLK_TCK said `{text}`"))
}

/// Waits for `child` to end by itself, successfully, reading its CPU time
/// as it goes; returns the last reading.
fn finish_measured(child: &mut Supervised, log: &Path, tick: f64) -> f64 {
    let (pid, until) = (child.pid(), Instant::now() + END);
    let mut cpu = 0.0;
    while child.try_wait().unwrap().is_none() {
        cpu = cpu_seconds(pid, tick).unwrap_or(cpu);
        assert!(Instant::now() < until, "{} did not end within {END:?}", child.label());
        std::thread::sleep(Duration::from_millis(100));
    }
    finish(child, log);
    cpu
}

/// The page's frame counts of a console of 64 robots at 100 Hz, and what the
/// console's process spent meanwhile.
struct PerfRun {
    page: Value,
    cpu_before: f64,
    cpu_after: f64,
    cpu_total: f64,
    browser_wall_s: f64,
    console_wall_s: f64,
}

/// A 64-robot deployment and one console process, a page on it for 10 s.
fn run_perf(dir: &Path, tmp: &Path, d: &str, out: &Path) -> PerfRun {
    let path = tmp.join("lanes64.toml");
    fs::write(&path, swarm_bench::scale::lanes_scenario(64, 20.0, 100.0)).unwrap();
    let out_s = out.to_str().unwrap();
    let (port, start, tick) = (free_port(), start_at(SETUP_64_NS), clock_tick());
    let (up_log, console_log) = (tmp.join("up.log"), tmp.join("console.log"));
    let addr = format!("127.0.0.1:{port}");
    let up_extra = ["--out", out_s, "--no-plots", "--no-record"];
    let mut up = spawn_swarm("up", &path, [d, &start], &up_extra, &up_log);
    let began = Instant::now();
    let console_extra = ["--listen", &addr, "--name", "perf"];
    let mut console = spawn_swarm("console", &path, [d, &start], &console_extra, &console_log);
    wait_listening(&mut console, port, &console_log);
    let artifacts = tmp.join("artifacts");
    let args = [
        "--perf".into(),
        format!("http://{addr}/"),
        "--seconds".into(),
        "10".into(),
        "--artifacts".into(),
        artifacts.display().to_string(),
    ];
    let cpu_before = cpu_seconds(console.pid(), tick).expect("the console runs");
    let browser = Instant::now();
    let status = run_browser(dir, &args, Duration::from_secs(90), &mut |_| {});
    let browser_wall_s = browser.elapsed().as_secs_f64();
    let cpu_after = cpu_seconds(console.pid(), tick).expect("the console still runs");
    let _ = fs::copy(artifacts.join("perf.png"), kept_artifacts().join("perf.png"));
    assert!(status.success(), "the browser script failed ({status}): see its FAILED line above");
    let cpu_total = finish_measured(&mut console, &console_log, tick);
    let console_wall_s = began.elapsed().as_secs_f64();
    finish(&mut up, &up_log);
    let text = fs::read_to_string(artifacts.join("result.json")).expect("result.json");
    let page = serde_json::from_str(&text).expect("result.json parses");
    PerfRun { page, cpu_before, cpu_after, cpu_total, browser_wall_s, console_wall_s }
}

#[test]
fn a_page_on_64_robots_gets_coalesced_frames() {
    let (_chromium, dir) = browser_env();
    let (_g, tmp, d, out) = setup("cb-perf");
    let run = run_perf(&dir, tmp.path(), &d, &out);
    let window = run.cpu_after - run.cpu_before;
    let report = json!({
        "robots": 64,
        "rate_hz": 100,
        "page": run.page,
        "console_cpu": {
            "while_browsing_s": window,
            "while_browsing_wall_s": run.browser_wall_s,
            "while_browsing_percent_of_a_core": 100.0 * window / run.browser_wall_s,
            "total_s": run.cpu_total,
            "total_wall_s": run.console_wall_s,
        },
    });
    let perf = kept_artifacts().join("perf.json");
    fs::write(&perf, format!("{report:#}\n")).expect("write perf.json");
    eprintln!("{}: {report:#}", perf.display());

    let rate = f(&run.page["frames_per_s"]);
    assert!((5.0..=21.0).contains(&rate), "{rate} frames/s, not the coalesced <= 20/s: {report:#}");
    let each = run.page["frames_each_second"].as_array().expect("frames_each_second");
    assert!(each.len() >= 9, "{report:#}");
    assert!(each.iter().all(|n| f(n) >= 1.0), "a second without a frame: {report:#}");
    assert_clean(&d);
}
