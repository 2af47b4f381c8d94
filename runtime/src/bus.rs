//! The on-host bus: typed iceoryx2 publish-subscribe and event services.
//!
//! What this module guarantees:
//!
//! * **Isolation by domain.** A [`Bus`] of domain `D` uses its own iceoryx2
//!   [`Config`] whose file prefix is [`file_prefix`]`(D)` =
//!   `iox2.swarm.D.`; processes of different domains never see each other's
//!   nodes, services or files. The prefix ends in `.`, a character a domain
//!   may not contain, so no domain's prefix is a prefix of another's (`a`
//!   vs. `a_b`), and it never matches iceoryx2's default `iox2_`.
//! * **Identical service settings everywhere.** Every process opens a topic
//!   with `open_or_create` and the settings of [`ServiceSettings::for_topic`]
//!   (benchmark streams: [`ServiceSettings::for_bench`]),
//!   which depend only on the topic and [`BusConfig::robots`]; whichever
//!   process comes first creates the service. iceoryx2 accepts an existing
//!   service whose limits are at least the requested ones, so a deployment
//!   must give every process the same robot count.
//! * **Type safety across processes.** Payloads are the `#[repr(C)]` structs
//!   of [`crate::msg`] with versioned iceoryx2 type names; a process of a
//!   build whose message differs gets [`BusError::IncompatibleType`].
//! * **Zero copy, no serialization.** [`Publisher::publish`] loans a slot in
//!   shared memory, writes the struct into it and sends the offset;
//!   [`Publisher::publish_in_place`] builds the message in the slot itself
//!   and [`Subscriber::try_recv_with`] reads it there (large messages never
//!   touch the stack).
//! * **Bounded start-up.** Opening a service retries transient failures
//!   (a peer is creating or removing it) for [`DEFAULT_OPEN_TIMEOUT`].
//! * **Clean shutdown.** The iceoryx2 node catches SIGINT/SIGTERM (from
//!   [`Bus::open`] on); [`Bus::wait`], [`Bus::terminated`] and
//!   [`Listener::wait`] report it, and the flag is latched for the whole
//!   process (iceoryx2 clears its own flag when it is read).
//! * **Crash recovery.** [`Bus::open`] removes what dead processes of the
//!   domain left behind; [`Bus::clean`] does it without opening a node.
//!
//! Threads: iceoryx2 `ipc` ports are not `Send`, and neither are [`Bus`],
//! [`Publisher`], [`Subscriber`], [`Notifier`] and [`Listener`]: create the
//! bus and its ports on the thread that uses them (one bus per process).
//! [`ThreadSafeBus`] (iceoryx2 `ipc_threadsafe`) has the same API and meets
//! the same services; its ports are `Send + Sync`, at the cost of one
//! uncontended lock per call (the host bridge publishes from zenoh's
//! threads with it).
//!
//! Latency notes (DESIGN §4): connections are made lazily, on the first
//! `publish`/`drain` after a peer appeared, so the first samples after start
//! can miss a subscriber that is still connecting; history (see
//! [`ServiceSettings`]) covers late joiners, but only once the publisher
//! publishes again or calls [`Publisher::update_connections`]. A wake-up
//! never promises a sample: drain after every wait.

use std::fmt;
use std::sync::Arc;
use std::sync::Once;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::node::{NodeState, NodeWaitFailure};
use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

use crate::msg::{CommandAck, InterventionCommand, InterventionRequest, RobotState, StationStatus};
use crate::topic::{BenchTopic, Topic};

/// The iceoryx2 service type of [`Bus`]: single-threaded ports.
pub type Ipc = ipc::Service;
/// The iceoryx2 service type of [`ThreadSafeBus`]: ports behind a mutex, `Send`
/// and `Sync`. Both kinds meet on the same services and shared memory.
pub type IpcThreadSafe = ipc_threadsafe::Service;
/// A bus whose ports may move to, and be shared with, other threads (e.g.
/// published into from a zenoh callback); costs one uncontended lock per call.
pub type ThreadSafeBus = Bus<IpcThreadSafe>;

/// How long [`Bus::publisher`] and friends retry transient failures while
/// peers start (setting up 64 robots took ~7 s on a 2-core VM).
pub const DEFAULT_OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// Longest single block inside [`Bus::wait`] and [`Listener::wait`], so a
/// termination signal is noticed within this time even when the kernel
/// delivers it to another thread (whose wake-up does not end our sleep).
const SIGNAL_POLL: Duration = Duration::from_millis(100);

/// [`Listener::wait`] asks the node about signals at least this often
/// while events keep arriving.
const SIGNAL_RECHECK: Duration = Duration::from_millis(10);

/// Pause between two attempts to open a service.
const RETRY_PAUSE: Duration = Duration::from_millis(20);

/// Most samples one [`Subscriber::drain`] call hands out, so a publisher
/// that outpaces the reader cannot trap it in the loop.
const DRAIN_LIMIT: usize = 4096;

/// Set once any bus of this process has seen SIGINT/SIGTERM. Signals are
/// per process, and iceoryx2 resets its flag when read, so keep our own.
static TERMINATED: AtomicBool = AtomicBool::new(false);

/// A message type that can travel on the bus.
///
/// Implemented for the five wire types of [`crate::msg`]. `KIND` is a short
/// stable name (also used as the message kind of the zenoh envelope).
pub trait Message: ZeroCopySend + Copy + fmt::Debug + 'static {
    /// Stable short name of the message kind, e.g. `"RobotState"`.
    const KIND: &'static str;
}

impl Message for RobotState {
    const KIND: &'static str = "RobotState";
}
impl Message for InterventionRequest {
    const KIND: &'static str = "InterventionRequest";
}
impl Message for InterventionCommand {
    const KIND: &'static str = "InterventionCommand";
}
impl Message for CommandAck {
    const KIND: &'static str = "CommandAck";
}
impl Message for StationStatus {
    const KIND: &'static str = "StationStatus";
}

