//! `swarm threshold`: the Bayes-risk-optimal HDDM threshold of a
//! drift-diffusion model, printed as a table or as JSON on stdout.

use std::io::Write;

use clap::Args;
use swarm_station::threshold::ThresholdDesign;

use crate::failure::Failure;

/// Arguments of `swarm threshold`.
#[derive(Args)]
pub struct ThresholdArgs {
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

/// Solves the design and prints it; nothing on stdout when it has no optimum.
pub fn run(args: ThresholdArgs) -> Result<(), Failure> {
    let design = ThresholdDesign {
        drift: args.drift,
        sigma: args.sigma,
        c1: args.c1,
        c2: args.c2,
        p0: args.p0,
    };
    let solution = design.solve()?;
    let mut out = std::io::stdout().lock();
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
