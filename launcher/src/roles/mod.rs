//! The process roles of a deployment: `swarm agent`, `swarm station`,
//! `swarm operator`. Each role is a loop over the iceoryx2 bus around the
//! same library pieces the lockstep simulator uses (robot, station, policy),
//! so a multi-process run can be checked against `swarm sim`.
//!
//! The loops live here rather than in their crates because the station role
//! writes the run folder with the simulator's writer and plots.

pub mod agent;
pub mod operator;
pub mod station;

use std::fs::File;
use std::io::{BufReader, BufWriter};
use std::path::Path;

use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{BusConfig, BusError};

use swarm_sim::run_folder::RunFolderError;

/// Why a role stopped.
#[derive(Debug, thiserror::Error)]
pub enum RoleError {
    /// The request to terminate (SIGINT/SIGTERM) arrived.
    #[error("terminated by signal")]
    Terminated,
    /// Bad arguments or scenario.
    #[error("{0}")]
    BadInput(String),
    /// The bus failed.
    #[error(transparent)]
    Bus(BusError),
    /// Writing outputs failed.
    #[error(transparent)]
    Output(#[from] RunFolderError),
    /// Other I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

impl From<BusError> for RoleError {
    fn from(e: BusError) -> Self {
        // A signal seen inside a bus call is the same request to stop.
        match e {
            BusError::Terminated => Self::Terminated,
            e => Self::Bus(e),
        }
    }
}

/// The bus configuration of `scenario` in `domain`.
pub fn bus_config(scenario: &Scenario, domain: &str) -> BusConfig {
    BusConfig {
        domain: domain.to_string(),
        swarm: scenario.name.clone(),
        robots: scenario.robot_count(),
    }
}

/// CPU time this process has used (s), from `/proc/self/schedstat`.
pub fn cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse::<u64>().ok()))
        .map_or(f64::NAN, |ns| ns as f64 * 1e-9)
}

/// Peak resident set size of this process (KiB), from `/proc/self/status`; 0 if unknown.
pub fn peak_rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        })
        .unwrap_or(0)
}

/// Writes `value` as JSON to `path`.
pub fn write_stats(path: &Path, value: &impl serde::Serialize) -> Result<(), RoleError> {
    Ok(swarm_sim::run_folder::write_json(path, value)?)
}

/// Writes a latency histogram (µs) in HdrHistogram's V2 format.
pub fn write_histogram(path: &Path, h: &Histogram<u64>) -> Result<(), RoleError> {
    let mut w = BufWriter::new(File::create(path)?);
    V2Serializer::new()
        .serialize(h, &mut w)
        .map_err(|e| std::io::Error::other(format!("{}: {e:?}", path.display())))?;
    Ok(())
}

/// Reads a histogram written by [`write_histogram`].
pub fn read_histogram(path: &Path) -> Result<Histogram<u64>, RoleError> {
    let mut r = BufReader::new(File::open(path)?);
    Deserializer::new()
        .deserialize(&mut r)
        .map_err(|e| RoleError::Io(std::io::Error::other(format!("{}: {e:?}", path.display()))))
}
