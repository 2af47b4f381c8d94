//! Waiting for the horizon: the launcher watches its children until the
//! station finishes (or, on a host without the station, every agent has),
//! the user interrupts, or the deadline passes. A child that dies before its
//! job is done is reported by role, robot and status as soon as it is seen.

use std::process::ExitStatus;
use std::time::{Duration, Instant};

use std::os::unix::process::ExitStatusExt;

use swarm_runtime::bus::{Bus, Publisher};
use swarm_runtime::clock::now_ns;
use swarm_runtime::msg::{Header, ProcessChange, ProcessEvent, RoleCode};
use swarm_runtime::topic::Topic;

use super::children::{Proc, Restart};
use super::plan::Plan;
use super::restart::Backoff;
use crate::supervisor::describe;

/// How long after the horizon the station may take to write its run.
const FINISH_TIME_NS: u64 = 60_000_000_000;

/// How the watch ended.
pub(super) enum Ending {
    /// The station exited, with this status.
    Station(ExitStatus),
    /// No station on this host and every agent here has exited.
    AgentsDone,
    /// SIGINT or SIGTERM reached the launcher.
    Interrupted,
    /// The station did not finish by the deadline.
    TimedOut,
    /// The bridge ended before the run did: this host is cut off from the
    /// others, so the run cannot go on.
    BridgeFailed {
        /// How it ended.
        status: String,
        /// Its log.
        log: std::path::PathBuf,
    },
}

impl Ending {
    /// Whether the run reached its end (the others end by themselves then).
    pub fn finished(&self) -> bool {
        matches!(self, Self::Station(_) | Self::AgentsDone)
    }
}

/// Watches `procs` until the run ends; `bus` is the launcher's own node,
/// which sees the user's Ctrl-C.
pub(super) fn wait_for_horizon(plan: &Plan, bus: &Bus, procs: &mut [Proc]) -> Ending {
    let events = bus
        .publisher(&Topic::Supervision)
        .inspect_err(|e| tracing::warn!("process events are not published: {e}"))
        .ok();
    let mut watch = Watch {
        plan,
        events,
        event_seq: 0,
        deadline_ns: plan.horizon_ns() + FINISH_TIME_NS,
        last_progress: Instant::now(),
        backoffs: procs.iter().map(|_| Backoff::new(Instant::now())).collect(),
        pending: Vec::new(),
        shard_died: None,
    };
    loop {
        let _ = bus.wait(Duration::from_millis(50));
        if bus.terminated() {
            eprintln!("swarm up: interrupted, stopping {} processes", procs.len());
            return Ending::Interrupted;
        }
        if let Some(ending) = watch.step(procs) {
            return ending;
        }
    }
}

struct Watch<'a> {
    plan: &'a Plan<'a>,
    /// Where each death and restart is said (the station writes it into
    /// `events.csv`, the recorder into the recording).
    events: Option<Publisher<ProcessEvent>>,
    event_seq: u64,
    deadline_ns: u64,
    last_progress: Instant,
    /// Each child's restarts, by index in `procs`.
    backoffs: Vec<Backoff>,
    /// Processes to start again: index in `procs` and when.
    pending: Vec<(usize, Instant)>,
    /// This host's station shard died beyond its restart policy: the
    /// agents here go on (another shard stands by for their robots or names
    /// them unsupervised), and the run ends with that status once they are done.
    shard_died: Option<ExitStatus>,
}

