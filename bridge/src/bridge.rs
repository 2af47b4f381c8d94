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
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use serde::Serialize;
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, BusError, Message, Notifier, Publisher, Subscriber};
use swarm_runtime::clock::now_ns;
use swarm_runtime::deployment::{Deployment, HostConfig};
use swarm_runtime::msg::{CommandAck, InterventionCommand, InterventionRequest, RobotState, StationStatus};
use swarm_runtime::topic::Topic;
use zenoh::Wait;
use zenoh::bytes::ZBytes;
use zenoh::liveliness::LivelinessToken;
use zenoh::sample::{Sample, SampleKind};

use crate::envelope::{DecodeError, Payload, decode, encode};
use crate::remote::{self, RemoteError};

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
    /// The inbound thread failed.
    #[error("inbound: {0}")]
    Inbound(String),
}

struct Ctx {
    host: String,
    buf: Vec<u8>,
    stats: BridgeStats,
    last_warning: Option<Instant>,
}

impl Ctx {
    fn dropped(&mut self, key: &str, e: &DecodeError) {
        match e {
            DecodeError::Version(_) => self.stats.version_mismatch += 1,
            DecodeError::WrongTopic { .. } => self.stats.wrong_topic += 1,
            DecodeError::Empty | DecodeError::Malformed(_) => self.stats.malformed += 1,
        }
        // One warning a second at most: a flood of garbage must not flood the log.
        if self.last_warning.is_none_or(|t| t.elapsed() >= Duration::from_secs(1)) {
            self.last_warning = Some(Instant::now());
            tracing::warn!(key, "dropped a payload off the network: {e}");
        }
    }
}

/// A message type the bridge carries.
trait Carried: Message {
    const NAME: &'static str;
    fn wrap(self) -> Payload;
    fn unwrap(p: Payload) -> Option<Self>;
}

macro_rules! carried {
    ($t:ty, $variant:ident, $name:literal) => {
        impl Carried for $t {
            const NAME: &'static str = $name;
            fn wrap(self) -> Payload {
                Payload::$variant(self)
            }
            fn unwrap(p: Payload) -> Option<Self> {
                match p {
                    Payload::$variant(m) => Some(m),
                    _ => None,
                }
            }
        }
    };
}
carried!(RobotState, RobotState, "state");
carried!(InterventionCommand, Command, "command");
carried!(CommandAck, CommandAck, "ack");
carried!(InterventionRequest, Request, "request");
carried!(StationStatus, Status, "status");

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

trait Pump {
    fn pump(&mut self, ctx: &mut Ctx) -> Result<usize, BridgeError>;
}

/// iceoryx2 -> zenoh for one topic this host owns.
struct Outbound<T: Carried> {
    sub: Subscriber<T>,
    key: String,
    publisher: zenoh::pubsub::Publisher<'static>,
    robot_token: Option<RobotToken>,
}

struct RobotToken {
    session: zenoh::Session,
    key: String,
    token: Option<LivelinessToken>,
    last_ns: u64,
}

impl<T: Carried> Pump for Outbound<T> {
    fn pump(&mut self, ctx: &mut Ctx) -> Result<usize, BridgeError> {
        let mut failed = None;
        let n = self.sub.drain(|m| {
            encode(&ctx.host, &m.wrap(), &mut ctx.buf);
            if let Err(e) = self.publisher.put(ctx.buf.as_slice()).wait() {
                failed = Some(e.to_string());
            }
        })?;
        if let Some(e) = failed {
            tracing::warn!(key = %self.key, "zenoh put failed: {e}");
        }
        *ctx.stats.sent.entry(T::NAME).or_default() += n as u64;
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
}

/// zenoh -> iceoryx2 for one topic this host consumes. Lives on the inbound
/// thread, fed by the zenoh subscriber's callback through a channel, so an
/// arrival is forwarded at once (an iceoryx2 timed wait here would round to
/// the kernel's 4 ms tick).
trait Inject {
    fn inject(&mut self, bytes: &[u8], ctx: &mut Ctx) -> Result<bool, BridgeError>;
    fn wake(&self) -> Result<(), BridgeError>;
}

struct Inbound<T: Carried> {
    topic: Topic,
    key: String,
    publisher: Publisher<T>,
    wake: Option<Notifier>,
}

impl<T: Carried> Inject for Inbound<T> {
    fn inject(&mut self, bytes: &[u8], ctx: &mut Ctx) -> Result<bool, BridgeError> {
        match decode(bytes, &self.topic) {
            Ok(env) if env.origin == ctx.host => ctx.stats.own_origin += 1,
            Ok(env) => {
                if let Some(m) = T::unwrap(env.payload) {
                    self.publisher.publish(&m)?;
                    *ctx.stats.received.entry(T::NAME).or_default() += 1;
                    return Ok(true);
                }
            }
            Err(e) => ctx.dropped(&self.key, &e),
        }
        Ok(false)
    }

