//! `swarm agent`: one robot as its own process (normally started by `swarm up`).

use std::path::PathBuf;

use clap::Args;
use swarm_launcher::roles::RunContext;
use swarm_launcher::roles::agent::{AgentOptions, run_agent};

use crate::cli::args::{DeployArgs, die_with_launcher};
use crate::failure::Failure;

/// Arguments of `swarm agent`.
#[derive(Args)]
pub struct AgentArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// Robot id, 1-based.
    #[arg(long)]
    robot: u32,
    /// Run seed (wind).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write statistics (JSON) here at exit.
    #[arg(long, value_name = "FILE")]
    stats: Option<PathBuf>,
    /// Test hook: ignore the first N commands.
    #[arg(long, hide = true, default_value_t = 0)]
    drop_first_commands: u32,
    /// Tick at phase (robot - 1) / robots of the period (lower station latency, more wake-ups).
    #[arg(long)]
    stagger: bool,
    /// Go on from the checkpoint an earlier process of this robot and this run (same
    /// --start-at) left beside --stats: its position and sequence number, from the current step
    /// (what `swarm up --restart` does). Without such a checkpoint it starts from the beginning,
    /// so a process manager may pass it on every start.
    #[arg(long, requires = "stats")]
    resume: bool,
    /// Benchmark hook: keep no checkpoint (a restart then starts from the beginning).
    #[arg(long, hide = true, conflicts_with = "resume")]
    no_checkpoint: bool,
}

/// Runs robot `--robot` of the scenario to its horizon.
pub fn run(args: AgentArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    let (scenario, start_ns) = args.deploy.load()?;
    if scenario.robot(args.robot).is_none() {
        return Err(Failure::usage(format_args!(
            "--robot {}: {} has robots 1..={}",
            args.robot,
            args.deploy.scenario_path().display(),
            scenario.robot_count()
        )));
    }
    let opts = AgentOptions {
        robot: args.robot,
        run: RunContext { domain: args.deploy.domain, start_ns, speed: args.deploy.speed },
        seed: args.seed,
        stats: args.stats,
        drop_first_commands: args.drop_first_commands,
        stagger: args.stagger,
        resume: args.resume,
        checkpoint: !args.no_checkpoint,
    };
    run_agent(scenario, &opts)?;
    Ok(())
}
