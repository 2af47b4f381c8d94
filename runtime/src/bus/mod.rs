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
//!   which depend only on the topic, [`BusConfig::robots`] and
//!   [`BusConfig::robots_read_peers`], both from the scenario every process
//!   reads ([`BusConfig::for_scenario`]); whichever process comes first
//!   creates the service. iceoryx2 accepts an existing service whose limits
//!   are at least the requested ones, so a deployment must give every
//!   process the same scenario.
//! * **Type safety across processes.** Payloads are the `#[repr(C)]` structs
//!   of [`crate::msg`] with versioned iceoryx2 type names; a process of a
//!   build whose message differs gets [`BusError::IncompatibleType`].
//! * **Zero copy, no serialization.** [`Publisher::publish`] loans a slot in
//!   shared memory, writes the struct into it and sends the offset;
//!   [`Publisher::publish_in_place`] builds the message in the slot itself
//!   and [`Subscriber::try_recv_with`] reads it there (large messages never
//!   touch the stack).
//! * **Bounded start-up.** Opening a service retries transient failures
//!   (a peer is creating or removing it) for [`DEFAULT_OPEN_TIMEOUT`];
//!   creating the node retries for 2 s when a peer's cleanup removed it
//!   half made.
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
//! Latency notes: connections are made lazily, on the first
//! `publish`/`drain` after a peer appeared, so the first samples after start
//! can miss a subscriber that is still connecting; history (see
//! [`ServiceSettings`]) covers late joiners, but only once the publisher
//! publishes again or calls [`Publisher::update_connections`]. A wake-up
//! never promises a sample: drain after every wait.

mod clean;
mod config;
mod domain;
mod endpoint;
mod error;
mod event;
mod fd;
mod port;
mod signal;

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use iceoryx2::node::{NodeCreationFailure, NodeWaitFailure};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::Builder as ServiceBuilder;

pub use clean::{CleanReport, STARTING_GRACE};
pub use config::{
    BusConfig, BusTopic, Ipc, IpcThreadSafe, OBSERVERS, ServiceSettings, TopicService,
};
pub use domain::file_prefix;
pub use error::{BusError, Terminated};
pub use event::{Listener, Notifier, tighten_timer_slack};
pub use fd::raise_fd_limit;
pub use port::{InvalidSamples, Message, Publisher, Subscriber};
pub use signal::{latch_termination_signals, termination_requested};

use domain::{domain_config, quiet_iceoryx2_logs};
use endpoint::Endpoint;
use error::{Attempt, PortCreateError, PortId, classify_event, classify_pubsub};
use event::EventService;
use fd::fd_hint;
use port::PubSub;

use crate::msg::Raw;
use signal::{SIGNAL_POLL, TERMINATED, poll_termination};

/// A bus whose ports may move to, and be shared with, other threads (e.g.
/// published into from a zenoh callback); costs one uncontended lock per call.
pub type ThreadSafeBus = Bus<IpcThreadSafe>;

/// How long [`Bus::publisher`] and friends retry transient failures while
/// peers start (setting up 64 robots took ~7 s on a 2-core VM).
pub const DEFAULT_OPEN_TIMEOUT: Duration = Duration::from_secs(10);