/// Where a bus lives and how large the swarm is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusConfig {
    /// Deployment isolation: 1-32 characters from `A-Z a-z 0-9 _ -`.
    /// Processes see each other only within one domain.
    pub domain: String,
    /// Topic namespace, the scenario name (see [`Topic::path`]).
    pub swarm: String,
    /// Robots in the swarm; sizes every service. Give every process of a
    /// deployment the same value.
    pub robots: usize,
}

impl BusConfig {
    /// A config from its three parts.
    pub fn new(domain: impl Into<String>, swarm: impl Into<String>, robots: usize) -> Self {
        Self { domain: domain.into(), swarm: swarm.into(), robots }
    }
}

/// The iceoryx2 settings of one topic's service (see the module docs for
/// why they are the same in every process).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSettings {
    /// Publishers (pub-sub) or notifiers (event) the service admits.
    pub max_senders: usize,
    /// Subscribers (pub-sub) or listeners (event) the service admits.
    pub max_receivers: usize,
    /// Processes (nodes) that may open the service at once.
    pub max_nodes: usize,
    /// Subscriber queue length (pub-sub only).
    pub buffer: usize,
    /// Samples a late subscriber receives on connecting (pub-sub only).
    pub history: usize,
}

impl ServiceSettings {
    /// The settings of `topic` for a swarm of `robots`.
    ///
    /// * receivers `robots + 8`: every robot reads every other robot's
    ///   state, plus the station, the host bridge and tools like
    ///   `swarm topic echo` (iceoryx2's default of 8 breaks at 8 robots);
    /// * nodes `robots + 16`: iceoryx2's default of 20 fails from ~20 robots;
    /// * buffer 16: rides out the 40-90 ms stalls of a loaded VM at 100 Hz;
    /// * history 1 for state and status (a late joiner wants the latest
    ///   value only), 8 for commands, acks and requests (nothing sent while
    ///   a peer is still connecting is lost);
    /// * senders: state 2 (the robot, or the host bridge for a remote
    ///   robot), everything else 3 (operator and a re-sending console or
    ///   launcher, plus the host bridge); event notifiers `robots + 8`
    ///   (every robot may wake the station), listeners 8.
    pub fn for_topic(topic: &Topic, robots: usize) -> Self {
        let max_receivers = robots + 8;
        let max_nodes = robots + 16;
        match topic {
            Topic::RobotState(_) => {
                Self { max_senders: 2, max_receivers, max_nodes, buffer: 16, history: 1 }
            }
            Topic::Status => {
                Self { max_senders: 3, max_receivers, max_nodes, buffer: 16, history: 1 }
            }
            Topic::Command(_) | Topic::CommandAck(_) | Topic::Request => {
                Self { max_senders: 3, max_receivers, max_nodes, buffer: 16, history: 8 }
            }
            Topic::StationWake | Topic::OperatorWake => {
                Self { max_senders: robots + 8, max_receivers: 8, max_nodes, buffer: 0, history: 0 }
            }
        }
    }
}

impl ServiceSettings {
    /// The settings of a benchmark stream (`swarm bench latency` only):
    /// one sender, one receiver, at most one sample in flight (buffer 2);
    /// 4 nodes (each process has one); no history, the benchmark says hello
    /// until answered.
    pub fn for_bench(topic: &BenchTopic) -> Self {
        Self {
            max_senders: 1,
            max_receivers: 1,
            max_nodes: 4,
            buffer: if topic.is_event() { 0 } else { 2 },
            history: 0,
        }
    }
}

/// What the bus can open: a deployment [`Topic`] or a [`BenchTopic`].
/// Gives the service name, the kind and the settings; sealed.
pub trait BusTopic: sealed::Sealed {
    /// The service name in the namespace of `swarm`.
    fn path(&self, swarm: &str) -> String;
    /// Whether it is an event (notifier/listener).
    fn is_event(&self) -> bool;
    /// Its service settings for a swarm of `robots`.
    fn settings(&self, robots: usize) -> ServiceSettings;
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for crate::topic::Topic {}
    impl Sealed for crate::topic::BenchTopic {}
}

impl BusTopic for Topic {
    fn path(&self, swarm: &str) -> String {
        Topic::path(self, swarm)
    }
    fn is_event(&self) -> bool {
        Topic::is_event(self)
    }
    fn settings(&self, robots: usize) -> ServiceSettings {
        ServiceSettings::for_topic(self, robots)
    }
}

impl BusTopic for BenchTopic {
    fn path(&self, swarm: &str) -> String {
        BenchTopic::path(self, swarm)
    }
    fn is_event(&self) -> bool {
        BenchTopic::is_event(self)
    }
    fn settings(&self, _robots: usize) -> ServiceSettings {
        ServiceSettings::for_bench(self)
    }
}

/// A termination signal (SIGINT or SIGTERM) arrived; shut down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a termination signal (SIGINT or SIGTERM) arrived")]
pub struct Terminated;

/// What [`Bus::clean`] removed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CleanReport {
    /// Dead nodes (crashed processes) whose resources were removed.
    pub dead_nodes: usize,
    /// Dead nodes whose resources could not be removed (permissions, or
    /// another process is removing them right now).
    pub failed_nodes: usize,
    /// Nodes that are still alive; their files are left alone.
    pub alive_nodes: usize,
    /// Left-over files of the domain removed from `/dev/shm` and
    /// `/tmp/iceoryx2` (only when no node of the domain is alive).
    pub files_removed: usize,
}

