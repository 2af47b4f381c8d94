//! `swarm up`: the multi-process deployment over iceoryx2, with real
//! processes. Each test uses its own domain and they run one at a time (a
//! lock in this binary), every run is bounded in time, and each test checks
//! that its domain left nothing in shared memory.

use std::collections::BTreeSet;
use std::fs;
use std::path::Path;
use std::process::{ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{
    assert_accounted, assert_clean, domain, episodes, f, python_script, repo_root, robot, run_ok,
    scenario, serial, setup, sim, summary, swarm, swarm_bin, swarm_on,
};
use serde_json::{Value, json};
use swarm_launcher::supervisor::{NextLine, Stream, Supervised};

/// `swarm clean --domain DOMAIN` succeeds and leaves nothing of the domain.
fn clean_and_check(domain: &str) {
    let o = swarm(&["clean", "--domain", domain]);
    assert!(o.status.success());
    assert_clean(domain);
}

/// `swarm up` in the background under the supervisor (killed and reaped if
/// the test panics), one of its output streams collected line by line.
pub(crate) struct Up {
    pub(crate) child: Supervised,
    stream: Stream,
    seen: Vec<String>,
}

impl Up {
    /// `swarm up SCENARIO --out OUT --domain DOMAIN EXTRA...`; collects stderr.
    pub(crate) fn start(scenario: &Path, out: &Path, domain: &str, extra: &[&str]) -> Self {
        let mut cmd = up_command(scenario, out, domain, extra);
        cmd.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::piped());
        Self::spawn(cmd, Stream::Stderr)
    }

    /// The same with `--interactive`: a person's console on stdin, and
    /// collects stdout (where the console prints).
    fn console(scenario: &Path, out: &Path, domain: &str, extra: &[&str]) -> (Self, ChildStdin) {
        let mut cmd = up_command(scenario, out, domain, extra);
        cmd.arg("--interactive").stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::null());
        let mut up = Self::spawn(cmd, Stream::Stdout);
        let stdin = up.child.take_stdin().unwrap();
        (up, stdin)
    }

    fn spawn(cmd: Command, stream: Stream) -> Self {
        let child = Supervised::spawn("swarm up", cmd).expect("swarm up starts");
        Self { child, stream, seen: Vec::new() }
    }

    /// Collects what it prints for `period` (so its pipe never fills).
    pub(crate) fn collect_for(&mut self, period: Duration) {
        let until = Instant::now() + period;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match self.child.next_line(self.stream, left.min(Duration::from_millis(100))) {
                NextLine::Line(l) => self.seen.push(l),
                NextLine::TimedOut => {}
                NextLine::Closed => std::thread::sleep(left.min(Duration::from_millis(100))),
            }
        }
    }

    /// Waits for a line containing `needle`.
    pub(crate) fn wait_for(&mut self, needle: &str, timeout: Duration) -> String {
        let until = Instant::now() + timeout;
        if let Some(l) = self.seen.iter().find(|l| l.contains(needle)) {
            return l.clone();
        }
        while Instant::now() < until {
            match self.child.next_line(self.stream, Duration::from_millis(100)) {
                NextLine::Line(l) => {
                    self.seen.push(l.clone());
                    if l.contains(needle) {
                        return l;
                    }
                }
                NextLine::TimedOut => {}
                NextLine::Closed => std::thread::sleep(Duration::from_millis(100)),
            }
        }
        panic!("no `{needle}` from swarm up within {timeout:?}; saw: {:#?}", self.seen);
    }

    /// Waits for the launcher to exit; returns its code and every line collected.
    pub(crate) fn finish(mut self, timeout: Duration) -> (Option<i32>, String) {
        let Some(status) = self.child.wait_timeout(timeout).unwrap() else {
            let _ = self.child.kill();
            panic!("swarm up did not finish within {timeout:?}: {:#?}", self.seen);
        };
        while let NextLine::Line(l) = self.child.next_line(self.stream, Duration::from_millis(200))
        {
            self.seen.push(l);
        }
        (status.code(), self.seen.join("\n"))
    }
}

/// `swarm up SCENARIO --out OUT --domain DOMAIN EXTRA...`, not started.
fn up_command(scenario: &Path, out: &Path, domain: &str, extra: &[&str]) -> Command {
    let mut cmd = Command::new(swarm_bin());
    cmd.arg("up").arg(scenario).arg("--out").arg(out).args(["--domain", domain]).args(extra);
    cmd
}

pub(crate) fn pid_alive(pid: u32) -> bool {
    fs::read_to_string(format!("/proc/{pid}/stat")).map(|s| !s.contains(") Z ")).unwrap_or(false)
}

