//! `swarm station`: the data-processing station as its own process.
//!
//! It sleeps on the station wake event (agents notify after each publish,
//! operators after each action). Each wake-up runs the same steps in the
//! same order: drain every robot's state subscriber into the same
//! [`RunObserver`] the lockstep simulator uses (so decisions depend only on
//! the samples' sim time) and publish the decision state after each sample
//! on the robot's decision topic (stamped with a per-robot sequence number
//! and the send instant), hand the samples' requests to the alert desk and
//! forward them, take the operators' actions, drain the robots'
//! acknowledgements, write the launcher's process events (a process
//! restarted or given up) into the events, check liveness (a robot silent for longer than its
//! deadline is reported lost, and back when its samples return), let the
//! desk apply what is due (leases, escalations) and publish its alert
//! updates, replies and commands (the station is the one process that
//! commands robots; commands are re-sent until acknowledged), write the tick
//! to the run folder, publish the status stream at most every 100 ms, and
//! decide whether the run is over: when every robot's last sample has
//! arrived, or at the horizon plus a grace period. Then every unanswered
//! alert expires and it writes the run folder's CSVs, plots and summary.
//!
//! The desk runs on the deployment's clock (sim time from the common start
//! instant: wall time at `--speed 1`), kept apart from the decisions.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Duration;

use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, Listener, Notifier, Publisher, Subscriber};
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::latency::{LatencyHistogram, LatencySummary};
use swarm_runtime::msg::{
    CommandAck, DecisionState, Header, InterventionRequest, OperatorName, ProcessChange,
    ProcessEvent, RequestAction, RobotState, RoleCode, StationStatus,
};
use swarm_runtime::records::{DeploymentWriters, Written};
use swarm_runtime::topic::Topic;
use swarm_runtime::usage;
use swarm_station::liveness::Liveness;
use swarm_station::{Dropped, Station, TriggerKind};

use super::{RoleError, RunContext, per_robot_where};
use desk::DeskPorts;
use swarm_sim::desk::AlertDesk;

mod desk;
mod resume;
pub mod shard;
mod wake;
mod woken;
use shard::{OnLoss, PeerChange, ShardScope};
use swarm_sim::lockstep::SimConfig;
use swarm_sim::observe::RunObserver;
use swarm_sim::record::{CommandCounts, EventKind, EventRow, Recorder, TraceRow, ack_event};
use swarm_sim::run_folder::RunFolder;
use swarm_sim::summary::{Latency, Summary};
pub use wake::WakeMode;

/// How long the station sleeps on its wake event at most.
const WAKE_TIMEOUT: Duration = Duration::from_millis(20);
/// How often the status stream is published (wall ns).
const STATUS_PERIOD_NS: u64 = 100_000_000;
/// How long past the horizon the station waits for late samples (wall ns).
const GRACE_NS: u64 = 2_000_000_000;
/// How far ahead of this station's clock (wall time) a sample may be dated:
/// the clock offset between hosts and a tick's scheduling. An agent stamps a
/// sample with its tick's sim time, which this clock reaches at the same
/// instant on one host; a sample dated later is dropped (`future`), so a
/// forged one dated ahead cannot make the real ones after it stale.
const FUTURE_SLACK: Duration = Duration::from_millis(500);

/// How to run the station.
#[derive(Debug, Clone)]
pub struct StationOptions {
    /// Bus domain and common clock.
    pub run: RunContext,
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
    /// Re-send an unacknowledged command after this long.
    pub resend: Duration,
    /// Operators listened to from the start (others are discovered).
    pub operators: Vec<OperatorName>,
    /// A restarted station: the run's recording (its first file) to
    /// rebuild the station's state from before it goes live.
    pub resume_from: Option<PathBuf>,
    /// Which robots it supervises: all, or one shard's.
    pub scope: ShardScope,
    /// How it waits for samples (`--wake`; `station/wake.rs`).
    pub wake: WakeMode,
}