/// Failures of the bus. Each message says what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The domain name is not usable as a file prefix.
    #[error(
        "invalid bus domain {domain:?}: use 1-32 characters from A-Z a-z 0-9 _ - (e.g. the deployment name)"
    )]
    InvalidDomain {
        /// The rejected domain.
        domain: String,
    },
    /// A node or topic name iceoryx2 does not accept.
    #[error("invalid {what} {name:?}: {reason}")]
    InvalidName {
        /// "node name" or "topic".
        what: &'static str,
        /// The rejected name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error(
        "cannot start the bus in domain {domain:?}: {detail}; check that /dev/shm and /tmp/iceoryx2 are writable, and run `swarm clean --domain {domain}` if a crashed run left files behind"
    )]
    NodeCreation {
        /// The domain.
        domain: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The service exists with settings this process cannot accept.
    #[error(
        "service {topic:?} exists with different settings ({detail}): another deployment of an incompatible build, or one with a larger robot count, uses domain {domain:?}; stop it, give every process the same robot count, or run `swarm clean --domain {domain}`"
    )]
    IncompatibleService {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// The service carries another message type (or version).
    #[error(
        "service {topic:?} does not carry {kind} as this build defines it (different type, version or layout): a process of another build uses domain {domain:?}; rebuild and restart every process, or run `swarm clean --domain {domain}`"
    )]
    IncompatibleType {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// Message kind this process asked for.
        kind: &'static str,
    },
    /// The service admits no more processes, publishers or subscribers.
    #[error(
        "{what} limit of service {topic:?} reached: the deployment has more processes than its robot count allows, two processes share one robot id, or a crashed run holds the slots; give every process the same robot count, or stop everything and run `swarm clean --domain {domain}`"
    )]
    LimitReached {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// "process", "publisher", "subscriber", "notifier" or "listener".
        what: &'static str,
    },
    /// The service stayed unavailable while peers were starting.
    #[error(
        "service {topic:?} of domain {domain:?} could not be opened within {waited:?} (last error: {last}); if a crashed run left it half-made, stop everything and run `swarm clean --domain {domain}`"
    )]
    OpenTimeout {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// How long it was retried.
        waited: Duration,
        /// iceoryx2's last error.
        last: String,
    },
    /// The operating system refused access.
    #[error(
        "no permission to use {topic:?} in domain {domain:?}: another user owns its files in /dev/shm or /tmp/iceoryx2; run as that user or pick another domain"
    )]
    Permission {
        /// Service name (or "node").
        topic: String,
        /// The domain.
        domain: String,
    },
    /// A termination signal arrived while the bus was waiting or opening.
    #[error("interrupted: a termination signal (SIGINT or SIGTERM) arrived; shut down")]
    Terminated,
    /// Any other iceoryx2 failure on a topic.
    #[error(
        "{op} on {topic:?} failed: {detail}; if it persists, stop the deployment and run `swarm clean --domain {domain}`"
    )]
    Transport {
        /// What was attempted ("publish", "receive", "create publisher", ...).
        op: &'static str,
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// iceoryx2's error.
        detail: String,
    },
}

impl From<Terminated> for BusError {
    fn from(_: Terminated) -> Self {
        BusError::Terminated
    }
}

/// The file prefix iceoryx2 uses for every file of `domain`
/// (`iox2.swarm.<domain>.`, in `/dev/shm` and under `/tmp/iceoryx2`).
pub fn file_prefix(domain: &str) -> Result<String, BusError> {
    let valid = (1..=32).contains(&domain.len())
        && domain.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if !valid {
        return Err(BusError::InvalidDomain { domain: domain.to_owned() });
    }
    Ok(format!("iox2.swarm.{domain}."))
}

/// The iceoryx2 config of a domain, built in code: no config file is
/// looked up, so iceoryx2 does not warn that none was loaded.
fn domain_config(domain: &str) -> Result<Config, BusError> {
    let prefix = file_prefix(domain)?;
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|_| BusError::InvalidDomain { domain: domain.to_owned() })?;
    // Default 128 costs ~470 KB of heap per subscriber (2 GB at 64 robots);
    // it only needs to hold samples of publishers that just left. Must be
    // >= subscriber_max_borrowed_samples (2) or iceoryx2 warns.
    config.defaults.publish_subscribe.subscriber_expired_connection_buffer = 4;
    Ok(config)
}

/// iceoryx2 logs to stderr; keep it to warnings and errors unless the user
/// asks for more with `IOX2_LOG_LEVEL`.
fn quiet_iceoryx2_logs() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| set_log_level_from_env_or(LogLevel::Warn));
}

/// Checks for (and latches) a termination signal via the node.
fn poll_termination<S: Service>(node: &Node<S>) -> bool {
    if TERMINATED.load(Ordering::Relaxed) {
        return true;
    }
    // A zero sleep only runs iceoryx2's signal check (which also installs
    // its handlers on first use).
    if let Err(NodeWaitFailure::TerminationRequest) = node.wait(Duration::ZERO) {
        TERMINATED.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

/// Raises the soft limit of open file descriptors to the hard limit and
/// returns the new soft limit. A robot process needs ~400 descriptors at 64
/// robots (iceoryx2 keeps one per connection and shared-memory segment) and
/// the usual soft limit of 1024 runs out before ~170 robots. Call it once at
/// process start, before [`Bus::open`].
pub fn raise_fd_limit() -> std::io::Result<u64> {
    use nix::sys::resource::{Resource, getrlimit, setrlimit};
    let (soft, hard) = getrlimit(Resource::RLIMIT_NOFILE).map_err(std::io::Error::from)?;
    if soft >= hard {
        return Ok(soft);
    }
    // Linux refuses limits above fs.nr_open even when the hard limit is
    // "unlimited".
    let cap = std::fs::read_to_string("/proc/sys/fs/nr_open")
        .ok()
        .and_then(|s| s.trim().parse::<u64>().ok())
        .unwrap_or(hard);
    let target = hard.min(cap).max(soft);
    setrlimit(Resource::RLIMIT_NOFILE, target, hard).map_err(std::io::Error::from)?;
    Ok(target)
}

/// " (N of M file descriptors in use: ...)" when the process is close to
/// its descriptor limit: iceoryx2 reports running out of them only as an
/// internal failure.
fn fd_hint() -> String {
    let Ok((soft, _)) = nix::sys::resource::getrlimit(nix::sys::resource::Resource::RLIMIT_NOFILE)
    else {
        return String::new();
    };
    let advice = "call bus::raise_fd_limit() at start or raise `ulimit -n`";
    match std::fs::read_dir("/proc/self/fd") {
        Ok(dir) => {
            let open = dir.count() as u64;
            if soft > 0 && open * 10 >= soft * 9 {
                format!(" ({open} of {soft} file descriptors in use: {advice})")
            } else {
                String::new()
            }
        }
        // Listing needs a descriptor itself.
        Err(e) if e.raw_os_error() == Some(nix::libc::EMFILE) => {
            format!(" (all {soft} file descriptors in use: {advice})")
        }
        Err(_) => String::new(),
    }
}

/// How one failed attempt to open a service is handled.
enum Attempt {
    /// Peers are creating or removing it: try again.
    Retry(String),
    /// Give up with this error.
    Fail(BusError),
}

/// One iceoryx2 node: the entry point of a process to the bus.
///
/// Not `Send`: keep the bus and its ports on one thread (see module docs).
pub struct Bus<S: Service = Ipc> {
    node: Arc<Node<S>>,
    config: BusConfig,
    open_timeout: Duration,
}

impl<S: Service> fmt::Debug for Bus<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Bus")
            .field("config", &self.config)
            .field("node", &self.node.name().as_str())
            .finish_non_exhaustive()
    }
}

