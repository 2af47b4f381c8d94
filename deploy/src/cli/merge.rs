//! `swarm merge`: one run folder from the run folders a sharded station's
//! hosts wrote.

use std::path::PathBuf;

use clap::Args;
use swarm_launcher::merge::{ShardFolder, merge_shards};
use swarm_runtime::deployment::Deployment;

use crate::failure::Failure;

/// Arguments of `swarm merge`.
#[derive(Args)]
#[command(after_long_help = "Example, after `swarm up SCENARIO --deployment \
    deploy/hosts/demo-shards.toml --host hostA --out runs/hostA` on hostA and `... --host hostC \
    --out runs/hostC` on hostC, with both folders copied to one machine:\n  \
    swarm merge --deployment deploy/hosts/demo-shards.toml --out runs/merged \
    west=runs/hostA east=runs/hostC")]
pub struct MergeArgs {
    /// The deployment manifest the shards ran (its `[[shards]]`).
    #[arg(long, value_name = "FILE")]
    deployment: PathBuf,
    /// The merged run folder to create; it must not exist unless --force, nor overlap a shard's
    /// folder.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Replace DIR if it exists (only once the merged folder is complete).
    #[arg(long)]
    force: bool,
    /// Each shard's run folder: its name in the manifest, `=`, the `--out` of its host's
    /// `swarm up` (if that run was never committed, DIR.partial is read). Every shard once.
    #[arg(value_name = "SHARD=DIR", required = true, value_parser = parse_shard_folder)]
    shards: Vec<ShardFolder>,
}

/// `SHARD=DIR`: a shard's name and its run folder.
fn parse_shard_folder(s: &str) -> Result<ShardFolder, String> {
    match s.split_once('=') {
        Some((shard, dir)) if !shard.is_empty() && !dir.is_empty() => {
            Ok(ShardFolder { shard: shard.to_owned(), dir: dir.into() })
        }
        _ => Err(format!("`{s}`: give a shard's run folder as SHARD=DIR, e.g. west=runs/hostA")),
    }
}

/// Merges the shards' folders; fails (after writing the merged folder) if
/// some robot has no results in any of them.
pub fn run(args: MergeArgs) -> Result<(), Failure> {
    let deployment = Deployment::load_hosts(&args.deployment)?;
    let merged = merge_shards(&deployment, &args.shards, &args.out, args.force)?;
    for (shard, why) in &merged.incomplete_shards {
        eprintln!("swarm merge: shard {shard} is incomplete: {why}");
    }
    if !merged.missing_robots.is_empty() {
        return Err(Failure::from(anyhow::anyhow!(
            "{} written, but robots {:?} have results in no shard's summary",
            merged.dir.display(),
            merged.missing_robots
        )));
    }
    eprintln!("swarm merge: {} shards merged into {}", args.shards.len(), merged.dir.display());
    Ok(())
}
