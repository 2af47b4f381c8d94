//! `swarm clean`: removes what a crashed deployment of a domain left in
//! shared memory.

use clap::Args;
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
    eprintln!("domain {}: {report:?}", args.domain);
    Ok(())
}