impl Bus {
    /// Opens the bus of `config.domain` as node `node_name` (shown by
    /// iceoryx2's tools; e.g. `robot-3`, `station`).
    ///
    /// Removes what dead processes of the domain left behind, and installs
    /// iceoryx2's SIGINT/SIGTERM handlers: from here on, Ctrl-C no longer
    /// kills the process; poll [`Bus::wait`] or [`Bus::terminated`].
    pub fn open(config: &BusConfig, node_name: &str) -> Result<Bus, BusError> {
        Self::open_as(config, node_name)
    }

    /// Names of all services of `config.domain`, sorted (for
    /// `swarm topic list`). Needs no bus of its own.
    pub fn list_topics(config: &BusConfig) -> Result<Vec<String>, BusError> {
        quiet_iceoryx2_logs();
        let iox_config = domain_config(&config.domain)?;
        let mut names = Vec::new();
        ipc::Service::list(&iox_config, |service| {
            names.push(service.static_details.name().to_string());
            CallbackProgression::Continue
        })
        .map_err(|e| BusError::Transport {
            op: "list services",
            topic: "*".to_owned(),
            domain: config.domain.clone(),
            detail: format!("{e:?}"),
        })?;
        names.sort();
        names.dedup();
        Ok(names)
    }

    /// Removes what crashed processes of `domain` left behind: the
    /// resources of dead nodes (and with them services nobody uses any
    /// more), and, when no node of the domain is alive, every remaining
    /// file with the domain's prefix in `/dev/shm` and `/tmp/iceoryx2`.
    /// Live processes are never disturbed.
    pub fn clean(domain: &str) -> Result<CleanReport, BusError> {
        quiet_iceoryx2_logs();
        let iox_config = domain_config(domain)?;
        let prefix = file_prefix(domain)?;
        let mut report = CleanReport::default();
        let mut dead = Vec::new();
        Node::<Ipc>::list(&iox_config, |state| {
            match state {
                NodeState::Alive(_) => report.alive_nodes += 1,
                NodeState::Dead(view) => dead.push(view),
                // Half-made or unreadable nodes: their files go in the sweep below.
                NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
            }
            CallbackProgression::Continue
        })
        .map_err(|e| BusError::Transport {
            op: "list nodes",
            topic: "*".to_owned(),
            domain: domain.to_owned(),
            detail: format!("{e:?}"),
        })?;
        for view in dead {
            match view.blocking_remove_stale_resources(Duration::from_secs(1)) {
                Ok(()) => report.dead_nodes += 1,
                Err(e) => {
                    tracing::warn!(domain, error = ?e, "could not remove a dead bus node");
                    report.failed_nodes += 1;
                }
            }
        }
        if report.alive_nodes == 0 {
            let root = std::path::PathBuf::from(iox_config.global.root_path().to_string());
            report.files_removed = remove_prefixed(std::path::Path::new("/dev/shm"), &prefix)
                + remove_prefixed(&root, &prefix);
        }
        Ok(report)
    }
}

impl ThreadSafeBus {
    /// Like [`Bus::open`], for ports that other threads may use.
    pub fn open_thread_safe(
        config: &BusConfig,
        node_name: &str,
    ) -> Result<ThreadSafeBus, BusError> {
        Self::open_as(config, node_name)
    }
}

