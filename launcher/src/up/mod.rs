//! `swarm up`: a whole deployment on this host, every robot, the station and
//! the operator as separate processes started from this one binary.
//!
//! The launcher guarantees, whatever happens:
//! - nothing starts unless the host can run its share (open files,
//!   processes, memory: `limits`);
//! - one deployment per domain: a lock file refuses a second `swarm up` on a
//!   domain in use, instead of corrupting its services;
//! - an agent that dies is started again when the restart policy says so
//!   (`restart`), from its checkpoint, on the same start instant;
//! - one common start instant for every process (`--start-at`), far enough
//!   ahead for all of them to open their services;
//! - every child is reaped: at the end, on Ctrl-C, or on failure it gets
//!   SIGINT, then SIGKILL after a grace period; what the domain left in
//!   shared memory is removed; a child dies with the launcher;
//! - a child that dies unexpectedly is reported by role, robot and status,
//!   listed in the summary's `failures`, and makes the exit status non-zero
//!   (the run folder is still committed); a bridge that ends stops the run
//!   at once, with its error;
//! - Ctrl-C (or SIGTERM) at any step of the start-up ends it like one
//!   during the run: the children started so far are stopped, the domain
//!   cleaned, the lock released, only the partial folder left (exit 130);
//! - each process logs to `DIR.partial/logs/`; the folder becomes `DIR` only
//!   when the station wrote a complete run.
//!
//! A run is a fixed sequence of steps: take the domain lock, claim the run
//! folder, spawn the children, wait for the horizon, stop the children,
//! collect their statistics into the summary, commit the folder.

mod children;
mod error;
mod limits;
mod lock;
mod options;
mod plan;
pub mod restart;
mod summary;
mod watch;

use std::path::PathBuf;

use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig};
use swarm_sim::run_folder::Claim;

pub use error::UpError;
pub use lock::{LockState, recorded_processes, remove_stale_lock};
pub use options::{MultiHost, UpOptions};
pub use plan::setup_time;

use children::Proc;
use lock::DomainLock;
use plan::Plan;
use restart::RestartMode;
use watch::Ending;

/// Runs the deployment; returns the final run folder.
pub fn up(scenario: &Scenario, opts: &UpOptions) -> Result<PathBuf, UpError> {
    // From here a Ctrl-C at any step ends the start-up like one during the run.
    swarm_runtime::bus::latch_termination_signals()?;
    let station_here = opts.multi_host.as_ref().is_none_or(|m| m.me().station);
    let (here, opened) = match &opts.multi_host {
        None => (scenario.robot_count(), scenario.robot_count()),
        // A recorder opens every robot's topics, whatever the shard here watches.
        Some(m) if opts.record && station_here => (m.me().robots.len(), scenario.robot_count()),
        Some(m) => (m.me().robots.len(), m.robots_opened()),
    };
    if let Some(why) = limits::HostLimits::read().problem(here as u64, opened as u64) {
        return Err(UpError::HostLimit(why));
    }
    let station_mode = opts.restart.modes.station;
    if station_mode != RestartMode::Never && !opts.record && station_here {
        return Err(UpError::Options(format!(
            "restart {station_mode} for the station restarts it from the run's recording, which \
             --no-record turns off: drop --no-record, or restart the station never"
        )));
    }
    let lock = DomainLock::acquire(&opts.domain)?;
    let cleaned = Bus::clean(&opts.domain)?;
    tracing::info!(?cleaned, "cleaned leftovers of domain {}", opts.domain);
    let claim = Claim::new(&opts.out, opts.force)?;
    let plan = Plan::new(scenario, opts, claim.partial(), &lock);
    let mut procs = children::spawn_all(&plan).inspect_err(|_| clean(&plan))?;
    let ending = watch_then_stop(&plan, &mut procs);
    clean(&plan);
    conclude(&plan, ending?, &procs)?;
    // Read before the commit renames the folder that holds the logs.
    let failures = summary::failures(&procs);
    let dir = claim.commit()?;
    if !failures.is_empty() {
        return Err(UpError::RolesDied { dir, failures });
    }
    Ok(dir)
}

/// Waits for the horizon, then stops every child (giving them a moment to
/// end by themselves if the run reached its end). The launcher's node stays
/// open until all are stopped, so a second Ctrl-C meanwhile is still seen
/// as a request, not a kill.
fn watch_then_stop(plan: &Plan, procs: &mut [Proc]) -> Result<Ending, UpError> {
    let bus =
        match Bus::open(&BusConfig::for_scenario(plan.scenario, &plan.opts.domain), "launcher") {
            Ok(bus) => bus,
            Err(e) => {
                children::stop_all(procs);
                return Err(e.into());
            }
        };
    let ending = watch::wait_for_horizon(plan, &bus, procs);
    if ending.finished() {
        children::wait_all(procs);
    }
    children::stop_all(procs);
    // A bridge serves until it is stopped and then ends cleanly: any other
    // end (it gave up connecting, say) is a failure of the run.
    for p in procs.iter_mut().filter(|p| p.entry.role == "bridge") {
        if !p.status.is_some_and(|s| s.success()) {
            p.entry.unexpected = true;
        }
    }
    Ok(ending)
}

/// What the ending means for the run: the summary completed (or this
/// host's written), or the error that says why there is no run.
fn conclude(plan: &Plan, ending: Ending, procs: &[Proc]) -> Result<(), UpError> {
    match ending {
        Ending::Station(status) if status.success() => summary::complete(plan, procs),
        Ending::Station(status) => station_failed(plan, procs, crate::supervisor::describe(status)),
        Ending::AgentsDone => summary::of_host(plan, procs),
        Ending::Interrupted => Err(UpError::Interrupted(plan.partial.clone())),
        Ending::TimedOut => station_failed(plan, procs, "timeout".into()),
        Ending::BridgeFailed { status, log } => Err(UpError::BridgeFailed {
            status,
            reason: children::last_error_line(&log),
            log: log.display().to_string(),
        }),
    }
}

/// The station ended the run without finishing it: the launcher's summary
/// goes into the partial folder, and the error names it.
fn station_failed(plan: &Plan, procs: &[Proc], status: String) -> Result<(), UpError> {
    let summary = match summary::of_failed_station(plan, procs, &status) {
        Ok(path) => path.display().to_string(),
        Err(e) => format!("none ({e})"),
    };
    Err(UpError::StationFailed { status, log: plan.station_log(), summary })
}

/// Removes what the domain left in shared memory (nothing of a live
/// process is touched).
fn clean(plan: &Plan) {
    let _ = Bus::clean(&plan.opts.domain);
}
