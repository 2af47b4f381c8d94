//! `swarm station`: the data-processing station as its own process.
//!
//! It sleeps on the station wake event (agents notify after each publish),
//! drains every robot's state subscriber, feeds the samples to the same
//! [`RunObserver`] the lockstep simulator uses (so decisions depend only on
//! the samples' sim time), publishes requests (waking the operator) and a
//! status stream, and writes the run folder's CSVs, plots and summary.
//! A robot silent for longer than its deadline is reported lost, and back
//! when its samples return. The run ends when every robot's last sample has
//! arrived, or at the horizon plus a grace period.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use hdrhistogram::Histogram;
use swarm_runtime::Scenario;
use swarm_runtime::bus::Bus;
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::msg::{
    AckOutcome, CommandAck, Header, InterventionRequest, RequestAction, RobotState, StationStatus,
};
use swarm_runtime::topic::Topic;
use swarm_station::{Station, TriggerKind};

use super::{RoleError, bus_config};
use swarm_sim::lockstep::{CommandCounts, EventRow, Recorder, SimConfig};
use swarm_sim::observe::RunObserver;
use swarm_sim::run_folder::RunFolder;
use swarm_sim::summary::{Latency, LatencySummary, Summary};
use swarm_sim::trace::TraceRow;

/// How to run the station.
#[derive(Debug, Clone)]
pub struct StationOptions {
    /// Deployment domain.
    pub domain: String,
    /// Common start instant (ns since the epoch).
    pub start_ns: u64,
    /// Real-time speed-up.
    pub speed: f64,
    /// Run seed (decision noise).
    pub seed: u64,
    /// Rule that raises requests.
    pub trigger: TriggerKind,
    /// The claimed `DIR.partial/` to write into.
    pub partial: PathBuf,
    /// Write the plots.
    pub plots: bool,
    /// A robot silent this long (wall) is reported lost.
    pub lost_after: Duration,
}

#[derive(Debug, Clone, Copy)]
struct Liveness {
    last_wall_ns: u64,
    last_t: f64,
    lost: bool,
}

