//! `swarm record`: a deployment's topics on this host into an MCAP file
//! (normally started by `swarm up`; by hand beside any deployment).

use std::path::PathBuf;

use clap::Args;
use swarm_launcher::roles::RunContext;
use swarm_launcher::roles::recorder::{RecorderOptions, run_recorder};
use swarm_recording::{RecordingOptions, TopicFilter};
use swarm_sim::recorded::run_metadata;
use swarm_station::TriggerKind;

use crate::cli::args::{
    DeployArgs, ShardsArg, die_with_launcher, parse_live, parse_trigger, positive_seconds,
};
use crate::failure::Failure;

/// Arguments of `swarm record`.
#[derive(Args)]
#[command(after_long_help = "Record every message topic of a running deployment on this host \
    (robot states, decisions, commands, acks, requests, status, alerts, action replies; not the \
    operators' actions, which the replies repeat) into an MCAP file that \
    Foxglove and any MCAP reader open, with the Foxglove views (scene, poses, log) beside them. \
    Drains on its own 20 ms timer with the drain instant as log time, flushes at least every \
    second (a killed recorder loses at most that), and stops on Ctrl-C, after --duration, or, \
    given --start-at, by itself after the run.\n\n\
    Example: swarm record deploy/scenarios/paper.toml --domain demo --out runs/paper.mcap\n\
    Then:    swarm inspect runs/paper.mcap   (what it holds)\n\
    \x20        swarm replay runs/paper.mcap    (play it back)")]
pub struct RecordArgs {
    #[command(flatten)]
    deploy: DeployArgs,
    #[command(flatten)]
    shards: ShardsArg,
    /// The MCAP file to write (split files get -001, -002, ... before the extension).
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Record only topics matching this glob (`*`, `?`), e.g. `robot/*/state` or
    /// `station/alerts`; repeatable.
    #[arg(long, value_name = "GLOB")]
    topics: Vec<String>,
    /// Start a new file once one has grown past N bytes.
    #[arg(long, value_name = "N")]
    split_size: Option<u64>,
    /// Serve the live Foxglove view (WebSocket) at this IPv4 address and port.
    #[arg(long, value_name = "IP:PORT", value_parser = parse_live)]
    live: Option<std::net::SocketAddrV4>,
    /// Write the recording's summary (counts, gaps, bytes, CPU) as JSON here.
    #[arg(long, value_name = "FILE")]
    stats: Option<PathBuf>,
    /// The run's seed (written into the recording's metadata).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// The run's trigger (written into the recording's metadata).
    #[arg(long, default_value = "hddm", value_parser = parse_trigger)]
    trigger: TriggerKind,
    /// How the run was started (written into the recording's metadata).
    #[arg(long, default_value = "record", value_parser = ["up", "sim", "record"])]
    mode: String,
    /// Stop after this many wall seconds.
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
    /// The recorder before this one died: keep its files as they are (the last one read up to
    /// its last complete record), count their messages in (what was lost meanwhile is a gap),
    /// and go on in the next split file, FILE-NNN.mcap. `swarm up --restart on-failure` passes it
    /// when it restarts the recorder.
    #[arg(long = "continue")]
    continues: bool,
}

/// Records until the run ends, a signal arrives or --duration passes.
pub fn run(args: RecordArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    let (scenario, start_ns) = args.deploy.load()?;
    let duration = args.duration.map(|s| positive_seconds("--duration", s)).transpose()?;
    if args.split_size == Some(0) {
        return Err(Failure::usage("--split-size must be > 0"));
    }
    let toml = std::fs::read_to_string(args.deploy.scenario_path()).map_err(Failure::bad_input)?;
    let given_start = args.deploy.start_at.is_some();
    let metadata = run_metadata(
        &scenario,
        toml,
        args.seed,
        args.trigger,
        &args.mode,
        if given_start { start_ns } else { swarm_runtime::clock::now_ns() },
    )?;
    let opts = RecorderOptions {
        domain: args.deploy.domain.clone(),
        out: args.out,
        metadata,
        recording: RecordingOptions {
            split_size: args.split_size,
            live: args.live,
            topics: TopicFilter::new(args.topics)?,
            continues: args.continues,
            shards: args.shards.list(),
        },
        run: given_start.then(|| RunContext {
            domain: args.deploy.domain.clone(),
            start_ns,
            speed: args.deploy.speed,
        }),
        duration,
        speed: args.deploy.speed,
    };
    let report = run_recorder(&scenario, &opts)?;
    if let Some(stats) = &args.stats {
        std::fs::write(stats, serde_json::to_vec_pretty(&report)?)?;
    }
    let s = &report.summary;
    eprintln!(
        "recorded {} messages ({} gaps, {} bytes) into {}",
        s.messages,
        s.gaps,
        s.bytes,
        s.files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>().join(", ")
    );
    Ok(())
}
