//! `swarm systemd`: writes the systemd units of one host of a deployment,
//! restarted under the manifest's `[restart]` policy.

use std::path::PathBuf;

use clap::Args;
use swarm_launcher::units::{UnitSettings, env_file, units_for};
use swarm_launcher::up::restart::RestartPolicy;
use swarm_runtime::deployment::{Deployment, RestartMode, RoleRestarts};

use crate::failure::Failure;

/// Where the env file tells the units the manifest is.
const INSTALLED_MANIFEST: &str = "/etc/swarm-hddm/hosts.toml";

/// Arguments of `swarm systemd`.
#[derive(Args)]
pub struct SystemdArgs {
    /// The deployment manifest (its `[restart]` table sets each role's policy).
    #[arg(long, value_name = "FILE")]
    deployment: PathBuf,
    /// The host of the manifest whose units to write.
    #[arg(long, value_name = "NAME")]
    host: String,
    /// Where to write the units and the env file.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Every role's restart mode, overriding the manifest's table: never, on-failure or always.
    #[arg(long, value_name = "POLICY")]
    restart: Option<RestartMode>,
    /// The most restarts of one unit within --restart-window (as `swarm up --max-restarts`).
    #[arg(long, default_value_t = 5, value_name = "N")]
    max_restarts: u32,
    /// The window --max-restarts counts in (s).
    #[arg(long, default_value_t = 60, value_name = "SECONDS")]
    restart_window: u64,
    /// The `swarm` binary on the host (an absolute path).
    #[arg(long, default_value = "/usr/local/bin/swarm", value_name = "PATH")]
    exe: String,
    /// Replace files that exist already (otherwise nothing is written).
    #[arg(long)]
    force: bool,
}

/// Writes the host's units and env file, and says how to install them.
pub fn run(args: SystemdArgs) -> Result<(), Failure> {
    let deployment = Deployment::load_hosts(&args.deployment)?;
    let Some(host) = deployment.host(&args.host) else {
        let names: Vec<&str> = deployment.hosts.iter().map(|h| h.name.as_str()).collect();
        return Err(Failure::usage(format_args!(
            "--host {}: {} has no such host (it has {})",
            args.host,
            args.deployment.display(),
            names.join(", ")
        )));
    };
    // Absolute (systemd wants it) and safe inside the station's sh -c '...'.
    if !args.exe.starts_with('/')
        || args.exe.contains(|c: char| c.is_whitespace() || "'\"$\\".contains(c))
    {
        return Err(Failure::usage(format_args!(
            "--exe {:?}: give an absolute path without spaces, quotes, `$` or `\\`",
            args.exe
        )));
    }
    if args.restart_window == 0 {
        return Err(Failure::usage("--restart-window must be > 0"));
    }
    let policy = RestartPolicy {
        modes: args.restart.map_or(deployment.restart, RoleRestarts::all),
        max_restarts: args.max_restarts,
        window: std::time::Duration::from_secs(args.restart_window),
    };
    let settings = UnitSettings { policy, exe: args.exe.clone() };
    let mut files = units_for(&deployment, host, &settings);
    files.push(env_file(host, INSTALLED_MANIFEST));
    let taken: Vec<String> = files
        .iter()
        .map(|u| args.out.join(&u.name))
        .filter(|p| p.exists())
        .map(|p| p.display().to_string())
        .collect();
    if !taken.is_empty() && !args.force {
        return Err(Failure::usage(format_args!(
            "{} exist already; pass --force to replace them",
            taken.join(", ")
        )));
    }
    std::fs::create_dir_all(&args.out)?;
    for u in &files {
        std::fs::write(args.out.join(&u.name), &u.text)?;
    }
    let units: Vec<&str> = files.iter().map(|u| u.name.as_str()).filter(|n| *n != "env").collect();
    eprintln!(
        "systemd: {} units of {} in {} ({}); install: copy them to /etc/systemd/system, the env \
         file to /etc/swarm-hddm/env (edit it), the manifest to {INSTALLED_MANIFEST}, then \
         systemctl daemon-reload",
        units.len(),
        host.name,
        args.out.display(),
        units.join(", ")
    );
    Ok(())
}