/// Runs the station until the run ends; writes the outputs into `opts.partial`.
pub fn run_station(scenario: Arc<Scenario>, opts: &StationOptions) -> Result<(), RoleError> {
    let mut station = StationLoop::open(scenario, opts)?;
    if let Some(recording) = &opts.resume_from {
        station.resume(recording)?;
    }
    while station.tick()? == Next::Wait {}
    station.expire_alerts()?;
    station.finish()
}

/// The station's bus ports.
struct Ports {
    bus: Bus,
    /// The watched robots' states, robot 1 first (`None`: not watched).
    states: Vec<Option<Subscriber<RobotState>>>,
    acks: Vec<Option<Subscriber<CommandAck>>>,
    /// One decision publisher per watched robot, robot 1 first.
    decisions: Vec<Option<Publisher<DecisionState>>>,
    wake: Listener,
    requests: Publisher<InterventionRequest>,
    wake_operator: Notifier,
    status: Publisher<StationStatus>,
    processes: Subscriber<ProcessEvent>,
    /// Every other shard's status, in the scope's peer order.
    peers: Vec<Subscriber<StationStatus>>,
}

impl Ports {
    fn open(scenario: &Scenario, domain: &str, scope: &ShardScope) -> Result<Self, RoleError> {
        let n = scenario.robot_count();
        let bus = Bus::open(&BusConfig::for_scenario(scenario, domain), "station")?;
        let watched = |id| scope.watches(id);
        Ok(Self {
            peers: scope
                .peers()
                .iter()
                .map(|p| bus.subscriber(&Topic::Status(p.id)))
                .collect::<Result<_, _>>()?,
            states: per_robot_where(n, watched, |id| bus.subscriber(&Topic::RobotState(id)))?,
            acks: per_robot_where(n, watched, |id| bus.subscriber(&Topic::CommandAck(id)))?,
            decisions: per_robot_where(n, watched, |id| bus.publisher(&Topic::Decision(id)))?,
            wake: bus.listener(&Topic::StationWake)?,
            requests: bus.publisher(&Topic::Request(scope.id))?,
            wake_operator: bus.notifier(&Topic::OperatorWake)?,
            status: bus.publisher(&Topic::Status(scope.id))?,
            processes: bus.subscriber(&Topic::Supervision)?,
            bus,
        })
    }
}

/// What the loop does after a wake-up.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Next {
    /// Sleep until the next wake-up.
    Wait,
    /// The run is over: write the outputs.
    Finish,
}

/// A state sample as it arrived.
#[derive(Debug, Clone, Copy)]
struct Arrival {
    /// Wall instant it was taken from the bus (ns).
    at_ns: u64,
    /// The process that wrote it, if its publisher is still known.
    writer: Option<u32>,
    state: RobotState,
}

impl Arrival {
    fn now(writer: Option<u32>, state: RobotState) -> Self {
        Self { at_ns: now_ns(), writer, state }
    }
}

/// What one wake-up produced; the buffers are reused across wake-ups.
#[derive(Default)]
struct Tick {
    rows: Vec<TraceRow>,
    events: Vec<EventRow>,
    requests: Vec<InterventionRequest>,
    acks: Vec<CommandAck>,
    processes: Vec<ProcessEvent>,
}

impl Tick {
    fn clear(&mut self) {
        self.rows.clear();
        self.events.clear();
        self.requests.clear();
        self.acks.clear();
        self.processes.clear();
    }
}

