//! What this host can run, checked before anything starts: a deployment
//! that would run the host out of file descriptors, processes or memory is
//! refused with the limit that binds, instead of failing half-way with
//! "Resource temporarily unavailable".
//!
//! The figures per robot are measured (the 64-robot deployment of the
//! process tests, `ls /proc/PID/fd` while it runs): the station holds about
//! 22 descriptors per robot it opens (1,397 for 64), the recorder about 21
//! (1,316), each in its own process under its own limit; an agent about 6
//! per peer it watches and 2.4 MiB of its own memory (PSS). The open-file
//! limit is per process, so what binds is the process that opens the most
//! robots: on one host the station (every robot); on a host of a
//! deployment its recorder (every robot) or, without one, its shard (the
//! robots it watches: those it supervises or stands by for). Across hosts
//! the figures hold: `swarm bench scale --deployment`'s 512 robots over two
//! shards held about 20 a robot in hostA's station and recorder.

use swarm_runtime::shown::Shown;

/// Descriptors the station (or the recorder) holds per robot it opens (22
/// measured, rounded up).
const FDS_PER_ROBOT: u64 = 24;
/// Descriptors of a process before it opens any robot's service.
const FDS_BASE: u64 = 128;
/// Memory of one agent process of its own (2.4 MiB measured, with room).
const AGENT_BYTES: u64 = 4 << 20;
/// Memory of the station, recorder and operator together, before robots.
const FIXED_BYTES: u64 = 96 << 20;
/// Memory the station and the recorder add per robot they open.
const BYTES_PER_ROBOT: u64 = 1 << 20;
/// Processes beside the agents: launcher, station, operator, recorder,
/// bridge, and room for their threads.
const OTHER_TASKS: u64 = 16;

/// What the host allows, read from the kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct HostLimits {
    /// The open-file limit every process raises itself to (hard limit,
    /// capped by `fs.nr_open`).
    pub open_files: u64,
    /// Tasks (processes and threads) that may still start: the least of
    /// the user's process limit, `kernel.pid_max` and `kernel.threads-max`,
    /// minus the tasks running now.
    pub free_tasks: u64,
    /// `MemAvailable`.
    pub free_bytes: u64,
}

impl HostLimits {
    /// This host's limits now; a limit that cannot be read does not bind.
    pub fn read() -> Self {
        use nix::sys::resource::{RLIM_INFINITY, Resource, getrlimit};
        let proc_u64 = |path: &str| {
            std::fs::read_to_string(path).ok().and_then(|s| s.trim().parse::<u64>().ok())
        };
        let hard_files = getrlimit(Resource::RLIMIT_NOFILE).map_or(u64::MAX, |(_, hard)| hard);
        let open_files = hard_files.min(proc_u64("/proc/sys/fs/nr_open").unwrap_or(u64::MAX));
        let nproc = getrlimit(Resource::RLIMIT_NPROC)
            .map_or(u64::MAX, |(soft, _)| if soft == RLIM_INFINITY { u64::MAX } else { soft });
        let max_tasks = nproc
            .min(proc_u64("/proc/sys/kernel/pid_max").unwrap_or(u64::MAX))
            .min(proc_u64("/proc/sys/kernel/threads-max").unwrap_or(u64::MAX));
        // The fourth field of /proc/loadavg is "running/total" tasks.
        let running = std::fs::read_to_string("/proc/loadavg")
            .ok()
            .and_then(|s| s.split_whitespace().nth(3)?.split('/').nth(1)?.parse::<u64>().ok())
            .unwrap_or(0);
        let free_bytes = std::fs::read_to_string("/proc/meminfo")
            .ok()
            .and_then(|s| {
                let line = s.lines().find(|l| l.starts_with("MemAvailable:"))?;
                line.split_whitespace().nth(1)?.parse::<u64>().ok()
            })
            .map_or(u64::MAX, |kb| kb.saturating_mul(1024));
        Self { open_files, free_tasks: max_tasks.saturating_sub(running), free_bytes }
    }

    /// Why this host cannot run `here` robot processes when its station
    /// (or recorder, or bridge) opens the services of `opened` robots, if
    /// it cannot.
    pub fn problem(&self, here: u64, opened: u64) -> Option<String> {
        let fds = FDS_BASE + FDS_PER_ROBOT * opened;
        if fds > self.open_files {
            let most = self.open_files.saturating_sub(FDS_BASE) / FDS_PER_ROBOT;
            return Some(format!(
                "{opened} robots need about {fds} open files in one process here (a station \
                 shard opens the robots it watches, a recorder every robot), above this \
                 host's limit of {} per process (`ulimit -Hn`, fs.nr_open): at most {most} \
                 robots per process; raise the hard limit, split the station into shards \
                 (`[[shards]]`) that each watch fewer, or run without the recorder \
                 (--no-record)",
                self.open_files
            ));
        }
        let tasks = here + OTHER_TASKS;
        if tasks > self.free_tasks {
            return Some(format!(
                "{here} robot processes here need about {tasks} new tasks, and this host can \
                 start {} more (`ulimit -u`, kernel.pid_max and threads-max, less what runs \
                 now): split the robots across hosts (--deployment) or raise the limit",
                self.free_tasks
            ));
        }
        let bytes = FIXED_BYTES + AGENT_BYTES * here + BYTES_PER_ROBOT * opened;
        if bytes > self.free_bytes {
            let gib = |b: u64| Shown((b as f64 / (1u64 << 30) as f64 * 100.0).round() / 100.0);
            return Some(format!(
                "{here} robot processes here need about {} GiB of memory, and {} GiB is \
                 available: split the robots across hosts (--deployment)",
                gib(bytes),
                gib(self.free_bytes)
            ));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROOMY: HostLimits =
        HostLimits { open_files: 1 << 20, free_tasks: 30_000, free_bytes: 16 << 30 };

    #[test]
    fn each_limit_binds_with_its_own_reason() {
        assert_eq!(ROOMY.problem(3, 3), None);
        assert_eq!(ROOMY.problem(1024, 1024), None);
        let few_files = HostLimits { open_files: 20_000, ..ROOMY };
        let why = few_files.problem(3, 4096).unwrap();
        assert!(
            why.contains("open files") && why.contains("at most 828 robots per process"),
            "{why}"
        );
        let few_tasks = HostLimits { free_tasks: 500, ..ROOMY };
        assert!(few_tasks.problem(1000, 1000).unwrap().contains("can start 500 more"));
        let little_memory = HostLimits { free_bytes: 1 << 30, ..ROOMY };
        let why = little_memory.problem(1000, 1000).unwrap();
        assert!(why.contains("4.98 GiB of memory, and 1 GiB"), "{why}");
    }

    #[test]
    fn this_host_runs_the_paper_scenario() {
        assert_eq!(HostLimits::read().problem(3, 3), None);
    }
}