/// Pause between two attempts to open a service.
const RETRY_PAUSE: Duration = Duration::from_millis(20);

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
        domain::list_topics(config)
    }

    /// Removes what crashed processes of `domain` left behind: the
    /// resources of dead nodes (and with them services nobody uses any
    /// more), and, when no node of the domain is alive, every remaining
    /// file with the domain's prefix in `/dev/shm` and `/tmp/iceoryx2`.
    /// Live processes are never disturbed.
    pub fn clean(domain: &str) -> Result<CleanReport, BusError> {
        clean::clean(domain)
    }

    /// How many processes of `domain` have a live bus node (0: whatever
    /// services the domain still lists were left by dead processes).
    pub fn alive_nodes(domain: &str) -> Result<usize, BusError> {
        clean::alive_nodes(domain)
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

/// How long [`create_node`] retries a node creation that a peer's
/// dead-node cleanup spoiled.
const NODE_CREATE_TIMEOUT: Duration = Duration::from_secs(2);

/// Creates the process's iceoryx2 node, retrying the failures a peer causes.
///
/// iceoryx2 writes a node's details before its monitor token; a process
/// whose own start-up cleans dead nodes at that moment takes the half-made
/// node for a dead one and removes its files, and this creation then fails
/// with `InternalError` or `SystemCorrupted` (two processes of one domain
/// starting together, e.g. `swarm up` and `swarm console`). A fresh attempt
/// gets a fresh node id and succeeds; permission errors are not retried.
fn create_node<S: Service>(
    name: &NodeName,
    config: &Config,
) -> Result<Node<S>, NodeCreationFailure> {
    let deadline = Instant::now() + NODE_CREATE_TIMEOUT;
    let mut pause = Duration::from_millis(5);
    loop {
        let created = NodeBuilder::new()
            .name(name)
            .config(config)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<S>();
        match created {
            Err(NodeCreationFailure::InternalError | NodeCreationFailure::SystemCorrupted)
                if Instant::now() < deadline =>
            {
                tracing::debug!(?pause, "bus node creation spoiled by a peer's cleanup; retrying");
                std::thread::sleep(pause);
                pause = (pause * 2).min(Duration::from_millis(200));
            }
            done => return done,
        }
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
        let node = create_node::<S>(&name, &iox_config).map_err(|e| BusError::NodeCreation {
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
        self.open_port(topic, |s: &PubSub<S, T>| s.publisher_builder().create()).map(Publisher)
    }

    /// A subscriber of `T` on `topic`; it receives the topic's history
    /// once a publisher updates its connections.
    pub fn subscriber<T: Message>(
        &self,
        topic: &impl BusTopic,
    ) -> Result<Subscriber<T, S>, BusError> {
        self.open_port(topic, |s: &PubSub<S, T>| s.subscriber_builder().create())
            .map(Subscriber::new)
    }

    /// A notifier on the event `topic`.
    pub fn notifier(&self, topic: &impl BusTopic) -> Result<Notifier<S>, BusError> {
        self.open_port(topic, |s: &EventService<S>| s.notifier_builder().create()).map(Notifier)
    }

    /// A listener on the event `topic`.
    pub fn listener(&self, topic: &impl BusTopic) -> Result<Listener<S>, BusError> {
        let endpoint =
            self.open_port(topic, |s: &EventService<S>| s.listener_builder().create())?;
        Ok(Listener::new(endpoint, Arc::clone(&self.node)))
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

    /// The id and settings of `topic`'s port, if `topic` is an event
    /// exactly when `event`.
    fn check_kind(
        &self,
        topic: &dyn BusTopic,
        event: bool,
    ) -> Result<(PortId, ServiceSettings), BusError> {
        let TopicService { path, is_event, settings } = topic.service(&self.config);
        if is_event != event {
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
        Ok((PortId { path, domain: self.config.domain.clone() }, settings))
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

    /// Creates a port of the opened service with `create`; when the
    /// service is full, removes dead nodes (a crashed process may hold the
    /// slot) and tries once more.
    fn create_port<F, P, E: PortCreateError>(
        &self,
        (service, id): (F, PortId),
        create: impl Fn(&F) -> Result<P, E>,
    ) -> Result<Endpoint<P, F>, BusError> {
        let mut cleaned = false;
        loop {
            match create(&service) {
                Ok(port) => return Ok(Endpoint::new(port, service, id)),
                Err(e) if e.is_full() && !cleaned => {
                    cleaned = true;
                    self.node.try_cleanup_dead_nodes();
                }
                Err(e) if e.is_full() => {
                    return Err(BusError::LimitReached {
                        topic: id.path.clone(),
                        domain: id.domain.clone(),
                        what: E::PORT,
                    });
                }
                Err(e) => {
                    return Err(BusError::Transport {
                        op: E::CREATE,
                        topic: id.path.clone(),
                        domain: id.domain.clone(),
                        detail: format!("{e:?}") + &fd_hint(),
                    });
                }
            }
        }
    }

    /// Opens (or creates) the service of `topic` and creates a port of it
    /// with `create`.
    fn open_port<F: ServiceKind<S>, P, E: PortCreateError>(
        &self,
        topic: &dyn BusTopic,
        create: impl Fn(&F) -> Result<P, E>,
    ) -> Result<Endpoint<P, F>, BusError> {
        let (id, settings) = self.check_kind(topic, F::EVENT)?;
        let name = self.service_name(&id.path)?;
        let service =
            self.retry(&id.path, || F::open(self.node.service_builder(&name), &settings, &id))?;
        self.create_port((service, id), create)
    }
}

/// A kind of service (publish-subscribe of one message type, or event):
/// how it is opened or created with a topic's settings.
trait ServiceKind<S: Service>: Sized {
    /// Whether the topics of this kind are events.
    const EVENT: bool;

    /// One attempt to open or create the service `builder` names.
    fn open(builder: ServiceBuilder<S>, s: &ServiceSettings, id: &PortId) -> Result<Self, Attempt>;
}

impl<S: Service, T: Message> ServiceKind<S> for PubSub<S, T> {
    const EVENT: bool = false;

    fn open(builder: ServiceBuilder<S>, s: &ServiceSettings, id: &PortId) -> Result<Self, Attempt> {
        let service = builder
            .publish_subscribe::<Raw<T>>()
            .max_publishers(s.max_senders)
            .max_subscribers(s.max_receivers)
            .max_nodes(s.max_nodes)
            .subscriber_max_buffer_size(s.buffer)
            .history_size(s.history)
            .subscriber_max_borrowed_samples(2)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|e| classify_pubsub(e, id, T::KIND))?;
        // iceoryx2 opens a service whose limit is at least the one asked
        // for; a single-writer topic must admit exactly its writer.
        let found = service.static_config().max_publishers();
        if found != s.max_senders {
            return Err(Attempt::Fail(BusError::LooseService {
                topic: id.path.clone(),
                domain: id.domain.clone(),
                expected: s.max_senders,
                found,
            }));
        }
        Ok(service)
    }
}

impl<S: Service> ServiceKind<S> for EventService<S> {
    const EVENT: bool = true;

    fn open(builder: ServiceBuilder<S>, s: &ServiceSettings, id: &PortId) -> Result<Self, Attempt> {
        builder
            .event()
            .event_id_max_value(s.max_event_id)
            .max_notifiers(s.max_senders)
            .max_listeners(s.max_receivers)
            .max_nodes(s.max_nodes)
            .open_or_create()
            .map_err(|e| classify_event(e, id))
    }
}
