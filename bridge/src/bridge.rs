//! `swarm bridge`: one process per host that carries the deployment's
//! remote topics between the host's iceoryx2 bus and zenoh.
//!
//! Who sends what follows from the manifest (ownership), which is what
//! keeps the bridges loop-free: a topic leaves a host only from the host
//! that owns it, and enters a host only where something consumes it.
//!
//! - robot states: owned by the robot's host; consumed by the station's
//!   host, and by robots' hosts when the robots sense each other;
//! - command acks: owned by the robot's host; consumed by the station's host
//!   and the scripted operator's (`operator = true`);
//! - commands: owned by the station's host (the station is the one authority
//!   over the robots); consumed by the robot's host;
//! - requests and decisions: owned by the station's host; consumed by the
//!   scripted operator's host;
//! - status: owned by the station's host; consumed by none (it stays there);
//! - alerts and replies: owned by the station's host; consumed by every host
//!   with operators;
//! - the actions of operator `n` (`operator/<n>/action`): owned by the one
//!   host that declares `n`; consumed by the station's host.
//!
//! A host "with operators" has `operator = true` or declared `operators`
//! ([`Deployment::operators_of`] gives its names). An action arriving from
//! zenoh wakes the station, as a robot state does; alerts, replies and
//! requests wake the operators. Every message is tagged with its origin
//! host; one that comes back to its origin is counted and dropped, never
//! re-published. Bytes that fail to decode, and valid messages on another
//! key (an action on another operator's key among them), are counted,
//! logged (rate-limited) and dropped. Each local robot has a zenoh
//! liveliness token while its samples flow. Under a launcher, a robot's
//! local states and commands leave the host only if their writer is the
//! one the launcher recorded for them (see
//! [`swarm_runtime::records`]); any other writer's are counted
//! (`foreign_writer`) and dropped, so a process outside the deployment
//! cannot speak for a robot to the other hosts either.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;
use swarm_runtime::bus::{
    BusConfig, BusError, IpcThreadSafe, Listener, Notifier, Publisher, Subscriber, ThreadSafeBus,
};
use swarm_runtime::clock::now_ns;
use swarm_runtime::deployment::{Deployment, HostConfig, SecurityMode};
use swarm_runtime::envelope::Wire;
use swarm_runtime::json::write_json;
use swarm_runtime::records::{DeploymentWriters, Written};
use swarm_runtime::remote::{
    RemoteBus, RemoteCallback, RemoteError, RemotePublisher, SessionSecurity,
};
use swarm_runtime::topic::Topic;
use swarm_runtime::{Scenario, by_message_type};
use zenoh::Wait;
use zenoh::liveliness::LivelinessToken;
use zenoh::sample::{Sample, SampleKind};

/// How to run one host's bridge.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// This host's name in the manifest.
    pub host: String,
    /// The host's iceoryx2 domain.
    pub domain: String,
    /// zenoh transport lease: a link silent this long is dead.
    pub lease: Duration,
    /// Write counters (JSON) here at exit.
    pub stats: Option<PathBuf>,
    /// Stop at this wall time (ns since the epoch); otherwise at SIGINT/SIGTERM.
    pub until_ns: Option<u64>,
}

/// What a bridge did.
#[derive(Debug, Clone, Default, Serialize)]
pub struct BridgeStats {
    /// This host.
    pub host: String,
    /// Messages put on zenoh, by topic kind.
    pub sent: BTreeMap<&'static str, u64>,
    /// Local messages not sent because their writer is not the
    /// deployment's own (under a launcher only).
    pub foreign_writer: u64,
    /// Messages taken from zenoh into iceoryx2, by topic kind.
    pub received: BTreeMap<&'static str, u64>,
    /// Messages from zenoh that could not be published into iceoryx2.
    pub inject_failed: u64,
    /// Messages that came back to their origin host (dropped).
    pub own_origin: u64,
    /// Payloads that did not decode (dropped).
    pub malformed: u64,
    /// Payloads of another wire version (dropped).
    pub version_mismatch: u64,
    /// Valid messages on the wrong key (dropped).
    pub wrong_topic: u64,
    /// Liveliness tokens that appeared (other hosts' robots).
    pub liveliness_alive: u64,
    /// Liveliness tokens that vanished.
    pub liveliness_dropped: u64,
    /// Messages zenoh's access control denied on this host's session
    /// (counted by [`crate::acl_audit`] when its layer is installed).
    pub acl_denied: u64,
    /// CPU time of every thread of the bridge until it stopped (s).
    pub cpu_seconds: f64,
    /// Its peak resident memory (KiB).
    pub peak_rss_kb: u64,
}