/// The station between wake-ups.
struct StationLoop<'a> {
    scenario: Arc<Scenario>,
    opts: &'a StationOptions,
    ports: Ports,
    observer: RunObserver,
    desk: AlertDesk,
    desk_ports: DeskPorts,
    folder: RunFolder,
    clock: SimClock,
    liveness: Liveness,
    /// Wall instant after which the run ends whatever arrived.
    end_ns: u64,
    /// Agent-to-station latency.
    to_station: LatencyHistogram,
    /// Operator-to-robot command latency.
    command: LatencyHistogram,
    counts: CommandCounts,
    /// Decision states published per robot (the next one's `seq`), robot 1 first.
    decision_seqs: Vec<u64>,
    /// Samples of one robot as they arrived.
    samples: Vec<Arrival>,
    /// Whose states the station takes (under a launcher: each robot's
    /// recorded agent or the bridge).
    writers: DeploymentWriters,
    /// Per robot, robot 1 first: the last sequence number a resumed
    /// station replayed from the recording, until a later sample arrives
    /// live (the samples up to it are not taken twice).
    replayed_seq: Vec<Option<u64>>,
    /// The last process event taken (its `seq`).
    process_seq: Option<u64>,
    tick: Tick,
    /// The robots the current wake-up is about.
    woken: woken::WokenRobots,
    wake: Option<wake::Wake>,
    status_seq: u64,
    next_status_ns: u64,
    /// The robots it supervises and the shards it watches.
    scope: ShardScope,
    /// Wall instant of the robots' last step: no shard is judged lost after it.
    last_step_ns: u64,
}

impl<'a> StationLoop<'a> {
    fn open(scenario: Arc<Scenario>, opts: &'a StationOptions) -> Result<Self, RoleError> {
        let scope = opts.scope.clone();
        let ports = Ports::open(&scenario, &opts.run.domain, &scope)?;
        let station = Station::new(&scenario, opts.trigger, opts.seed).map_err(|e| {
            RoleError::BadInput(format!("the scenario's [hddm] parameters give no threshold: {e}"))
        })?;
        let observer = RunObserver::new(&scenario, station);
        let desk = AlertDesk::of_shard(&scenario, opts.run.start_ns, scope.id.number())
            .map_err(|e| RoleError::BadInput(format!("the alert arbiter cannot run: {e}")))?;
        let mut desk_ports = DeskPorts::open(&ports.bus, &scenario, opts.resend, &scope)?;
        for name in &opts.operators {
            desk_ports.listen(&ports.bus, *name)?;
        }
        desk_ports.discover(&ports.bus)?;
        let folder = RunFolder::open(&opts.partial)?;
        let clock = opts.run.clock(scenario.dt, 0);
        let last_t = (scenario.steps() - 1) as f64 * scenario.dt;
        let n = scenario.robot_count();
        tracing::info!(
            robots = n,
            shard = %scope.name,
            supervised = (1..=n as u32).filter(|&r| scope.supervises(r)).count(),
            threshold = observer.station().threshold().threshold,
            "station ready"
        );
        Ok(Self {
            liveness: Liveness::new(n, opts.run.start_ns, opts.lost_after, last_t)
                .only(|r| scope.supervises(r)),
            last_step_ns: clock.wall_ns(last_t),
            end_ns: clock.wall_ns(scenario.horizon) + GRACE_NS,
            to_station: LatencyHistogram::new(),
            command: LatencyHistogram::new(),
            counts: CommandCounts::default(),
            decision_seqs: vec![0; n],
            samples: Vec::with_capacity(16),
            writers: DeploymentWriters::new(&opts.run.domain),
            replayed_seq: vec![None; n],
            process_seq: None,
            tick: Tick { rows: Vec::with_capacity(4 * n), ..Tick::default() },
            woken: woken::WokenRobots::new(n, |r| scope.watches(r)),
            scope,
            wake: wake::Wake::new(opts.wake, n)?,
            status_seq: 0,
            next_status_ns: 0,
            scenario,
            opts,
            ports,
            observer,
            desk,
            desk_ports,
            folder,
            clock,
        })
    }

