//! Running the benchmark's children inside the simulated hosts of
//! `deploy/multihost-demo.sh`: network namespaces, each with a mount
//! namespace of its own (private `/dev/shm` and iceoryx2 folders), that the
//! script holds open with one idle anchor process per host and names to
//! the benchmark as `--enter HOST=PID`.
//!
//! What it guarantees: a child runs as `setpriv --pdeathsig KILL nsenter
//! --target PID --net --mount -- swarm ARGS` (both exec, so the child's pid
//! is the process's), dies with the benchmark, is supervised (killed and
//! reaped on drop if still running), and appends its stderr to its own log,
//! which every error about it names. Entering namespaces needs root: without
//! it, or without an anchor for a host the benchmark needs, the benchmark
//! refuses with the command that sets them up.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::Duration;

use swarm_launcher::supervisor::{Stream, Supervised};

use crate::child::quiet_zenoh;
use crate::error::BenchError;

/// A child of the benchmark inside one simulated host.
pub struct Proc {
    /// The process.
    pub child: Supervised,
    /// Its stderr.
    pub log: PathBuf,
}

impl Proc {
    /// `e`, pointing at the child's log.
    pub fn failed(&self, e: impl std::fmt::Display) -> BenchError {
        BenchError::Protocol(format!("{e}; see {}", self.log.display()))
    }

    /// Waits (bounded) for the line `ready` on its stdout.
    pub fn ready(&mut self, timeout: Duration) -> Result<(), BenchError> {
        match self.child.wait_for_line(Stream::Stdout, timeout, |l| l == "ready") {
            Ok(_) => Ok(()),
            Err(e) => Err(self.failed(e)),
        }
    }

    /// Waits (bounded) for a successful exit.
    pub fn finish(&mut self, timeout: Duration) -> Result<(), BenchError> {
        match self.child.finish(timeout) {
            Ok(_) => Ok(()),
            Err(e) => Err(self.failed(e)),
        }
    }

    /// SIGTERM, then a bounded wait for a successful exit.
    pub fn stop(&mut self, timeout: Duration) -> Result<(), BenchError> {
        match self.child.interrupt() {
            Ok(()) => self.finish(timeout),
            Err(e) => Err(self.failed(e)),
        }
    }
}

/// The simulated hosts this benchmark may enter, by name.
pub struct Hosts {
    /// Each host's anchor process.
    pids: BTreeMap<String, i32>,
    /// This very binary.
    exe: PathBuf,
    /// How to set the hosts up (the refusal's advice).
    needs: &'static str,
}

impl Hosts {
    /// The hosts of `--enter HOST=PID...`; `needs` says how to make them.
    pub fn entered(enter: &[String], needs: &'static str) -> Result<Self, BenchError> {
        if enter.is_empty() || !is_root() {
            return Err(bad(needs));
        }
        let mut pids = BTreeMap::new();
        for e in enter {
            let (host, pid) = e
                .split_once('=')
                .and_then(|(h, p)| Some((h.to_string(), p.parse::<i32>().ok().filter(|&p| p > 0)?)))
                .ok_or_else(|| bad(format!("--enter {e}: expected HOST=PID, e.g. hostA=1234")))?;
            if !std::path::Path::new(&format!("/proc/{pid}/ns/net")).exists() {
                return Err(bad(format!("--enter {e}: no process {pid}; {needs}")));
            }
            pids.insert(host, pid);
        }
        Ok(Self { pids, exe: std::env::current_exe()?, needs })
    }

    /// Refuses unless `host` was entered.
    pub fn require(&self, host: &str) -> Result<(), BenchError> {
        if self.pids.contains_key(host) {
            Ok(())
        } else {
            Err(bad(format!("--enter {host}=PID is missing; {}", self.needs)))
        }
    }

    /// Starts `swarm ARGS` inside `host` (entered: [`Hosts::require`]),
    /// called `name` in errors, its stderr appended to `log`.
    pub fn spawn(
        &self,
        host: &str,
        name: &str,
        args: &[String],
        log: PathBuf,
    ) -> Result<Proc, BenchError> {
        self.require(host)?;
        let stderr = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&log)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", log.display())))?;
        let mut cmd = Command::new("setpriv");
        cmd.args(["--pdeathsig", "KILL", "nsenter", "--target"])
            .arg(self.pids[host].to_string())
            .args(["--net", "--mount", "--"])
            .arg(&self.exe)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(stderr);
        quiet_zenoh(&mut cmd);
        let child = Supervised::spawn(format!("{name} in {host}"), cmd)
            .map_err(|e| {
                BenchError::Protocol(format!("{e}: install util-linux (setpriv, nsenter)"))
            })?
            .with_stop_signal(nix::sys::signal::Signal::SIGTERM);
        Ok(Proc { child, log })
    }
}

fn bad(msg: impl Into<String>) -> BenchError {
    BenchError::BadInput(msg.into())
}

/// Whether this process runs with effective uid 0 (from /proc, no libc call).
fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status").is_ok_and(|s| {
        s.lines()
            .find_map(|l| l.strip_prefix("Uid:"))
            .and_then(|l| l.split_whitespace().nth(1).map(|e| e == "0"))
            .unwrap_or(false)
    })
}