/// Runs the station until the run ends; writes the outputs into `opts.partial`.
pub fn run_station(scenario: Arc<Scenario>, opts: &StationOptions) -> Result<(), RoleError> {
    let n = scenario.robot_count() as u32;
    let bus = Bus::open(&bus_config(&scenario, &opts.domain), "station")?;
    let state_subs = (1..=n)
        .map(|id| bus.subscriber::<RobotState>(&Topic::RobotState(id)))
        .collect::<Result<Vec<_>, _>>()?;
    let ack_subs = (1..=n)
        .map(|id| bus.subscriber::<CommandAck>(&Topic::CommandAck(id)))
        .collect::<Result<Vec<_>, _>>()?;
    let wake = bus.listener(&Topic::StationWake)?;
    let request_pub = bus.publisher::<InterventionRequest>(&Topic::Request)?;
    let wake_operator = bus.notifier(&Topic::OperatorWake)?;
    let status_pub = bus.publisher::<StationStatus>(&Topic::Status)?;

    let config = SimConfig { seed: opts.seed, trigger: opts.trigger };
    let station = Station::new(&scenario, opts.trigger, opts.seed).map_err(|e| {
        RoleError::BadInput(format!("the scenario's [hddm] parameters give no threshold: {e}"))
    })?;
    let mut observer = RunObserver::new(&scenario, station);
    let mut folder = RunFolder::open(&opts.partial)?;
    let clock = SimClock::new(opts.start_ns, scenario.dt, opts.speed);
    let last_t = (scenario.steps() - 1) as f64 * scenario.dt;
    let end_ns = clock.wall_ns(scenario.horizon) + 2_000_000_000;

    let mut live =
        vec![Liveness { last_wall_ns: opts.start_ns, last_t: f64::NAN, lost: false }; n as usize];
    let mut to_station = Histogram::<u64>::new_with_bounds(1, 60_000_000, 3).expect("valid bounds");
    let mut command = Histogram::<u64>::new_with_bounds(1, 60_000_000, 3).expect("valid bounds");
    let mut counts = CommandCounts::default();
    let mut rows: Vec<TraceRow> = Vec::with_capacity(4 * n as usize);
    let mut events: Vec<EventRow> = Vec::new();
    let mut requests: Vec<InterventionRequest> = Vec::new();
    let mut samples: Vec<(u64, RobotState)> = Vec::with_capacity(16);
    let mut status_seq = 0u64;
    let mut next_status_ns = 0u64;
    tracing::info!(
        robots = n,
        threshold = observer.station().threshold().threshold,
        "station ready"
    );

    loop {
        wake.wait(Duration::from_millis(20))?;
        if bus.terminated() {
            folder.flush()?;
            return Err(RoleError::Terminated);
        }
        rows.clear();
        events.clear();
        requests.clear();
        let now = now_ns();
        for (i, sub) in state_subs.iter().enumerate() {
            samples.clear();
            sub.drain(|s| samples.push((now_ns(), *s)))?;
            for (arrived, s) in &samples {
                if s.header.sent_ns > 0 {
                    let _ =
                        to_station.record((arrived.saturating_sub(s.header.sent_ns) / 1000).max(1));
                }
                match observer.observe(s, &mut rows, &mut events, &mut requests) {
                    Ok(()) => {
                        let l = &mut live[i];
                        if l.lost {
                            l.lost = false;
                            tracing::warn!(robot = i + 1, t = s.header.t, "robot back");
                            events.push(EventRow {
                                t: s.header.t,
                                robot: i as u32 + 1,
                                kind: "robot_back",
                                detail: String::new(),
                            });
                        }
                        l.last_wall_ns = *arrived;
                        l.last_t = s.header.t;
                    }
                    Err(dropped) => tracing::debug!("dropped: {dropped}"),
                }
            }
        }
        for req in &requests {
            let mut r = *req;
            r.header.sent_ns = now_ns();
            request_pub.publish(&r)?;
            wake_operator.notify()?;
            if r.action == RequestAction::Raise {
                tracing::info!(
                    robot = r.header.robot,
                    t = r.header.t,
                    z = r.decision_info,
                    "request raised"
                );
            }
        }
        for sub in &ack_subs {
            sub.drain(|a| {
                if a.received_ns > a.command_sent_ns && a.command_sent_ns > 0 {
                    let _ = command.record(((a.received_ns - a.command_sent_ns) / 1000).max(1));
                }
                let (kind, counter) = match a.outcome {
                    AckOutcome::Applied => ("command_applied", &mut counts.applied),
                    AckOutcome::Duplicate => ("command_duplicate", &mut counts.duplicate),
                    AckOutcome::Rejected => ("command_rejected", &mut counts.rejected),
                };
                *counter += 1;
                events.push(EventRow {
                    t: a.header.t,
                    robot: a.header.robot,
                    kind,
                    detail: format!("command {} {}", a.command_id, a.reason_str())
                        .trim_end()
                        .to_string(),
                });
            })?;
        }
        for (i, l) in live.iter_mut().enumerate() {
            let finished = l.last_t >= last_t - 1e-9;
            if !l.lost
                && !finished
                && now > opts.start_ns
                && now.saturating_sub(l.last_wall_ns) > opts.lost_after.as_nanos() as u64
            {
                l.lost = true;
                let t = clock.sim_time(now);
                tracing::warn!(robot = i + 1, t, "robot lost: silent for {:?}", opts.lost_after);
                events.push(EventRow {
                    t,
                    robot: i as u32 + 1,
                    kind: "robot_lost",
                    detail: format!("no sample for {:.3} s", (now - l.last_wall_ns) as f64 * 1e-9),
                });
            }
        }
        folder.tick(&rows, &events)?;

        if now >= next_status_ns {
            next_status_ns = now + 100_000_000;
            let c = observer.station().counts();
            let mut status = StationStatus {
                header: Header {
                    robot: 0,
                    seq: status_seq,
                    t: clock.sim_time(now),
                    sent_ns: now_ns(),
                },
                robot_count: n,
                received: c.received,
                gaps: c.gaps,
                start_ns: opts.start_ns,
                ..StationStatus::default()
            };
            for (id, l) in (1u32..).zip(&live) {
                status.set_lost(id, l.lost);
            }
            status_pub.publish(&status)?;
            request_pub.update_connections()?;
            status_seq += 1;
        }

        let all_done = live.iter().all(|l| l.last_t >= last_t - 1e-9);
        if all_done || now >= end_ns {
            if !all_done {
                tracing::warn!("horizon passed before every robot's last sample arrived");
            }
            break;
        }
    }

    let c = observer.station().counts();
    // Samples never seen at the end of a stream are gaps too.
    let tail: u64 = live
        .iter()
        .map(|l| {
            if l.last_t.is_nan() {
                scenario.steps()
            } else {
                ((last_t - l.last_t) / scenario.dt).round().max(0.0) as u64
            }
        })
        .sum();
    let outcome = observer.outcome(c.received + c.gaps + tail, counts);
    let mut summary = Summary::new(&scenario, "up", config, &outcome);
    summary.messages.gaps += tail;
    summary.latency = Some(Latency {
        agent_to_station: LatencySummary::of(&to_station),
        agent_to_agent: LatencySummary::default(),
        command: LatencySummary::of(&command),
    });
    summary.station_cpu_seconds = Some(super::cpu_seconds());
    summary.station_peak_rss_kb = Some(super::peak_rss_kb());
    folder.write_outputs(&scenario, &summary, &outcome.episode_spans(), opts.plots)?;
    tracing::info!(received = c.received, gaps = c.gaps + tail, "station done");
    Ok(())
}