    /// Sleeps until woken, then runs one wake-up's steps in order.
    fn tick(&mut self) -> Result<Next, RoleError> {
        let woken = &mut self.woken;
        let (listener, states) = (&self.ports.wake, &self.ports.states);
        wake::Wake::wait(&mut self.wake, listener, states, WAKE_TIMEOUT, woken)?;
        if self.ports.bus.terminated() {
            self.folder.flush()?;
            return Err(RoleError::Terminated);
        }
        self.tick.clear();
        let now = now_ns();
        let t = self.clock.sim_time(now);
        self.woken.take(now);
        self.drain_states(t)?;
        // Before the actions: one on an alert a handback retracts now is
        // refused as retracted, and none is taken for a robot given away.
        self.check_peers(now)?;
        self.forward_requests()?;
        self.desk_ports.drain_actions(&mut self.desk, t, &mut self.tick.events)?;
        self.drain_acks(t)?;
        self.drain_processes()?;
        self.check_liveness(now);
        self.desk.tick(t, &mut self.tick.events);
        if self.desk_ports.publish(&mut self.desk, |r| self.scope.supervises(r))? > 0 {
            self.ports.wake_operator.notify()?;
        }
        self.desk_ports.send_due(now)?;
        self.desk_ports.discover(&self.ports.bus)?;
        self.folder.tick(&self.tick.rows, &self.tick.events)?;
        self.publish_status(now)?;
        Ok(self.next(now))
    }

    /// Feeds the new samples of the robots this wake-up is about
    /// ([`woken`]) to the observer, in robot order, publishes the decision
    /// state after each accepted one, and hands the sample and its requests
    /// to the alert desk at time `t`.
    fn drain_states(&mut self, t_desk: f64) -> Result<(), RoleError> {
        let latest = self.clock.sim_time(now_ns() + FUTURE_SLACK.as_nanos() as u64);
        self.observer.admit_until(latest);
        for w in 0..self.woken.robots().len() {
            let robot = self.woken.robots()[w];
            let i = robot as usize - 1;
            let (Some(sub), samples) = (&self.ports.states[i], &mut self.samples) else {
                continue;
            };
            samples.clear();
            sub.drain_with_writer(|writer, s| samples.push(Arrival::now(writer, *s)))?;
            let invalid = sub.take_invalid();
            if invalid.count > 0 {
                self.observer.count_invalid(robot, invalid.count);
            }
            for k in 0..self.samples.len() {
                let arrival = self.samples[k];
                self.live_sample(robot, &arrival, t_desk)?;
            }
        }
        Ok(())
    }

    /// One sample of `robot` from its topic: observed, and its decision
    /// state published. A sample the resumed station replayed already is
    /// skipped; one from a writer outside the deployment is refused.
    fn live_sample(&mut self, robot: u32, arrival: &Arrival, t_desk: f64) -> Result<(), RoleError> {
        let (i, arrived, s) = (robot as usize - 1, arrival.at_ns, &arrival.state);
        if !self.writers.admits(Written::State(robot), arrival.writer) {
            let dropped = self.observer.refuse_foreign(robot, s);
            let foreign = self.observer.station().counts().dropped.foreign_writer;
            if foreign == 1 && dropped == Dropped::ForeignWriter(robot) {
                tracing::warn!(
                    robot,
                    writer = ?arrival.writer,
                    "dropped a state from a process the launcher did not start as this robot's \
                     agent or the bridge (counted in foreign_writer)"
                );
            }
            return Ok(());
        }
        if self.replayed_seq[i].is_some_and(|last| s.header.seq <= last) {
            return Ok(());
        }
        self.replayed_seq[i] = None;
        wake::Wake::heard(&mut self.wake, robot, s);
        if s.header.sent_ns > 0 {
            self.to_station.record_stamps(s.header.sent_ns, arrived);
        }
        if let Some(mut decision) = self.take_sample(robot, arrived, s, t_desk) {
            decision.header.sent_ns = now_ns();
            if let Some(publisher) = &self.ports.decisions[i] {
                publisher.publish(&decision)?;
            }
        }
        Ok(())
    }