impl Watch<'_> {
    /// One look at the children; the ending once there is one.
    fn step(&mut self, procs: &mut [Proc]) -> Option<Ending> {
        // Reaped first: a bridge that failed before the agents finished is
        // the ending, not the agents' end.
        if let Some(ending) = self.reap(procs) {
            return Some(ending);
        }
        self.restart_due(procs);
        let agents_done = self.pending.is_empty()
            && procs.iter().filter(|p| p.entry.role == "agent").all(|p| p.entry.exit.is_some());
        if agents_done && let Some(status) = self.shard_died {
            return Some(Ending::Station(status));
        }
        if !self.plan.station && agents_done {
            return Some(Ending::AgentsDone);
        }
        if now_ns() > self.deadline_ns {
            eprintln!("swarm up: the station did not finish in time; stopping everything");
            return Some(Ending::TimedOut);
        }
        self.report_progress();
        None
    }

    /// Records every child that ended since the last look, reports those
    /// that ended before their job was done; the ending if the station or
    /// the bridge ended.
    fn reap(&mut self, procs: &mut [Proc]) -> Option<Ending> {
        let mut ending = None;
        for (i, p) in procs.iter_mut().enumerate() {
            let Some(status) = p.poll() else { continue };
            let role = p.entry.role;
            // Whether it ended before its job was done. The station's
            // success is the run's end; a bridge serves until it is stopped,
            // so any end is a death; an agent that ends before its last step
            // died early (it exits right after that step, one period before
            // the horizon); the others may end whenever they succeed.
            let died = match role {
                "station" => !status.success(),
                "bridge" => true,
                "agent" => !(status.success() && now_ns() >= self.plan.last_step_ns()),
                _ => !status.success(),
            };
            // The policy may start it again: the station from the recording,
            // the bridge with a new zenoh session, ...
            let restarted = died
                && super::children::restartable(&p.entry, self.plan.opts)
                && self.schedule_restart(i, p, status);
            // A bridge that ends after the run's ending was found is part of
            // that ending, not a failure of its own.
            let given_up = died && !restarted && !(role == "bridge" && ending.is_some());
            if given_up {
                self.publish(p, status, ProcessChange::GivenUp, Duration::ZERO);
                p.entry.unexpected = true;
            }
            match role {
                "station" if !restarted && given_up && self.plan.is_shard() => {
                    eprintln!(
                        "swarm up: this host's station shard died ({}): its agents go on, and \
                         the other shards see to their robots (log: {})",
                        describe(status),
                        p.log.display()
                    );
                    self.shard_died = Some(status);
                }
                "station" if !restarted => ending = Some(Ending::Station(status)),
                "bridge" if given_up => {
                    eprintln!("swarm up: {} ended: {}", p.label(), describe(status));
                    let log = p.log.clone();
                    ending = Some(Ending::BridgeFailed { status: describe(status), log });
                }
                _ if given_up => eprintln!(
                    "swarm up: {} died unexpectedly: {} (log: {})",
                    p.label(),
                    describe(status),
                    p.log.display()
                ),
                _ => {}
            }
        }
        ending
    }

    /// Whether dead process `p` (index `i`) is to start again; if so it is
    /// scheduled and its restart recorded.
    fn schedule_restart(&mut self, i: usize, p: &mut Proc, status: ExitStatus) -> bool {
        let now = Instant::now();
        let policy = &self.plan.opts.restart;
        let Some(delay) = self.backoffs[i].next(p.entry.role, policy, status, now) else {
            if policy.modes.of(p.entry.role).wants(status.success()) {
                eprintln!("swarm up: {} reached its restart limit", p.label());
            }
            return false;
        };
        let exit = describe(status);
        eprintln!(
            "swarm up: {} died: {exit}; restarting it in {:.1} s (restart {})",
            p.label(),
            delay.as_secs_f64(),
            p.entry.restarts.len() + 1
        );
        let at = self.plan.clock.sim_time(now_ns());
        p.entry.restarts.push(Restart { pid: p.entry.pid, exit, at, after: delay.as_secs_f64() });
        self.publish(p, status, ProcessChange::Restarting, delay);
        self.pending.push((i, now + delay));
        true
    }

    /// Says on the bus that `p` ended with `status` and what happens now:
    /// for an agent one event per robot it ran (a fleet's death loses each
    /// of its robots, and the station raises each robot's alert), else one
    /// with robot 0.
    fn publish(&mut self, p: &Proc, status: ExitStatus, change: ProcessChange, backoff: Duration) {
        let Some(events) = &self.events else { return };
        let Some(role) = RoleCode::of_name(p.entry.role) else { return };
        let robots = p.entry.robots().map_or(0..=0, |r| r.ids());
        for robot in robots {
            let now = now_ns();
            let event = ProcessEvent {
                header: Header {
                    robot,
                    seq: self.event_seq,
                    t: self.plan.clock.sim_time(now),
                    sent_ns: now,
                },
                role,
                change,
                pid: p.entry.pid,
                exit: status.code().or(status.signal().map(|s| -s)).unwrap_or(0),
                restarts: p.entry.restarts.len() as u32,
                backoff_ms: u32::try_from(backoff.as_millis()).unwrap_or(u32::MAX),
            };
            self.event_seq += 1;
            if let Err(e) = events.publish(&event) {
                tracing::warn!("cannot publish `{event}`: {e}");
            }
        }
    }

    /// Starts the processes whose back-off is over.
    fn restart_due(&mut self, procs: &mut [Proc]) {
        let now = Instant::now();
        let (due, later): (Vec<_>, Vec<_>) = self.pending.drain(..).partition(|&(_, at)| at <= now);
        self.pending = later;
        for (i, _) in due {
            let p = &mut procs[i];
            match super::children::respawn(self.plan, p) {
                Ok(()) => {
                    self.backoffs[i].started(now);
                    eprintln!("swarm up: restarted {}", p.label());
                }
                Err(e) => {
                    p.entry.unexpected = true;
                    eprintln!("swarm up: cannot restart {}: {e}", p.label());
                }
            }
        }
    }

    /// Every 2 s of a scripted run: how far the simulated time is.
    fn report_progress(&mut self) {
        if self.plan.opts.interactive || self.last_progress.elapsed() < Duration::from_secs(2) {
            return;
        }
        self.last_progress = Instant::now();
        let t = self.plan.clock.sim_time(now_ns());
        let horizon = self.plan.scenario.horizon;
        if t > 0.0 {
            eprintln!("swarm up: t = {:.1} s of {} s", t.min(horizon), horizon);
        }
    }
}
