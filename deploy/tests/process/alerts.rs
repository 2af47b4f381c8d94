//! The station's alert protocol with real processes: operators (scripted,
//! or consoles driven through their stdin) claim and answer the station's
//! alerts over iceoryx2, the station arbitrates and is the one process
//! that commands the robots. Each test has its own domain, runs under the
//! one-at-a-time lock, is bounded in time and checks that its domain left
//! nothing in shared memory.

use std::fs;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{assert_clean, f, run_ok, scenario, setup, summary, swarm_bin};
use serde_json::Value;
use swarm_launcher::supervisor::{NextLine, Stream, Supervised};
use swarm_runtime::clock::now_ns;

/// How long a console may take to show what the test waits for.
const SHOW: Duration = Duration::from_secs(40);
/// How long a deployment may take to end once the test is done with it.
const END: Duration = Duration::from_secs(90);
/// Wall time the processes get between their start and the common start.
const SETUP_NS: u64 = 3_000_000_000;

/// A common start instant far enough ahead for every process to be ready.
fn start_at() -> String {
    (now_ns() + SETUP_NS).to_string()
}

/// A copy of the paper scenario in `dir` whose scripted operator answers
/// `delay` s after an alert is raised.
fn paper_with_delay(dir: &Path, delay: f64) -> PathBuf {
    let text = fs::read_to_string(scenario("paper")).unwrap();
    assert!(text.contains("reaction_delay = 0.0"), "paper.toml changed its operator");
    let path = dir.join(format!("paper-delay-{delay}.toml"));
    fs::write(&path, text.replace("reaction_delay = 0.0", &format!("reaction_delay = {delay}")))
        .unwrap();
    path
}

/// An operator console (of `swarm up --interactive` or of `swarm operator
/// --interactive`) under the supervisor: killed and reaped if the test
/// panics; its stdout collected line by line, its stdin the person.
struct Console {
    name: &'static str,
    child: Supervised,
    stdin: Option<ChildStdin>,
    seen: Vec<String>,
}

impl Console {
    /// `swarm up SCENARIO --out OUT --domain DOMAIN --start-at START
    /// --speed SPEED --no-plots --interactive`: its operator is `operator`.
    fn up(scenario: &Path, out: &Path, domain: &str, start: &str, speed: &str) -> Self {
        let mut cmd = Command::new(swarm_bin());
        cmd.arg("up").arg(scenario).arg("--out").arg(out);
        cmd.args(["--domain", domain, "--start-at", start, "--speed", speed, "--no-plots"]);
        Self::spawn("operator", cmd)
    }

    /// `swarm operator SCENARIO --domain DOMAIN --start-at START --speed
    /// SPEED --name NAME --interactive`, joining a running deployment.
    fn join(scenario: &Path, domain: &str, start: &str, speed: &str, name: &'static str) -> Self {
        let mut cmd = Command::new(swarm_bin());
        cmd.arg("operator").arg(scenario);
        cmd.args(["--domain", domain, "--start-at", start, "--speed", speed, "--name", name]);
        Self::spawn(name, cmd)
    }

    fn spawn(name: &'static str, mut cmd: Command) -> Self {
        cmd.arg("--interactive").stdin(Stdio::piped()).stdout(Stdio::piped());
        cmd.stderr(Stdio::null());
        let mut child = Supervised::spawn(name, cmd).expect("the console starts");
        let stdin = child.take_stdin();
        Self { name, child, stdin, seen: Vec::new() }
    }

    /// Types `line` at the console.
    fn type_line(&mut self, line: &str) {
        let stdin = self.stdin.as_mut().expect("the console's stdin is open");
        writeln!(stdin, "{line}").expect("the console reads its stdin");
    }

    /// Waits for a line containing `needle` printed after the line at index
    /// `from` of what was seen; returns its index and text.
    fn wait_after(&mut self, from: usize, needle: &str) -> (usize, String) {
        let until = Instant::now() + SHOW;
        let mut i = from;
        loop {
            while i < self.seen.len() {
                if self.seen[i].contains(needle) {
                    return (i, self.seen[i].clone());
                }
                i += 1;
            }
            assert!(
                Instant::now() < until,
                "no `{needle}` at {}'s console within {SHOW:?}; saw: {:#?}",
                self.name,
                self.seen
            );
            match self.child.next_line(Stream::Stdout, Duration::from_millis(100)) {
                NextLine::Line(l) => self.seen.push(l),
                NextLine::TimedOut => {}
                NextLine::Closed => std::thread::sleep(Duration::from_millis(100)),
            }
        }
    }

