//! `swarm eval`: the Monte-Carlo study of the triggers, written to a run
//! folder that appears complete or not at all; the table goes to stdout.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use clap::Args;
use swarm_eval::{
    Condition, Family, ReactionTime, StudyConfig, markdown_table, rules_table, run_study,
    write_outputs,
};
use swarm_sim::run_folder::Claim;

use crate::failure::Failure;
use crate::progress::Progress;

/// The trials of `--quick`: enough for every trigger to meet traps and
/// controls (about 12 traps and 10 controls at seed 0).
pub const QUICK_TRIALS: u32 = 40;

/// Arguments of `swarm eval`.
#[derive(Args)]
pub struct EvalArgs {
    /// Variant family: local-minima (the paper's trap between two
    /// obstacles, randomized), narrow-gaps (the same with the gap widened
    /// so most robots squeeze through slowly: the hard negatives),
    /// u-shaped (the same pair closed into a cup by two arms facing the
    /// robot), two-traps (a second pair on the way from the first
    /// rescue to a farther goal, the preset re-timed after each rescue) or
    /// head-on (a scripted second robot meeting the subject inside a gap
    /// one robot passes alone, or in open space; the trap is needing help).
    #[arg(long, value_parser = |s: &str| s.parse::<Family>())]
    family: Family,
    /// Number of trials, >= 1.
    #[arg(long, default_value_t = 1000, conflicts_with = "quick")]
    trials: u32,
    /// A bounded study: 40 trials of the family, every trigger,
    /// sweep and forecast check (seconds; what CI runs).
    #[arg(long)]
    quick: bool,
    /// Study seed: every trial's variant and run seed derive from it.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output folder; must not exist unless --force.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Worker threads, >= 1 (default: every core).
    #[arg(long)]
    jobs: Option<usize>,
    /// Replace DIR if it exists (only once the new study is complete).
    #[arg(long)]
    force: bool,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
    /// Gusts of this deviation per axis (m/s, 0 to 0.5) in every trial,
    /// instead of each variant's own (up to 0.01 m/s in half of them).
    #[arg(long, value_name = "M_PER_S")]
    gust_sigma: Option<f64>,
    /// The gusts' correlation time (s, with --gust-sigma).
    #[arg(long, value_name = "S", default_value_t = 1.0, requires = "gust_sigma")]
    gust_tau: f64,
    /// The station sees every position with Gaussian noise of this
    /// deviation per axis (m, 0 to 0.5; `[hddm] position_noise`).
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    position_noise: f64,
    /// The scripted operator answers each alert after a reaction time drawn
    /// per trial from a log-normal of this median (s, (0, 30]; suggested:
    /// 2); without it the operator answers on the next step, as in the paper.
    #[arg(long, value_name = "S")]
    reaction_median: Option<f64>,
    /// The deviation of the reaction time's logarithm (with
    /// --reaction-median; 0.5 puts 80% of the answers within 0.53 to 1.9
    /// times the median).
    #[arg(long, value_name = "SIGMA", default_value_t = ReactionTime::SIGMA, requires = "reaction_median")]
    reaction_sigma: f64,
    /// Obstacle rows switch off only at D + this (m, 0 to 1; `[control]
    /// avoidance_hysteresis`): removes the velocity spikes of a robot held
    /// at a trap. 0, the default, is the paper's switch at D.
    #[arg(long, value_name = "M", default_value_t = 0.0)]
    avoidance_hysteresis: f64,
}

/// Runs the study on `--jobs` threads and writes its outputs.
pub fn run(args: EvalArgs) -> Result<(), Failure> {
    let jobs =
        args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from));
    if args.trials == 0 {
        return Err(Failure::usage("--trials must be at least 1"));
    }
    if jobs == 0 {
        return Err(Failure::usage("--jobs must be at least 1"));
    }
    let trials = if args.quick { QUICK_TRIALS } else { args.trials };
    let condition = Condition {
        gust_sigma: args.gust_sigma,
        gust_tau: args.gust_tau,
        position_noise: args.position_noise,
        reaction: args.reaction_median.map_or(ReactionTime::Instant, |median_s| {
            ReactionTime::LogNormal { median_s, sigma: args.reaction_sigma }
        }),
        avoidance_hysteresis: args.avoidance_hysteresis,
    };
    if let Some(problem) = condition.problem() {
        return Err(Failure::usage(problem));
    }
    let config = StudyConfig { family: args.family, trials, seed: args.seed, jobs, condition };
    // Any failure to claim --out is about the folder the user named.
    let claim = Claim::new(&args.out, args.force).map_err(Failure::bad_input)?;
    let started = Instant::now();
    let mut progress = Progress::new("eval");
    let study = run_study(&config, &mut |f| progress.report(f))?;
    progress.note("writing plots and tables");
    write_outputs(claim.partial(), &study, !args.no_plots)?;
    let dir = claim.commit()?;
    progress.done();
    eprintln!(
        "{}: {} trials on {} threads, {:.1} s wall",
        dir.display(),
        config.trials,
        jobs,
        started.elapsed().as_secs_f64()
    );
    let mut out = std::io::stdout().lock();
    write!(out, "{}{}", markdown_table(&study.report, &study.sweeps), rules_table(&study.rules))?;
    Ok(())
}
