//! The chaos test: a seeded killer SIGKILLs a random agent, the station, the
//! operator or the recorder every 1.5 s of a `swarm up --restart on-failure`
//! run (the four kinds in a random order each round of four), and nothing
//! is lost or left behind.
//!
//! CI runs the bounded version (8 robots, 10 s of kills plus 10 s of slack);
//! the full one is 32 robots for 20 s:
//!
//! ```text
//! eval "$(bash scripts/test-setup.sh)"
//! SWARM_CHAOS_ROBOTS=32 SWARM_CHAOS_SECONDS=20 SWARM_CHAOS_SEED=7 \
//!     cargo test --workspace --test process -- chaos --nocapture
//! ```

use std::collections::BTreeMap;
use std::fs;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::common::{assert_accounted, assert_clean, python_script, robot, setup, sim, summary};
use crate::up::{Up, pid_alive, swarm_scenario};

/// How often the killer strikes.
const PERIOD: Duration = Duration::from_millis(1500);

/// A number from the environment, or `default`.
fn env_or(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// xorshift64*: the killer's choices, reproducible from the seed.
struct Killer(u64);

impl Killer {
    /// Seeded through splitmix64, so small seeds start well mixed.
    fn new(seed: u64) -> Self {
        let mut z = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        Self((z ^ (z >> 31)).max(1))
    }

    fn next(&mut self, below: u64) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) % below
    }
}

/// The live pid of each process the domain's lock records, by name
/// (`station`, `agent:3`, ...): the latest line of a name is its current one.
fn current_pids(domain: &str) -> BTreeMap<String, u32> {
    swarm_launcher::up::recorded_processes(domain)
        .into_iter()
        .filter(|(_, pid)| pid_alive(*pid))
        .collect()
}

#[test]
fn a_seeded_killer_every_1_5_s_loses_no_sample_and_leaves_nothing_behind() {
    let robots = env_or("SWARM_CHAOS_ROBOTS", 8);
    let seconds = env_or("SWARM_CHAOS_SECONDS", 10);
    let seed = env_or("SWARM_CHAOS_SEED", 1);
    eprintln!("chaos: {robots} robots, kills for {seconds} s, seed {seed}");
    let (_g, tmp, d, out) = setup("chaos");
    let path = tmp.path().join("chaos.toml");
    // Each robot 8 m from its goal: reached at about 8 s alone.
    let scenario = swarm_scenario(robots as usize, (seconds + 10) as f64, true, 9.0);
    fs::write(&path, scenario).unwrap();
    let reference = sim(&path, &tmp.path().join("sim"), &[]);
    let extra = ["--no-plots", "--restart", "on-failure", "--max-restarts", "100"];
    let mut up = Up::start(&path, &out, &d, &extra);
    up.wait_for("t = ", Duration::from_secs(60));
    let mut killer = Killer::new(seed);
    let mut killed = Vec::new();
    // Rounds of the four kinds in a random order: every kind is hit once
    // in each four kills.
    let mut round: Vec<u64> = Vec::new();
    let until = Instant::now() + Duration::from_secs(seconds);
    while Instant::now() < until {
        up.collect_for(PERIOD);
        if round.is_empty() {
            round = vec![0, 1, 2, 3];
            for i in (1..round.len()).rev() {
                round.swap(i, killer.next(i as u64 + 1) as usize);
            }
        }
        let target = match round.pop().unwrap() {
            0 => "station".to_owned(),
            1 => "operator".to_owned(),
            2 => "recorder".to_owned(),
            _ => format!("agent:{}", 1 + killer.next(robots)),
        };
        let Some(&pid) = current_pids(&d).get(&target) else {
            eprintln!("chaos: {target} is not running (restarting?), skipped");
            continue;
        };
        Command::new("kill").args(["-9", &pid.to_string()]).status().unwrap();
        eprintln!("chaos: killed {target} (pid {pid})");
        killed.push(target);
    }
    let (code, stderr) = up.finish(Duration::from_secs(seconds + 120));
    assert_eq!(code, Some(0), "every restart within the policy: {stderr}");
    let s = summary(&out);
    // The summary names every restart, by role.
    let restarts: Vec<String> =
        s["restarts"].as_array().unwrap().iter().map(|r| r.as_str().unwrap().to_owned()).collect();
    assert_eq!(restarts.len(), killed.len(), "killed {killed:?}, restarts {restarts:#?}");
    for target in &killed {
        let named = match target.split_once(':') {
            Some((_, id)) => format!("agent (robot {id}): signal 9"),
            None => format!("{target}: signal 9"),
        };
        assert!(restarts.iter().any(|r| r.starts_with(&named)), "{named}: {restarts:#?}");
    }
    // Each restart is an event in events.csv (the station's) and in the
    // recording (read by the Python MCAP reader).
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    let restarted = events.lines().filter(|l| l.contains(",process_restarted,")).count();
    assert_eq!(restarted, killed.len(), "{events}");
    let files = swarm_recording::writer::existing_files(&out.join("run.mcap"));
    let mut args: Vec<&std::ffi::OsStr> = files.iter().map(|p| p.as_os_str()).collect();
    args.push("--allow-truncated".as_ref());
    let o = python_script("check_recording.py", &args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let check: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let topic = format!("swarm/swarm{robots}/launcher/events");
    let recorded = check["topics"][&topic].as_u64().unwrap_or(0);
    assert_eq!(recorded, killed.len() as u64, "{}", check["topics"]);
    for id in 1..=robots {
        let ours = robot(&s, id);
        // Every robot that reaches its goal alone reaches it here too.
        if !robot(&reference, id)["goal_reached_at"].is_null() {
            assert!(!ours["goal_reached_at"].is_null(), "robot {id}: {ours}");
        }
        assert_accounted(ours);
    }
    assert_clean(&d);
}
