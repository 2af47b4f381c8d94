//! `swarm`: the one binary of swarm-hddm. It parses arguments and calls the
//! libraries; everything testable lives there.
//!
//! Exit codes: 0 success; 1 the command ran and failed (e.g. no interior
//! optimum, a write error); 2 bad input (arguments, scenario file).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use swarm_deploy::run_folder::RunFolder;
use swarm_deploy::sim::{SimConfig, simulate};
use swarm_deploy::summary::Summary;
use swarm_runtime::Scenario;
use swarm_station::TriggerKind;
use swarm_station::threshold::{ThresholdDesign, ThresholdError};

#[derive(Parser)]
#[command(
    name = "swarm",
    version,
    about = "Multi-robot runtime with human-in-the-loop intervention (HDDM + NSBC)",
    long_about = "swarm-hddm: robots run null-space-based behavioural control, a station watches \
                  each robot's position error with a human drift-diffusion model and asks a \
                  person for help when the evidence crosses a Bayes-risk-optimal threshold.\n\n\
                  Start with:  swarm sim deploy/scenarios/paper.toml --out runs/paper\n\
                  Logging: set RUST_LOG (e.g. RUST_LOG=debug)."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a scenario in one deterministic process (all robots, station and operator in lockstep).
    #[command(long_about = "Run a scenario in one process, every robot, the station and the \
        scripted operator stepping in lockstep. Deterministic for a seed: the oracle for \
        multi-process runs.\n\nWrites DIR.partial/ while running and renames it to DIR when \
        done: summary.json, trajectory.csv, events.csv and the plots trajectories.png, \
        obstacle_distances.png, decision_info.png, intervention.png.\n\n\
        Example: swarm sim deploy/scenarios/paper.toml --out runs/paper --trigger baseline")]
    Sim(SimArgs),
    /// Compute the Bayes-risk-optimal HDDM threshold (eq. 14-17).
    #[command(long_about = "Compute the HDDM threshold that minimises the Bayes risk \
        B = c1 DT + c2 ER of a drift-diffusion model with drift V (the initial velocity error \
        v~0), noise S and start point P (the initial position error p~0). With P > 0 the \
        wanted threshold is B's interior local minimum; if B has none the command says so \
        and exits with 1.\n\nExample (the paper scenario's 3.00 m): \
        swarm threshold --drift 1 --sigma 1.2 --c1 1 --c2 60 --p0 0.1")]
    Threshold(ThresholdArgs),
}

#[derive(Args)]
struct SimArgs {
    /// Scenario file (TOML), e.g. deploy/scenarios/paper.toml.
    scenario: PathBuf,
    /// Output folder; must not exist unless --force.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Run seed for wind and decision noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Rule that raises intervention requests: hddm, baseline, or none (never ask).
    #[arg(long, default_value = "hddm", value_parser = parse_trigger)]
    trigger: TriggerKind,
    /// Replace DIR (and a leftover DIR.partial) if it exists; the old DIR goes only once the new run is complete.
    #[arg(long)]
    force: bool,
    /// Skip the PNG plots.
    #[arg(long)]
    no_plots: bool,
}

#[derive(Args)]
struct ThresholdArgs {
    /// Drift: the initial velocity error v~0 (m/s), > 0.
    #[arg(long, value_name = "V")]
    drift: f64,
    /// Noise sigma of the DDM (m/sqrt(s)), > 0.
    #[arg(long, value_name = "S")]
    sigma: f64,
    /// Cost weight of decision time, > 0.
    #[arg(long, value_name = "X")]
    c1: f64,
    /// Cost weight of errors, > 0.
    #[arg(long, value_name = "Y")]
    c2: f64,
    /// Start point: the initial position error p~0 (m), >= 0.
    #[arg(long, value_name = "P", default_value_t = 0.0)]
    p0: f64,
    /// Print {"threshold", "error_rate", "decision_time", "bayes_risk"} as JSON.
    #[arg(long)]
    json: bool,
}

fn parse_trigger(s: &str) -> Result<TriggerKind, String> {
    s.parse()
}