impl<S: Service> Bus<S> {
    fn open_as(config: &BusConfig, node_name: &str) -> Result<Self, BusError> {
        quiet_iceoryx2_logs();
        let iox_config = domain_config(&config.domain)?;
        let name = NodeName::new(node_name).map_err(|e| BusError::InvalidName {
            what: "node name",
            name: node_name.to_owned(),
            reason: format!("{e:?} (use at most 128 characters)"),
        })?;
        let node = NodeBuilder::new()
            .name(&name)
            .config(&iox_config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<S>()
            .map_err(|e| BusError::NodeCreation {
                domain: config.domain.clone(),
                detail: format!("{e:?}"),
            })?;
        // The builder already cleans on creation (config default); this
        // second pass costs one directory listing and gives us the count.
        let cleanup = node.try_cleanup_dead_nodes();
        if cleanup.cleanups > 0 || cleanup.failed_cleanups > 0 {
            tracing::info!(
                domain = %config.domain,
                removed = cleanup.cleanups,
                failed = cleanup.failed_cleanups,
                "removed resources of dead bus nodes"
            );
        }
        poll_termination(&node);
        Ok(Bus { node: Arc::new(node), config: config.clone(), open_timeout: DEFAULT_OPEN_TIMEOUT })
    }

    /// The config the bus was opened with.
    pub fn config(&self) -> &BusConfig {
        &self.config
    }

    /// Changes how long opening a port retries transient failures
    /// (default [`DEFAULT_OPEN_TIMEOUT`]).
    pub fn set_open_timeout(&mut self, timeout: Duration) {
        self.open_timeout = timeout;
    }

    /// A publisher of `T` on `topic`.
    pub fn publisher<T: Message>(
        &self,
        topic: &impl BusTopic,
    ) -> Result<Publisher<T, S>, BusError> {
        let path = self.check_kind(topic, false)?;
        let service = self.open_pubsub::<T>(topic, &path)?;
        let port = self.with_cleanup_retry(&path, "publisher", || {
            service.publisher_builder().create().map_err(|e| match e {
                PublisherCreateError::ExceedsMaxSupportedPublishers => None,
                e => Some(format!("{e:?}")),
            })
        })?;
        Ok(Publisher { port, _service: service, path, domain: self.config.domain.clone() })
    }

    /// A subscriber of `T` on `topic`; it receives the topic's history
    /// once a publisher updates its connections.
    pub fn subscriber<T: Message>(
        &self,
        topic: &impl BusTopic,
    ) -> Result<Subscriber<T, S>, BusError> {
        let path = self.check_kind(topic, false)?;
        let service = self.open_pubsub::<T>(topic, &path)?;
        let port = self.with_cleanup_retry(&path, "subscriber", || {
            service.subscriber_builder().create().map_err(|e| match e {
                SubscriberCreateError::ExceedsMaxSupportedSubscribers => None,
                e => Some(format!("{e:?}")),
            })
        })?;
        Ok(Subscriber { port, _service: service, path, domain: self.config.domain.clone() })
    }

    /// A notifier on the event `topic`.
    pub fn notifier(&self, topic: &impl BusTopic) -> Result<Notifier<S>, BusError> {
        let path = self.check_kind(topic, true)?;
        let service = self.open_event(topic, &path)?;
        let port = self.with_cleanup_retry(&path, "notifier", || {
            service.notifier_builder().create().map_err(|e| match e {
                iceoryx2::port::notifier::NotifierCreateError::ExceedsMaxSupportedNotifiers => None,
                e => Some(format!("{e:?}")),
            })
        })?;
        Ok(Notifier { port, _service: service, path, domain: self.config.domain.clone() })
    }

    /// A listener on the event `topic`.
    pub fn listener(&self, topic: &impl BusTopic) -> Result<Listener<S>, BusError> {
        let path = self.check_kind(topic, true)?;
        let service = self.open_event(topic, &path)?;
        let port = self.with_cleanup_retry(&path, "listener", || {
            service.listener_builder().create().map_err(|e| match e {
                iceoryx2::port::listener::ListenerCreateError::ExceedsMaxSupportedListeners => None,
                e => Some(format!("{e:?}")),
            })
        })?;
        Ok(Listener {
            port,
            _service: service,
            node: Arc::clone(&self.node),
            last_signal_poll: std::cell::Cell::new(Instant::now()),
            path,
            domain: self.config.domain.clone(),
        })
    }

    /// Sleeps for `timeout` (the idle wait of a process without listener);
    /// `Err` once SIGINT or SIGTERM arrived, also if it arrived earlier,
    /// within ~100 ms of the signal.
    pub fn wait(&self, timeout: Duration) -> Result<(), Terminated> {
        let deadline = Instant::now() + timeout;
        loop {
            if TERMINATED.load(Ordering::Relaxed) {
                return Err(Terminated);
            }
            let remaining = deadline.saturating_duration_since(Instant::now());
            if remaining.is_zero() {
                return Ok(());
            }
            // In slices: the kernel may deliver the signal to another thread
            // (libtest, tokio), and then this thread's sleep is not
            // interrupted; iceoryx2 checks its flag only around the sleep.
            match self.node.wait(remaining.min(SIGNAL_POLL)) {
                Ok(()) => {}
                Err(NodeWaitFailure::TerminationRequest) => {
                    TERMINATED.store(true, Ordering::Relaxed);
                    return Err(Terminated);
                }
                // EINTR, by SIGINT (iceoryx2 leaves its flag set then) or by
                // a harmless signal: the top of the loop tells which.
                Err(NodeWaitFailure::Interrupt) => {
                    poll_termination(&self.node);
                }
            }
        }
    }

    /// Whether SIGINT or SIGTERM arrived (non-blocking; latched).
    pub fn terminated(&self) -> bool {
        poll_termination(&self.node)
    }

    fn check_kind(&self, topic: &dyn BusTopic, event: bool) -> Result<String, BusError> {
        let path = topic.path(&self.config.swarm);
        if topic.is_event() != event {
            return Err(BusError::InvalidName {
                what: "topic",
                name: path,
                reason: if event {
                    "it is a message topic; use publisher/subscriber".into()
                } else {
                    "it is an event; use notifier/listener".into()
                },
            });
        }
        Ok(path)
    }

    fn service_name(&self, path: &str) -> Result<ServiceName, BusError> {
        ServiceName::new(path).map_err(|e| BusError::InvalidName {
            what: "topic",
            name: path.to_owned(),
            reason: format!("{e:?} (check the swarm name)"),
        })
    }

    /// Retries `attempt` until it succeeds, fails for good, the open
    /// timeout passes or a termination signal arrives.
    fn retry<R>(
        &self,
        path: &str,
        mut attempt: impl FnMut() -> Result<R, Attempt>,
    ) -> Result<R, BusError> {
        let start = Instant::now();
        loop {
            match attempt() {
                Ok(r) => return Ok(r),
                Err(Attempt::Fail(e)) => return Err(e),
                Err(Attempt::Retry(last)) => {
                    if start.elapsed() >= self.open_timeout {
                        return Err(BusError::OpenTimeout {
                            topic: path.to_owned(),
                            domain: self.config.domain.clone(),
                            waited: start.elapsed(),
                            last,
                        });
                    }
                    tracing::debug!(topic = path, error = %last, "service not ready, retrying");
                    self.wait(RETRY_PAUSE)?;
                }
            }
        }
    }

    /// Creates a port; when the service is full, removes dead nodes (a
    /// crashed process may hold the slot) and tries once more.
    /// `create` returns `Err(None)` for "limit reached".
    fn with_cleanup_retry<P>(
        &self,
        path: &str,
        what: &'static str,
        mut create: impl FnMut() -> Result<P, Option<String>>,
    ) -> Result<P, BusError> {
        let mut cleaned = false;
        loop {
            match create() {
                Ok(port) => return Ok(port),
                Err(None) if !cleaned => {
                    cleaned = true;
                    self.node.try_cleanup_dead_nodes();
                }
                Err(None) => {
                    return Err(BusError::LimitReached {
                        topic: path.to_owned(),
                        domain: self.config.domain.clone(),
                        what,
                    });
                }
                Err(Some(detail)) => {
                    let detail = detail + &fd_hint();
                    return Err(BusError::Transport {
                        op: match what {
                            "publisher" => "create publisher",
                            "subscriber" => "create subscriber",
                            "notifier" => "create notifier",
                            _ => "create listener",
                        },
                        topic: path.to_owned(),
                        domain: self.config.domain.clone(),
                        detail,
                    });
                }
            }
        }
    }

    fn open_pubsub<T: Message>(
        &self,
        topic: &dyn BusTopic,
        path: &str,
    ) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>, BusError>
    {
        let name = self.service_name(path)?;
        let s = topic.settings(self.config.robots);
        let domain = &self.config.domain;
        self.retry(path, || {
            self.node
                .service_builder(&name)
                .publish_subscribe::<T>()
                .max_publishers(s.max_senders)
                .max_subscribers(s.max_receivers)
                .max_nodes(s.max_nodes)
                .subscriber_max_buffer_size(s.buffer)
                .history_size(s.history)
                .subscriber_max_borrowed_samples(2)
                .enable_safe_overflow(true)
                .open_or_create()
                .map_err(|e| classify_pubsub(e, path, domain, T::KIND))
        })
    }

    fn open_event(
        &self,
        topic: &dyn BusTopic,
        path: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<S>, BusError> {
        let name = self.service_name(path)?;
        let s = topic.settings(self.config.robots);
        let domain = &self.config.domain;
        self.retry(path, || {
            self.node
                .service_builder(&name)
                .event()
                .max_notifiers(s.max_senders)
                .max_listeners(s.max_receivers)
                .max_nodes(s.max_nodes)
                .open_or_create()
                .map_err(|e| classify_event(e, path, domain))
        })
    }
}

fn classify_pubsub(
    e: PublishSubscribeOpenOrCreateError,
    path: &str,
    domain: &str,
    kind: &'static str,
) -> Attempt {
    use PublishSubscribeCreateError as C;
    use PublishSubscribeOpenError as O;
    use PublishSubscribeOpenOrCreateError as E;
    let topic = || path.to_owned();
    let domain = || domain.to_owned();
    let detail = format!("{e:?}");
    match e {
        E::SystemInFlux
        | E::PublishSubscribeOpenError(
            O::DoesNotExist
            | O::HangsInCreation
            | O::IsMarkedForDestruction
            | O::ServiceInCorruptedState,
        )
        | E::PublishSubscribeCreateError(
            C::AlreadyExists | C::IsBeingCreatedByAnotherInstance | C::HangsInCreation,
        ) => Attempt::Retry(detail),
        E::PublishSubscribeOpenError(O::Interrupt)
        | E::PublishSubscribeCreateError(C::Interrupt) => Attempt::Fail(BusError::Terminated),
        E::PublishSubscribeOpenError(O::IncompatibleTypes) => {
            Attempt::Fail(BusError::IncompatibleType { topic: topic(), domain: domain(), kind })
        }
        E::PublishSubscribeOpenError(O::ExceedsMaxNumberOfNodes) => {
            Attempt::Fail(BusError::LimitReached {
                topic: topic(),
                domain: domain(),
                what: "process",
            })
        }
        E::PublishSubscribeOpenError(O::InsufficientPermissions)
        | E::PublishSubscribeCreateError(C::InsufficientPermissions) => {
            Attempt::Fail(BusError::Permission { topic: topic(), domain: domain() })
        }
        E::PublishSubscribeOpenError(
            O::IncompatibleMessagingPattern
            | O::IncompatibleAttributes
            | O::DoesNotSupportRequestedMinBufferSize
            | O::DoesNotSupportRequestedMinHistorySize
            | O::DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | O::DoesNotSupportRequestedAmountOfPublishers
            | O::DoesNotSupportRequestedAmountOfSubscribers
            | O::DoesNotSupportRequestedAmountOfNodes
            | O::IncompatibleOverflowBehavior
            | O::VersionMismatch,
        ) => Attempt::Fail(BusError::IncompatibleService {
            topic: topic(),
            domain: domain(),
            detail,
        }),
        _ => Attempt::Fail(BusError::Transport {
            op: "open service",
            topic: topic(),
            domain: domain(),
            detail: detail + &fd_hint(),
        }),
    }
}

fn classify_event(e: EventOpenOrCreateError, path: &str, domain: &str) -> Attempt {
    use EventCreateError as C;
    use EventOpenError as O;
    use EventOpenOrCreateError as E;
    let topic = || path.to_owned();
    let domain = || domain.to_owned();
    let detail = format!("{e:?}");
    match e {
        E::SystemInFlux
        | E::EventOpenError(
            O::DoesNotExist
            | O::HangsInCreation
            | O::IsMarkedForDestruction
            | O::ServiceInCorruptedState,
        )
        | E::EventCreateError(
            C::AlreadyExists | C::IsBeingCreatedByAnotherInstance | C::ServiceInCorruptedState,
        ) => Attempt::Retry(detail),
        E::EventOpenError(O::Interrupt) | E::EventCreateError(C::Interrupt) => {
            Attempt::Fail(BusError::Terminated)
        }
        E::EventOpenError(O::ExceedsMaxNumberOfNodes) => Attempt::Fail(BusError::LimitReached {
            topic: topic(),
            domain: domain(),
            what: "process",
        }),
        E::EventOpenError(O::InsufficientPermissions)
        | E::EventCreateError(C::InsufficientPermissions) => {
            Attempt::Fail(BusError::Permission { topic: topic(), domain: domain() })
        }
        E::EventOpenError(
            O::IncompatibleMessagingPattern
            | O::IncompatibleAttributes
            | O::IncompatibleDeadline
            | O::IncompatibleNotifierCreatedEvent
            | O::IncompatibleNotifierDroppedEvent
            | O::IncompatibleNotifierDeadEvent
            | O::DoesNotSupportRequestedAmountOfNotifiers
            | O::DoesNotSupportRequestedAmountOfListeners
            | O::DoesNotSupportRequestedMaxEventId
            | O::DoesNotSupportRequestedAmountOfNodes
            | O::VersionMismatch,
        ) => Attempt::Fail(BusError::IncompatibleService {
            topic: topic(),
            domain: domain(),
            detail,
        }),
        _ => Attempt::Fail(BusError::Transport {
            op: "open service",
            topic: topic(),
            domain: domain(),
            detail: detail + &fd_hint(),
        }),
    }
}

/// Removes every file below `dir` whose name starts with `prefix`, and
/// directories emptied by that; returns how many files went.
fn remove_prefixed(dir: &std::path::Path, prefix: &str) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let path = entry.path();
        let Ok(kind) = entry.file_type() else {
            continue;
        };
        let name = entry.file_name();
        let ours = name.to_string_lossy().starts_with(prefix);
        if kind.is_dir() {
            let inside = remove_prefixed(&path, prefix);
            removed += inside;
            if ours || inside > 0 {
                // Only if now empty (node directories are named by node
                // id, not prefixed): never touch what is not ours.
                let _ = std::fs::remove_dir(&path);
            }
        } else if ours && std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Publishes `T` on one topic. Not `Send`.
pub struct Publisher<T: Message, S: Service = Ipc> {
    port: iceoryx2::port::publisher::Publisher<S, T, ()>,
    _service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>,
    path: String,
    domain: String,
}

impl<T: Message, S: Service> fmt::Debug for Publisher<T, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Publisher")
            .field("topic", &self.path)
            .field("kind", &T::KIND)
            .finish_non_exhaustive()
    }
}