/// Why the bridge stopped.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// The host is not in the manifest.
    #[error("host `{0}` is not in the deployment manifest")]
    UnknownHost(String),
    /// iceoryx2.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// zenoh.
    #[error(transparent)]
    Remote(#[from] RemoteError),
    /// Writing stats.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// What the outbound pumps did.
#[derive(Debug, Default)]
struct Pumped {
    /// Messages put on zenoh, by topic kind.
    sent: BTreeMap<&'static str, u64>,
    /// Messages dropped for their writer ([`BridgeStats::foreign_writer`]).
    foreign_writer: u64,
}

/// iceoryx2 -> zenoh for one topic this host owns.
trait Pump {
    /// Forwards what is queued; only what `writers` admits of a topic
    /// whose writers the deployment fixes.
    fn pump(
        &mut self,
        writers: &mut DeploymentWriters,
        pumped: &mut Pumped,
    ) -> Result<usize, BridgeError>;
    /// Whether this pump carries a robot's states (woken by the agents' events).
    fn sends_states(&self) -> bool;
}

struct Outbound<T: Wire> {
    sub: Subscriber<T, IpcThreadSafe>,
    /// Whose messages these are, if the deployment fixes their writers.
    written: Option<Written>,
    /// Skip what this bridge itself injected (a topic it also receives).
    skip_own: bool,
    publisher: RemotePublisher<T>,
    robot_token: Option<RobotToken>,
}

struct RobotToken {
    session: zenoh::Session,
    key: String,
    token: Option<LivelinessToken>,
    last_ns: u64,
}

impl<T: Wire> Pump for Outbound<T> {
    fn pump(
        &mut self,
        writers: &mut DeploymentWriters,
        pumped: &mut Pumped,
    ) -> Result<usize, BridgeError> {
        let (mut failed, mut foreign) = (None, 0);
        let publish = |m: &T| {
            if let Err(e) = self.publisher.publish(m) {
                failed = Some(e);
            }
        };
        let own = std::process::id();
        let n = match (self.written, self.skip_own) {
            (None, false) => self.sub.drain(publish)?,
            (written, _) => {
                let mut publish = publish;
                let mut n = 0;
                let skip_own = self.skip_own;
                self.sub.drain_with_writer(|writer, m| {
                    if skip_own && writer == Some(own) {
                        return;
                    }
                    if written.is_none_or(|topic| writers.admits(topic, writer)) {
                        publish(m);
                        n += 1;
                    } else {
                        foreign += 1;
                    }
                })?;
                n
            }
        };
        if let Some(e) = failed {
            tracing::warn!("{e}");
        }
        if foreign > 0 && pumped.foreign_writer == 0 {
            tracing::warn!(
                topic = ?self.written,
                "dropped a message from a process the launcher did not start as its writer \
                 (counted in foreign_writer)"
            );
        }
        pumped.foreign_writer += foreign;
        *pumped.sent.entry(T::NAME).or_default() += n as u64;
        if let Some(rt) = &mut self.robot_token {
            let now = now_ns();
            if n > 0 {
                rt.last_ns = now;
                if rt.token.is_none() {
                    rt.token = rt.session.liveliness().declare_token(rt.key.clone()).wait().ok();
                }
            } else if rt.token.is_some() && now.saturating_sub(rt.last_ns) > 1_000_000_000 {
                // The robot fell silent: withdraw its token.
                if let Some(t) = rt.token.take() {
                    let _ = t.undeclare().wait();
                }
            }
        }
        Ok(n)
    }

    fn sends_states(&self) -> bool {
        self.robot_token.is_some()
    }
}

/// zenoh -> iceoryx2 for one topic this host consumes: published from
/// zenoh's receive thread as the message arrives (thread-safe ports), so no
/// thread has to be woken to forward it.
struct Inbound {
    kind: &'static str,
    received: Arc<AtomicU64>,
    _callback: RemoteCallback,
}

/// The hosts that own (publish) `topic`: a robot's host its states and
/// acks; the station shard that supervises a robot, and that shard's
/// standby, its commands and decisions (the station is the one authority
/// over the robots); a shard's host its own station streams; an operator's
/// host its actions.
fn owners<'a>(d: &'a Deployment, topic: &Topic) -> Vec<&'a HostConfig> {
    match topic {
        Topic::RobotState(j) | Topic::CommandAck(j) => d.host_of_robot(*j).into_iter().collect(),
        Topic::Command(j) | Topic::Decision(j) => d.supervisors_of_robot(*j),
        Topic::Request(k) | Topic::Status(k) | Topic::Alerts(k) | Topic::Reply(k) => {
            d.shard(*k).and_then(|s| d.host(&s.host)).into_iter().collect()
        }
        Topic::OperatorAction(name) => d.host_of_operator(*name).into_iter().collect(),
        // Each host's launcher speaks of its own processes, on its host.
        Topic::Supervision | Topic::StationWake | Topic::OperatorWake => Vec::new(),
    }
}

