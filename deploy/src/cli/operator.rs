//! `swarm operator`: answers the station's alerts as its own process, under
//! its own name, by the scenario's scripted policy or a person at this
//! terminal. Several run side by side on one deployment.

use clap::Args;
use swarm_launcher::roles::operator::{Front, OperatorOptions, run_operator};
use swarm_launcher::roles::{RESEND, RunContext};
use swarm_runtime::msg::OperatorName;

use crate::cli::args::{
    DeployArgs, ShardsArg, die_with_launcher, parse_operator_name, positive_seconds,
};
use crate::failure::Failure;

/// Arguments of `swarm operator`.
#[derive(Args)]
#[command(after_help = "Counterpart: a running deployment (`swarm up SCENARIO --domain D`, whose \
own scripted operator is called `operator`). Join it with another name, e.g.\n  \
swarm operator SCENARIO --domain D --start-at NS --name ana --interactive\n\
(NS: `start_ns` of the station's status: \
`swarm topic echo swarm/<scenario>/station/status --domain D --count 1`). \
Every operator sees every alert and the others' claims; the station accepts the first \
valid answer and tells the rest who answered.")]
pub struct OperatorArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    #[command(flatten)]
    shards: ShardsArg,
    /// This operator's name (1-32 of A-Z a-z 0-9 _ -): its action key
    /// `swarm/<scenario>/operator/NAME/action`; claims belong to it, so an
    /// operator restarted under its name keeps them. Across hosts the
    /// manifest declares each name on the host it acts from.
    #[arg(long, default_value = swarm_runtime::deployment::DEFAULT_OPERATOR, value_parser = parse_operator_name)]
    name: OperatorName,
    /// Answer at this terminal instead of the scenario's scripted policy.
    #[arg(long)]
    interactive: bool,
    /// Show an unanswered alert again after this many seconds.
    #[arg(long, default_value_t = 10.0)]
    remind: f64,
}

/// Answers alerts until the horizon.
pub fn run(args: OperatorArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    let (scenario, start_ns) = args.deploy.load()?;
    let remind = positive_seconds("--remind", args.remind)?;
    let opts = OperatorOptions {
        run: RunContext { domain: args.deploy.domain, start_ns, speed: args.deploy.speed },
        name: args.name,
        front: if args.interactive { Front::Terminal } else { Front::Scripted },
        remind,
        resend: RESEND,
        shards: args.shards.list(),
    };
    run_operator(scenario, &opts)?;
    Ok(())
}