fn pid_in(line: &str) -> u32 {
    line.split("pid ")
        .nth(1)
        .and_then(|s| s.split(|c: char| !c.is_ascii_digit()).next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no pid in `{line}`"))
}

/// `swarm up` to the end; asserts success and returns its summary.
fn up_ok(scenario: &Path, out: &Path, domain: &str, extra: &[&str]) -> Value {
    run_ok("up", scenario, out, &[&["--domain", domain], extra].concat())
}

/// `swarm up` of the paper scenario at speed 10 with `extra`, in `tmp/up`,
/// held to the station timeline of `swarm sim` (which every distributed run
/// reproduces): robot 2's one episode raised within 0.03 s of the
/// simulation's (6.23 s), its human task as long within 0.05 s (off at
/// 9.43 s), robots 1 and 3 never triggered, robot 2 home, every sample
/// accounted for and every process ended. Returns the run's summary.
fn paper_up_matching_the_lockstep_run(tmp: &Path, domain: &str, extra: &[&str]) -> Value {
    let reference = sim(&scenario("paper"), &tmp.join("sim"), &["--no-plots"]);
    let s =
        up_ok(&scenario("paper"), &tmp.join("up"), domain, &[&["--speed", "10"], extra].concat());
    assert_eq!(s["mode"], "up");

    let ep_sim = &episodes(robot(&reference, 2))[0];
    let eps = episodes(robot(&s, 2));
    assert_eq!(eps.len(), 1, "robot 2 episodes: {eps:?}");
    let on = f(&eps[0]["on"]);
    assert!((on - f(&ep_sim["on"])).abs() <= 0.03 + 1e-9, "on {on} vs sim {}", ep_sim["on"]);
    let dur = f(&eps[0]["off"]) - f(&eps[0]["applied_at"]);
    let dur_sim = f(&ep_sim["off"]) - f(&ep_sim["applied_at"]);
    assert!((dur - dur_sim).abs() <= 0.05 + 1e-9, "human task {dur} s vs sim {dur_sim} s");
    for id in [1, 3] {
        assert!(episodes(robot(&s, id)).is_empty(), "robot {id} triggered");
    }
    assert!(!robot(&s, 2)["goal_reached_at"].is_null());

    for p in s["processes"].as_array().unwrap() {
        assert_eq!(p["unexpected"], false, "{p}");
        assert!(!pid_alive(p["pid"].as_u64().unwrap() as u32), "{p} still runs");
    }
    let m = &s["messages"];
    assert_eq!(m["sent"], 9000);
    assert_eq!(f(&m["received"]) + f(&m["gaps"]), 9000.0);
    assert!(f(&s["latency"]["agent_to_station"]["samples"]) > 8000.0);
    assert!(f(&s["latency"]["command"]["samples"]) >= 1.0);
    s
}

#[test]
fn paper_scenario_as_processes_matches_the_lockstep_run() {
    let (_g, tmp, d, _) = setup("paper");
    let s = paper_up_matching_the_lockstep_run(tmp.path(), &d, &[]);
    let pids: BTreeSet<u64> =
        s["processes"].as_array().unwrap().iter().map(|p| p["pid"].as_u64().unwrap()).collect();
    assert!(pids.len() >= 5, "distinct processes: {pids:?}");
    let logs = tmp.path().join("up/logs");
    for name in ["station.log", "operator.log", "agent-1.log", "agent-2.log", "agent-3.log"] {
        assert!(logs.join(name).exists(), "{name} missing");
    }
    assert!(tmp.path().join("up/decision_info.png").exists());
    assert_clean(&d);
}

/// `--wake predictive` changes when the station looks, not what it decides:
/// the same episodes as the lockstep run, and every sample it took counted
/// (at speed 10 on a loaded machine the agents often run late steps back
/// to back, so whether any is found spinning is the next test's).
#[test]
fn paper_scenario_with_the_predictive_wake_matches_the_lockstep_run() {
    let (_g, tmp, d, _) = setup("wake");
    let s = paper_up_matching_the_lockstep_run(tmp.path(), &d, &["--wake", "predictive"]);
    let w = &s["wake"];
    let g = |k: &str| w[k].as_f64().unwrap_or_else(|| panic!("{k} of {w}"));
    assert_eq!(g("samples"), f(&s["messages"]["received"]), "{w}");
    assert!(g("hits") <= g("windows") && g("misses") <= g("windows"), "{w}");
    assert_clean(&d);
}

/// At speed 1 a robot ticks every 10 ms and the predictive station finds
/// its samples spinning in their windows; the event mode has no `wake`.
#[test]
fn the_predictive_station_finds_periodic_samples_spinning() {
    let (_g, tmp, d, out) = setup("wake1");
    let path = tmp.path().join("one.toml");
    fs::write(&path, swarm_scenario(1, 3.0, false, 3.0)).unwrap();
    let s = up_ok(&path, &out, &d, &["--no-plots", "--no-record", "--wake", "predictive"]);
    let w = &s["wake"];
    let g = |k: &str| w[k].as_f64().unwrap_or_else(|| panic!("{k} of {w}"));
    assert_eq!(g("samples"), f(&s["messages"]["received"]), "{w}");
    assert!(g("hits") >= 1.0, "no sample found spinning: {w}");
    assert!(g("windows") >= g("hits") && g("window_us") > 0.0, "{w}");
    assert!((g("hit_rate") - g("hits") / g("samples")).abs() < 1e-9, "{w}");
    let event = up_ok(&path, &tmp.path().join("event"), &d, &["--no-plots", "--no-record"]);
    assert!(event.get("wake").is_none(), "{}", event["wake"]);
    assert_clean(&d);
}

#[test]
fn paper_scenario_as_one_fleet_process_matches_the_lockstep_run() {
    let (_g, tmp, d, _) = setup("fleet");
    let s = paper_up_matching_the_lockstep_run(tmp.path(), &d, &["--robots-per-process", "3"]);
    // One agent process ran the three robots ...
    let agents: Vec<&Value> =
        s["processes"].as_array().unwrap().iter().filter(|p| p["role"] == "agent").collect();
    assert_eq!(agents.len(), 1, "{agents:?}");
    assert_eq!(agents[0]["fleet"], "1-3", "{}", agents[0]);
    let pid = agents[0]["pid"].clone();
    // ... each with its own statistics (all 3,000 of its steps, the
    // process's pid) and checkpoint, as separate processes would have.
    let logs = tmp.path().join("up/logs");
    for id in 1..=3 {
        let stats = &s["agents"].as_array().unwrap()[id - 1];
        assert_eq!(
            (&stats["robot"], &stats["fleet"], &stats["pid"]),
            (&json!(id), &json!("1-3"), &pid)
        );
        assert_eq!(stats["published"], 3000, "{stats}");
        assert!(logs.join(format!("agent-{id}.checkpoint")).exists());
        assert_eq!(robot(&s, id as u64)["messages"]["sent"], 3000);
    }
    assert!(logs.join("agent-1-3.log").exists());
    assert_clean(&d);
}

#[test]
fn a_killed_fleet_loses_each_of_its_robots_and_only_those() {
    let (_g, _tmp, d, out) = setup("fleetkill");
    let extra = ["--speed", "5", "--no-plots", "--robots-per-process", "2"];
    let mut up = Up::start(&scenario("paper"), &out, &d, &extra);
    let line = up.wait_for("started agent (robots 1-2", Duration::from_secs(30));
    let pid = pid_in(&line);
    up.wait_for("started agent (robot 3", Duration::from_secs(30));
    up.wait_for("t = ", Duration::from_secs(30));
    Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap();
    let (code, stderr) = up.finish(Duration::from_secs(60));
    assert_eq!(code, Some(1), "{stderr}");
    let died = format!("agent (robots 1-2, pid {pid}) died unexpectedly: signal 9");
    assert!(stderr.contains(&died), "{stderr}");
    let s = summary(&out);
    assert_eq!(s["failures"], json!([format!("agent (robots 1-2, pid {pid}): signal 9")]));
    // The station hears of the death once per robot of the fleet, raises
    // each one's error-tier alert and finds each silent.
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let rows = |robot: u32, kind: &str| {
        let needle = format!(",{robot},{kind},");
        events.lines().filter(|l| l.contains(&needle)).count()
    };
    for id in [1, 2] {
        assert_eq!(rows(id, "process_given_up"), 1, "robot {id}: {events}");
        assert_eq!(rows(id, "alert_raised"), 1, "robot {id}: {events}");
        assert_eq!(rows(id, "robot_lost"), 1, "robot {id}: {events}");
        // What each sent before the kill, from its own checkpoint.
        let m = &robot(&s, u64::from(id))["messages"];
        assert!(f(&m["sent"]) > 0.0 && f(&m["sent"]) < 3000.0, "{m}");
        assert_eq!(f(&m["received"]) + f(&m["gaps"]) + f(&m["unseen_after_last"]), f(&m["sent"]));
    }
    // Robot 3, in a process of its own, runs on to its goal.
    assert_eq!((rows(3, "process_given_up"), rows(3, "robot_lost")), (0, 0), "{events}");
    assert!(!robot(&s, 3)["goal_reached_at"].is_null());
    assert_eq!(robot(&s, 3)["messages"]["sent"], 3000);
    for p in s["processes"].as_array().unwrap() {
        assert!(!pid_alive(p["pid"].as_u64().unwrap() as u32), "{p}");
    }
    assert_clean(&d);
}

#[test]
fn a_killed_agent_is_reported_lost_and_nothing_is_left_behind() {
    let (_g, _tmp, d, out) = setup("kill");
    let mut up = Up::start(&scenario("paper"), &out, &d, &["--speed", "5", "--no-plots"]);
    let line = up.wait_for("started agent (robot 3", Duration::from_secs(30));
    let pid = pid_in(&line);
    up.wait_for("t = ", Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(500));
    let killed_at = Instant::now();
    Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap();
    let (code, stderr) = up.finish(Duration::from_secs(60));
    // The run is committed, but a dead agent makes the exit status say so.
    assert_eq!(code, Some(1), "{stderr}");
    let died = format!("agent (robot 3, pid {pid}) died unexpectedly: signal 9");
    assert!(stderr.contains(&died), "swarm up did not report the dead agent: {stderr}");
    assert!(stderr.contains("died before the end: agent (robot 3"), "{stderr}");
    let _ = killed_at;
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let lost: Vec<&str> = events.lines().filter(|l| l.contains(",3,robot_lost,")).collect();
    assert_eq!(lost.len(), 1, "robot 3 lost events: {lost:?}");
    // The launcher's word on it, written by the station.
    let given_up: Vec<&str> =
        events.lines().filter(|l| l.contains(",3,process_given_up,")).collect();
    assert_eq!(given_up.len(), 1, "{events}");
    assert!(given_up[0].contains(&format!("agent (robot 3, pid {pid}): signal 9")), "{given_up:?}");
    // ... and the error-tier alert it raised for a person to see to.
    let raised: Vec<&str> = events.lines().filter(|l| l.contains(",3,alert_raised,")).collect();
    assert_eq!(raised.len(), 1, "{events}");
    assert!(raised[0].to_lowercase().contains("error"), "{raised:?}");
    // Reported within 1 s of wall time: at speed 5 that is 5 s of sim time after its last sample.
    let t_lost: f64 = lost[0].split(',').next().unwrap().parse().unwrap();
    let traj = fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let last_t = traj
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("3"))
        .map(|l| l.split(',').next().unwrap().parse::<f64>().unwrap())
        .fold(0.0, f64::max);
    assert!(t_lost - last_t <= 5.0, "lost at {t_lost}, last sample {last_t}");
    assert!(t_lost > last_t, "lost before its last sample?");
    let s = summary(&out);
    let entry =
        s["processes"].as_array().unwrap().iter().find(|p| p["robot"] == 3).unwrap().clone();
    assert_eq!(entry["unexpected"], true);
    assert_eq!(s["failures"], serde_json::json!([format!("agent (robot 3, pid {pid}): signal 9")]));
    // Honest accounting: robot 3's own count of what it sent before it died,
    // the station's received and gaps, and the rest counted apart.
    let m = &robot(&s, 3)["messages"];
    let (sent, received, gaps) = (f(&m["sent"]), f(&m["received"]), f(&m["gaps"]));
    assert!(sent > 0.0 && sent < 3000.0, "robot 3 sent {sent} of 3000 steps before dying");
    assert_eq!(f(&m["lost"]), sent - received, "{m}");
    assert_eq!(received + gaps + f(&m["unseen_after_last"]), sent, "{m}");
    assert!(sent - received <= 2.0, "robot 3 lost {} of {sent}", sent - received);
    let all = &s["messages"];
    let robots_sent: f64 = (1..=3).map(|id| f(&robot(&s, id)["messages"]["sent"])).sum();
    assert_eq!(f(&all["sent"]), robots_sent, "{all}");
    assert_eq!(f(&all["lost"]), f(&all["sent"]) - f(&all["received"]), "{all}");
    assert!(!pid_alive(pid));
    for p in s["processes"].as_array().unwrap() {
        assert!(!pid_alive(p["pid"].as_u64().unwrap() as u32));
    }
    assert_clean(&d);
}