/// Whether `host` consumes `topic`.
fn consumes(scenario: &Scenario, d: &Deployment, host: &HostConfig, topic: &Topic) -> bool {
    let supervises = |j: u32| d.supervisors_of_robot(j).iter().any(|h| h.name == host.name);
    match topic {
        Topic::RobotState(j) => {
            supervises(*j) || (scenario.inter_robot.is_some() && !host.robots.is_empty())
        }
        Topic::Command(j) => host.robots.contains(j),
        Topic::CommandAck(j) => supervises(*j) || host.operator,
        Topic::Request(_) | Topic::Decision(_) => host.operator,
        Topic::Alerts(_) | Topic::Reply(_) => host.operator || !host.operators.is_empty(),
        Topic::OperatorAction(_) => host.station,
        // Every shard hears every other shard's heartbeat.
        Topic::Status(_) => d.is_sharded() && host.station,
        Topic::Supervision | Topic::StationWake | Topic::OperatorWake => false,
    }
}

/// Runs the bridge of `opts.host` until it is told to stop.
pub fn run_bridge(
    scenario: &Scenario,
    deployment: &Deployment,
    opts: &BridgeOptions,
) -> Result<BridgeStats, BridgeError> {
    let me = deployment
        .host(&opts.host)
        .ok_or_else(|| BridgeError::UnknownHost(opts.host.clone()))?
        .clone();
    let bus = ThreadSafeBus::open_thread_safe(
        &BusConfig::for_scenario(scenario, &opts.domain),
        &format!("bridge-{}", me.name),
    )?;
    let swarm = scenario.name.as_str();
    if deployment.security.mode == SecurityMode::None {
        tracing::warn!(
            host = %me.name,
            "security mode `none`: zenoh links are plain TCP and any peer that reaches an \
             endpoint may read and send every topic; use mode `mtls` (see `swarm certs`)"
        );
    }
    let security = SessionSecurity::of_host(deployment, &me.name);
    let times = (opts.lease, Duration::from_secs(60));
    let remote =
        RemoteBus::open(&me.zenoh, &security, &me.name, swarm, times, &|| bus.terminated())?;
    let mut links = Links::open(scenario, deployment, &me, &bus, &remote)?;
    let liveliness = Liveliness::declare(&remote, &me, swarm)?;
    // Robot states wake the outbound loop at once (agents notify the
    // station's wake event after each state); everything else is picked up
    // at the next tick (~4 ms). A host without robot states to
    // send does not listen: on the station's host that event is the
    // station's, and waking this loop too would make it race the station
    // for a core on every injected state.
    let sends_states = links.pumps.iter().any(|p| p.sends_states());
    let wake = if sends_states { Some(bus.listener(&Topic::StationWake)?) } else { None };
    tracing::info!(
        host = %me.name,
        outbound = links.pumps.len(),
        inbound = links.inbound.len(),
        "bridge ready"
    );

    let mut forwarder = Forwarder {
        bus: &bus,
        wake,
        until_ns: opts.until_ns,
        writers: DeploymentWriters::new(&opts.domain),
    };
    let mut pumped = Pumped::default();
    forwarder.run(&mut links.pumps, &remote, &mut pumped)?;
    let mut stats = BridgeStats {
        host: me.name.clone(),
        sent: pumped.sent,
        foreign_writer: pumped.foreign_writer,
        ..BridgeStats::default()
    };
    links.count(&mut stats);
    liveliness.count(&mut stats);
    let drops = remote.drops();
    stats.own_origin = drops.own_origin;
    stats.malformed = drops.malformed;
    stats.version_mismatch = drops.version_mismatch;
    stats.wrong_topic = drops.wrong_topic;
    stats.acl_denied = crate::acl_audit::denied();
    stats.cpu_seconds = swarm_runtime::usage::cpu_seconds();
    stats.peak_rss_kb = swarm_runtime::usage::peak_rss_kb();
    if let Some(path) = &opts.stats {
        write_json(path, &stats)?;
    }
    tracing::info!(stats = ?stats, "bridge done");
    let _ = remote.close();
    Ok(stats)
}

