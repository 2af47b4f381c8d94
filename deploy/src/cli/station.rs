//! `swarm station`: the data-processing station as its own process (normally
//! started by `swarm up`), writing into a run folder `swarm up` claimed.

use std::path::PathBuf;

use clap::Args;
use swarm_launcher::roles::station::shard::ShardScope;
use swarm_launcher::roles::station::{StationOptions, WakeMode, run_station};
use swarm_launcher::roles::{RESEND, RunContext};
use swarm_runtime::msg::OperatorName;
use swarm_station::TriggerKind;

use crate::cli::args::{
    DeployArgs, die_with_launcher, load_deployment, parse_operator_name, parse_trigger, parse_wake,
    positive_seconds,
};
use crate::failure::Failure;

/// Arguments of `swarm station`.
#[derive(Args)]
pub struct StationArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    /// The claimed run folder (DIR.partial) to write into.
    #[arg(long, value_name = "DIR")]
    partial: PathBuf,
    /// Run seed (decision noise).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rule that raises intervention requests.
    #[arg(long, default_value = "hddm", value_parser = parse_trigger)]
    trigger: TriggerKind,
    /// Report a robot lost after this many wall seconds of silence.
    #[arg(long, default_value_t = 0.5)]
    lost_after: f64,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Listen to this operator's actions from the start (repeatable; `swarm
    /// up` passes its own and the manifest's). Others are found within 2 s.
    #[arg(long = "operator", value_name = "NAME", value_parser = parse_operator_name)]
    operators: Vec<OperatorName>,
    /// Restarted: rebuild the station from the run's recording so far (the
    /// first file, e.g. DIR.partial/run.mcap, while `swarm record` writes
    /// it), then go live; the same alerts keep their ids. `swarm up
    /// --restart on-failure` passes it when it restarts the station.
    #[arg(long, value_name = "FILE.mcap")]
    resume_from: Option<PathBuf>,
    /// The deployment manifest: with `--host`, run the station shard of
    /// that host (`[[shards]]`), supervising its robots, watching the
    /// shards it stands by for and hearing every other shard's status.
    /// `swarm up --deployment` passes both. Without it: the one station,
    /// every robot.
    #[arg(long, value_name = "FILE", requires = "host")]
    deployment: Option<PathBuf>,
    /// This host's name in the manifest (with `--deployment`).
    #[arg(long, value_name = "NAME", requires = "deployment")]
    host: Option<String>,
    /// How to wait for samples: `event` (sleep on the station wake event) or `predictive`
    /// (learn each robot's period and phase from the send stamps, sleep until shortly before
    /// its next sample, spin until it comes or its window passes, then the event again; hits
    /// and misses go into summary.json `wake`). The decisions are the same either way.
    #[arg(long, value_name = "MODE", default_value = "event", value_parser = parse_wake)]
    wake: WakeMode,
}

/// Watches every robot to the horizon and writes the run's records.
pub fn run(args: StationArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    let (scenario, start_ns) = args.deploy.load()?;
    let n = scenario.robot_count();
    let scope = match (&args.deployment, &args.host) {
        (Some(path), Some(host)) => {
            let d = load_deployment(path, host, &scenario)?;
            ShardScope::of_host(&d, host, n)
                .map_err(|e| Failure::usage(format_args!("--host {host}: {e}")))?
        }
        _ => ShardScope::whole(n),
    };
    let opts = StationOptions {
        scope,
        lost_after: positive_seconds("--lost-after", args.lost_after)?,
        run: RunContext { domain: args.deploy.domain, start_ns, speed: args.deploy.speed },
        seed: args.seed,
        trigger: args.trigger,
        partial: args.partial,
        plots: !args.no_plots,
        resend: RESEND,
        operators: args.operators,
        resume_from: args.resume_from,
        wake: args.wake,
    };
    run_station(scenario, &opts)?;
    Ok(())
}
