//! Why `swarm up` failed. The binary maps these to exit codes: a domain in
//! use or an output folder in the way is the user's input, an interrupt is
//! 130, everything else a failure.

use std::path::PathBuf;

use swarm_runtime::bus::BusError;
use swarm_sim::run_folder::RunFolderError;

use crate::supervisor::SuperviseError;

/// Why a deployment failed.
#[derive(Debug, thiserror::Error)]
pub enum UpError {
    /// Another deployment holds the domain: its lock file names a live
    /// process.
    #[error(
        "domain `{domain}` is in use by another swarm up (pid {pid}, lock {lock}): pass another --domain or stop it"
    )]
    DomainInUse {
        /// The domain.
        domain: String,
        /// Holder's pid.
        pid: u32,
        /// Lock file.
        lock: String,
    },
    /// The domain's lock is still held by processes of a deployment whose
    /// launcher is gone, and they could not be stopped.
    #[error(
        "domain `{domain}` is held by processes of an earlier deployment whose launcher is gone \
         (pids {pids:?}, lock {lock}): stop them, or pass another --domain"
    )]
    DomainHeld {
        /// The domain.
        domain: String,
        /// The live holders.
        pids: Vec<u32>,
        /// Lock file.
        lock: String,
    },
    /// The options contradict each other; nothing was started.
    #[error("{0}")]
    Options(String),
    /// This host cannot run its share of the deployment (open files,
    /// processes or memory); nothing was started.
    #[error("this host cannot run the deployment: {0}")]
    HostLimit(String),
    /// The output folder could not be claimed (it, or a partial run, is in
    /// the way) or committed.
    #[error(transparent)]
    Output(#[from] RunFolderError),
    /// A child could not be started, waited for or stopped; the error names
    /// it.
    #[error(transparent)]
    Child(#[from] SuperviseError),
    /// Interrupted by the user.
    #[error("interrupted: every process stopped, the partial run is in {0}")]
    Interrupted(PathBuf),
    /// The station did not produce a run.
    #[error("the station failed ({status}); see {log}; the run's summary so far: {summary}")]
    StationFailed {
        /// Its exit status, or `timeout`.
        status: String,
        /// Its log.
        log: String,
        /// The launcher's `summary.json` in the partial folder.
        summary: String,
    },
    /// This host's bridge ended during the run; `reason` is the last error
    /// its log gives (which names the endpoint it could not use).
    #[error("the bridge failed ({status}): {reason}; see {log}")]
    BridgeFailed {
        /// Its exit status.
        status: String,
        /// The last error line of its log.
        reason: String,
        /// Its log.
        log: String,
    },
    /// The run completed, but processes of it died before their job was
    /// done (the summary's `failures` lists them).
    #[error("the run is in {dir}, but {} died before the end: {}", failures.len(), failures.join("; "))]
    RolesDied {
        /// The committed run folder.
        dir: PathBuf,
        /// Each process that died, with how it ended.
        failures: Vec<String>,
    },
    /// Cleaning the domain's shared memory, or opening the launcher's own
    /// node (which watches for Ctrl-C), failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Reading or writing a log, statistics or summary file; the error
    /// names the file where it can.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}