/// What one host's bridge does with one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Route {
    /// iceoryx2 -> zenoh: the host owns it and another host consumes it.
    Send,
    /// zenoh -> iceoryx2: the host consumes it and another host owns it.
    Receive,
    /// Both: a topic with two owners (a robot's commands or decisions: its
    /// shard and that shard's standby) on a host that owns it and consumes
    /// what the other sends. The outbound side skips what this bridge
    /// itself injected, and zenoh drops a session's own messages, so
    /// nothing circles.
    Both,
    /// Nothing: it stays on (or never reaches) the host.
    Neither,
}

/// What `me`'s bridge does with `topic`: only an owner sends, only what
/// someone elsewhere consumes leaves it, and a host takes a topic from
/// zenoh only if another host owns it (so an owner never takes its own
/// topic back).
fn route(scenario: &Scenario, deployment: &Deployment, me: &HostConfig, topic: &Topic) -> Route {
    let owners = owners(deployment, topic);
    let owns = owners.iter().any(|h| h.name == me.name);
    let elsewhere = |h: &HostConfig| h.name != me.name && consumes(scenario, deployment, h, topic);
    let sends = owns && deployment.hosts.iter().any(elsewhere);
    let receives =
        consumes(scenario, deployment, me, topic) && owners.iter().any(|h| h.name != me.name);
    match (sends, receives) {
        (true, true) => Route::Both,
        (true, false) => Route::Send,
        (false, true) => Route::Receive,
        (false, false) => Route::Neither,
    }
}

/// The topics of a swarm of `robots` under `deployment` that a bridge may
/// carry: every message topic, with one action topic per operator name the
/// manifest declares (events stay on their host).
fn bridged_topics(deployment: &Deployment, robots: u32) -> Vec<Topic> {
    let mut topics: Vec<Topic> = (1..=robots)
        .flat_map(|j| {
            [Topic::RobotState(j), Topic::Command(j), Topic::CommandAck(j), Topic::Decision(j)]
        })
        .collect();
    for shard in deployment.shards() {
        let k = shard.id;
        topics.extend([Topic::Request(k), Topic::Status(k), Topic::Alerts(k), Topic::Reply(k)]);
    }
    let operators = deployment.hosts.iter().flat_map(|h| deployment.operators_of(h));
    topics.extend(operators.map(Topic::OperatorAction));
    topics
}

/// This host's links: a pump per topic it owns and another host consumes,
/// an inbound callback per topic it consumes from elsewhere.
struct Links {
    pumps: Vec<Box<dyn Pump>>,
    inbound: Vec<Inbound>,
    /// Messages from zenoh that could not be published into iceoryx2.
    inject_failed: Arc<AtomicU64>,
}

impl Links {
    fn open(
        scenario: &Scenario,
        deployment: &Deployment,
        me: &HostConfig,
        bus: &ThreadSafeBus,
        remote: &RemoteBus,
    ) -> Result<Self, BridgeError> {
        let mut links =
            Links { pumps: Vec::new(), inbound: Vec::new(), inject_failed: Arc::default() };
        for topic in &bridged_topics(deployment, scenario.robot_count() as u32) {
            let route = route(scenario, deployment, me, topic);
            match route {
                Route::Send | Route::Both => {
                    let robot_token = match topic {
                        Topic::RobotState(j) => Some(RobotToken {
                            session: remote.session().clone(),
                            key: format!("swarm/{}/alive/robot/{j}", scenario.name),
                            token: None,
                            last_ns: 0,
                        }),
                        _ => None,
                    };
                    let skip_own = route == Route::Both;
                    links.pumps.push(outbound(bus, remote, topic, robot_token, skip_own)?);
                }
                Route::Receive | Route::Neither => {}
            }
            if matches!(route, Route::Receive | Route::Both) {
                let inbound = inbound_topic(bus, remote, me, topic, &links.inject_failed)?;
                links.inbound.push(inbound);
            }
        }
        Ok(links)
    }