    /// Waits for a line containing `needle`, seen at any time; returns it.
    fn wait_for(&mut self, needle: &str) -> String {
        self.wait_after(0, needle).1
    }

    /// A joined operator leaves (Ctrl-C) once its part is done: it must
    /// stop at once and remove its own shared memory. (One that outlives
    /// `swarm up` would leave the domain's last file to `swarm clean`,
    /// which `swarm up` runs when its own processes have ended.)
    fn leave(mut self) {
        drop(self.stdin.take());
        self.child.interrupt().unwrap();
        let Some(status) = self.child.wait_timeout(Duration::from_secs(10)).unwrap() else {
            let _ = self.child.kill();
            panic!("{} did not stop on Ctrl-C: {:#?}", self.name, self.seen);
        };
        assert_eq!(status.code(), Some(130), "{} stopped with {status}", self.name);
    }

    /// Closes the console's input and waits for its process to end
    /// successfully by itself (after the horizon).
    fn finish(mut self) {
        drop(self.stdin.take());
        let Some(status) = self.child.wait_timeout(END).unwrap() else {
            let _ = self.child.kill();
            panic!("{}'s console did not end within {END:?}: {:#?}", self.name, self.seen);
        };
        assert!(status.success(), "{}'s console ended with {status}: {:#?}", self.name, self.seen);
    }
}

/// The rows of `events.csv` of the run folder `out`.
fn events(out: &Path) -> Vec<String> {
    let text = fs::read_to_string(out.join("events.csv")).expect("events.csv");
    text.lines().skip(1).map(str::to_owned).collect()
}

/// The rows of `events` of robot `robot` (0: the deployment) and `kind`.
fn rows<'a>(events: &'a [String], robot: u32, kind: &str) -> Vec<&'a str> {
    let key = format!(",{robot},{kind},");
    events.iter().map(String::as_str).filter(|l| l.contains(&key)).collect()
}

/// The time (first column) of an event or trajectory row.
fn time_of(row: &str) -> f64 {
    row.split(',').next().and_then(|t| t.parse().ok()).unwrap_or_else(|| panic!("row `{row}`"))
}

/// Robot 2's alert in a summary.
fn alert_of_robot_2(s: &Value) -> &Value {
    let alerts = s["alerts"].as_array().expect("summary has alerts");
    alerts
        .iter()
        .find(|a| a["id"]["robot"] == 2)
        .unwrap_or_else(|| panic!("no alert of robot 2: {alerts:?}"))
}

#[test]
fn two_operators_answer_the_same_alert_and_robot_2_applies_one_command() {
    let (_g, _tmp, d, out) = setup("al-two");
    let (paper, start) = (scenario("paper"), start_at());
    let mut ana = Console::up(&paper, &out, &d, &start, "2");
    let mut bo = Console::join(&paper, &d, &start, "2", "bo");
    ana.wait_for("ALERT r2-e1");
    bo.wait_for("ALERT r2-e1");

    ana.type_line("2 claim");
    ana.wait_for("ok: claim r2-e1");
    bo.wait_for("r2-e1 claimed by operator");
    bo.type_line("2 accept");
    let refused = bo.wait_for("refused: intervene_suggested r2-e1");
    assert!(refused.contains("claimed by operator"), "bo's refusal names no holder: {refused}");
    ana.type_line("2 accept");
    ana.wait_for("ok: intervene_suggested r2-e1");
    let answered = bo.wait_for("r2-e1 answered by operator");
    assert!(answered.contains("intervene_suggested"), "{answered}");
    for console in [&mut ana, &mut bo] {
        console.wait_for("robot 2 applied command");
    }
    bo.leave();
    ana.finish();

    let events = events(&out);
    let applied = rows(&events, 2, "command_applied");
    assert_eq!(applied.len(), 1, "robot 2 applied one command: {events:#?}");
    assert_eq!(rows(&events, 2, "command_sent").len(), 1, "{events:#?}");
    let refusals = rows(&events, 2, "action_refused");
    assert!(refusals.iter().any(|r| r.contains("bo")), "no refusal of bo: {events:#?}");
    assert_eq!(rows(&events, 2, "alert_claimed").len(), 1, "{events:#?}");
    let s = summary(&out);
    let alert = alert_of_robot_2(&s);
    assert_eq!(alert["outcome"], "responded", "{alert}");
    assert_eq!(alert["responded_by"], "operator", "{alert}");
    assert!(f(&alert["time_to_claim"]) <= f(&alert["time_to_respond"]), "{alert}");
    assert_clean(&d);
}

