//! `swarm bridge`: one process per host that carries the deployment's
//! remote topics between the host's iceoryx2 bus and zenoh.
//!
//! Who sends what follows from the manifest (ownership), which is what
//! keeps the bridges loop-free: a topic leaves a host only from the host
//! that owns it (robot states and acks from the robot's host, commands from
//! the operator's host, requests and status from the station's host), and
//! enters a host only where something consumes it. Every message is tagged
//! with its origin host; one that comes back to its origin is counted and
//! dropped, never re-published. Bytes that fail to decode are counted,
//! logged (rate-limited) and dropped. Each local robot has a zenoh
//! liveliness token while its samples flow.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;
use swarm_runtime::Scenario;
use swarm_runtime::bus::{
    BusConfig, BusError, IpcThreadSafe, Notifier, Publisher, Subscriber, ThreadSafeBus,
};
use swarm_runtime::clock::now_ns;
use swarm_runtime::deployment::{Deployment, HostConfig};
use swarm_runtime::envelope::Wire;
use swarm_runtime::msg::{
    CommandAck, InterventionCommand, InterventionRequest, RobotState, StationStatus,
};
use swarm_runtime::remote::{RemoteBus, RemoteCallback, RemoteError, RemotePublisher};
use swarm_runtime::topic::Topic;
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

/// Calls the generic `$f::<T>($args)` with `T` the message type of `$topic`.
macro_rules! by_message_type {
    ($topic:expr, $f:ident($($arg:expr),*)) => {
        match $topic {
            Topic::RobotState(_) => $f::<RobotState>($($arg),*),
            Topic::Command(_) => $f::<InterventionCommand>($($arg),*),
            Topic::CommandAck(_) => $f::<CommandAck>($($arg),*),
            Topic::Request => $f::<InterventionRequest>($($arg),*),
            Topic::Status => $f::<StationStatus>($($arg),*),
            Topic::StationWake | Topic::OperatorWake => unreachable!("event topics are not bridged"),
        }
    };
}

/// iceoryx2 -> zenoh for one topic this host owns.
trait Pump {
    fn pump(&mut self, sent: &mut BTreeMap<&'static str, u64>) -> Result<usize, BridgeError>;
    /// Whether this pump carries a robot's states (woken by the agents' events).
    fn sends_states(&self) -> bool;
}

struct Outbound<T: Wire> {
    sub: Subscriber<T, IpcThreadSafe>,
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
    fn pump(&mut self, sent: &mut BTreeMap<&'static str, u64>) -> Result<usize, BridgeError> {
        let mut failed = None;
        let n = self.sub.drain(|m| {
            if let Err(e) = self.publisher.publish(m) {
                failed = Some(e);
            }
        })?;
        if let Some(e) = failed {
            tracing::warn!("{e}");
        }
        *sent.entry(T::NAME).or_default() += n as u64;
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

/// Which host owns (publishes) `topic`.
fn owner<'a>(d: &'a Deployment, topic: &Topic) -> Option<&'a HostConfig> {
    match topic {
        Topic::RobotState(j) | Topic::CommandAck(j) => d.host_of_robot(*j),
        Topic::Command(_) => Some(d.operator_host()),
        Topic::Request | Topic::Status => Some(d.station_host()),
        Topic::StationWake | Topic::OperatorWake => None,
    }
}

/// Whether `host` consumes `topic`.
fn consumes(scenario: &Scenario, host: &HostConfig, topic: &Topic) -> bool {
    match topic {
        Topic::RobotState(_) => {
            host.station || (scenario.inter_robot.is_some() && !host.robots.is_empty())
        }
        Topic::Command(j) => host.robots.contains(j),
        Topic::CommandAck(_) => host.station || host.operator,
        Topic::Request => host.operator,
        Topic::Status => false,
        Topic::StationWake | Topic::OperatorWake => false,
    }
}

/// The iceoryx2 bus of a host of this deployment.
pub fn bus_config(scenario: &Scenario, domain: &str) -> BusConfig {
    BusConfig::new(domain, scenario.name.clone(), scenario.robot_count())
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
        &bus_config(scenario, &opts.domain),
        &format!("bridge-{}", me.name),
    )?;
    let swarm = scenario.name.as_str();
    let remote =
        RemoteBus::open(&me.zenoh, &me.name, swarm, opts.lease, Duration::from_secs(60), &|| {
            bus.terminated()
        })?;
    let n = scenario.robot_count() as u32;
    let mut topics: Vec<Topic> = (1..=n)
        .flat_map(|j| [Topic::RobotState(j), Topic::Command(j), Topic::CommandAck(j)])
        .collect();
    topics.extend([Topic::Request, Topic::Status]);

    let inject_failed = Arc::new(AtomicU64::new(0));
    let mut pumps: Vec<Box<dyn Pump>> = Vec::new();
    let mut inbound: Vec<Inbound> = Vec::new();
    for topic in &topics {
        let owned = owner(deployment, topic).is_some_and(|h| h.name == me.name);
        if owned {
            // Only what someone elsewhere consumes leaves the host.
            if deployment.hosts.iter().any(|h| h.name != me.name && consumes(scenario, h, topic)) {
                let robot_token = match topic {
                    Topic::RobotState(j) => Some(RobotToken {
                        session: remote.session().clone(),
                        key: format!("swarm/{swarm}/alive/robot/{j}"),
                        token: None,
                        last_ns: 0,
                    }),
                    _ => None,
                };
                pumps.push(outbound(&bus, &remote, topic, robot_token)?);
            }
        } else if consumes(scenario, &me, topic) {
            inbound.push(inbound_topic(&bus, &remote, &me, topic, &inject_failed)?);
        }
    }