#[test]
fn a_lost_command_is_resent_and_applied_once() {
    let (_g, _tmp, d, out) = setup("resend");
    let s = up_ok(
        &scenario("paper"),
        &out,
        &d,
        &["--speed", "10", "--no-plots", "--agent-arg", "2:--drop-first-commands=1"],
    );
    let agent2 = s["agents"].as_array().unwrap().iter().find(|a| a["robot"] == 2).unwrap();
    assert_eq!(agent2["commands_dropped"], 1);
    assert_eq!(agent2["commands_applied"], 1, "applied once: {agent2}");
    let eps = episodes(robot(&s, 2));
    assert_eq!(eps.len(), 1);
    assert_eq!(eps[0]["outcome"], "completed");
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    assert_eq!(events.lines().filter(|l| l.contains(",2,command_applied,")).count(), 1, "{events}");
    // The station alone commands the robots, so the re-send is its own.
    let log = fs::read_to_string(out.join("logs/station.log")).unwrap();
    assert!(
        log.contains("re-sent: no acknowledgement yet"),
        "the station never re-sent the dropped command: {log}"
    );
    assert_clean(&d);
}

#[test]
fn a_human_task_that_times_out_fails_and_is_raised_again() {
    let (_g, tmp, d, out) = setup("timeout");
    let text = fs::read_to_string(scenario("paper")).unwrap().replace(
        "waypoint = [14.0, 9.0]\neps = 0.075",
        "waypoint = [29.0, 19.0]\ngain = 0.05\neps = 0.075\ntimeout = 2.0",
    );
    let path = tmp.path().join("timeout.toml");
    fs::write(&path, text).unwrap();
    let s = up_ok(&path, &out, &d, &["--speed", "10", "--no-plots"]);
    let eps = episodes(robot(&s, 2));
    assert!(eps.len() >= 2, "episodes: {eps:?}");
    assert_eq!(eps[0]["outcome"], "failed");
    let (off0, on1) = (f(&eps[0]["off"]), f(&eps[1]["on"]));
    assert!(
        (off0 - f(&eps[0]["applied_at"]) - 2.0).abs() < 0.05,
        "timeout after 2 s: {:?}",
        eps[0]
    );
    assert!(on1 >= off0 && on1 - off0 < 0.05, "raised again at once: {on1} after {off0}");
    assert_clean(&d);
}

#[test]
fn two_domains_run_side_by_side_and_one_domain_only_once() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (domain("a"), domain("b"));
    let paper = scenario("paper");
    let (out_a, out_b) = (tmp.path().join("a"), tmp.path().join("b"));
    let fast = ["--speed", "10", "--no-plots"];
    let mut up_a = Up::start(&paper, &out_a, &a, &fast);
    up_a.wait_for("started agent (robot 3", Duration::from_secs(30));
    // The same domain again is refused, and does not disturb the first.
    let clash = swarm_on("up", &paper, &tmp.path().join("c"), &["--domain", &a]);
    assert_eq!(clash.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&clash.stderr).contains("in use"),
        "{}",
        String::from_utf8_lossy(&clash.stderr)
    );
    // So is a second run into the same folder, on another domain or by
    // `swarm sim`, --force or not: the message names the first run's pid.
    let held = format!("being written by another run (pid {})", up_a.child.pid());
    let on_b = ["--domain", b.as_str(), "--force"];
    for (cmd, extra) in [("up", &on_b[..]), ("sim", &["--force"][..]), ("sim", &[][..])] {
        let second = swarm_on(cmd, &paper, &out_a, extra);
        let stderr = String::from_utf8_lossy(&second.stderr);
        assert_eq!(second.status.code(), Some(2), "{cmd} {extra:?}: {stderr}");
        assert!(stderr.contains(&held), "{cmd} {extra:?}: {stderr}");
    }
    let up_b = Up::start(&paper, &out_b, &b, &fast);
    let (code_a, err_a) = up_a.finish(Duration::from_secs(90));
    let (code_b, err_b) = up_b.finish(Duration::from_secs(90));
    assert_eq!(code_a, Some(0), "{err_a}");
    assert_eq!(code_b, Some(0), "{err_b}");
    for out in [&out_a, &out_b] {
        let s = summary(out);
        // Each station saw exactly its own three robots' samples.
        assert_eq!(s["messages"]["sent"], 9000);
        assert!(f(&s["messages"]["received"]) <= 9000.0);
        assert_eq!(episodes(robot(&s, 2)).len(), 1);
    }
    assert_clean(&a);
    assert_clean(&b);
}