impl<T: Message, S: Service> Publisher<T, S> {
    /// Copies `msg` into a loaned shared-memory slot and sends it to every
    /// connected subscriber (a full subscriber queue drops its oldest
    /// sample). Also connects subscribers that appeared since the last call
    /// and hands them the history. After an error the publisher stays
    /// usable.
    pub fn publish(&self, msg: &T) -> Result<(), BusError> {
        let sample = self.port.loan_uninit().map_err(|e| self.err("publish", e))?;
        sample.write_payload(*msg).send().map_err(|e| self.err("publish", e))?;
        Ok(())
    }

    /// Like [`Publisher::publish`], but builds the message in the loaned
    /// slot: it starts as `T::default()` and `fill` sets its fields.
    pub fn publish_with(&self, fill: impl FnOnce(&mut T)) -> Result<(), BusError>
    where
        T: Default,
    {
        let sample = self.port.loan_uninit().map_err(|e| self.err("publish", e))?;
        let mut sample = sample.write_payload(T::default());
        fill(sample.payload_mut());
        sample.send().map_err(|e| self.err("publish", e))?;
        Ok(())
    }

    /// Like [`Publisher::publish_with`], but never builds a `T` outside
    /// shared memory: the loaned slot is default-initialised in place
    /// (iceoryx2's [`PlacementDefault`], field by field) and `fill` then
    /// edits it there. For large messages (a 1 MiB payload must not pass
    /// through the stack); the cost is one in-place default write of `T`.
    pub fn publish_in_place(&self, fill: impl FnOnce(&mut T)) -> Result<(), BusError>
    where
        T: PlacementDefault,
    {
        let mut sample = self.port.loan_uninit().map_err(|e| self.err("publish", e))?;
        let slot = sample.payload_mut().as_mut_ptr();
        // SAFETY: `slot` points at the freshly loaned, not yet initialised
        // payload of this sample, which iceoryx2 allocates with the size and
        // alignment of `T`; that is exactly what `placement_default`
        // requires. Afterwards every field of the payload is initialised
        // (the derive initialises each field recursively), so
        // `assume_init` is sound.
        #[allow(unsafe_code)]
        let mut sample = unsafe {
            T::placement_default(slot);
            sample.assume_init()
        };
        fill(sample.payload_mut());
        sample.send().map_err(|e| self.err("publish", e))?;
        Ok(())
    }

