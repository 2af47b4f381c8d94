//! `swarm inspect`: what a recording holds (duration, channels, counts,
//! rates, sizes, the run's metadata), as text or JSON.

use std::io::Write;
use std::path::PathBuf;

use clap::Args;

use crate::failure::Failure;

/// Arguments of `swarm inspect`.
#[derive(Args)]
#[command(after_long_help = "Show what an MCAP recording of swarm holds: the run's metadata \
    (scenario, seed, trigger, wire versions, threshold design), its duration, and per \
    channel the schema, message count, rate and bytes. A recording cut short (recorder \
    killed) is read up to its last complete chunk and marked truncated. A file that is not \
    MCAP, or an MCAP file of another program, exits with 2 and the reason.\n\n\
    Example: swarm inspect runs/paper/run.mcap --json\n\
    Record one with `swarm record` (or `swarm up`, `swarm sim`); play it back with `swarm replay`.")]
pub struct InspectArgs {
    /// The recording (MCAP file).
    file: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    json: bool,
}

/// Prints what the recording holds.
pub fn run(args: InspectArgs) -> Result<(), Failure> {
    let inspection = swarm_recording::inspect::inspect(&args.file)?;
    let text = if args.json {
        format!("{}\n", serde_json::to_string_pretty(&inspection)?)
    } else {
        inspection.to_string()
    };
    // A reader that stops early (`| head`) is no failure of ours.
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e.into()),
        _ => Ok(()),
    }
}