    /// Takes one sample of `robot` that arrived at wall `arrived`: the
    /// observer's decision, the desk's sample and requests at `t_desk`,
    /// liveness. Returns the decision state to publish (its `seq` stamped),
    /// or `None` for a dropped sample.
    fn take_sample(
        &mut self,
        robot: u32,
        arrived: u64,
        s: &RobotState,
        t_desk: f64,
    ) -> Option<DecisionState> {
        let (i, t) = (robot as usize - 1, &mut self.tick);
        let before = (t.rows.len(), t.events.len(), t.requests.len());
        let mut decision =
            match self.observer.observe(robot, s, &mut t.rows, &mut t.events, &mut t.requests) {
                Ok(decision) => decision,
                Err(dropped) => {
                    tracing::debug!("dropped: {dropped}");
                    return None;
                }
            };
        if !self.scope.supervises(robot) {
            // A robot this shard stands by for: its HDDM runs warm, nothing
            // of it leaves the shard until a takeover.
            t.rows.truncate(before.0);
            t.events.truncate(before.1);
            t.requests.truncate(before.2);
            return None;
        }
        let before = before.2;
        self.desk.sample(t_desk, s, &mut t.events);
        self.desk.requests(t_desk, &t.requests[before..], &mut t.events);
        decision.header.seq = self.decision_seqs[i];
        self.decision_seqs[i] += 1;
        if self.liveness.heard(robot, s.header.t, arrived) {
            tracing::warn!(robot, t = s.header.t, "robot back");
            t.events.push(EventRow {
                t: s.header.t,
                robot,
                kind: EventKind::RobotBack,
                detail: String::new(),
            });
        }
        Some(decision)
    }

    /// Publishes the requests the samples raised or withdrew, waking the
    /// operator for each.
    fn forward_requests(&mut self) -> Result<(), RoleError> {
        for req in &self.tick.requests {
            let mut r = *req;
            r.header.sent_ns = now_ns();
            self.ports.requests.publish(&r)?;
            self.ports.wake_operator.notify()?;
            if r.action == RequestAction::Raise {
                tracing::info!(
                    robot = r.header.robot,
                    t = r.header.t,
                    z = r.decision_info,
                    "request raised"
                );
            }
        }
        Ok(())
    }

    /// Counts and records the acknowledgements of commands of the robots
    /// this wake-up is about (an agent's ack is followed by its next state
    /// within one control period, which wakes the station for it) and
    /// settles them in the outbox and the desk (at time `t`).
    fn drain_acks(&mut self, t: f64) -> Result<(), RoleError> {
        let acks = &mut self.tick.acks;
        for &robot in self.woken.robots() {
            if let Some(sub) = &self.ports.acks[robot as usize - 1] {
                sub.drain(|a| acks.push(*a))?;
            }
        }
        self.woken.clear();
        for k in 0..self.tick.acks.len() {
            let a = self.tick.acks[k];
            self.take_ack(&a, t);
        }
        Ok(())
    }

    /// One acknowledgement of a command: its latency, event and count; it
    /// settles the command in the outbox and the desk (at time `t`).
    fn take_ack(&mut self, a: &CommandAck, t: f64) {
        if a.received_ns > a.command_sent_ns && a.command_sent_ns > 0 {
            self.command.record_stamps(a.command_sent_ns, a.received_ns);
        }
        self.tick.events.push(ack_event(a, &mut self.counts));
        self.desk_ports.acknowledge(a);
        self.desk.ack(t, a, &mut self.tick.events);
    }

    /// Takes the launcher's process events.
    fn drain_processes(&mut self) -> Result<(), RoleError> {
        let events = &mut self.tick.processes;
        self.ports.processes.drain(|e| events.push(*e))?;
        for k in 0..self.tick.processes.len() {
            let e = self.tick.processes[k];
            self.take_process(&e);
        }
        Ok(())
    }