    /// Connects subscribers that appeared since the last call and delivers
    /// the history to them. `publish` does this too; a publisher that
    /// publishes rarely (status, requests) should call this every loop
    /// tick so late joiners get the latest value promptly.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.port.update_connections().map_err(|e| self.err("update connections", e))
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        &self.path
    }

    fn err(&self, op: &'static str, e: impl fmt::Debug) -> BusError {
        BusError::Transport {
            op,
            topic: self.path.clone(),
            domain: self.domain.clone(),
            detail: format!("{e:?}"),
        }
    }
}

/// Receives `T` from one topic. Not `Send`.
pub struct Subscriber<T: Message, S: Service = Ipc> {
    port: iceoryx2::port::subscriber::Subscriber<S, T, ()>,
    _service: iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>,
    path: String,
    domain: String,
}

impl<T: Message, S: Service> fmt::Debug for Subscriber<T, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Subscriber")
            .field("topic", &self.path)
            .field("kind", &T::KIND)
            .finish_non_exhaustive()
    }
}

impl<T: Message, S: Service> Subscriber<T, S> {
    /// Hands every queued sample, oldest first, to `f` (borrowed straight
    /// from shared memory) and returns how many there were. Stops after
    /// 4096 samples so a fast publisher cannot trap the caller.
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, BusError> {
        let mut count = 0;
        while count < DRAIN_LIMIT {
            match self.port.receive().map_err(|e| self.err(e))? {
                Some(sample) => {
                    f(sample.payload());
                    count += 1;
                }
                None => break,
            }
        }
        Ok(count)
    }

    /// Hands the oldest queued sample, borrowed straight from shared
    /// memory, to `f` and returns its result; `None` if the queue is empty.
    /// Zero copy, one sample: the receive path of large messages.
    pub fn try_recv_with<R>(&self, f: impl FnOnce(&T) -> R) -> Result<Option<R>, BusError> {
        Ok(self.port.receive().map_err(|e| self.err(e))?.map(|sample| f(sample.payload())))
    }

