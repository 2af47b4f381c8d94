//! The CPU each role of a process tree uses over a window of the run,
//! measured from outside: the CPU time of every thread of every descendant
//! of each host's launcher, read at the window's start and end.
//!
//! The time is the sum of `/proc/PID/task/TID/schedstat` (nanoseconds on
//! the CPU), not `/proc/PID/stat`'s user + system ticks: a tick is 10 ms,
//! and a small shard uses less than that in a second-long window, so ticks
//! would say 0 %. A thread that ends inside the window takes its time with
//! it; the roles' threads (the zenoh and tokio workers, the station's
//! listing thread) live as long as their process. Where the kernel has no
//! schedstat, the ticks are used.
//!
//! Why from outside: the roles report their CPU over their whole life, and
//! at a thousand robots opening the services takes far longer than the run
//! itself (`swarm_launcher::up::setup_time`), so a life figure says little
//! about what a shard costs while the swarm runs. A window inside the
//! horizon, after the first second, is the steady state.
//!
//! What it guarantees: a process counts only if it lived through the whole
//! window (seen at both ends with the same start time, so a reused pid is
//! never mistaken for it); its role is the `swarm` subcommand of its command
//! line (`station`, `agent`, `bridge`, `record`, `operator`, `up`, ...);
//! nothing here signals or waits for a process. Reading `/proc` of
//! processes in other namespaces needs only the same pid namespace, which
//! `nsenter --net --mount` keeps.

use std::collections::BTreeMap;

/// Nanoseconds per clock tick of `/proc/PID/stat` times
/// (`sysconf(_SC_CLK_TCK)` is 100 on Linux).
const NS_PER_TICK: u64 = 10_000_000;

/// One process as seen at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seen {
    /// Its start time (ticks since boot), which tells a reused pid apart.
    started: u64,
    /// CPU time of its threads (ns).
    cpu_ns: u64,
}

/// Every descendant of the roots at one instant, by root, then by pid, with
/// its role.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    trees: BTreeMap<u32, BTreeMap<u32, (String, Seen)>>,
}

/// The sum of the time on the CPU of `pid`'s live threads (ns), or `None`
/// where the kernel keeps no schedstat.
fn threads_cpu_ns(pid: u32) -> Option<u64> {
    let mut total = 0u64;
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).ok()?.flatten() {
        let text = std::fs::read_to_string(task.path().join("schedstat")).ok()?;
        total += text.split_whitespace().next()?.parse::<u64>().ok()?;
    }
    Some(total)
}

/// What this module reads of a process: (parent pid, start time, cpu time).
fn stat(pid: u32) -> Option<(u32, Seen)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name is in parentheses and may hold spaces: fields
    // start after the last ')'.
    let rest = &text[text.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    // After the name: state(0) ppid(1) ... utime(11) stime(12) ... starttime(19).
    let num = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok());
    let ppid = u32::try_from(num(1)?).ok()?;
    let cpu_ns = match threads_cpu_ns(pid) {
        Some(ns) => ns,
        None => (num(11)? + num(12)?) * NS_PER_TICK,
    };
    Some((ppid, Seen { started: num(19)?, cpu_ns }))
}

/// The `swarm` subcommand of `pid`'s command line (`agent`, `station`,
/// ...), or its program's name for anything else.
fn role(pid: u32) -> String {
    let raw = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    let args: Vec<String> =
        raw.split(|&b| b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect();
    let program = args.first().map(|p| p.rsplit('/').next().unwrap_or(p).to_string());
    match (program.as_deref(), args.get(1)) {
        (Some(p), Some(sub)) if p.starts_with("swarm") => sub.clone(),
        (Some(p), _) => p.to_string(),
        (None, _) => String::new(),
    }
}

impl Snapshot {
    /// Every live descendant of each of `roots` (the roots too), now.
    pub fn take(roots: &[u32]) -> Self {
        let mut all = BTreeMap::new();
        for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
            let Some(pid) = e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()) else {
                continue;
            };
            if let Some(s) = stat(pid) {
                all.insert(pid, s);
            }
        }
        let mut children: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
        for (&pid, &(ppid, _)) in &all {
            children.entry(ppid).or_default().push(pid);
        }
        let trees = roots
            .iter()
            .map(|&root| {
                let mut tree = BTreeMap::new();
                let mut todo = vec![root];
                while let Some(pid) = todo.pop() {
                    if let Some(&(_, seen)) = all.get(&pid) {
                        tree.insert(pid, (role(pid), seen));
                        todo.extend(children.get(&pid).into_iter().flatten());
                    }
                }
                (root, tree)
            })
            .collect();
        Self { trees }
    }

    /// CPU (% of one core) per role under each root from `self` to `later`,
    /// `seconds` apart: only processes alive at both ends count.
    pub fn cpu_since(&self, later: &Self, seconds: f64) -> BTreeMap<u32, BTreeMap<String, f64>> {
        let mut out: BTreeMap<u32, BTreeMap<String, f64>> = BTreeMap::new();
        for (root, tree) in &self.trees {
            let per_role = out.entry(*root).or_default();
            let Some(after) = later.trees.get(root) else { continue };
            for (pid, (role, before)) in tree {
                let Some((_, now)) = after.get(pid).filter(|(_, s)| s.started == before.started)
                else {
                    continue;
                };
                let used = now.cpu_ns.saturating_sub(before.cpu_ns) as f64 / 1e9;
                *per_role.entry(role.clone()).or_default() += used / seconds * 100.0;
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_child_is_counted_under_its_root_and_a_sleeping_one_barely() {
        let mut busy =
            std::process::Command::new("sh").args(["-c", "while :; do :; done"]).spawn().unwrap();
        let mut idle = std::process::Command::new("sleep").arg("30").spawn().unwrap();
        let me = std::process::id();
        let before = Snapshot::take(&[me]);
        std::thread::sleep(std::time::Duration::from_millis(600));
        let after = Snapshot::take(&[me]);
        let _ = (busy.kill(), idle.kill(), busy.wait(), idle.wait());
        let cpu = before.cpu_since(&after, 0.6);
        let mine = &cpu[&me];
        // A spinning shell gets a good share of a core even on a loaded machine.
        assert!(mine.get("sh").copied().unwrap_or(0.0) > 10.0, "{mine:?}");
        assert!(mine.get("sleep").copied().unwrap_or(0.0) < 5.0, "{mine:?}");
    }

    #[test]
    fn only_processes_alive_at_both_ends_count_and_a_reused_pid_does_not() {
        let seen = |started, ms: u64| Seen { started, cpu_ns: ms * 1_000_000 };
        let tree = |list: &[(u32, &str, Seen)]| {
            let t = list.iter().map(|&(pid, role, s)| (pid, (role.to_string(), s))).collect();
            Snapshot { trees: BTreeMap::from([(1, t)]) }
        };
        let before = tree(&[
            (10, "agent", seen(5, 100)),
            (11, "agent", seen(5, 0)),
            (12, "bridge", seen(6, 0)),
        ]);
        // 10 used 50 ms; 11 ended; 12 ended and its pid went to a new process.
        let after = tree(&[(10, "agent", seen(5, 150)), (12, "bridge", seen(90, 400))]);
        let cpu = before.cpu_since(&after, 2.0);
        assert_eq!(cpu[&1].get("agent"), Some(&2.5));
        assert_eq!(cpu[&1].get("bridge"), None);
    }
}
