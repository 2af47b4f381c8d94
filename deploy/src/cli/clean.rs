//! `swarm clean`: removes what a crashed deployment of a domain left in
//! shared memory, and its domain lock if the `swarm up` that took it is gone.

use clap::Args;
use swarm_launcher::up::{LockState, remove_stale_lock};
use swarm_runtime::bus::Bus;

use crate::failure::Failure;

/// Arguments of `swarm clean`.
#[derive(Args)]
pub struct CleanArgs {
    /// Deployment domain to clean.
    #[arg(long)]
    domain: String,
}

/// Cleans the domain and prints what it found.
pub fn run(args: CleanArgs) -> Result<(), Failure> {
    // Cleaning fails when iceoryx2 cannot use the domain the user named
    // (its name or its node list), so that is reported as bad input.
    let report = Bus::clean(&args.domain).map_err(Failure::bad_input)?;
    let r = report;
    eprintln!(
        "domain {}: removed {} dead nodes ({} could not be), {} leftover files; {} nodes alive, {} \
         starting",
        args.domain, r.dead_nodes, r.failed_nodes, r.files_removed, r.alive_nodes, r.starting_nodes
    );
    if r.alive_nodes + r.starting_nodes > 0 {
        eprintln!("  (files are swept only when no process of the domain runs or is starting)");
    }
    match remove_stale_lock(&args.domain)? {
        LockState::Free => {}
        LockState::Held(pids) => {
            eprintln!("  its lock is held by running processes: pids {pids:?}")
        }
        LockState::RemovedStale(pid) => eprintln!(
            "  removed its stale lock (left by pid {}, no longer running)",
            pid.map_or("?".into(), |p| p.to_string())
        ),
    }
    Ok(())
}