    /// The oldest queued sample, copied out, if any.
    pub fn try_recv(&self) -> Result<Option<T>, BusError> {
        Ok(self.port.receive().map_err(|e| self.err(e))?.map(|sample| *sample.payload()))
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        &self.path
    }

    fn err(&self, e: impl fmt::Debug) -> BusError {
        BusError::Transport {
            op: "receive",
            topic: self.path.clone(),
            domain: self.domain.clone(),
            detail: format!("{e:?}"),
        }
    }
}

/// Wakes the listeners of one event topic. Not `Send`.
pub struct Notifier<S: Service = Ipc> {
    port: iceoryx2::port::notifier::Notifier<S>,
    _service: iceoryx2::service::port_factory::event::PortFactory<S>,
    path: String,
    domain: String,
}

impl<S: Service> fmt::Debug for Notifier<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Notifier").field("topic", &self.path).finish_non_exhaustive()
    }
}

impl<S: Service> Notifier<S> {
    /// Wakes every listener of the topic (a listener that is not waiting
    /// finds the event at its next wait).
    pub fn notify(&self) -> Result<(), BusError> {
        self.port.notify().map(|_| ()).map_err(|e| BusError::Transport {
            op: "notify",
            topic: self.path.clone(),
            domain: self.domain.clone(),
            detail: format!("{e:?}"),
        })
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        &self.path
    }
}

/// Sleeps until one event topic is notified. Not `Send`.
pub struct Listener<S: Service = Ipc> {
    port: iceoryx2::port::listener::Listener<S>,
    _service: iceoryx2::service::port_factory::event::PortFactory<S>,
    node: Arc<Node<S>>,
    /// When [`Listener::wait`] last asked the node about signals.
    last_signal_poll: std::cell::Cell<Instant>,
    path: String,
    domain: String,
}

impl<S: Service> fmt::Debug for Listener<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Listener").field("topic", &self.path).finish_non_exhaustive()
    }
}

impl<S: Service> Listener<S> {
    /// Blocks until a notification arrives (`Ok(true)`) or `timeout`
    /// passes (`Ok(false)`), then drains every pending notification.
    /// Returns [`BusError::Terminated`] within ~100 ms of SIGINT/SIGTERM.
    ///
    /// iceoryx2 blocks forever for a timeout under 1 µs and rounds to the
    /// kernel tick (4 ms here); this wait never blocks for a zero or tiny
    /// timeout, and blocks in slices of at most 100 ms to notice signals.
    pub fn wait(&self, timeout: Duration) -> Result<bool, BusError> {
        // One clock read per pass: on a fast event loop each costs ~40 ns.
        let mut now = Instant::now();
        let deadline = now + timeout;
        let mut woken_without_event = false;
        loop {
            if self.terminated(woken_without_event, now) {
                return Err(BusError::Terminated);
            }
            let remaining = deadline.saturating_duration_since(now);
            if remaining < Duration::from_micros(1) {
                return self.try_wait();
            }
            // Whole microseconds, rounded up: the socket timeout has µs
            // resolution and 0 would mean "forever".
            let slice =
                Duration::from_micros(remaining.min(SIGNAL_POLL).as_nanos().div_ceil(1000) as u64);
            match self.port.timed_wait(|_| {}, slice) {
                Ok(n) if n > 0 => return Ok(true),
                // A timeout or EINTR (perhaps the signal): ask the node now.
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => woken_without_event = true,
                Err(e) => return Err(self.err(e)),
            }
            now = Instant::now();
        }
    }

    /// Whether a termination signal arrived. Asking the node costs a
    /// syscall (iceoryx2 checks its flag around a `nanosleep(0)`), ~0.3 µs
    /// on every wake-up of a fast event loop; so ask it only after a wait
    /// ended without an event, or when [`SIGNAL_RECHECK`] has passed since
    /// the last time (a stream of events must not hide a signal). The
    /// latched flag is read every time.
    fn terminated(&self, force: bool, now: Instant) -> bool {
        if TERMINATED.load(Ordering::Relaxed) {
            return true;
        }
        if !force && now.saturating_duration_since(self.last_signal_poll.get()) < SIGNAL_RECHECK {
            return false;
        }
        self.last_signal_poll.set(now);
        poll_termination(&self.node)
    }

    /// Drains pending notifications without blocking; `true` if any.
    pub fn try_wait(&self) -> Result<bool, BusError> {
        match self.port.try_wait(|_| {}) {
            Ok(n) => Ok(n > 0),
            Err(ListenerWaitError::InterruptSignal) => Ok(false),
            Err(e) => Err(self.err(e)),
        }
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        &self.path
    }

    fn err(&self, e: impl fmt::Debug) -> BusError {
        BusError::Transport {
            op: "wait for event",
            topic: self.path.clone(),
            domain: self.domain.clone(),
            detail: format!("{e:?}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_validation() {
        assert_eq!(file_prefix("t1_a-B").unwrap(), "iox2.swarm.t1_a-B.");
        for bad in ["", "a.b", "a/b", "a b", &"x".repeat(33), "ü"] {
            let err = file_prefix(bad).unwrap_err();
            assert!(err.to_string().contains("A-Z a-z 0-9 _ -"), "{err}");
        }
        assert!(file_prefix(&"x".repeat(32)).is_ok());
    }

    #[test]
    fn prefixes_are_prefix_free() {
        let a = file_prefix("a").unwrap();
        let ab = file_prefix("a_b").unwrap();
        assert!(!ab.starts_with(&a) && !a.starts_with(&ab));
        assert!(!a.starts_with("iox2_"));
    }

    #[test]
    fn settings_scale_with_the_swarm() {
        let s = ServiceSettings::for_topic(&Topic::RobotState(1), 64);
        assert_eq!((s.max_receivers, s.max_nodes, s.history), (72, 80, 1));
        assert!(s.buffer >= 8);
        let c = ServiceSettings::for_topic(&Topic::Command(1), 64);
        assert!(c.history >= 8 && c.max_senders >= 2);
        let e = ServiceSettings::for_topic(&Topic::StationWake, 64);
        assert!(e.max_senders >= 72);
    }
}