    /// Adds what the inbound links received and failed to inject to `stats`.
    fn count(self, stats: &mut BridgeStats) {
        for i in self.inbound {
            *stats.received.entry(i.kind).or_default() += i.received.load(Ordering::Relaxed);
        }
        stats.inject_failed = self.inject_failed.load(Ordering::Relaxed);
    }
}

/// The bridge's zenoh liveliness: a token for the host, and on the
/// station's host a subscriber that counts (and logs) other hosts' robots
/// appearing and vanishing.
struct Liveliness {
    alive: Arc<AtomicU64>,
    gone: Arc<AtomicU64>,
    _subscriber: Option<zenoh::pubsub::Subscriber<()>>,
    _host_token: LivelinessToken,
}

impl Liveliness {
    fn declare(remote: &RemoteBus, me: &HostConfig, swarm: &str) -> Result<Self, BridgeError> {
        let zenoh_err = |e: zenoh::Error| RemoteError::Zenoh(e.to_string());
        let alive = Arc::new(AtomicU64::new(0));
        let gone = Arc::new(AtomicU64::new(0));
        let subscriber = if me.station {
            let (a, g) = (alive.clone(), gone.clone());
            let on_change = move |s: Sample| {
                let key = s.key_expr().as_str().to_string();
                match s.kind() {
                    SampleKind::Put => {
                        a.fetch_add(1, Ordering::Relaxed);
                        tracing::info!(%key, "liveliness: alive");
                    }
                    SampleKind::Delete => {
                        g.fetch_add(1, Ordering::Relaxed);
                        tracing::warn!(%key, "liveliness: gone");
                    }
                }
            };
            let liveliness = remote.session().liveliness();
            let declared = liveliness.declare_subscriber(format!("swarm/{swarm}/alive/**"));
            Some(declared.callback(on_change).wait().map_err(zenoh_err)?)
        } else {
            None
        };
        let host_token = remote
            .session()
            .liveliness()
            .declare_token(format!("swarm/{swarm}/alive/host/{}", me.name))
            .wait()
            .map_err(zenoh_err)?;
        Ok(Self { alive, gone, _subscriber: subscriber, _host_token: host_token })
    }

    /// Adds the liveliness changes seen to `stats`.
    fn count(&self, stats: &mut BridgeStats) {
        stats.liveliness_alive = self.alive.load(Ordering::Relaxed);
        stats.liveliness_dropped = self.gone.load(Ordering::Relaxed);
    }
}

/// The iceoryx2 -> zenoh loop: wait for work, forward it, report; until a
/// signal or the deadline says stop.
struct Forwarder<'a> {
    bus: &'a ThreadSafeBus,
    /// The agents' wake event, if this host sends robot states.
    wake: Option<Listener<IpcThreadSafe>>,
    until_ns: Option<u64>,
    /// Whose local states and commands leave the host.
    writers: DeploymentWriters,
}

