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

use crate::roles::checkpoint::{self, CheckpointFile};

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
    let all_here = plan.robots.len() == plan.scenario.robot_count();
    let mut sequence_gaps = 0;
    for r in summary["robots"].as_array_mut().into_iter().flatten() {
        let id = r["id"].as_u64().unwrap_or(0);
        let m = &mut r["messages"];
        let (received, gaps) = (count(&m["received"]), count(&m["gaps"]));
        sequence_gaps += gaps;
        if let Some(&(_, sent)) = agents.sent.iter().find(|(robot, _)| u64::from(*robot) == id) {
            m["sent"] = sent.into();
            m["lost"] = sent.saturating_sub(received).into();
            m["unseen_after_last"] = sent.saturating_sub(received + gaps).into();
        }
    }
    if all_here {
        // Sent is the agents' own count; gaps are the station's sequence
        // gaps; what was sent after a robot's last accepted sample (a robot
        // that died, the run's end) is counted apart, never inferred.
        let messages = &mut summary["messages"];
        let received = count(&messages["received"]);
        messages["sent"] = agents.published.into();
        messages["sent_source"] = "agents".into();
        messages["gaps"] = sequence_gaps.into();
        messages["lost"] = agents.published.saturating_sub(received).into();
        messages["unseen_after_last"] =
            agents.published.saturating_sub(received + sequence_gaps).into();
        summary["latency"]["agent_to_agent"] =
            serde_json::to_value(LatencySummary::of(&agents.agent_to_agent)).expect("serializable");
    }
    add_processes(&mut summary, plan, procs, agents);
    if plan.records() {
        summary["recording"] = recording(plan, procs);
    }
    write_json(&path, &summary)?;
    Ok(())
}

/// The summary of a host without the station: its processes, agents and
/// bridge.
pub(super) fn of_host(plan: &Plan, procs: &[Proc]) -> Result<(), UpError> {
    let mut summary = serde_json::json!({
        "schema_version": swarm_sim::summary::SCHEMA_VERSION,
        "mode": "up-host",
        "host": plan.opts.multi_host.as_ref().map(|m| m.host.clone()),
    });
    add_launcher_view(&mut summary, plan, procs);
    write_json(&plan.partial.join("summary.json"), &summary)?;
    Ok(())
}

/// The summary of a run whose station ended without finishing it (it died
/// beyond its restart policy, or the run ran out of time): what the
/// launcher knows, written into the partial folder so that how the run
/// ended is on record (`complete: false`, `station_end`). Returns its path.
pub(super) fn of_failed_station(
    plan: &Plan,
    procs: &[Proc],
    station_end: &str,
) -> Result<std::path::PathBuf, UpError> {
    let path = plan.partial.join("summary.json");
    let mut summary = serde_json::json!({
        "schema_version": swarm_sim::summary::SCHEMA_VERSION,
        "mode": "up",
        "complete": false,
        "station_end": station_end,
    });
    add_launcher_view(&mut summary, plan, procs);
    write_json(&path, &summary)?;
    Ok(path)
}

/// What only the launcher knows, for a summary the station did not write:
/// what every summary gets from it ([`add_processes`]), and what the agents
/// published, in all and per robot (from its statistics or, if it wrote
/// none because it was stopped or killed, its checkpoint).
fn add_launcher_view(summary: &mut Value, plan: &Plan, procs: &[Proc]) {
    let agents = AgentStats::read(&plan.logs, &plan.robots);
    summary["published"] = agents.published.into();
    summary["sent"] = agents
        .sent
        .iter()
        .map(|&(robot, sent)| serde_json::json!({ "robot": robot, "sent": sent }))
        .collect::<Vec<_>>()
        .into();
    add_processes(summary, plan, procs, agents);
}

/// What every summary gets from the launcher: the processes and how they
/// ended, the failures and restarts, the agents' statistics and overruns,
/// the bridges' counters.
fn add_processes(summary: &mut Value, plan: &Plan, procs: &[Proc], agents: AgentStats) {
    summary["processes"] = serde_json::to_value(entries(procs)).expect("serializable");
    summary["failures"] = failures(procs).into();
    summary["restarts"] = restarts(procs).into();
    summary["agents"] = Value::Array(agents.entries);
    summary["overruns"] = agents.overruns.into();
    summary["bridges"] = Value::Array(bridge_stats(&plan.logs));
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

/// Each process that died before its job was done: `agent (robot 2, pid
/// N): signal 9`.
/// A bridge's entry also gives the last error of its log (the endpoint it
/// could not listen on or connect to).
pub(super) fn failures(procs: &[Proc]) -> Vec<String> {
    let died = procs.iter().filter(|p| p.entry.unexpected);
    died.map(|p| {
        let how = format!("{}: {}", p.label(), p.entry.exit.as_deref().unwrap_or("?"));
        match p.entry.role {
            "bridge" => format!("{how} ({})", super::children::last_error_line(&p.log)),
            _ => how,
        }
    })
    .collect()
}

/// Each restart: `agent (robot 2): signal 9 at 5.01 s, started again after 0.5 s`.
fn restarts(procs: &[Proc]) -> Vec<String> {
    let each = procs.iter().flat_map(|p| p.entry.restarts.iter().map(move |r| (p, r)));
    each.map(|(p, r)| {
        let who = p.entry.robots().map_or(p.entry.role.to_owned(), |r| {
            format!("{} ({})", p.entry.role, super::children::robots_named(r))
        });
        format!("{who}: {} at {:.2} s, started again after {} s", r.exit, r.at, r.after)
    })
    .collect()
}

fn count(v: &Value) -> u64 {
    v.as_u64().unwrap_or(0)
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
    /// States published per robot: its statistics file's count, or for
    /// an agent that died, its SIGKILL-proof checkpoint's.
    sent: Vec<(u32, u64)>,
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
            sent: Vec::new(),
            overruns: 0,
            agent_to_agent: LatencyHistogram::new(),
        };
        for &id in robots {
            let file = stats.join(format!("agent-{id}.json"));
            let written =
                fs::read_to_string(&file).ok().and_then(|s| serde_json::from_str::<Value>(&s).ok());
            let sent = match written {
                Some(v) => {
                    all.overruns += v["overruns"].as_u64().unwrap_or(0);
                    let sent = v["published"].as_u64().unwrap_or(0);
                    all.entries.push(v);
                    Some(sent)
                }
                None => {
                    let counted =
                        CheckpointFile::read(&checkpoint::path_beside(&file)).map(|c| c.sent);
                    tracing::warn!(robot = id, ?counted, "agent wrote no statistics (it died)");
                    counted
                }
            };
            if let Some(sent) = sent {
                all.published += sent;
                all.sent.push((id, sent));
            }
            if let Ok(h) = LatencyHistogram::read(&file.with_extension("hgrm")) {
                all.agent_to_agent.merge(&h);
            }
        }
        all
    }
}