#[test]
fn a_console_started_after_the_alert_sees_it_open() {
    let (_g, tmp, d, out) = setup("al-late");
    // The scripted operator waits 20 s: the alert stays open for the late console.
    let (paper, start) = (paper_with_delay(tmp.path(), 20.0), start_at());
    let mut up = Command::new(swarm_bin());
    up.arg("up").arg(&paper).arg("--out").arg(&out);
    up.args(["--domain", &d, "--start-at", &start, "--speed", "2", "--no-plots"]);
    up.stdin(Stdio::null()).stdout(Stdio::null()).stderr(Stdio::null());
    let mut up = Supervised::spawn("swarm up", up).expect("swarm up starts");

    let station_log = tmp.path().join("run.partial/logs/station.log");
    let until = Instant::now() + SHOW;
    while !fs::read_to_string(&station_log).is_ok_and(|l| l.contains("request raised")) {
        assert!(Instant::now() < until, "the station raised nothing within {SHOW:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
    let mut late = Console::join(&paper, &d, &start, "2", "late");
    let shown = late.wait_for("ALERT r2-e1");
    assert!(shown.contains("answers: accept"), "{shown}");
    assert!(!shown.contains("claimed by"), "the open alert shows a holder: {shown}");
    // The late operator is heard too: its answer is the one applied.
    late.type_line("r2-e1 accept");
    late.wait_for("ok: intervene_suggested r2-e1");
    late.wait_for("robot 2 applied command");
    late.leave();
    let status = up.wait_timeout(END).unwrap().expect("swarm up ends after the horizon");
    assert!(status.success(), "swarm up: {status}");

    let events = events(&out);
    let raised = rows(&events, 2, "alert_raised");
    assert_eq!(raised.len(), 1, "{events:#?}");
    let snapshots = rows(&events, 0, "action_accepted");
    assert!(snapshots.iter().any(|r| r.contains("late") && r.contains("snapshot")), "{events:#?}");
    assert_eq!(rows(&events, 2, "command_applied").len(), 1, "{events:#?}");
    let s = summary(&out);
    let alert = alert_of_robot_2(&s);
    assert_eq!(alert["responded_by"], "late", "{alert}");
    assert!(f(&alert["time_to_respond"]) < 20.0, "answered before the script: {alert}");
    assert_clean(&d);
}

/// Robot `robot`'s samples `(t, x, y)` in the text of a `trajectory.csv`.
fn track(trajectory: &str, robot: u32) -> Vec<(f64, f64, f64)> {
    let mut lines = trajectory.lines();
    assert_eq!(lines.next().map(|h| h.starts_with("t,robot,x,y,")), Some(true), "header");
    let id = robot.to_string();
    lines
        .map(|l| l.split(',').collect::<Vec<_>>())
        .filter(|c| c.get(1) == Some(&id.as_str()))
        .map(|c| {
            let n = |i: usize| c[i].parse::<f64>().unwrap_or_else(|_| panic!("row {c:?}"));
            (n(0), n(2), n(3))
        })
        .collect()
}

/// How far the samples of `track` in `[from, to]` get from the first of them.
fn spread(track: &[(f64, f64, f64)], from: f64, to: f64) -> f64 {
    let window: Vec<_> = track.iter().filter(|p| p.0 >= from && p.0 <= to).collect();
    let first = window.first().unwrap_or_else(|| panic!("no sample in [{from}, {to}]"));
    window.iter().map(|p| (p.1 - first.1).hypot(p.2 - first.2)).fold(0.0, f64::max)
}

/// The command id a `command_sent` row names (`command N...`).
fn command_id(row: &str) -> String {
    let detail = row.splitn(4, ',').nth(3).unwrap_or_default().trim_start_matches('"');
    let id = detail.strip_prefix("command ").and_then(|d| d.split([' ', ':']).next());
    id.unwrap_or_else(|| panic!("no command id in `{row}`")).to_owned()
}

#[test]
fn hold_all_holds_every_robot_until_release() {
    let (_g, _tmp, d, out) = setup("al-hold");
    let start = start_at();
    let mut ana = Console::up(&scenario("paper"), &out, &d, &start, "2");
    ana.wait_for("ok: snapshot");
    // One wall second into the run (2 s of sim time), then hold for two wall seconds.
    let start_ns: u64 = start.parse().unwrap();
    std::thread::sleep(Duration::from_nanos((start_ns + 1_000_000_000).saturating_sub(now_ns())));
    ana.type_line("hold");
    let (held, _) = ana.wait_after(0, "ok: hold");
    for id in 1..=3 {
        ana.wait_after(held, &format!("robot {id} applied command"));
    }
    std::thread::sleep(Duration::from_secs(2));
    ana.type_line("go");
    let (went, _) = ana.wait_after(held, "ok: go");
    for id in 1..=3 {
        ana.wait_after(went, &format!("robot {id} applied command"));
    }
    ana.finish();

    let events = events(&out);
    let trajectory = fs::read_to_string(out.join("trajectory.csv")).expect("trajectory.csv");
    let mut moved_after = 0.0_f64;
    for id in 1..=3 {
        let sent = rows(&events, id, "command_sent");
        let hold = sent.iter().find(|r| r.contains("hold position"));
        let release = sent.iter().find(|r| r.contains("release the hold"));
        let (Some(hold), Some(release)) = (hold, release) else {
            panic!("robot {id} was not sent a hold and its release: {events:#?}");
        };
        let applied = |cmd: &str| {
            let row = rows(&events, id, "command_applied")
                .into_iter()
                .find(|r| r.ends_with(&format!("command {}", command_id(cmd))));
            time_of(row.unwrap_or_else(|| panic!("robot {id} never applied `{cmd}`")))
        };
        let (held_at, released_at) = (applied(hold), applied(release));
        assert!(held_at < released_at, "robot {id}: held {held_at}, released {released_at}");
        let track = track(&trajectory, id);
        let still = spread(&track, held_at + 0.05, time_of(release));
        assert!(still < 0.1, "robot {id} moved {still} m while holding");
        moved_after = moved_after.max(spread(&track, released_at, released_at + 3.0));
    }
    assert!(moved_after > 0.5, "no robot moved on after the release: {moved_after} m");
    assert_clean(&d);
}

#[test]
fn the_scripted_operator_answers_the_paper_alert_through_the_station() {
    let (_g, _tmp, d, out) = setup("al-paper");
    let s =
        run_ok("up", &scenario("paper"), &out, &["--domain", &d, "--speed", "10", "--no-plots"]);
    let alert = alert_of_robot_2(&s);
    assert_eq!(alert["outcome"], "responded", "{alert}");
    assert_eq!(alert["responded_by"], "operator", "{alert}");
    assert!((f(&alert["raised_at"]) - 6.23).abs() < 0.03, "{alert}");
    // Reaction delay 0: the answer is one round trip, well under a sim second.
    assert!(f(&alert["time_to_respond"]) < 0.5, "{alert}");
    assert!(f(&s["latency"]["action_to_command"]["samples"]) >= 1.0, "{}", s["latency"]);
    let events = events(&out);
    assert_eq!(rows(&events, 2, "alert_raised").len(), 1, "{events:#?}");
    assert_eq!(rows(&events, 2, "alert_responded").len(), 1, "{events:#?}");
    assert_eq!(rows(&events, 2, "command_applied").len(), 1, "{events:#?}");
    let log = fs::read_to_string(out.join("logs/station.log")).unwrap();
    assert!(log.contains("sent command 1"), "the station sent no command: {log}");
    assert_clean(&d);
}
