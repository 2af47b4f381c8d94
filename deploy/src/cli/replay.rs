//! `swarm replay FILE.mcap`: a recorded run re-decided offline (`--decide`,
//! logic in `swarm_sim::decide`) or published again onto a bus with its
//! recorded timing (logic in `swarm_launcher::roles::replay`). This module
//! only parses the arguments and prints.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use swarm_launcher::roles::replay::{
    ReplayOptions, Selection, open_recording, recorded_pace, run_replay,
};
use swarm_sim::decide::{Overrides, decide_recording};
use swarm_station::TriggerKind;

use crate::cli::args::{die_with_launcher, parse_trigger};
use crate::failure::Failure;

/// Arguments of `swarm replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// The recording (run.mcap of `swarm sim --out` or `swarm up --out`).
    file: PathBuf,
    /// Re-decide the recorded robot states offline, as fast as they can be read, and print the
    /// crossings and episodes beside the recorded requests (open loop: the recorded trajectory
    /// holds the operator's help; a closed-loop what-if is `swarm sim` with the other
    /// parameters).
    #[arg(long)]
    decide: bool,
    /// With --decide: compare Z with this threshold (m) instead of the designed one.
    #[arg(long, requires = "decide", conflicts_with = "c2")]
    threshold: Option<f64>,
    /// With --decide: redesign the threshold with this error cost c2.
    #[arg(long, requires = "decide")]
    c2: Option<f64>,
    /// With --decide: raise requests with this rule instead of the recorded one.
    #[arg(long, requires = "decide", value_parser = parse_trigger)]
    trigger: Option<TriggerKind>,
    /// Print JSON instead of text (the --decide report, or the replay's counts).
    #[arg(long)]
    json: bool,
    /// Replay this many times faster than recorded.
    #[arg(long, default_value_t = 1.0, conflicts_with = "decide")]
    speed: f64,
    /// Deployment domain to publish on.
    #[arg(long, default_value = "default", conflicts_with = "decide")]
    domain: String,
    /// Wall instant (ns since the Unix epoch) the recorded start maps to (default: 1 s from
    /// now). Give a station the --start-at and --speed this command prints on start: the speed
    /// is --speed times the recorded pace (a `swarm up --speed S` recording is S times fast).
    #[arg(long, value_name = "NS", conflicts_with = "decide")]
    start_at: Option<u64>,
    /// Start again at the end, until Ctrl-C.
    #[arg(long = "loop", conflicts_with = "decide")]
    looping: bool,
    /// What to publish: `inputs` (robot states only) or `all` (the recorded station's
    /// messages too: decisions, requests, status, alerts, replies, commands, acks). A recording
    /// of an older build replays if this build still reads its wire versions.
    #[arg(long, default_value = "inputs", conflicts_with = "decide")]
    only: Selection,
}

/// Re-decides or replays the recording.
pub fn run(args: ReplayArgs) -> Result<(), Failure> {
    if args.decide { decide(&args) } else { replay(args) }
}

/// `--decide`: prints the report and how long it took (on stderr).
fn decide(args: &ReplayArgs) -> Result<(), Failure> {
    let overrides = Overrides { threshold: args.threshold, c2: args.c2, trigger: args.trigger };
    let started = Instant::now();
    let report = decide_recording(&args.file, &overrides)?;
    let elapsed = started.elapsed();
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, &report)?;
        writeln!(out)?;
    } else {
        write!(out, "{report}")?;
    }
    eprintln!("re-decided {} states in {:.3} s", report.states, elapsed.as_secs_f64());
    Ok(())
}

/// Live replay onto the bus of `--domain`.
fn replay(args: ReplayArgs) -> Result<(), Failure> {
    die_with_launcher()?;
    if !(args.speed.is_finite() && args.speed > 0.0 && args.speed <= 1000.0) {
        return Err(Failure::usage(format_args!("--speed {} must be in (0, 1000]", args.speed)));
    }
    let start_ns = args.start_at.unwrap_or_else(|| swarm_runtime::clock::now_ns() + 1_000_000_000);
    // A `swarm up --speed S` recording is already S times fast.
    let pace = recorded_pace(&open_recording(&args.file)?).unwrap_or(1.0);
    eprintln!(
        "replaying {} onto domain {}: give a station --start-at {start_ns} --speed {}",
        args.file.display(),
        args.domain,
        format_speed(args.speed * pace)
    );
    let opts = ReplayOptions {
        domain: args.domain,
        start_ns,
        speed: args.speed,
        looping: args.looping,
        selection: args.only,
    };
    let stats = run_replay(&args.file, &opts)?;
    let mut out = std::io::stdout().lock();
    if args.json {
        serde_json::to_writer_pretty(&mut out, &stats)?;
        writeln!(out)?;
    } else {
        writeln!(
            out,
            "published {} messages ({} not selected, {} dropped) in {} pass(es){}",
            stats.published,
            stats.skipped,
            stats.dropped,
            stats.passes,
            if stats.truncated { "; the recording was cut short" } else { "" }
        )?;
    }
    Ok(())
}

/// `speed` to 3 significant digits, without trailing zeros (`10`, `2.5`).
fn format_speed(speed: f64) -> String {
    let digits = (2 - speed.abs().log10().floor() as i32).clamp(0, 6) as usize;
    let text = format!("{speed:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        text
    }
}