impl Forwarder<'_> {
    fn run(
        &mut self,
        pumps: &mut [Box<dyn Pump>],
        remote: &RemoteBus,
        pumped: &mut Pumped,
    ) -> Result<(), BridgeError> {
        let mut last_report = Instant::now();
        while self.wait_for_work()? {
            let mut moved = 0;
            for p in pumps.iter_mut() {
                moved += p.pump(&mut self.writers, pumped)?;
            }
            if moved > 0 {
                // Let zenoh's send task, just woken, run before this loop's
                // own bookkeeping (see the inbound callback).
                std::thread::yield_now();
            }
            if last_report.elapsed() >= Duration::from_secs(5) {
                last_report = Instant::now();
                tracing::info!(
                    sent = ?pumped.sent,
                    foreign_writer = pumped.foreign_writer,
                    drops = ?remote.drops(),
                    "bridge counters"
                );
            }
        }
        Ok(())
    }

    /// Sleeps until robot states arrive or the next tick; `false` once the
    /// bridge is to stop (a termination signal, or the deadline passed).
    fn wait_for_work(&self) -> Result<bool, BridgeError> {
        let waited = match &self.wake {
            Some(w) => w.wait(Duration::from_millis(1)).map(drop),
            // The same ~4 ms cadence as a listener's 1 ms timed wait (the kernel tick).
            None => self.bus.wait(Duration::from_millis(4)).map_err(BusError::from),
        };
        match waited {
            Err(BusError::Terminated) => return Ok(false),
            r => r?,
        }
        Ok(!(self.bus.terminated() || self.until_ns.is_some_and(|u| now_ns() >= u)))
    }
}

fn outbound(
    bus: &ThreadSafeBus,
    remote: &RemoteBus,
    topic: &Topic,
    robot_token: Option<RobotToken>,
    skip_own: bool,
) -> Result<Box<dyn Pump>, BridgeError> {
    fn make<T: Wire>(
        bus: &ThreadSafeBus,
        remote: &RemoteBus,
        topic: &Topic,
        robot_token: Option<RobotToken>,
        skip_own: bool,
    ) -> Result<Box<dyn Pump>, BridgeError> {
        Ok(Box::new(Outbound::<T> {
            sub: bus.subscriber::<T>(topic)?,
            written: Written::of(topic),
            skip_own,
            publisher: remote.publisher::<T>(topic)?,
            robot_token,
        }))
    }
    by_message_type!(topic.kind(), T => make::<T>(bus, remote, topic, robot_token, skip_own),
        events => unreachable!("event topics are not bridged"))
}

