//! The run's `summary.json` from what only the launcher knows: the
//! processes and how they ended, what the agents published (their
//! statistics files), the agent-to-agent latency merged over all agents,
//! and the bridges' counters. With the station on this host the station's
//! summary is completed; without it this host writes a summary of its own.

use std::fs;
use std::path::Path;

use serde_json::Value;
use swarm_runtime::json::write_json;
use swarm_runtime::latency::{LatencyHistogram, LatencySummary};

use super::children::{Proc, ProcessEntry};
use super::error::UpError;
use super::plan::Plan;

/// Adds the processes, agents, overruns and bridges to the station's
/// summary; with every robot on this host also what they sent, the gaps
/// (published but never accepted by the station) and the agent-to-agent
/// latency.
pub(super) fn complete(plan: &Plan, procs: &[Proc]) -> Result<(), UpError> {
    let path = plan.partial.join("summary.json");
    let mut summary: Value = serde_json::from_str(&fs::read_to_string(&path)?)
        .map_err(|e| std::io::Error::other(format!("{}: {e}", path.display())))?;
    let agents = AgentStats::read(&plan.logs, &plan.robots);
    if plan.robots.len() == plan.scenario.robot_count() {
        let messages = &mut summary["messages"];
        let received = messages["received"].as_u64().unwrap_or(0);
        messages["sent"] = agents.published.into();
        messages["gaps"] = agents.published.saturating_sub(received).into();
        summary["latency"]["agent_to_agent"] =
            serde_json::to_value(LatencySummary::of(&agents.agent_to_agent)).expect("serializable");
    }
    summary["processes"] = serde_json::to_value(entries(procs)).expect("serializable");
    summary["agents"] = Value::Array(agents.entries);
    summary["overruns"] = agents.overruns.into();
    summary["bridges"] = Value::Array(bridge_stats(&plan.logs));
    if plan.records() {
        summary["recording"] = recording(plan, procs);
    }
    write_json(&path, &summary)?;
    Ok(())
}

/// The summary of a host without the station: its processes, agents and
/// bridge.
pub(super) fn of_host(plan: &Plan, procs: &[Proc]) -> Result<(), UpError> {
    let agents = AgentStats::read(&plan.logs, &plan.robots);
    let summary = serde_json::json!({
        "schema_version": swarm_sim::summary::SCHEMA_VERSION,
        "mode": "up-host",
        "host": plan.opts.multi_host.as_ref().map(|m| m.host.clone()),
        "processes": entries(procs),
        "agents": agents.entries,
        "published": agents.published,
        "overruns": agents.overruns,
        "bridges": bridge_stats(&plan.logs),
    });
    write_json(&plan.partial.join("summary.json"), &summary)?;
    Ok(())
}

/// What the recorder wrote (`logs/recorder.json`: path, messages, bytes,
/// per topic, gaps), with the path relative to the run folder; if it wrote
/// nothing (it died), the file it left and how the recorder ended.
fn recording(plan: &Plan, procs: &[Proc]) -> Value {
    let stats = plan.logs.join("recorder.json");
    match fs::read_to_string(&stats).ok().and_then(|s| serde_json::from_str::<Value>(&s).ok()) {
        Some(mut v) => {
            // The recorder wrote into DIR.partial, which becomes DIR: name
            // the files relative to the run folder.
            v["path"] = "run.mcap".into();
            if let Some(files) = v["files"].as_array_mut() {
                for f in files {
                    let name = f.as_str().map(|p| relative_to(p, &plan.partial));
                    *f = name.into();
                }
            }
            v
        }
        None => {
            let exit = procs
                .iter()
                .find(|p| p.entry.role == "recorder")
                .and_then(|p| p.entry.exit.clone());
            tracing::warn!(?exit, "the recorder wrote no statistics (did it die?)");
            serde_json::json!({
                "path": "run.mcap",
                "complete": false,
                "recorder_exit": exit,
            })
        }
    }
}

/// `path` relative to `folder` if it lies inside it.
fn relative_to(path: &str, folder: &Path) -> String {
    Path::new(path)
        .strip_prefix(folder)
        .map_or_else(|_| path.to_owned(), |p| p.display().to_string())
}

fn entries(procs: &[Proc]) -> Vec<&ProcessEntry> {
    procs.iter().map(|p| &p.entry).collect()
}

/// Every `bridge-*.json` in `stats`, as written.
fn bridge_stats(stats: &Path) -> Vec<Value> {
    fs::read_dir(stats)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| {
            let name = e.file_name().to_string_lossy().to_string();
            name.starts_with("bridge-") && name.ends_with(".json")
        })
        .filter_map(|e| {
            fs::read_to_string(e.path()).ok().and_then(|s| serde_json::from_str(&s).ok())
        })
        .collect()
}

/// What the agents' statistics files say, summed over the robots.
struct AgentStats {
    /// Each agent's file, as written.
    entries: Vec<Value>,
    /// States published.
    published: u64,
    /// Ticks that overran their period.
    overruns: u64,
    /// Agent-to-agent latency of all agents (their `.hgrm` files).
    agent_to_agent: LatencyHistogram,
}

impl AgentStats {
    /// Reads `agent-ID.json` and `agent-ID.hgrm` of every robot in
    /// `stats`; an agent that wrote none (it died) is warned about and left
    /// out.
    fn read(stats: &Path, robots: &[u32]) -> Self {
        let mut all = Self {
            entries: Vec::new(),
            published: 0,
            overruns: 0,
            agent_to_agent: LatencyHistogram::new(),
        };
        for &id in robots {
            let file = stats.join(format!("agent-{id}.json"));
            match fs::read_to_string(&file)
                .ok()
                .and_then(|s| serde_json::from_str::<Value>(&s).ok())
            {
                Some(v) => {
                    all.published += v["published"].as_u64().unwrap_or(0);
                    all.overruns += v["overruns"].as_u64().unwrap_or(0);
                    all.entries.push(v);
                }
                None => tracing::warn!(robot = id, "agent wrote no statistics (did it die?)"),
            }
            if let Ok(h) = LatencyHistogram::read(&file.with_extension("hgrm")) {
                all.agent_to_agent.merge(&h);
            }
        }
        all
    }
}