    /// One process event of the launcher, into the events (once: the
    /// topic's history repeats what a resumed station replayed).
    fn take_process(&mut self, e: &ProcessEvent) {
        if self.process_seq.is_some_and(|last| e.header.seq <= last) {
            return;
        }
        self.process_seq = Some(e.header.seq);
        let kind = match e.change {
            ProcessChange::Restarting => EventKind::ProcessRestarted,
            ProcessChange::GivenUp => EventKind::ProcessGivenUp,
        };
        tracing::warn!("{e}");
        let (t, robot, detail) = (e.header.t, e.header.robot, e.to_string());
        if e.role == RoleCode::Agent && !self.scope.supervises(e.header.robot) {
            return;
        }
        if e.change == ProcessChange::GivenUp && e.role == RoleCode::Agent {
            self.desk.given_up(t, robot, &detail, &mut self.tick.events);
        }
        self.tick.events.push(EventRow { t, robot, kind, detail });
    }

    /// Reports the robots silent for too long at `now` lost.
    fn check_liveness(&mut self, now: u64) {
        let (clock, lost_after, events) =
            (&self.clock, self.opts.lost_after, &mut self.tick.events);
        let desk = &mut self.desk;
        self.liveness.check(now, |lost| {
            let t = clock.sim_time(now);
            tracing::warn!(robot = lost.robot, t, "robot lost: silent for {lost_after:?}");
            events.push(EventRow {
                t,
                robot: lost.robot,
                kind: EventKind::RobotLost,
                detail: format!("no sample for {:.3} s", lost.silent_ns as f64 * 1e-9),
            });
            desk.lost(t, lost.robot, events);
        });
    }

    /// Hears the other shards' statuses and acts on each one newly lost or
    /// back at `now` (see [`shard`]).
    fn check_peers(&mut self, now: u64) -> Result<(), RoleError> {
        for i in 0..self.ports.peers.len() {
            if self.ports.peers[i].drain(|_| {})? > 0 {
                self.scope.heard(i, now);
            }
        }
        for (i, change) in self.scope.check(now, self.opts.run.start_ns, self.last_step_ns) {
            let peer = self.scope.peers()[i].clone();
            self.peer_changed(now, &peer, change);
        }
        Ok(())
    }

    /// `peer` is newly lost or back at `now`: one `shard_lost` or
    /// `shard_returned` event per robot of it. Lost, its robots are taken
    /// over, named unsupervised in an error-tier alert, or only noted; back,
    /// they are handed back (this shard stops supervising them and retracts
    /// its open alerts about them) or their unsupervised alerts retracted.
    /// Commands this shard queued for them stay due until acknowledged: an
    /// operator's answer given while it supervised them is still delivered.
    fn peer_changed(&mut self, now: u64, peer: &shard::Peer, change: PeerChange) {
        let t = self.clock.sim_time(now);
        let (kind, detail) = shard::change_event(&self.scope.name, peer, change);
        match change {
            PeerChange::Lost => tracing::error!("station shard lost: {detail}"),
            PeerChange::Returned { .. } => tracing::warn!("station shard back: {detail}"),
        }
        for &robot in &peer.robots {
            self.tick.events.push(EventRow { t, robot, kind, detail: detail.clone() });
            let events = &mut self.tick.events;
            match (change, peer.on_loss) {
                (PeerChange::Lost, OnLoss::TakeOver) => {
                    self.liveness.supervise(robot, now);
                    self.woken.supervise(robot);
                }
                (PeerChange::Lost, OnLoss::Report) => {
                    self.desk.unsupervised(t, robot, &peer.name, events);
                }
                (PeerChange::Returned { .. }, OnLoss::TakeOver) => {
                    self.liveness.unsupervise(robot);
                    self.desk.handed_back(t, robot, events);
                }
                (PeerChange::Returned { .. }, OnLoss::Report) => {
                    self.desk.handed_back(t, robot, events);
                }
                (_, OnLoss::Note) => {}
            }
        }
    }

