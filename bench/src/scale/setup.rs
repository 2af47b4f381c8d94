//! What every scale run shares, on one host or across hosts: the options,
//! the generated scenario, and counting a fleet's process once.

use std::path::PathBuf;

use serde_json::Value;

/// Options of `swarm bench scale`.
#[derive(Debug, Clone)]
pub struct ScaleOptions {
    /// Swarm sizes to run.
    pub sizes: Vec<usize>,
    /// Sim (= wall) seconds per size.
    pub seconds: f64,
    /// Also write the results as JSON to this file.
    pub json: Option<PathBuf>,
    /// Keep the run folders under this folder instead of temporary ones.
    pub keep: Option<PathBuf>,
    /// Robots tick at staggered phases of the period (lower latency, more station wake-ups).
    pub stagger: bool,
    /// Control (and publish) rate of every robot (Hz).
    pub rate: f64,
    /// Robots per agent process (1: every robot its own process).
    pub robots_per_process: usize,
    /// No recorder.
    pub no_record: bool,
    /// Run across the simulated hosts of these manifests ([`across`]).
    pub deployment: Vec<PathBuf>,
    /// The simulated hosts' anchors, `HOST=PID` (with `deployment`).
    pub enter: Vec<String>,
}

/// The rates a generated scenario may run at (Hz): from 2 Hz, as its gains
/// (up to 2 /s) must stay within 1/dt (the scenario validator's rule), to
/// 1,000 Hz, which no agent here keeps.
pub const RATES_HZ: std::ops::RangeInclusive<f64> = 2.0..=1000.0;

/// A generated scenario: `n` robots in lanes 0.4 m apart, no obstacles, at
/// `rate` Hz.
pub fn lanes_scenario(n: usize, horizon: f64, rate: f64) -> String {
    let mut s = format!(
        "name = \"scale{n}\"\ndt = {}\nhorizon = {horizon}\narena = {{ min = [0.0, 0.0], max = [40.0, {}] }}\n\
         [control]\nsafety_distance = 1.5\nlambda_move = 1.0\nv_max = 1.0\nlambda_avoid = 2.0\nlambda_human = 1.0\n\
         kappa = 2.0\ngoal_tolerance = 0.05\nsensor_range = 4.0\n",
        1.0 / rate,
        1.0 + 0.4 * n as f64
    );
    for i in 0..n {
        let y = 0.5 + 0.4 * i as f64;
        s.push_str(&format!("[[robots]]\nstart = [1.0, {y}]\ngoal = [39.0, {y}]\n"));
    }
    s.push_str("[hddm]\ndrift = 1.0\nsigma = 1.2\nc1 = 1.0\nc2 = 60.0\np0 = 0.1\n[baseline]\nspeed_below = 0.05\ndwell = 0.5\n");
    s
}

/// One statistics entry per agent process: the robots of a fleet share its
/// pid, CPU and RSS, so its first robot's entry stands for it.
pub fn agent_processes(agents: &[Value]) -> Vec<&Value> {
    let mut seen = std::collections::BTreeSet::new();
    agents.iter().filter(|a| seen.insert(a["pid"].as_u64().unwrap_or(0))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use swarm_runtime::Scenario;

    #[test]
    fn generated_scenarios_are_valid_for_every_size() {
        for n in [1, 8, 64, 256, 1024] {
            let s =
                Scenario::parse(&lanes_scenario(n, 10.0, 100.0), Path::new("scale.toml")).unwrap();
            assert_eq!(s.robot_count(), n);
            assert_eq!(s.steps(), 1000);
        }
        for rate in [*RATES_HZ.start(), 10.0, 30.0, *RATES_HZ.end()] {
            let s = Scenario::parse(&lanes_scenario(8, 10.0, rate), Path::new("scale.toml"));
            assert_eq!(s.unwrap().steps(), (10.0 * rate) as u64, "{rate} Hz");
        }
    }

    #[test]
    fn a_fleets_robots_count_their_process_once() {
        let entry = |robot: u32, pid: u32| serde_json::json!({ "robot": robot, "pid": pid });
        let agents = [entry(1, 10), entry(2, 10), entry(3, 11), entry(4, 12), entry(5, 12)];
        let robots: Vec<u64> =
            agent_processes(&agents).iter().map(|a| a["robot"].as_u64().unwrap()).collect();
        assert_eq!(robots, [1, 3, 4]);
    }
}
