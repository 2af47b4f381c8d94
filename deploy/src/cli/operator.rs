//! `swarm operator`: answers the station's intervention requests as its own
//! process, by the scenario's scripted policy or a person at this terminal.

use std::time::Duration;

use clap::Args;
use swarm_launcher::roles::RunContext;
use swarm_launcher::roles::operator::{OperatorOptions, run_operator};

use crate::cli::args::{DeployArgs, die_with_launcher, positive_seconds};
use crate::failure::Failure;

/// How often an unacknowledged command is sent again.
const RESEND: Duration = Duration::from_millis(100);

/// Arguments of `swarm operator`.
#[derive(Args)]
pub struct OperatorArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// Answer at this terminal instead of the scenario's scripted policy.
    #[arg(long)]
    interactive: bool,
    /// Show an unanswered request again after this many seconds.
    #[arg(long, default_value_t = 10.0)]
    remind: f64,
}

/// Answers requests until the horizon.
pub fn run(args: OperatorArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    let (scenario, start_ns) = args.deploy.load()?;
    let remind = positive_seconds("--remind", args.remind)?;
    let opts = OperatorOptions {
        run: RunContext { domain: args.deploy.domain, start_ns, speed: args.deploy.speed },
        interactive: args.interactive,
        remind,
        resend: RESEND,
    };
    run_operator(scenario, &opts)?;
    Ok(())
}