    /// Publishes the status stream when its period has passed at `now`.
    fn publish_status(&mut self, now: u64) -> Result<(), RoleError> {
        if now < self.next_status_ns {
            return Ok(());
        }
        self.next_status_ns = now + STATUS_PERIOD_NS;
        let c = self.observer.station().counts();
        let mut status = StationStatus {
            header: Header {
                robot: 0,
                seq: self.status_seq,
                t: self.clock.sim_time(now),
                sent_ns: now_ns(),
            },
            robot_count: self.scenario.robot_count() as u32,
            received: c.received,
            gaps: c.gaps,
            start_ns: self.opts.run.start_ns,
            open_alerts: self.desk.open_alerts(),
            holding: self.desk.arbiter().hold().is_some(),
            hold_by: self
                .desk
                .arbiter()
                .hold()
                .and_then(|h| OperatorName::new(&h.by).ok())
                .unwrap_or_default(),
            ..StationStatus::default()
        };
        // Every id fits: the scenario holds at most `RobotSet::CAPACITY` robots.
        for (id, lost) in self.liveness.lost_flags() {
            status.lost.set(id, lost);
        }
        self.ports.status.publish(&status)?;
        self.ports.requests.update_connections()?;
        self.status_seq += 1;
        Ok(())
    }

    /// Whether the run is over at `now`.
    fn next(&self, now: u64) -> Next {
        let all_done = self.liveness.all_finished();
        if !all_done && now < self.end_ns {
            return Next::Wait;
        }
        if !all_done {
            tracing::warn!("horizon passed before every robot's last sample arrived");
        }
        Next::Finish
    }

    /// The run is over: every unanswered alert expires, and the last
    /// updates are published and written.
    fn expire_alerts(&mut self) -> Result<(), RoleError> {
        self.tick.clear();
        let t = self.clock.sim_time(now_ns());
        self.desk.finish(t, &mut self.tick.events);
        if self.desk_ports.publish(&mut self.desk, |r| self.scope.supervises(r))? > 0 {
            self.ports.wake_operator.notify()?;
        }
        self.folder.tick(&[], &self.tick.events)?;
        let unacknowledged = self.desk_ports.unacknowledged();
        if unacknowledged > 0 {
            tracing::warn!(unacknowledged, "commands never acknowledged");
        }
        Ok(())
    }

    /// Writes the run folder's outputs and summary.
    fn finish(self) -> Result<(), RoleError> {
        let scenario = &self.scenario;
        let c = self.observer.station().counts();
        // Samples never seen at the end of a stream are gaps too.
        let tail = self.liveness.missing_tail(scenario.dt, scenario.steps());
        let mut outcome = self.observer.outcome(c.received + c.gaps + tail, self.counts);
        outcome.alerts = self.desk.records();
        let config = SimConfig { seed: self.opts.seed, trigger: self.opts.trigger };
        let mut summary = Summary::new(scenario, "up", config, &outcome);
        if !self.scope.id.is_whole() {
            // A shard's run is its robots': not those it only watched as a
            // standby (the drop counts stay the shard's, of every sample).
            summary.robots.retain(|r| self.scope.supervises(r.id));
            let m = &mut summary.messages;
            m.received = summary.robots.iter().map(|r| r.messages.received).sum();
            m.gaps = summary.robots.iter().map(|r| r.messages.gaps).sum();
            m.sent = m.received + m.gaps + tail;
        }
        summary.messages.gaps += tail;
        summary.latency = Some(Latency {
            agent_to_station: LatencySummary::of(&self.to_station),
            agent_to_agent: LatencySummary::default(),
            command: LatencySummary::of(&self.command),
            action_to_command: LatencySummary::of(&self.desk_ports.action_to_command),
        });
        summary.station_cpu_seconds = Some(usage::cpu_seconds());
        summary.station_peak_rss_kb = Some(usage::peak_rss_kb());
        summary.wake = wake::Wake::summary(&self.wake);
        let spans = outcome.episode_spans();
        self.folder.write_outputs(scenario, &summary, &spans, self.opts.plots)?;
        tracing::info!(received = c.received, gaps = c.gaps + tail, "station done");
        Ok(())
    }
}
