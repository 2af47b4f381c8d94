//! `swarm`: the one binary of swarm-hddm. It parses arguments, hands each
//! subcommand to its module in [`cli`], and turns the outcome into the exit
//! code; everything testable lives in the libraries.
//!
//! Exit codes: 0 success; 1 the command ran and failed (e.g. no interior
//! optimum, a write error); 2 bad input (arguments, scenario file); 130
//! stopped by SIGINT or SIGTERM.

mod cli;
mod failure;
mod progress;

use std::process::ExitCode;

use clap::Parser;
use tracing_subscriber::Layer as _;
use tracing_subscriber::layer::SubscriberExt as _;
use tracing_subscriber::util::SubscriberInitExt as _;

use crate::cli::Command;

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

fn main() -> ExitCode {
    let cli = Cli::parse();
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"));
    tracing_subscriber::registry()
        .with(tracing_subscriber::fmt::layer().with_writer(std::io::stderr).with_filter(filter))
        .with(swarm_bridge::acl_audit::layer())
        .init();
    let result = match cli.command {
        Command::Sim(args) => cli::sim::run(args),
        Command::Threshold(args) => cli::threshold::run(args),
        Command::Up(args) => cli::up::run(args),
        Command::Agent(args) => cli::agent::run(args),
        Command::Station(args) => cli::station::run(args),
        Command::Operator(args) => cli::operator::run(args),
        Command::Console(args) => cli::console::run(args),
        Command::Bridge(args) => cli::bridge::run(args),
        Command::Certs(args) => cli::certs::run(args),
        Command::Record(args) => cli::record::run(args),
        Command::Replay(args) => cli::replay::run(args),
        Command::Inspect(args) => cli::inspect::run(args),
        Command::Merge(args) => cli::merge::run(args),
        Command::Topic(cmd) => cli::topic::run(cmd),
        Command::Clean(args) => cli::clean::run(args),
        Command::Systemd(args) => cli::systemd::run(args),
        Command::Status(args) => cli::status::run(args),
        Command::Bench(cmd) => cli::bench::run(cmd),
        Command::Eval(args) => cli::eval::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(failure) => {
            eprintln!("error: {}", failure.message());
            ExitCode::from(failure.exit_code())
        }
    }
}