/// An error with the exit code it deserves.
struct Failure {
    code: u8,
    error: anyhow::Error,
}

impl<E: Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Self {
            code: 1,
            error: e.into(),
        }
    }
}

fn bad_input(error: impl Into<anyhow::Error>) -> Failure {
    Failure {
        code: 2,
        error: error.into(),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    let result = match cli.command {
        Command::Sim(args) => run_sim(args),
        Command::Threshold(args) => run_threshold(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => {
            eprintln!("error: {:#}", f.error);
            ExitCode::from(f.code)
        }
    }
}

fn run_sim(args: SimArgs) -> Result<(), Failure> {
    let scenario = Arc::new(Scenario::load(&args.scenario).map_err(bad_input)?);
    let config = SimConfig {
        seed: args.seed,
        trigger: args.trigger,
    };
    let mut folder = RunFolder::create(&args.out, args.force).map_err(bad_input)?;
    let started = Instant::now();
    let mut progress = Progress::new("sim");
    let outcome = simulate(scenario.clone(), config, &mut folder, &mut |f| progress.report(f))
        .with_context(|| format!("run left in {}", folder.partial_dir().display()))?;
    progress.note("writing plots and summary");
    let summary = Summary::of_sim(&scenario, config, &outcome);
    let dir = folder.finish(&scenario, &summary, &outcome.episode_spans(), !args.no_plots)?;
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
            "  robot {}: goal {}, max Z {:.3} m, min obstacle distance {:.3} m, episodes [{}]",
            r.id,
            fmt_time(r.goal_reached_at),
            r.max_decision_info,
            r.min_obstacle_distance,
            episodes.join("; ")
        );
    }
    Ok(())
}

fn fmt_time(t: Option<f64>) -> String {
    t.map_or_else(|| "never".to_string(), |t| format!("{t:.2} s"))
}

fn run_threshold(args: ThresholdArgs) -> Result<(), Failure> {
    let design = ThresholdDesign {
        drift: args.drift,
        sigma: args.sigma,
        c1: args.c1,
        c2: args.c2,
        p0: args.p0,
    };
    let solution = design.solve().map_err(|e| match e {
        ThresholdError::InvalidParameter { .. } => bad_input(e),
        ThresholdError::NoInteriorOptimum { .. } => Failure::from(e),
    })?;
    let mut out = std::io::stdout().lock();
    use std::io::Write;
    if args.json {
        serde_json::to_writer(&mut out, &solution)?;
        writeln!(out)?;
    } else {
        writeln!(out, "threshold      {:.6} m", solution.threshold)?;
        writeln!(out, "error rate     {:.6e}", solution.error_rate)?;
        writeln!(out, "decision time  {:.6} s", solution.decision_time)?;
        writeln!(out, "Bayes risk     {:.6}", solution.bayes_risk)?;
    }
    Ok(())
}

/// A progress line on stderr for runs longer than a second.
struct Progress {
    label: &'static str,
    started: Instant,
    last: Option<Instant>,
    tty: bool,
}

impl Progress {
    fn new(label: &'static str) -> Self {
        Self {
            label,
            started: Instant::now(),
            last: None,
            tty: std::io::stderr().is_terminal(),
        }
    }

    fn report(&mut self, fraction: f64) {
        let now = Instant::now();
        if now - self.started < Duration::from_secs(1)
            || self.last.is_some_and(|l| now - l < Duration::from_millis(if self.tty { 200 } else { 2000 }))
        {
            return;
        }
        self.last = Some(now);
        let line = format!("{}: {:5.1}% ({:.1} s)", self.label, fraction * 100.0, (now - self.started).as_secs_f64());
        if self.tty {
            eprint!("\r{line}");
        } else {
            eprintln!("{line}");
        }
    }

    fn note(&mut self, what: &str) {
        if self.started.elapsed() >= Duration::from_secs(1) {
            self.last = Some(Instant::now());
            if self.tty {
                eprint!("\r{}: {what}...          ", self.label);
            } else {
                eprintln!("{}: {what}...", self.label);
            }
        }
    }

    fn done(&self) {
        if self.tty && self.last.is_some() {
            eprintln!();
        }
    }
}