fn inbound_topic(
    bus: &ThreadSafeBus,
    remote: &RemoteBus,
    me: &HostConfig,
    topic: &Topic,
    failed: &Arc<AtomicU64>,
) -> Result<Inbound, BridgeError> {
    fn make<T: Wire>(
        bus: &ThreadSafeBus,
        remote: &RemoteBus,
        topic: &Topic,
        wake: Option<Notifier<IpcThreadSafe>>,
        failed: Arc<AtomicU64>,
    ) -> Result<Inbound, BridgeError> {
        // A robot's state wakes the station with the robot's id, as its
        // agent does on its own host: the station drains only that robot.
        let wake_id = match topic {
            Topic::RobotState(robot) => *robot as usize,
            _ => 0,
        };
        let publisher: Publisher<T, IpcThreadSafe> = bus.publisher::<T>(topic)?;
        let received = Arc::new(AtomicU64::new(0));
        let count = received.clone();
        let callback = remote.on_message::<T>(topic, move |m| {
            match publisher
                .publish(&m)
                .and_then(|()| wake.as_ref().map_or(Ok(()), |w| w.notify_id(wake_id)))
            {
                Ok(()) => {
                    count.fetch_add(1, Ordering::Relaxed);
                    // The consumer was woken through a socket, which the
                    // kernel treats as a hand-over: it queues the consumer
                    // on this core, expecting this thread to sleep. zenoh's
                    // thread goes on for a while, so let the consumer run
                    // now (measured: the last hop 38 -> 18 µs p50 on 2 cores).
                    std::thread::yield_now();
                }
                // Counted; only the first is logged (a full or vanished bus is not transient).
                Err(e) => {
                    if failed.fetch_add(1, Ordering::Relaxed) == 0 {
                        tracing::warn!("could not forward a message into iceoryx2: {e}");
                    }
                }
            }
        })?;
        Ok(Inbound { kind: T::NAME, received, _callback: callback })
    }
    // What arrives for the station or the operators wakes them.
    let wake = match topic {
        Topic::RobotState(_) | Topic::OperatorAction(_) if me.station => {
            Some(bus.notifier(&Topic::StationWake)?)
        }
        Topic::Request(_) | Topic::Alerts(_) | Topic::Reply(_) => {
            Some(bus.notifier(&Topic::OperatorWake)?)
        }
        _ => None,
    };
    by_message_type!(topic.kind(), T => make::<T>(bus, remote, topic, wake, failed.clone()),
        events => unreachable!("event topics are not bridged"))
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use swarm_runtime::msg::OperatorName;
    use swarm_runtime::shard::Shard;

    use super::*;

    /// The names of the hosts that own `topic`.
    fn owner_names(d: &Deployment, topic: &Topic) -> Vec<String> {
        owners(d, topic).iter().map(|h| h.name.clone()).collect()
    }

    fn scenario() -> Scenario {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
        Scenario::load(&root.join("deploy/scenarios/paper.toml")).unwrap()
    }

    /// Robots on `robots` (which also has the operators ana and bo),
    /// station and scripted operator on `station`, a console host `desk`
    /// with cy, and a host `idle` with neither.
    fn deployment() -> Deployment {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("hosts.toml");
        let host = |name: &str, extra: &str| {
            format!(
                "[[hosts]]\nname = \"{name}\"\naddress = \"127.0.0.1\"\n{extra}\n\
                 zenoh = {{ mode = \"client\", connect = [\"tcp/127.0.0.1:7447\"] }}\n"
            )
        };
        let text = [
            host("robots", "robots = [1, 2, 3]\noperators = [\"ana\", \"bo\"]"),
            host("station", "station = true\noperator = true"),
            host("desk", "operators = [\"cy\"]"),
            host("idle", ""),
        ]
        .concat();
        std::fs::write(&path, text).unwrap();
        Deployment::load(&path, 3).unwrap()
    }

    fn action(name: &str) -> Topic {
        Topic::OperatorAction(OperatorName::new(name).unwrap())
    }

    /// The hosts that consume `topic`.
    fn consumers(s: &Scenario, d: &Deployment, topic: &Topic) -> Vec<String> {
        d.hosts.iter().filter(|h| consumes(s, d, h, topic)).map(|h| h.name.clone()).collect()
    }

    #[test]
    fn the_station_owns_commands_alerts_and_replies() {
        let (s, d) = (scenario(), deployment());
        for topic in [Topic::Command(2), Topic::Alerts(Shard::WHOLE), Topic::Reply(Shard::WHOLE)] {
            assert_eq!(owner_names(&d, &topic), ["station"], "{topic}");
        }
        assert_eq!(consumers(&s, &d, &Topic::Command(2)), ["robots"]);
        // Every host with operators, the scripted one's included.
        for topic in [Topic::Alerts(Shard::WHOLE), Topic::Reply(Shard::WHOLE)] {
            assert_eq!(consumers(&s, &d, &topic), ["robots", "station", "desk"], "{topic}");
        }
    }

    #[test]
    fn an_operators_actions_go_from_its_host_to_the_station() {
        let (s, d) = (scenario(), deployment());
        for (name, host) in [("ana", "robots"), ("bo", "robots"), ("cy", "desk")] {
            let topic = action(name);
            assert_eq!(owner_names(&d, &topic), [host], "{name}");
            assert_eq!(consumers(&s, &d, &topic), ["station"], "{name}");
        }
        // The scripted operator's default name, on the station's own host:
        // owned and consumed there, so it never crosses zenoh.
        let scripted = action(swarm_runtime::deployment::DEFAULT_OPERATOR);
        assert_eq!(owner_names(&d, &scripted), ["station"]);
        // A name the manifest does not declare has no owner: nobody sends it.
        assert!(owners(&d, &action("eve")).is_empty());
    }

    #[test]
    fn every_declared_operator_has_its_action_topic() {
        let d = deployment();
        let topics = bridged_topics(&d, 3);
        let actions: Vec<Topic> =
            topics.iter().filter(|t| matches!(t, Topic::OperatorAction(_))).copied().collect();
        let expected: Vec<Topic> =
            ["ana", "bo", swarm_runtime::deployment::DEFAULT_OPERATOR, "cy"].map(action).into();
        assert_eq!(actions, expected);
        for t in [
            Topic::Alerts(Shard::WHOLE),
            Topic::Reply(Shard::WHOLE),
            Topic::Request(Shard::WHOLE),
            Topic::Status(Shard::WHOLE),
            Topic::Command(3),
        ] {
            assert!(topics.contains(&t), "{t}");
        }
        assert!(!topics.iter().any(Topic::is_event));
    }

    /// The hosts whose bridge does `what` with `topic`.
    fn hosts_that(s: &Scenario, d: &Deployment, topic: &Topic, what: Route) -> Vec<String> {
        let doing = |h: &&HostConfig| route(s, d, h, topic) == what;
        d.hosts.iter().filter(doing).map(|h| h.name.clone()).collect()
    }

    #[test]
    fn each_topic_has_one_sender_and_reaches_its_consumers() {
        let (s, d) = (scenario(), deployment());
        for topic in bridged_topics(&d, 3) {
            let senders = hosts_that(&s, &d, &topic, Route::Send);
            let receivers = hosts_that(&s, &d, &topic, Route::Receive);
            let own = owner_names(&d, &topic).pop();
            let mut elsewhere = consumers(&s, &d, &topic);
            elsewhere.retain(|h| Some(h) != own.as_ref());
            assert_eq!(receivers, elsewhere, "{topic}");
            let expected: Vec<String> = own.filter(|_| !elsewhere.is_empty()).into_iter().collect();
            assert_eq!(senders, expected, "{topic}");
        }
        let station = d.station_host();
        assert_eq!(route(&s, &d, station, &Topic::Alerts(Shard::WHOLE)), Route::Send);
        assert_eq!(route(&s, &d, station, &action("cy")), Route::Receive);
        // The scripted operator acts from the station's host: no zenoh hop.
        let scripted = action(swarm_runtime::deployment::DEFAULT_OPERATOR);
        assert_eq!(route(&s, &d, station, &scripted), Route::Neither);
        let desk = d.host("desk").unwrap();
        assert_eq!(route(&s, &d, desk, &action("cy")), Route::Send);
        assert_eq!(route(&s, &d, desk, &Topic::Reply(Shard::WHOLE)), Route::Receive);
        assert_eq!(route(&s, &d, desk, &Topic::Request(Shard::WHOLE)), Route::Neither);
        let idle = d.host("idle").unwrap();
        assert!(bridged_topics(&d, 3).iter().all(|t| route(&s, &d, idle, t) == Route::Neither));
    }

    /// The demo's hosts with the station as two shards: `west` on hostA
    /// (robots 1, 2, standby `east`), `east` on hostC (robot 3, the operator).
    fn sharded() -> Deployment {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("hosts.toml");
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/hosts/demo-shards.toml"),
        )
        .unwrap();
        std::fs::write(&path, text).unwrap();
        Deployment::load(&path, 3).unwrap()
    }

    #[test]
    fn shards_send_their_own_streams_and_a_standby_reaches_the_robots_it_may_take_over() {
        let (s, d) = (scenario(), sharded());
        let [a, b, c] = ["hostA", "hostB", "hostC"].map(|h| d.host(h).unwrap());
        let (west, east) = (Shard::new(1).unwrap(), Shard::new(2).unwrap());
        let routes = |t: Topic| [a, b, c].map(|h| route(&s, &d, h, &t));
        use Route::{Neither as N, Receive as R, Send as S};
        // Robot 1's state reaches its shard (on its own host) and the standby.
        assert_eq!(routes(Topic::RobotState(1)), [S, N, R]);
        // Robot 3's reaches its shard only.
        assert_eq!(routes(Topic::RobotState(3)), [N, S, R]);
        // Robot 1's commands: its shard writes them on its host, the
        // standby's come over zenoh.
        assert_eq!(owner_names(&d, &Topic::Command(1)), ["hostA", "hostC"]);
        assert_eq!(routes(Topic::Command(1)), [R, N, S]);
        assert_eq!(routes(Topic::Command(3)), [N, R, S]);
        // Each shard's streams leave its host; each hears the other's status.
        assert_eq!(routes(Topic::Alerts(west)), [S, N, R]);
        assert_eq!(routes(Topic::Alerts(east)), [N, N, N]);
        assert_eq!(routes(Topic::Status(west)), [S, N, R]);
        assert_eq!(routes(Topic::Status(east)), [R, N, S]);
        // The operator's actions reach both shards.
        assert_eq!(routes(action(swarm_runtime::deployment::DEFAULT_OPERATOR)), [R, N, S]);
        let topics = bridged_topics(&d, 3);
        assert!(topics.contains(&Topic::Reply(west)) && topics.contains(&Topic::Reply(east)));
        assert!(!topics.contains(&Topic::Reply(Shard::WHOLE)));
    }
}