    fn wake(&self) -> Result<(), BridgeError> {
        if let Some(w) = &self.wake {
            w.notify()?;
        }
        Ok(())
    }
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
        Topic::RobotState(_) => host.station || (scenario.inter_robot.is_some() && !host.robots.is_empty()),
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
pub fn run_bridge(scenario: &Scenario, deployment: &Deployment, opts: &BridgeOptions) -> Result<BridgeStats, BridgeError> {
    let me = deployment
        .host(&opts.host)
        .ok_or_else(|| BridgeError::UnknownHost(opts.host.clone()))?
        .clone();
    let bus = Bus::open(&bus_config(scenario, &opts.domain), &format!("bridge-{}", me.name))?;
    let session = remote::open(&me.zenoh, opts.lease, Duration::from_secs(60), &|| bus.terminated())?;
    let swarm = scenario.name.as_str();
    let n = scenario.robot_count() as u32;
    let mut topics: Vec<Topic> = (1..=n)
        .flat_map(|j| [Topic::RobotState(j), Topic::Command(j), Topic::CommandAck(j)])
        .collect();
    topics.extend([Topic::Request, Topic::Status]);

    let mut pumps: Vec<Box<dyn Pump>> = Vec::new();
    let mut inbound_topics: Vec<Topic> = Vec::new();
    for topic in &topics {
        let key = topic.path(swarm);
        let owned = owner(deployment, topic).is_some_and(|h| h.name == me.name);
        if owned {
            // Only what someone elsewhere consumes leaves the host.
            if !deployment.hosts.iter().any(|h| h.name != me.name && consumes(scenario, h, topic)) {
                continue;
            }
            // Express: send at once instead of batching (latency over throughput).
            let publisher = session
                .declare_publisher(key.clone())
                .express(true)
                .wait()
                .map_err(|e| RemoteError::Zenoh(e.to_string()))?;
            let robot_token = match topic {
                Topic::RobotState(j) => Some(RobotToken {
                    session: session.clone(),
                    key: format!("swarm/{swarm}/alive/robot/{j}"),
                    token: None,
                    last_ns: 0,
                }),
                _ => None,
            };
            pumps.push(outbound(&bus, topic, key, publisher, robot_token)?);
        } else if consumes(scenario, &me, topic) {
            inbound_topics.push(*topic);
        }
    }
    let inbound = InboundThread::start(scenario, &opts.domain, &me, &inbound_topics)?;
    let mut subscribers = Vec::with_capacity(inbound_topics.len());
    for (i, topic) in inbound_topics.iter().enumerate() {
        let tx = inbound.sender();
        subscribers.push(
            session
                .declare_subscriber(topic.path(swarm))
                .callback(move |s: Sample| {
                    let _ = tx.send((i, s.payload().clone()));
                })
                .wait()
                .map_err(|e| RemoteError::Zenoh(e.to_string()))?,
        );
    }

    let alive = Arc::new(AtomicU64::new(0));
    let gone = Arc::new(AtomicU64::new(0));
    let _liveliness = if me.station {
        let (a, g) = (alive.clone(), gone.clone());
        Some(
            session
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
    let _host_token = session
        .liveliness()
        .declare_token(format!("swarm/{swarm}/alive/host/{}", me.name))
        .wait()
        .map_err(|e| RemoteError::Zenoh(e.to_string()))?;
    // Robot states wake the outbound loop at once; commands, acks and
    // requests are picked up at the next tick (~4 ms).
    let wake = bus.listener(&Topic::StationWake)?;
    tracing::info!(host = %me.name, pumps = pumps.len(), "bridge ready");

    let mut ctx = Ctx {
        host: me.name.clone(),
        buf: Vec::with_capacity(512),
        stats: BridgeStats {
            host: me.name.clone(),
            ..BridgeStats::default()
        },
        last_warning: None,
    };
    let mut last_report = Instant::now();
    loop {
        match wake.wait(Duration::from_millis(1)) {
            Err(BusError::Terminated) => break,
            r => r?,
        };
        if bus.terminated() || opts.until_ns.is_some_and(|u| now_ns() >= u) {
            break;
        }
        for p in &mut pumps {
            p.pump(&mut ctx)?;
        }
        if last_report.elapsed() >= Duration::from_secs(5) {
            last_report = Instant::now();
            tracing::info!(sent = ?ctx.stats.sent, received = ?ctx.stats.received, malformed = ctx.stats.malformed, "bridge counters");
        }
    }
    drop(subscribers);
    let inbound_stats = inbound.stop()?;
    ctx.stats.received = inbound_stats.received;
    ctx.stats.own_origin = inbound_stats.own_origin;
    ctx.stats.malformed = inbound_stats.malformed;
    ctx.stats.version_mismatch = inbound_stats.version_mismatch;
    ctx.stats.wrong_topic = inbound_stats.wrong_topic;
    ctx.stats.liveliness_alive = alive.load(Ordering::Relaxed);
    ctx.stats.liveliness_dropped = gone.load(Ordering::Relaxed);
    if let Some(path) = &opts.stats {
        let mut text = serde_json::to_string_pretty(&ctx.stats).map_err(std::io::Error::other)?;
        text.push('\n');
        std::fs::write(path, text)?;
    }
    tracing::info!(stats = ?ctx.stats, "bridge done");
    let _ = session.close().wait();
    Ok(ctx.stats)
}

fn outbound(
    bus: &Bus,
    topic: &Topic,
    key: String,
    publisher: zenoh::pubsub::Publisher<'static>,
    robot_token: Option<RobotToken>,
) -> Result<Box<dyn Pump>, BridgeError> {
    fn make<T: Carried>(
        bus: &Bus,
        topic: &Topic,
        key: String,
        publisher: zenoh::pubsub::Publisher<'static>,
        robot_token: Option<RobotToken>,
    ) -> Result<Box<dyn Pump>, BridgeError> {
        Ok(Box::new(Outbound::<T> {
            sub: bus.subscriber::<T>(topic)?,
            key,
            publisher,
            robot_token,
        }))
    }
    by_message_type!(topic, make(bus, topic, key, publisher, robot_token))
}

/// The inbound side: its own thread and iceoryx2 node (ports are not
/// `Send`), fed by zenoh callbacks through a channel.
struct InboundThread {
    tx: mpsc::Sender<(usize, ZBytes)>,
    stop: Arc<AtomicBool>,
    handle: std::thread::JoinHandle<Result<BridgeStats, String>>,
}

impl InboundThread {
    fn start(scenario: &Scenario, domain: &str, me: &HostConfig, topics: &[Topic]) -> Result<Self, BridgeError> {
        let (tx, rx) = mpsc::channel::<(usize, ZBytes)>();
        let (ready_tx, ready_rx) = mpsc::channel::<Result<(), String>>();
        let stop = Arc::new(AtomicBool::new(false));
        let (config, me, topics, flag) = (bus_config(scenario, domain), me.clone(), topics.to_vec(), stop.clone());
        let handle = std::thread::Builder::new()
            .name("bridge-inbound".into())
            .spawn(move || {
                let setup = || -> Result<(Bus, Vec<Box<dyn Inject>>), BridgeError> {
                    let bus = Bus::open(&config, &format!("bridge-{}-in", me.name))?;
                    let mut injects = Vec::with_capacity(topics.len());
                    for t in &topics {
                        injects.push(inbound(&bus, &me, t, t.path(&config.swarm))?);
                    }
                    Ok((bus, injects))
                };
                let (_bus, mut injects) = match setup() {
                    Ok(v) => {
                        let _ = ready_tx.send(Ok(()));
                        v
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e.to_string()));
                        return Err(e.to_string());
                    }
                };
                let mut ctx = Ctx {
                    host: me.name.clone(),
                    buf: Vec::new(),
                    stats: BridgeStats::default(),
                    last_warning: None,
                };
                let mut woken = vec![false; injects.len()];
                while !flag.load(Ordering::Relaxed) {
                    let Ok(first) = rx.recv_timeout(Duration::from_millis(50)) else { continue };
                    // Forward everything that is there, then wake each consumer once.
                    for (i, bytes) in std::iter::once(first).chain(rx.try_iter()) {
                        woken[i] |= injects[i].inject(&bytes.to_bytes(), &mut ctx).map_err(|e| e.to_string())?;
                    }
                    for (i, w) in woken.iter_mut().enumerate().filter(|(_, w)| **w) {
                        injects[i].wake().map_err(|e| e.to_string())?;
                        *w = false;
                    }
                }
                Ok(ctx.stats)
            })?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self { tx, stop, handle }),
            Ok(Err(e)) => Err(BridgeError::Inbound(e)),
            Err(_) => Err(BridgeError::Inbound("the inbound thread died while starting".into())),
        }
    }

    fn sender(&self) -> mpsc::Sender<(usize, ZBytes)> {
        self.tx.clone()
    }

    fn stop(self) -> Result<BridgeStats, BridgeError> {
        self.stop.store(true, Ordering::Relaxed);
        drop(self.tx);
        self.handle
            .join()
            .map_err(|_| BridgeError::Inbound("the inbound thread panicked".into()))?
            .map_err(BridgeError::Inbound)
    }
}

fn inbound(bus: &Bus, me: &HostConfig, topic: &Topic, key: String) -> Result<Box<dyn Inject>, BridgeError> {
    fn make<T: Carried>(bus: &Bus, topic: &Topic, key: String, wake: Option<Notifier>) -> Result<Box<dyn Inject>, BridgeError> {
        Ok(Box::new(Inbound::<T> {
            topic: *topic,
            key,
            publisher: bus.publisher::<T>(topic)?,
            wake,
        }))
    }
    let wake = match topic {
        Topic::RobotState(_) if me.station => Some(bus.notifier(&Topic::StationWake)?),
        Topic::Request => Some(bus.notifier(&Topic::OperatorWake)?),
        _ => None,
    };
    by_message_type!(topic, make(bus, topic, key, wake))
}