#[test]
fn ctrl_c_stops_everything_and_leaves_only_the_partial_run() {
    let (_g, tmp, d, out) = setup("int");
    let mut up = Up::start(&scenario("paper"), &out, &d, &["--no-plots"]);
    let mut pids = Vec::new();
    for role in [
        "started station",
        "started operator",
        "started agent (robot 1",
        "started agent (robot 2",
        "started agent (robot 3",
    ] {
        pids.push(pid_in(&up.wait_for(role, Duration::from_secs(30))));
    }
    up.wait_for("t = ", Duration::from_secs(30));
    up.child.interrupt().unwrap();
    let (code, stderr) = up.finish(Duration::from_secs(30));
    assert_eq!(code, Some(130), "{stderr}");
    for pid in pids {
        assert!(!pid_alive(pid), "process {pid} survived Ctrl-C");
    }
    assert!(!out.exists(), "an interrupted run must not look complete");
    assert!(tmp.path().join("run.partial/trajectory.csv").exists());
    assert_clean(&d);
}

/// After a Ctrl-C during the start-up: every child named so far is gone,
/// the lock is released, the domain holds nothing and no run was committed.
fn assert_nothing_left(up: Up, tmp: &Path, out: &Path, domain: &str) -> Option<i32> {
    let (code, stderr) = up.finish(Duration::from_secs(30));
    for line in stderr.lines().filter(|l| l.contains("swarm up: started ")) {
        let pid = pid_in(line);
        assert!(!pid_alive(pid), "process {pid} survived: {line}");
    }
    let lock = std::env::temp_dir().join(format!("swarm-hddm/{domain}.lock"));
    assert!(!lock.exists(), "{} left: {stderr}", lock.display());
    assert!(!out.exists(), "an interrupted start-up must not look complete");
    assert_clean(domain);
    assert!(!tmp.join("run").exists());
    code
}

#[test]
fn ctrl_c_at_any_step_of_the_start_up_stops_it_like_a_later_one() {
    let (_g, tmp, d, out) = setup("early");
    let paper = scenario("paper");
    // While it spawns its children: deterministic, once the first is named.
    let mut up = Up::start(&paper, &out, &d, &["--no-plots"]);
    up.wait_for("swarm up: started ", Duration::from_secs(30));
    up.child.interrupt().unwrap();
    assert_eq!(assert_nothing_left(up, tmp.path(), &out, &d), Some(130));
    assert!(
        tmp.path().join("run.partial/logs").exists(),
        "the partial run stays, as on a later Ctrl-C"
    );
    // At fixed instants from its start: taking the lock, cleaning, claiming
    // the folder. A signal before `main` runs kills it by the default
    // action (nothing made yet); from then on it is a stop request.
    for ms in [0, 5, 15, 40] {
        let _ = fs::remove_dir_all(tmp.path().join("run.partial"));
        let mut up = Up::start(&paper, &out, &d, &["--no-plots"]);
        std::thread::sleep(Duration::from_millis(ms));
        up.child.interrupt().unwrap();
        let code = assert_nothing_left(up, tmp.path(), &out, &d);
        assert!(matches!(code, Some(130) | None), "SIGINT after {ms} ms: exit {code:?}");
    }
}

