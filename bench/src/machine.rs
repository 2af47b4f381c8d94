//! What the results were measured on ([`Machine`], in every report), and
//! pinning a process to a CPU.

use serde::Serialize;

use crate::error::BenchError;

/// What the results were measured on.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// CPUs available to the process.
    pub cpus: usize,
    /// Kernel release (`uname -r`).
    pub kernel: String,
    /// CPU model name from `/proc/cpuinfo`.
    pub cpu_model: String,
    /// Whether the two processes were pinned to CPUs.
    pub pinned: bool,
    /// CPUs of (this process, the peer) when pinned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pin_cpus: Option<[usize; 2]>,
    /// The iceoryx2 version both paths use (from the workspace's lock file).
    pub iceoryx2: &'static str,
}

/// The iceoryx2 version in `Cargo.lock`, as `build.rs` read it.
pub const ICEORYX2_VERSION: &str = env!("SWARM_BENCH_ICEORYX2_VERSION");

impl Machine {
    /// Facts about this host; call before pinning (CPU count is per affinity).
    pub fn probe(pin_cpus: Option<[usize; 2]>) -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let cpu_model = cpuinfo
            .lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map_or_else(|| "unknown".to_string(), |(_, v)| v.trim().to_string());
        Self {
            cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
                .map_or_else(|_| "unknown".to_string(), |s| s.trim().to_string()),
            cpu_model,
            pinned: pin_cpus.is_some(),
            pin_cpus,
            iceoryx2: ICEORYX2_VERSION,
        }
    }
}

/// Pins the calling process (all its future threads) to `cpu`.
pub fn pin_to(cpu: usize) -> Result<(), BenchError> {
    use nix::sched::{CpuSet, sched_setaffinity};
    let mut set = CpuSet::new();
    set.set(cpu).map_err(|e| BenchError::BadInput(format!("cannot pin to CPU {cpu}: {e}")))?;
    sched_setaffinity(nix::unistd::Pid::from_raw(0), &set)
        .map_err(|e| BenchError::BadInput(format!("cannot pin to CPU {cpu}: {e}")))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_iceoryx2_version_comes_from_the_lock_file() {
        let lock = include_str!("../../Cargo.lock");
        assert!(lock.contains(&format!("name = \"iceoryx2\"\nversion = \"{ICEORYX2_VERSION}\"")));
    }
}
