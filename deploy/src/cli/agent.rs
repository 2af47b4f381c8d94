//! `swarm agent`: one robot as its own process (normally started by `swarm
//! up`), or with `--robots A-B` a fleet of robots in one process for scale
//! runs. Bad ranges are refused before anything opens: by clap (`0`, `A`
//! after `B`, both or neither of `--robot` and `--robots`), or with exit 2
//! when the scenario has fewer robots or a fleet's `--stats` would make its
//! robots share one file.

use std::path::PathBuf;

use clap::{ArgGroup, Args};
use swarm_launcher::roles::RunContext;
use swarm_launcher::roles::agent::{AgentOptions, ROBOT_PLACEHOLDER, run_agent};
use swarm_runtime::fleet::RobotRange;

use crate::cli::args::{DeployArgs, die_with_launcher};
use crate::failure::Failure;

/// Arguments of `swarm agent`.
#[derive(Args)]
#[command(group(ArgGroup::new("which_robots").required(true).args(["robot", "robots"])))]
pub struct AgentArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// Robot id, 1-based: this one robot in this process (the default of every deployment).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..))]
    robot: Option<u32>,
    /// Robots A to B (1-based, e.g. 1-64) in this one process, for scale runs: each keeps its
    /// own topics, sequence numbers, statistics and checkpoint, as separate processes would.
    #[arg(long, value_name = "A-B")]
    robots: Option<RobotRange>,
    /// Run seed (wind).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write statistics (JSON) here at exit; `{robot}` in the path stands for the robot's id,
    /// which --robots needs (each robot writes its own file).
    #[arg(long, value_name = "FILE")]
    stats: Option<PathBuf>,
    /// Test hook: ignore the first N commands (each robot of the process).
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

/// Runs robot `--robot` (or robots `--robots`) of the scenario to its horizon.
pub fn run(args: AgentArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    // clap has made sure exactly one is given, and --robot from 1.
    let robots = args
        .robots
        .or(args.robot.and_then(|id| RobotRange::one(id).ok()))
        .ok_or_else(|| Failure::usage("give --robot N (from 1) or --robots A-B"))?;
    let flag = if args.robot.is_some() { "--robot" } else { "--robots" };
    let shared_stats = args.stats.as_ref().filter(|s| {
        !robots.is_single() && !s.to_str().is_some_and(|s| s.contains(ROBOT_PLACEHOLDER))
    });
    if let Some(stats) = shared_stats {
        return Err(Failure::usage(format_args!(
            "--stats {}: with --robots {robots} each robot writes its own file: put \
             {ROBOT_PLACEHOLDER} in the path (e.g. logs/agent-{ROBOT_PLACEHOLDER}.json)",
            stats.display()
        )));
    }
    let (scenario, start_ns) = args.deploy.load()?;
    if robots.last() as usize > scenario.robot_count() {
        return Err(Failure::usage(format_args!(
            "{flag} {robots}: {} has robots 1..={}",
            args.deploy.scenario_path().display(),
            scenario.robot_count()
        )));
    }
    let opts = AgentOptions {
        robots,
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
