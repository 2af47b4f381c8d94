//! `swarm bridge`: carries a multi-host deployment's topics between this
//! host's iceoryx2 bus and zenoh (normally started by `swarm up --deployment`).

use std::path::PathBuf;
use std::time::Duration;

use clap::Args;
use swarm_bridge::{BridgeOptions, run_bridge};

use crate::cli::args::{DeployArgs, die_with_launcher, load_deployment};
use crate::failure::Failure;

/// Shortest zenoh lease the bridge uses: a smaller `--lease-ms` is raised to it.
const MIN_LEASE_MS: u64 = 100;

/// Arguments of `swarm bridge`.
#[derive(Args)]
pub struct BridgeArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// The deployment manifest.
    #[arg(long, value_name = "FILE")]
    deployment: PathBuf,
    /// This host's name in the manifest.
    #[arg(long, value_name = "NAME")]
    host: String,
    /// zenoh transport lease in ms: a link silent this long is declared dead.
    #[arg(long, default_value_t = 1000)]
    lease_ms: u64,
    /// Write the bridge's counters (JSON) here at exit.
    #[arg(long, value_name = "FILE")]
    stats: Option<PathBuf>,
}

/// Forwards this host's topics until stopped.
pub fn run(args: BridgeArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    let (scenario, _) = args.deploy.load()?;
    let deployment = load_deployment(&args.deployment, &args.host, &scenario)?;
    let opts = BridgeOptions {
        host: args.host,
        domain: args.deploy.domain,
        lease: Duration::from_millis(args.lease_ms.max(MIN_LEASE_MS)),
        stats: args.stats,
        until_ns: None,
    };
    run_bridge(&scenario, &deployment, &opts)?;
    Ok(())
}