    let alive = Arc::new(AtomicU64::new(0));
    let gone = Arc::new(AtomicU64::new(0));
    let _liveliness = if me.station {
        let (a, g) = (alive.clone(), gone.clone());
        Some(
            remote
                .session()
                .liveliness()
                .declare_subscriber(format!("swarm/{swarm}/alive/**"))
                .callback(move |s: Sample| {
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
                })
                .wait()
                .map_err(|e| RemoteError::Zenoh(e.to_string()))?,
        )
    } else {
        None
    };
    let _host_token = remote
        .session()
        .liveliness()
        .declare_token(format!("swarm/{swarm}/alive/host/{}", me.name))
        .wait()
        .map_err(|e| RemoteError::Zenoh(e.to_string()))?;
    // Robot states wake the outbound loop at once (agents notify the
    // station's wake event after each state); commands, acks and requests
    // are picked up at the next tick (~4 ms). A host without robot states to
    // send does not listen: on the station's host that event is the
    // station's, and waking this loop too would make it race the station
    // for a core on every injected state.
    let sends_states = pumps.iter().any(|p| p.sends_states());
    let wake = if sends_states { Some(bus.listener(&Topic::StationWake)?) } else { None };
    tracing::info!(host = %me.name, outbound = pumps.len(), inbound = inbound.len(), "bridge ready");

    let mut stats = BridgeStats { host: me.name.clone(), ..BridgeStats::default() };
    let mut last_report = Instant::now();
    loop {
        let waited = match &wake {
            Some(w) => w.wait(Duration::from_millis(1)).map(drop),
            // The same ~4 ms cadence as a listener's 1 ms timed wait (the kernel tick).
            None => bus.wait(Duration::from_millis(4)).map_err(BusError::from),
        };
        match waited {
            Err(BusError::Terminated) => break,
            r => r?,
        }
        if bus.terminated() || opts.until_ns.is_some_and(|u| now_ns() >= u) {
            break;
        }
        let mut moved = 0;
        for p in &mut pumps {
            moved += p.pump(&mut stats.sent)?;
        }
        if moved > 0 {
            // Let zenoh's send task, just woken, run before this loop's
            // own bookkeeping (see the inbound callback).
            std::thread::yield_now();
        }
        if last_report.elapsed() >= Duration::from_secs(5) {
            last_report = Instant::now();
            tracing::info!(sent = ?stats.sent, drops = ?remote.drops(), "bridge counters");
        }
    }
    for i in inbound {
        *stats.received.entry(i.kind).or_default() += i.received.load(Ordering::Relaxed);
    }
    let drops = remote.drops();
    stats.inject_failed = inject_failed.load(Ordering::Relaxed);
    stats.own_origin = drops.own_origin;
    stats.malformed = drops.malformed;
    stats.version_mismatch = drops.version_mismatch;
    stats.wrong_topic = drops.wrong_topic;
    stats.liveliness_alive = alive.load(Ordering::Relaxed);
    stats.liveliness_dropped = gone.load(Ordering::Relaxed);
    if let Some(path) = &opts.stats {
        let mut text = serde_json::to_string_pretty(&stats).map_err(std::io::Error::other)?;
        text.push('\n');
        std::fs::write(path, text)?;
    }
    tracing::info!(stats = ?stats, "bridge done");
    let _ = remote.close();
    Ok(stats)
}

fn outbound(
    bus: &ThreadSafeBus,
    remote: &RemoteBus,
    topic: &Topic,
    robot_token: Option<RobotToken>,
) -> Result<Box<dyn Pump>, BridgeError> {
    fn make<T: Wire>(
        bus: &ThreadSafeBus,
        remote: &RemoteBus,
        topic: &Topic,
        robot_token: Option<RobotToken>,
    ) -> Result<Box<dyn Pump>, BridgeError> {
        Ok(Box::new(Outbound::<T> {
            sub: bus.subscriber::<T>(topic)?,
            publisher: remote.publisher::<T>(topic)?,
            robot_token,
        }))
    }
    by_message_type!(topic, make(bus, remote, topic, robot_token))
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
        let publisher: Publisher<T, IpcThreadSafe> = bus.publisher::<T>(topic)?;
        let received = Arc::new(AtomicU64::new(0));
        let count = received.clone();
        let callback = remote.on_message::<T>(topic, move |m| {
            match publisher
                .publish(&m)
                .and_then(|()| wake.as_ref().map_or(Ok(()), Notifier::notify))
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
    let wake = match topic {
        Topic::RobotState(_) if me.station => Some(bus.notifier(&Topic::StationWake)?),
        Topic::Request => Some(bus.notifier(&Topic::OperatorWake)?),
        _ => None,
    };
    by_message_type!(topic, make(bus, remote, topic, wake, failed.clone()))
}
