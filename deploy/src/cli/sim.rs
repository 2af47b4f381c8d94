//! `swarm sim`: one scenario in one deterministic process, written to a run
//! folder that appears complete or not at all.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use clap::Args;
use swarm_recording::{Recording, RecordingOptions};
use swarm_sim::lockstep::{SimConfig, simulate};
use swarm_sim::recorded::{WithRecording, run_metadata};
use swarm_sim::run_folder::{Claim, RunFolder};
use swarm_sim::summary::Summary;
use swarm_station::TriggerKind;

use crate::cli::args::{load_scenario, parse_trigger};
use crate::failure::Failure;
use crate::progress::Progress;

/// Arguments of `swarm sim`.
#[derive(Args)]
pub struct SimArgs {
    /// Scenario file (TOML), e.g. deploy/scenarios/paper.toml.
    scenario: PathBuf,
    /// Output folder; must not exist unless --force.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Run seed for wind and decision noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rule that raises intervention requests: hddm, baseline, cusum-lag ([cusum]), or none (never ask).
    #[arg(long, default_value = "hddm", value_parser = parse_trigger)]
    trigger: TriggerKind,
    /// Replace DIR (and a leftover DIR.partial) if it exists; the old DIR goes only once the new run is complete.
    #[arg(long)]
    force: bool,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Do not write run.mcap (the recording of every topic, sim time as log time).
    #[arg(long)]
    no_record: bool,
}

/// Runs the scenario, writes the run folder and prints a summary on stderr.
pub fn run(args: SimArgs) -> Result<(), Failure> {
    let scenario = Arc::new(load_scenario(&args.scenario)?);
    let config = SimConfig { seed: args.seed, trigger: args.trigger };
    // Any failure to claim --out is about the folder the user named.
    let claim = Claim::new(&args.out, args.force).map_err(Failure::bad_input)?;
    let mut folder = RunFolder::open(claim.partial())?;
    let started = Instant::now();
    let mut progress = Progress::new("sim");
    let left = || format!("run left in {}", claim.partial().display());
    let (outcome, recording) = if args.no_record {
        let outcome = simulate(scenario.clone(), config, &mut folder, &mut |f| progress.report(f))
            .with_context(left)?;
        (outcome, None)
    } else {
        let toml = std::fs::read_to_string(&args.scenario)?;
        let metadata = run_metadata(&scenario, toml, config.seed, config.trigger, "sim", 0)?;
        let path = claim.partial().join("run.mcap");
        let recording = Recording::create(&path, &scenario, metadata, RecordingOptions::default())?;
        let mut recorder = WithRecording::new(&mut folder, recording);
        let outcome =
            simulate(scenario.clone(), config, &mut recorder, &mut |f| progress.report(f))
                .with_context(left)?;
        (outcome, Some(recorder.finish(claim.partial())?))
    };
    progress.note("writing plots and summary");
    let mut summary = Summary::new(&scenario, "sim", config, &outcome);
    summary.recording = recording;
    folder.write_outputs(&scenario, &summary, &outcome.episode_spans(), !args.no_plots)?;
    let dir = claim.commit()?;
    progress.done();
    eprintln!(
        "{}: {} robots, {} steps, trigger {}, threshold {:.4} m, {:.2} s wall",
        dir.display(),
        scenario.robot_count(),
        scenario.steps(),
        config.trigger,
        outcome.threshold.threshold,
        started.elapsed().as_secs_f64()
    );
    for r in &summary.robots {
        let episodes: Vec<String> = r
            .episodes
            .iter()
            .map(|e| format!("on {:.2} s, off {}", e.on, fmt_time(e.off)))
            .collect();
        eprintln!(
            "  robot {}: goal {}, max Z {:.3} m, min obstacle distance {}, episodes [{}]",
            r.id,
            fmt_time(r.goal_reached_at),
            r.max_decision_info,
            r.min_obstacle_distance.map_or_else(|| "-".to_string(), |d| format!("{d:.3} m")),
            episodes.join("; ")
        );
    }
    Ok(())
}

fn fmt_time(t: Option<f64>) -> String {
    t.map_or_else(|| "never".to_string(), |t| format!("{t:.2} s"))
}
