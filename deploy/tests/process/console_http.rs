//! The web console's HTTP side, checked with Python's own HTTP client
//! (scripts/http_probe.py, `http.client`): bad requests get 400 / 404 / 409
//! / 413 with a reason and never stop the console; off loopback every
//! request and the event stream need the console's token. The token test
//! serves on an address of a network namespace it creates (and removes), so
//! it runs as root.

use std::fs;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use crate::common::{assert_clean, python, repo_root, scenario, setup, summary};
use crate::console_browser::{
    SETUP_NS, events, finish, free_port, rows, spawn_swarm, start_at, tail, wait_listening,
};
use serde_json::{Value, json};
use swarm_launcher::supervisor::Supervised;

/// Longest a probe may take (the alert comes ~6 s after a 5 s start-up).
const PROBE: Duration = Duration::from_secs(90);

/// Runs `steps` against `base` with scripts/http_probe.py, through `prefix`
/// (e.g. `ip netns exec NS`); returns each step's result by name.
fn probe(prefix: &[&str], base: &str, steps: &Value, dir: &Path) -> Value {
    let plan = dir.join(format!("probe-{}.json", free_port()));
    fs::write(&plan, json!({ "base": base, "steps": steps }).to_string()).unwrap();
    let script = repo_root().join("scripts/http_probe.py");
    let (program, args) = match prefix.split_first() {
        Some((p, rest)) => (*p, rest.to_vec()),
        None => ("timeout", vec![]),
    };
    let mut cmd = Command::new(program);
    if prefix.is_empty() {
        cmd.arg(PROBE.as_secs().to_string());
    }
    cmd.args(args).arg(python()).arg(script).arg(&plan);
    let out = assert_cmd::Command::from_std(cmd).timeout(PROBE).output().expect("run http_probe");
    assert!(
        out.status.success(),
        "http_probe failed ({}): {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("http_probe prints JSON")
}

/// A POST of `body` to /api/action.
fn action(name: &str, body: &str) -> Value {
    json!({ "name": name, "method": "POST", "path": "/api/action",
            "headers": { "Content-Type": "application/json" }, "body": body })
}

/// Asserts `result` has `status` and, for an error, a JSON reason.
fn expect(results: &Value, name: &str, status: u64) -> Value {
    let r = &results[name];
    assert_eq!(r["status"], status, "{name}: {r:#}");
    if status >= 400 {
        let reason = r["json"]["error"].as_str().unwrap_or_else(|| panic!("{name}: no reason {r}"));
        assert!(!reason.is_empty(), "{name}: empty reason");
    }
    r["json"].clone()
}

/// The requests, in order: the alert shows, then bad input of each kind,
/// alice's claim and bob's refused one, then alice's answer.
fn bad_input_steps() -> (Value, Value) {
    let huge = format!(r#"{{"action": "claim", "alert": "{}"}}"#, "r".repeat(5000));
    let alice = json!([
        { "name": "alert shows", "method": "GET", "path": "/api/state",
          "wait_for": "\"r2-e1\"", "timeout": 60 },
        action("malformed", "{\"action\": \"claim\", "),
        action("unknown action", r#"{"action": "launch"}"#),
        action("not a number", r#"{"action": "respond", "alert": "r2-e1", "response": "intervene_at", "waypoint": [NaN, 1]}"#),
        action("unknown alert", r#"{"action": "claim", "alert": "r7-e1"}"#),
        action("oversized", &huge),
        action("claim", r#"{"action": "claim", "alert": "r2-e1"}"#),
        action("outside the arena", r#"{"action": "respond", "alert": "r2-e1", "response": "intervene_at", "waypoint": [1e308, 5]}"#),
        { "name": "no such page", "method": "GET", "path": "/nope" },
    ]);
    let bob = json!([
        { "name": "claimed shows", "method": "GET", "path": "/api/state",
          "wait_for": "\"by\":\"alice\"", "timeout": 30 },
        action("claim held by alice", r#"{"action": "claim", "alert": "r2-e1"}"#),
    ]);
    (alice, bob)
}

#[test]
fn bad_requests_get_their_status_and_reason_and_the_run_goes_on() {
    let (_g, tmp, d, out) = setup("ch-bad");
    let paper = scenario("paper");
    let (pa, pb, start) = (free_port(), free_port(), start_at(SETUP_NS));
    let (a, b) = (format!("127.0.0.1:{pa}"), format!("127.0.0.1:{pb}"));
    let (up_log, bob_log) = (tmp.path().join("up.log"), tmp.path().join("bob.log"));
    let up_extra =
        ["--out", out.to_str().unwrap(), "--no-plots", "--console", &a, "--operator", "alice"];
    let mut up = spawn_swarm("up", &paper, [&d, &start], &up_extra, &up_log);
    let mut bob =
        spawn_swarm("console", &paper, [&d, &start], &["--listen", &b, "--name", "bob"], &bob_log);
    wait_listening(&mut up, pa, &up_log);
    wait_listening(&mut bob, pb, &bob_log);

    let (alice_steps, bob_steps) = bad_input_steps();
    let got = probe(&[], &format!("http://{a}"), &alice_steps, tmp.path());
    for (name, status) in [
        ("malformed", 400),
        ("unknown action", 400),
        ("not a number", 400),
        ("unknown alert", 404),
        ("oversized", 413),
        ("outside the arena", 400),
        ("no such page", 404),
    ] {
        expect(&got, name, status);
    }
    assert_eq!(expect(&got, "claim", 200)["accepted"], true);
    let held = probe(&[], &format!("http://{b}"), &bob_steps, tmp.path());
    let refused = expect(&held, "claim held by alice", 409);
    assert_eq!(refused["by"], "alice", "{refused}");
    assert!(!refused["refusal"].as_str().unwrap_or("").is_empty(), "no station reason: {refused}");

    let answer = json!([action(
        "answer",
        r#"{"action": "respond", "alert": "r2-e1", "response": "intervene_suggested"}"#
    )]);
    let answered = probe(&[], &format!("http://{a}"), &answer, tmp.path());
    assert_eq!(expect(&answered, "answer", 200)["accepted"], true);
    finish(&mut bob, &bob_log);
    finish(&mut up, &up_log);
    let events = events(&out);
    assert_eq!(rows(&events, 2, "command_applied").len(), 1, "{events:#?}");
    let s = summary(&out);
    assert_eq!(s["alerts"][0]["responded_by"], "alice", "{:#}", s["alerts"]);
    assert_clean(&d);
}

/// A network namespace whose loopback interface also carries `address`
/// (a plain unicast address, so the console treats it as off loopback;
/// no dummy or veth device, which not every kernel here has), removed
/// (with every process still in it) on drop.
struct Namespace {
    name: String,
}

impl Namespace {
    fn create(name: &str, address: &str) -> Self {
        let ns = Namespace { name: name.to_string() };
        let _ = Command::new("ip").args(["netns", "del", name]).status();
        for args in [
            vec!["netns", "add", name],
            vec!["-n", name, "link", "set", "lo", "up"],
            vec!["-n", name, "addr", "add", &format!("{address}/32"), "dev", "lo"],
        ] {
            let o = Command::new("ip").args(&args).output().expect("run ip (iproute2)");
            assert!(
                o.status.success(),
                "ip {}: {} (this test creates a network namespace: run it as root)",
                args.join(" "),
                String::from_utf8_lossy(&o.stderr)
            );
        }
        ns
    }
}

impl Drop for Namespace {
    fn drop(&mut self) {
        if let Ok(o) = Command::new("ip").args(["netns", "pids", &self.name]).output() {
            for pid in String::from_utf8_lossy(&o.stdout).split_whitespace() {
                let _ = Command::new("kill").args(["-KILL", pid]).status();
            }
        }
        let _ = Command::new("ip").args(["netns", "del", &self.name]).status();
    }
}

/// The token a console printed in its log (`...?token=T`).
fn printed_token(console: &mut Supervised, log: &Path) -> String {
    let found = console.wait_ready("print its token", Duration::from_secs(30), || {
        fs::read_to_string(log).is_ok_and(|t| t.contains("?token="))
    });
    if let Err(e) = found {
        panic!("{e}; its log:\n{}", tail(log));
    }
    let text = fs::read_to_string(log).unwrap();
    let token = text.split("?token=").nth(1).unwrap().split_whitespace().next().unwrap();
    token.to_string()
}

/// The requests of the token test: each resource without the token, with a
/// wrong one, and with the right one in each of the three places it may be.
fn token_steps(token: &str) -> Value {
    let wrong = "0".repeat(token.len());
    json!([
        { "name": "page without", "method": "GET", "path": "/", "timeout": 30 },
        { "name": "stream without", "method": "GET", "path": "/api/events" },
        { "name": "state wrong", "method": "GET", "path": "/api/state",
          "headers": { "Authorization": format!("Bearer {wrong}") } },
        action("action without", r#"{"action": "hold_all"}"#),
        { "name": "page with query", "method": "GET", "path": format!("/?token={token}") },
        { "name": "stream with bearer", "method": "GET", "path": "/api/events",
          "headers": { "Authorization": format!("Bearer {token}") } },
        { "name": "script with cookie", "method": "GET", "path": "/app.js",
          "headers": { "Cookie": format!("swarm_console_token={token}") } },
    ])
}

#[test]
fn off_loopback_every_request_needs_the_token() {
    let (_g, tmp, d, _out) = setup("ch-token");
    let ns_name = format!("swc{}", std::process::id());
    let address = "10.213.7.1";
    let ns = Namespace::create(&ns_name, address);
    let listen = format!("{address}:{}", free_port());
    let log = tmp.path().join("console.log");
    let mut cmd = Command::new("ip");
    cmd.args(["netns", "exec", &ns_name]).arg(crate::common::swarm_bin());
    cmd.arg("console").arg(scenario("paper"));
    cmd.args(["--domain", &d, "--start-at", &start_at(SETUP_NS), "--listen", &listen]);
    cmd.stdin(std::process::Stdio::null()).stdout(std::process::Stdio::null());
    cmd.stderr(fs::File::create(&log).unwrap());
    let mut console = Supervised::spawn("swarm console in a namespace", cmd).expect("starts");
    let token = printed_token(&mut console, &log);
    assert!(token.len() >= 32 && token.bytes().all(|b| b.is_ascii_hexdigit()), "token {token}");

    let got = probe(
        &["ip", "netns", "exec", &ns_name],
        &format!("http://{listen}"),
        &token_steps(&token),
        tmp.path(),
    );
    for name in ["page without", "stream without", "state wrong", "action without"] {
        expect(&got, name, 401);
    }
    expect(&got, "page with query", 200);
    let cookie = got["page with query"]["headers"]["set-cookie"].as_str().unwrap_or("");
    assert!(cookie.contains(&token) && cookie.contains("HttpOnly"), "cookie: {cookie}");
    let stream = &got["stream with bearer"];
    assert_eq!(stream["status"], 200, "{stream:#}");
    assert!(stream["body"].as_str().unwrap().starts_with("event: init"), "{stream:#}");
    expect(&got, "script with cookie", 200);

    let status = console.stop(Duration::from_secs(10)).expect("stop the console");
    drop(ns);
    eprintln!("the console ended with {status} on SIGINT");
    assert_clean(&d);
}
