//! `cargo run -p swarm-runtime --example bus_scale -- N`: one process plays
//! the bus side of N robots (N state publishers, every subscriber to every
//! other state topic) in a throw-away domain, sends one round, and reports
//! setup time, deliveries and open file descriptors. A quick check of the
//! service limits; the multi-process benchmark lives in `swarm bench`.
//! In one process the subscriber count grows as N(N-1), and with it the
//! descriptors (~6 per subscriber): N = 40 needs ~10k.

use std::io::Write;
use std::time::{Duration, Instant};

use swarm_runtime::bus::{Bus, BusConfig, raise_fd_limit};
use swarm_runtime::msg::{Header, HumanTaskStatus, RobotState};
use swarm_runtime::topic::Topic;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let n: u32 = std::env::args().nth(1).map_or(Ok(16), |s| s.parse())?;
    let fd_limit = raise_fd_limit()?;
    let domain = format!("scale{}", std::process::id());
    let config = BusConfig::new(&domain, "scale", n as usize);
    let start = Instant::now();
    // Clean the throw-away domain whatever happens below.
    let result = run(&config, n, fd_limit, start);
    let report = Bus::clean(&domain)?;
    let mut out = std::io::stdout();
    writeln!(out, "clean: {report:?}")?;
    if result? == 0 {
        return Err("nothing delivered".into());
    }
    Ok(())
}

fn run(
    config: &BusConfig,
    n: u32,
    fd_limit: u64,
    start: Instant,
) -> Result<usize, Box<dyn std::error::Error>> {
    let received = {
        let bus = Bus::open(config, "scale")?;
        let pubs = (1..=n)
            .map(|id| bus.publisher::<RobotState>(&Topic::RobotState(id)))
            .collect::<Result<Vec<_>, _>>()?;
        let mut subs = Vec::new();
        for me in 1..=n {
            for other in (1..=n).filter(|&o| o != me) {
                subs.push(bus.subscriber::<RobotState>(&Topic::RobotState(other))?);
            }
        }
        let setup = start.elapsed();
        for (i, p) in pubs.iter().enumerate() {
            p.publish(&RobotState {
                header: Header { robot: i as u32 + 1, ..Header::default() },
                position: [0.0; 2],
                velocity: [0.0; 2],
                human: HumanTaskStatus::Idle,
                goal_reached: false,
                command_id: 0,
                human_since: f64::NAN,
            })?;
        }
        bus.wait(Duration::from_millis(10))?;
        let mut received = 0;
        for s in &subs {
            received += s.drain(|_| {})?;
        }
        let fds = std::fs::read_dir("/proc/self/fd").map(|d| d.count()).unwrap_or(0);
        let maps = std::fs::read_to_string("/proc/self/maps").map_or(0, |m| m.lines().count());
        let mut out = std::io::stdout();
        writeln!(
            out,
            "robots {n}: setup {setup:?}, {} subscribers, {received} of {} delivered, {fds} fds open (limit {fd_limit}), {maps} memory maps",
            subs.len(),
            subs.len()
        )?;
        received
    };
    Ok(received)
}