#[test]
fn bad_deployments_are_refused_before_anything_starts() {
    let (_g, tmp, bad, out) = setup("bad");
    let paper = scenario("paper");
    let o = swarm(&["agent", paper.to_str().unwrap(), "--robot", "9", "--domain", &bad]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("--robot 9") && err.contains("1..=3"), "{err}");
    let broken = tmp.path().join("broken.toml");
    fs::write(&broken, fs::read_to_string(&paper).unwrap().replace("dt = 0.01", "dt = -0.01"))
        .unwrap();
    let o = swarm_on("up", &broken, &out, &["--domain", &bad]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("broken.toml: dt"));
    assert!(!out.exists() && !tmp.path().join("run.partial").exists());
    let o = swarm_on("up", &paper, &out, &["--domain", "no/slash"]);
    assert_eq!(o.status.code(), Some(2), "{}", String::from_utf8_lossy(&o.stderr));
    // The station restarts from the recording: no restart policy without it.
    let o =
        swarm_on("up", &paper, &out, &["--domain", &bad, "--restart", "on-failure", "--no-record"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("restart on-failure for the station") && err.contains("--no-record"),
        "{err}"
    );
    assert!(!out.exists() && !tmp.path().join("run.partial").exists());
    crate::common::assert_clean(&bad);
}

/// A generated scenario: `n` robots in lanes 0.4 m apart from x = 1 to
/// `goal_x`, no obstacles.
pub(crate) fn swarm_scenario(n: usize, horizon: f64, inter_robot: bool, goal_x: f64) -> String {
    let mut s = format!(
        "name = \"swarm{n}\"\ndt = 0.01\nhorizon = {horizon}\narena = {{ min = [0.0, 0.0], max = [40.0, 40.0] }}\n\
         [control]\nsafety_distance = 1.5\nlambda_move = 1.0\nv_max = 1.0\nlambda_avoid = 2.0\nlambda_human = 1.0\n\
         kappa = 2.0\ngoal_tolerance = 0.05\nsensor_range = 4.0\n"
    );
    if inter_robot {
        s.push_str("[inter_robot]\nsafety_distance = 0.3\ngain = 2.0\n");
    }
    for i in 0..n {
        let y = 0.5 + 0.4 * i as f64;
        s.push_str(&format!("[[robots]]\nstart = [1.0, {y}]\ngoal = [{goal_x}, {y}]\n"));
    }
    s.push_str("[hddm]\ndrift = 1.0\nsigma = 1.2\nc1 = 1.0\nc2 = 60.0\np0 = 0.1\n[baseline]\nspeed_below = 0.05\ndwell = 0.5\n");
    s
}

#[test]
fn sixty_four_agents_every_sample_accounted_for() {
    let (_g, tmp, d, out) = setup("s64");
    let path = tmp.path().join("swarm64.toml");
    fs::write(&path, swarm_scenario(64, 10.0, false, 39.0)).unwrap();
    let s = up_ok(&path, &out, &d, &["--no-plots"]);
    let m = &s["messages"];
    let (sent, received, gaps) = (f(&m["sent"]), f(&m["received"]), f(&m["gaps"]));
    assert_eq!(sent, 64.0 * 1000.0, "every agent published every step");
    assert_eq!(received + gaps, sent, "received + gaps = sent");
    assert!(gaps <= 0.001 * sent, "lost {gaps} of {sent}");
    let cpu = f(&s["station_cpu_seconds"]);
    assert!(cpu > 0.0, "station CPU time reported: {cpu}");
    // 64 agents, the station, the operator and the recorder.
    assert_eq!(s["processes"].as_array().unwrap().len(), 67);
    let recording = &s["recording"];
    let mut recorded_gaps = 0.0;
    for agent in s["agents"].as_array().unwrap() {
        let (id, published) = (agent["robot"].as_u64().unwrap(), f(&agent["published"]));
        let topic = &recording["per_topic"][format!("robot/{id}/state")];
        let (recorded, missed) = (f(&topic["recorded"]), f(&topic["gaps"]));
        assert_eq!(recorded + missed, published, "robot {id}: recorded + gaps = sent: {topic}");
        recorded_gaps += missed;
    }
    assert!(recorded_gaps <= 0.001 * sent, "recorder lost {recorded_gaps} of {sent}");
    assert!(out.join("run.mcap").is_file());
    eprintln!(
        "64 agents: received {received}, gaps {gaps}, recorded gaps {recorded_gaps}, station CPU \
         {cpu:.2} s, overruns {}",
        s["overruns"]
    );
    assert_clean(&d);
}

#[test]
fn topic_tools_inspect_a_running_deployment() {
    let (_g, _tmp, d, out) = setup("tools");
    let mut up = Up::start(&scenario("paper"), &out, &d, &["--speed", "2", "--no-plots"]);
    up.wait_for("t = ", Duration::from_secs(30));

    let o = swarm(&["topic", "list", "--domain", &d]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let list = String::from_utf8_lossy(&o.stdout).to_string();
    for t in
        ["swarm/paper/robot/1/state", "swarm/paper/robot/3/command", "swarm/paper/station/request"]
    {
        assert!(list.lines().any(|l| l == t), "`{t}` not listed: {list}");
    }

    let o = swarm(&[
        "topic",
        "echo",
        "swarm/paper/robot/2/state",
        "--domain",
        &d,
        "--count",
        "5",
        "--duration",
        "10",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let lines: Vec<Value> = String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON message per line"))
        .collect();
    assert_eq!(lines.len(), 5);
    assert!(lines.iter().all(|m| m["header"]["robot"] == 2));

    let o =
        swarm(&["topic", "hz", "swarm/paper/robot/1/state", "--domain", &d, "--duration", "2.5"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    let rate: f64 = text
        .lines()
        .last()
        .and_then(|l| l.split(": ").nth(1))
        .and_then(|r| r.split(' ').next())
        .and_then(|r| r.parse().ok())
        .unwrap_or_else(|| panic!("no rate in {text}"));
    // 100 Hz at speed 2: 200 Hz, with generous bounds for a loaded VM.
    assert!((100.0..=300.0).contains(&rate), "rate {rate} Hz");

    let o = swarm(&["topic", "echo", "swarm/paper/robot/9/state", "--domain", &d, "--count", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("is the deployment running?"));

    let (code, stderr) = up.finish(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{stderr}");
    clean_and_check(&d);
}

#[test]
fn a_person_answers_at_the_console() {
    let (_g, _tmp, d, out) = setup("console");
    let (mut up, mut stdin) =
        Up::console(&scenario("paper"), &out, &d, &["--speed", "5", "--no-plots"]);
    let mut expect = |needle: &str| up.wait_for(needle, Duration::from_secs(40));
    use std::io::Write as _;
    let alert = expect("ALERT r2-e1");
    assert!(alert.contains("threshold 3.002"), "{alert}");
    // (13, 8) is an obstacle's centre: the station refuses the waypoint.
    writeln!(stdin, "intervene 13 8").unwrap();
    let refused = expect("refused");
    assert!(
        refused.contains("safety distance") || refused.contains("obstacle"),
        "the station's refusal names no obstacle: {refused}"
    );
    writeln!(stdin, "accept").unwrap();
    expect("robot 2 applied command");
    drop(stdin);
    let (code, _) = up.finish(Duration::from_secs(60));
    assert_eq!(code, Some(0), "swarm up --interactive did not succeed");
    let s = summary(&out);
    let eps = episodes(robot(&s, 2));
    assert_eq!(eps.len(), 1);
    assert_eq!(eps[0]["outcome"], "completed");
    assert!(!robot(&s, 2)["goal_reached_at"].is_null());
    assert_clean(&d);
}

#[test]
fn an_agent_alone_keeps_controlling_itself() {
    // No station, no operator: the robot still runs its whole horizon.
    let (_g, tmp, d, _) = setup("alone");
    let stats = tmp.path().join("agent-1.json");
    let o = swarm(&[
        "agent",
        scenario("paper").to_str().unwrap(),
        "--robot",
        "1",
        "--domain",
        &d,
        "--speed",
        "20",
        "--stats",
        stats.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: Value = serde_json::from_str(&fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["published"], 3000);
    assert!(f(&v["goal_reached_at"]) > 17.0, "{v}");
    // --resume with the checkpoint of another run (another start instant)
    // starts from the beginning: the whole horizon again, from the start.
    let path = scenario("paper");
    let (paper, stats_file) = (path.to_str().unwrap(), stats.to_str().unwrap());
    let args = ["agent", paper, "--robot", "1", "--domain", &d, "--speed", "20"];
    let mut cmd = assert_cmd::Command::new(swarm_bin());
    cmd.args(args).args(["--stats", stats_file, "--resume"]).env("RUST_LOG", "info");
    let o = cmd.timeout(Duration::from_secs(60)).output().unwrap();
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{said}");
    assert!(said.contains("no checkpoint of this run: from the start"), "{said}");
    let v: Value = serde_json::from_str(&fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(v["published"], 3000, "a fresh run, not a continuation: {v}");
    clean_and_check(&d);
}

#[test]
fn a_stalled_agent_is_reported_lost_then_back() {
    let (_g, _tmp, d, out) = setup("stall");
    let mut up = Up::start(&scenario("paper"), &out, &d, &["--speed", "5", "--no-plots"]);
    let pid = pid_in(&up.wait_for("started agent (robot 1", Duration::from_secs(30)));
    up.wait_for("t = ", Duration::from_secs(30));
    Command::new("kill").args(["-STOP", &pid.to_string()]).status().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    Command::new("kill").args(["-CONT", &pid.to_string()]).status().unwrap();
    let (code, stderr) = up.finish(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{stderr}");
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let kinds: Vec<&str> = events
        .lines()
        .filter(|l| l.split(',').nth(1) == Some("1"))
        .filter_map(|l| l.split(',').nth(2))
        .filter(|k| k.starts_with("robot_"))
        .collect();
    assert_eq!(kinds, ["robot_lost", "robot_back"], "{events}");
    let s = summary(&out);
    // The late agent caught up: it still published every step.
    assert_eq!(s["agents"][0]["published"], 3000);
    assert!(f(&s["agents"][0]["overruns"]) >= 1.0);
    assert_clean(&d);
}

#[test]
fn a_bridge_that_cannot_listen_fails_the_host_naming_the_endpoint() {
    let (_g, tmp, d, out) = setup("nolisten");
    // Another process (this test) holds the station host's zenoh port.
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = taken.local_addr().unwrap().port();
    let local = fs::read_to_string(repo_root().join("deploy/hosts/local.toml")).unwrap();
    let manifest = tmp.path().join("local.toml");
    fs::write(&manifest, local.replace(":17447", &format!(":{port}"))).unwrap();
    let started = Instant::now();
    let m = manifest.to_str().unwrap();
    let args = ["--deployment", m, "--host", "station", "--speed", "10", "--no-plots"];
    let o =
        swarm_on("up", &scenario("paper"), &out, &[&["--domain", d.as_str()], &args[..]].concat());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    let endpoint = format!("cannot listen on tcp/127.0.0.1:{port}: Address already in use");
    assert!(stderr.contains(&endpoint), "{stderr}");
    assert!(started.elapsed() < Duration::from_secs(20), "took {:?}", started.elapsed());
    assert!(!out.exists(), "no run is committed");
    assert_clean(&d);
    // A robots host whose router never comes: its agents run their horizon
    // alone (robots never wait), but the bridge gave up, so the exit says so.
    drop(taken);
    let args = ["--deployment", m, "--host", "robots", "--speed", "10", "--no-plots", "--force"];
    let o =
        swarm_on("up", &scenario("paper"), &out, &[&["--domain", d.as_str()], &args[..]].concat());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    let endpoint = format!("Unable to connect to any of [Single(tcp/127.0.0.1:{port})]");
    assert!(stderr.contains("bridge (pid") && stderr.contains(&endpoint), "{stderr}");
    assert!(summary(&out)["failures"][0].as_str().unwrap().contains(&endpoint));
    assert_clean(&d);
}

#[test]
fn a_crashed_domain_shows_stale_topics_and_clean_removes_them_and_its_lock() {
    let (_g, tmp, d, _) = setup("stale");
    let stats = tmp.path().join("agent-1.json");
    let mut cmd = Command::new(swarm_bin());
    cmd.arg("agent").arg(scenario("paper")).args(["--robot", "1", "--domain", &d]);
    cmd.arg("--stats").arg(&stats).stdout(Stdio::null()).stderr(Stdio::null());
    let mut agent = Supervised::spawn("swarm agent", cmd).unwrap();
    // Its counter moves once it publishes; then it is killed mid-run.
    let until = Instant::now() + Duration::from_secs(30);
    let counter = stats.with_extension("checkpoint");
    // Its two slots start with the sent count (56 bytes apart).
    let sent = |b: Vec<u8>| {
        b.chunks_exact(56).map(|s| u64::from_le_bytes(s[..8].try_into().unwrap())).max()
    };
    while fs::read(&counter).ok().and_then(sent).unwrap_or(0) == 0 {
        assert!(Instant::now() < until, "the agent never published");
        std::thread::sleep(Duration::from_millis(50));
    }
    agent.kill().unwrap();
    let _ = agent.wait_timeout(Duration::from_secs(5));
    let list = swarm(&["topic", "list", "--domain", &d]);
    let topics = String::from_utf8_lossy(&list.stdout);
    assert!(topics.contains("swarm/paper/robot/1/state (stale)"), "{topics}");
    assert!(topics.lines().all(|l| l.ends_with(" (stale)")), "{topics}");
    assert!(String::from_utf8_lossy(&list.stderr).contains(&format!("swarm clean --domain {d}")));
    // A lock a dead `swarm up` left: a pid above the kernel's maximum.
    let lock = std::env::temp_dir().join("swarm-hddm").join(format!("{}.lock", d.as_str()));
    fs::create_dir_all(lock.parent().unwrap()).unwrap();
    fs::write(&lock, "4194305\n").unwrap();
    let o = swarm(&["clean", "--domain", &d]);
    let said = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{said}");
    assert!(said.contains("removed its stale lock (left by pid 4194305"), "{said}");
    assert!(!lock.exists());
    let list = swarm(&["topic", "list", "--domain", &d]);
    assert_eq!(String::from_utf8_lossy(&list.stdout), "", "clean removed every topic");
    clean_and_check(&d);
}

#[test]
fn a_killed_launcher_leaves_no_process_and_the_next_run_is_clean() {
    let (_g, tmp, d, out) = setup("killlauncher");
    let paper = scenario("paper");
    let mut up = Up::start(&paper, &out, &d, &["--speed", "5", "--no-plots"]);
    let mut children: Vec<u32> = Vec::new();
    for role in ["recorder", "station", "operator", "agent (robot 1", "agent (robot 3"] {
        children.push(pid_in(&up.wait_for(&format!("started {role}"), Duration::from_secs(30))));
    }
    let lock = std::env::temp_dir().join("swarm-hddm").join(format!("{}.lock", d.as_str()));
    let recorded = fs::read_to_string(&lock).unwrap();
    for pid in &children {
        assert!(recorded.contains(&format!(" {pid}\n")), "{pid} not in the lock: {recorded}");
    }
    up.wait_for("t = ", Duration::from_secs(30));
    Command::new("kill").args(["-9", &up.child.pid().to_string()]).status().unwrap();
    let killed = Instant::now();
    while children.iter().any(|&p| pid_alive(p)) {
        assert!(killed.elapsed() < Duration::from_secs(2), "children alive 2 s after the launcher");
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = up.finish(Duration::from_secs(5));
    // The next run on the domain takes the lock nobody holds and runs clean.
    let s = up_ok(&paper, &out, &d, &["--speed", "10", "--no-plots", "--force"]);
    let reference = sim(&paper, &tmp.path().join("sim"), &["--no-plots"]);
    assert_eq!(s["messages"]["sent"], 9000, "only the new run's agents published");
    let (eps, ep_sim) = (episodes(robot(&s, 2)), &episodes(robot(&reference, 2))[0]);
    assert_eq!(eps.len(), 1, "robot 2 episodes: {eps:?}");
    let on = f(&eps[0]["on"]);
    assert!((on - f(&ep_sim["on"])).abs() <= 0.03 + 1e-9, "on {on} vs sim {}", ep_sim["on"]);
    assert!(!lock.exists());
    assert_clean(&d);
}

#[test]
fn swarm_status_lists_every_process_and_each_robots_last_sample() {
    let (_g, _tmp, d, out) = setup("status");
    let mut up = Up::start(&scenario("paper"), &out, &d, &["--speed", "3", "--no-plots"]);
    let agent2 = pid_in(&up.wait_for("started agent (robot 2", Duration::from_secs(30)));
    up.wait_for("t = ", Duration::from_secs(30));
    let o = swarm(&["status", "--domain", &d]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let launcher = up.child.pid();
    assert!(
        text.lines().any(|l| l.starts_with("launcher") && l.contains(&format!(" {launcher} ")))
    );
    let agent_line = text.lines().find(|l| l.contains(&format!(" {agent2} "))).unwrap_or_default();
    assert!(agent_line.starts_with("agent") && agent_line.contains(" 2 "), "{text}");
    assert!(!agent_line.contains("gone"), "{text}");
    for role in ["station", "operator", "recorder"] {
        assert!(text.lines().any(|l| l.starts_with(role)), "{role} missing: {text}");
    }
    for id in 1..=3 {
        let line = format!("robot {id:>3}: sim time");
        assert!(text.contains(&line), "{line} missing: {text}");
    }
    let (code, stderr) = up.finish(Duration::from_secs(60));
    assert_eq!(code, Some(0), "{stderr}");
    assert_clean(&d);
}

#[test]
fn a_killed_agent_restarts_from_where_it_was_and_robot_2_is_still_helped() {
    let (_g, _tmp, d, out) = setup("restart");
    let extra = ["--speed", "2", "--no-plots", "--restart", "on-failure"];
    let mut up = Up::start(&scenario("paper"), &out, &d, &extra);
    let pid = pid_in(&up.wait_for("started agent (robot 2", Duration::from_secs(30)));
    // Killed at about 3 s of sim time, well before its episode (6.23 s):
    // the first progress line comes in the run's first 2 s of wall time.
    up.wait_for("t = ", Duration::from_secs(30));
    std::thread::sleep(Duration::from_millis(1200));
    Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap();
    let restarted = up.wait_for("restarted agent (robot 2", Duration::from_secs(10));
    let new_pid = pid_in(&restarted);
    assert_ne!(new_pid, pid);
    // `swarm status`: one line per incarnation of agent 2.
    let o = swarm(&["status", "--domain", &d]);
    let text = String::from_utf8_lossy(&o.stdout).into_owned();
    let columns = |pid: u32| -> Vec<String> {
        let line = text.lines().find(|l| l.split_whitespace().nth(2) == Some(&pid.to_string()));
        line.unwrap_or_else(|| panic!("no line of pid {pid}: {text}"))
            .split_whitespace()
            .map(str::to_owned)
            .collect()
    };
    assert_eq!(columns(pid)[..6], ["agent", "2", &pid.to_string(), "1", "1", "gone"], "{text}");
    assert_eq!(columns(new_pid)[..5], ["agent", "2", &new_pid.to_string(), "2", "1"], "{text}");
    let (code, stderr) = up.finish(Duration::from_secs(90));
    assert_eq!(code, Some(0), "a restart within the policy is no failure: {stderr}");
    assert!(stderr.contains("died: signal 9; restarting it in 0.5 s (restart 1)"), "{stderr}");
    let s = summary(&out);
    assert_eq!(s["failures"], serde_json::json!([]));
    let restarts = s["restarts"].as_array().unwrap();
    assert_eq!(restarts.len(), 1, "{restarts:?}");
    assert!(restarts[0].as_str().unwrap().starts_with("agent (robot 2): signal 9 at "));
    // No teleport: robot 2's trajectory moves on from where it was.
    let traj = fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let rows: Vec<(f64, f64, f64)> = traj
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("2"))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap_or(f64::NAN)).collect();
            (v[0], v[2], v[3])
        })
        .collect();
    let jump =
        rows.windows(2).max_by(|a, b| (a[1].0 - a[0].0).total_cmp(&(b[1].0 - b[0].0))).unwrap();
    let (before, after) = (jump[0], jump[1]);
    assert!(after.0 - before.0 > 0.5, "the silence while it was dead: {before:?} -> {after:?}");
    let moved = (after.1 - before.1).hypot(after.2 - before.2);
    assert!(moved < 0.05, "robot 2 jumped {moved} m across its restart: {before:?} -> {after:?}");
    // The station saw it lost and back, counted nothing twice, and it was still helped.
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(events.lines().any(|l| l.contains(",2,robot_lost,")), "{events}");
    assert!(events.lines().any(|l| l.contains(",2,robot_back,")), "{events}");
    let r2 = robot(&s, 2);
    assert_eq!(episodes(r2).len(), 1, "{r2}");
    assert!(!r2["goal_reached_at"].is_null(), "{r2}");
    assert_accounted(r2);
    let m = &r2["messages"];
    assert!(f(&m["sent"]) < 3000.0, "it sent nothing while dead: {m}");
    assert_clean(&d);
}

#[test]
fn a_killed_operator_restarts_and_answers_the_open_alert_once() {
    let (_g, tmp, d, out) = setup("oprestart");
    let paper = paper_with_reaction_delay(tmp.path());
    let extra = ["--no-plots", "--restart", "on-failure"];
    let mut up = Up::start(&paper, &out, &d, &extra);
    let operator = pid_in(&up.wait_for("started operator", Duration::from_secs(30)));
    wait_for_station_log(tmp.path(), "request raised");
    // Killed after the alert, before its answer.
    Command::new("kill").args(["-9", &operator.to_string()]).status().unwrap();
    up.wait_for("restarted operator", Duration::from_secs(10));
    let (code, stderr) = up.finish(Duration::from_secs(90));
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&out);
    let restarts = s["restarts"].as_array().unwrap();
    assert!(restarts.len() == 1 && restarts[0].as_str().unwrap().starts_with("operator: signal 9"));
    let agent2 = s["agents"].as_array().unwrap().iter().find(|a| a["robot"] == 2).unwrap();
    assert_eq!(agent2["commands_applied"], 1, "one command for the one answer: {agent2}");
    let eps = episodes(robot(&s, 2));
    assert_eq!(eps.len(), 1, "no second alert for the episode: {eps:?}");
    assert!(f(&eps[0]["applied_at"]) > 7.0, "answered by the restarted operator: {eps:?}");
    assert_clean(&d);
}

/// The paper scenario with the scripted operator answering 1 s after an
/// alert (the one raised at 6.23 s stays open until about 7.23 s).
fn paper_with_reaction_delay(dir: &Path) -> std::path::PathBuf {
    let text = fs::read_to_string(scenario("paper")).unwrap();
    let paper = dir.join("paper-delay.toml");
    fs::write(&paper, text.replace("reaction_delay = 0.0", "reaction_delay = 1.0")).unwrap();
    paper
}

/// Waits until the station's log says `line`.
fn wait_for_station_log(dir: &Path, line: &str) {
    let station_log = dir.join("run.partial/logs/station.log");
    let until = Instant::now() + Duration::from_secs(40);
    while !fs::read_to_string(&station_log).is_ok_and(|l| l.contains(line)) {
        assert!(Instant::now() < until, "the station never logged `{line}`");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Runs the paper scenario with `--restart on-failure`, SIGKILLs the
/// station once its log says `line`, and checks what any station restart
/// keeps: exit 0 with the restart in the summary, robot 2's one episode and
/// one alert, answered, with one command applied, every sample accounted
/// for, and in the recording (read by the Python MCAP reader) robot 2's
/// alert raised once under one id. Returns the run folder's events.csv.
fn kill_the_station_when_it_logs(tag: &str, line: &str) -> String {
    let (_g, tmp, d, out) = setup(tag);
    let paper = paper_with_reaction_delay(tmp.path());
    let mut up = Up::start(&paper, &out, &d, &["--no-plots", "--restart", "on-failure"]);
    let station = pid_in(&up.wait_for("started station", Duration::from_secs(30)));
    wait_for_station_log(tmp.path(), line);
    Command::new("kill").args(["-9", &station.to_string()]).status().unwrap();
    let restarted = up.wait_for("restarted station", Duration::from_secs(10));
    assert_ne!(pid_in(&restarted), station);
    let (code, stderr) = up.finish(Duration::from_secs(90));
    assert_eq!(code, Some(0), "a restart within the policy is no failure: {stderr}");
    let s = summary(&out);
    let restarts = s["restarts"].as_array().unwrap();
    assert!(
        restarts.len() == 1 && restarts[0].as_str().unwrap().starts_with("station: signal 9"),
        "{restarts:?}"
    );
    let eps = episodes(robot(&s, 2));
    assert_eq!(eps.len(), 1, "no second episode: {eps:?}");
    let agent2 = s["agents"].as_array().unwrap().iter().find(|a| a["robot"] == 2).unwrap();
    assert_eq!(agent2["commands_applied"], 1, "one command for the one answer: {agent2}");
    let alerts: Vec<&Value> =
        s["alerts"].as_array().unwrap().iter().filter(|a| a["id"]["robot"] == 2).collect();
    assert_eq!(alerts.len(), 1, "{alerts:?}");
    assert!(!alerts[0]["time_to_respond"].is_null(), "answered: {alerts:?}");
    assert!(!robot(&s, 2)["goal_reached_at"].is_null());
    for id in 1..=3 {
        assert_accounted(robot(&s, id));
    }
    let o = python_script("check_recording.py", &[out.join("run.mcap").as_os_str()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let rec: Value = serde_json::from_slice(&o.stdout).unwrap();
    let changes: Vec<&Value> =
        rec["alert_changes"].as_array().unwrap().iter().filter(|c| c["robot"] == 2).collect();
    let raised = changes.iter().filter(|c| c["change"] == "raised").count();
    assert_eq!(raised, 1, "{changes:?}");
    let ids: BTreeSet<String> = changes.iter().map(|c| c["id"].to_string()).collect();
    assert_eq!(ids.len(), 1, "{ids:?}");
    assert!(changes.iter().any(|c| c["change"] == "responded"), "{changes:?}");
    let traj = fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let first_t = traj.lines().nth(1).and_then(|l| l.split(',').next()).unwrap();
    assert_eq!(first_t.parse::<f64>().unwrap(), 0.0, "rewritten from the start: {first_t}");
    assert_clean(&d);
    fs::read_to_string(out.join("events.csv")).unwrap()
}

/// Robot 2's rows of `kind` in `events`.
fn robot2_events(events: &str, kind: &str) -> usize {
    events.lines().filter(|l| l.contains(&format!(",2,{kind},"))).count()
}

#[test]
fn a_station_killed_with_an_open_alert_resumes_and_the_alert_is_answered_once() {
    // Killed after robot 2's alert (6.23 s), before its answer (about 7.23 s).
    let events = kill_the_station_when_it_logs("stopen", "request raised");
    assert_eq!(robot2_events(&events, "alert_raised"), 1, "{events}");
    assert_eq!(robot2_events(&events, "alert_responded"), 1, "{events}");
    assert_resumed_once(&events);
}

/// One `station_resumed` row in `events`.
fn assert_resumed_once(events: &str) {
    assert_eq!(events.lines().filter(|l| l.contains(",station_resumed,")).count(), 1, "{events}");
}

#[test]
fn a_station_killed_during_the_human_task_raises_no_second_alert() {
    // Killed once the command is out: robot 2 runs its human task.
    let events = kill_the_station_when_it_logs("sttask", "sent command");
    assert_eq!(robot2_events(&events, "alert_raised"), 1, "{events}");
    assert_eq!(robot2_events(&events, "episode_closed"), 1, "{events}");
    assert_resumed_once(&events);
}

#[test]
fn a_station_beyond_its_restart_limit_fails_the_run_and_the_summary_says_so() {
    let (_g, tmp, d, out) = setup("stlimit");
    let extra = ["--speed", "2", "--no-plots", "--restart", "on-failure", "--max-restarts", "1"];
    let mut up = Up::start(&scenario("paper"), &out, &d, &extra);
    let first = pid_in(&up.wait_for("started station", Duration::from_secs(30)));
    up.wait_for("t = ", Duration::from_secs(30));
    Command::new("kill").args(["-9", &first.to_string()]).status().unwrap();
    let second = pid_in(&up.wait_for("restarted station", Duration::from_secs(10)));
    std::thread::sleep(Duration::from_secs(1));
    Command::new("kill").args(["-9", &second.to_string()]).status().unwrap();
    let (code, stderr) = up.finish(Duration::from_secs(60));
    assert_eq!(code, Some(1), "{stderr}");
    assert!(
        stderr.contains("station (pid") && stderr.contains("reached its restart limit"),
        "{stderr}"
    );
    assert!(stderr.contains("the run's summary so far:"), "{stderr}");
    // Not committed: the partial folder holds the launcher's summary.
    assert!(!out.exists());
    let s = summary(&tmp.path().join("run.partial"));
    assert_eq!(
        (&s["mode"], &s["complete"], &s["station_end"]),
        (&json!("up"), &json!(false), &json!("signal 9"))
    );
    let restarts = s["restarts"].as_array().unwrap();
    assert!(
        restarts.len() == 1 && restarts[0].as_str().unwrap().starts_with("station: signal 9"),
        "{s}"
    );
    let failures: Vec<&str> =
        s["failures"].as_array().unwrap().iter().filter_map(Value::as_str).collect();
    assert_eq!(failures, [format!("station (pid {second}): signal 9")], "{s}");
    // What each robot sent, from its checkpoint (agents stopped by the
    // launcher write no statistics).
    let sent = s["sent"].as_array().unwrap();
    assert_eq!(sent.len(), 3, "{s}");
    assert!(sent.iter().all(|r| r["sent"].as_u64().is_some_and(|n| n > 0)), "{s}");
}

#[test]
fn a_killed_recorder_restarts_in_the_next_split_file_and_counts_what_it_missed() {
    let (_g, _tmp, d, out) = setup("recrestart");
    let extra = ["--speed", "2", "--no-plots", "--restart", "on-failure"];
    let mut up = Up::start(&scenario("paper"), &out, &d, &extra);
    let recorder = pid_in(&up.wait_for("started recorder", Duration::from_secs(30)));
    up.wait_for("t = ", Duration::from_secs(30));
    Command::new("kill").args(["-9", &recorder.to_string()]).status().unwrap();
    let restarted = up.wait_for("restarted recorder", Duration::from_secs(10));
    assert_ne!(pid_in(&restarted), recorder);
    let (code, stderr) = up.finish(Duration::from_secs(90));
    assert_eq!(code, Some(0), "{stderr}");
    let s = summary(&out);
    let restarts = s["restarts"].as_array().unwrap();
    assert!(restarts.len() == 1 && restarts[0].as_str().unwrap().starts_with("recorder: signal 9"));
    let rec = &s["recording"];
    let files: Vec<&str> =
        rec["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap()).collect();
    assert_eq!(files.len(), 2, "{rec}");
    assert!(files[0].ends_with("run.mcap") && files[1].ends_with("run-001.mcap"), "{files:?}");
    // Both files read by the Python MCAP reader (the first cut short by the kill).
    let paths = [out.join("run.mcap"), out.join("run-001.mcap")];
    let mut args: Vec<&std::ffi::OsStr> = paths.iter().map(|p| p.as_os_str()).collect();
    args.push("--allow-truncated".as_ref());
    let o = python_script("check_recording.py", &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let check: Value = serde_json::from_slice(&o.stdout).unwrap();
    for id in 1..=3 {
        let topic = format!("robot/{id}/state");
        let count = &rec["per_topic"][&topic];
        let theirs = check["topics"][format!("swarm/paper/{topic}")].as_u64().unwrap();
        assert_eq!(count["recorded"].as_u64().unwrap(), theirs, "{topic}: {count}");
        // What the recorder missed while it was dead is counted as gaps.
        let sent = f(&robot(&s, id)["messages"]["sent"]);
        assert_eq!(f(&count["recorded"]) + f(&count["gaps"]), sent, "{topic}: {count}");
        assert!(f(&count["gaps"]) > 0.0, "{topic}: {count}");
    }
    assert_clean(&d);
}
