//! The raw baseline: the benchmark's message exchange written straight
//! against iceoryx2 (`NodeBuilder`, `service_builder`, `publish_subscribe`,
//! `event`), without the runtime's bus.
//!
//! What it guarantees: the same iceoryx2 settings as the runtime path, so a
//! ratio measures only what the runtime adds — the domain's config (file
//! prefix, `subscriber_expired_connection_buffer = 4`), the service limits
//! of [`ServiceSettings::for_bench`] for the same bench topic,
//! `subscriber_max_borrowed_samples(2)` and safe overflow, and the same work
//! per message (default-initialise the loaned slot in place, write the
//! header, send; receive and read the header in place). Its services are
//! named `raw/bench/<bytes>/...` in the benchmark's domain, so
//! `Bus::clean` of that domain removes them too.

use std::time::{Duration, Instant};

use iceoryx2::config::Config;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use swarm_runtime::bus::{ServiceSettings, file_prefix};
use swarm_runtime::topic::BenchTopic;

use crate::error::BenchError;
use crate::link::{Link, Side, poll_until};
use crate::payload::{BenchHeader, BenchPayload};

type Ipc = ipc::Service;

/// How long opening a raw service retries while the other process creates it.
const OPEN_TIMEOUT: Duration = Duration::from_secs(10);

fn raw_err(what: &str, e: impl std::fmt::Debug) -> BenchError {
    BenchError::Raw(format!("{what}: {e:?}"))
}

/// [`raw_err`] for `map_err`.
fn made<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> BenchError {
    move |e| raw_err(what, e)
}

/// The iceoryx2 node of the raw baseline in `domain`.
pub fn node(domain: &str) -> Result<Node<Ipc>, BenchError> {
    let mut config = Config::default();
    config.global.prefix =
        FileName::new(file_prefix(domain)?.as_bytes()).map_err(|e| raw_err("prefix", e))?;
    // As the runtime's domain config does.
    config.defaults.publish_subscribe.subscriber_expired_connection_buffer = 4;
    NodeBuilder::new()
        .name(&NodeName::new("bench-raw").map_err(|e| raw_err("node name", e))?)
        .config(&config)
        .create::<Ipc>()
        .map_err(|e| raw_err("create node", e))
}

/// Retries `open` (the peer may be creating the service right now).
fn retry<R, E: std::fmt::Debug>(
    what: &str,
    mut open: impl FnMut() -> Result<R, E>,
) -> Result<R, BenchError> {
    let start = Instant::now();
    loop {
        match open() {
            Ok(r) => return Ok(r),
            Err(e) if start.elapsed() >= OPEN_TIMEOUT => return Err(raw_err(what, e)),
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
}

/// One end of the raw exchange.
pub struct RawLink<P: BenchPayload> {
    tx: Publisher<Ipc, P, ()>,
    rx: Subscriber<Ipc, P, ()>,
    wake: Option<(Notifier<Ipc>, Listener<Ipc>)>,
}

impl<P: BenchPayload> RawLink<P> {
    /// Opens the raw services of payload `P` on `node`: pub-sub only
    /// (`event == false`, the receiver spins) or with an event per direction,
    /// with the bench settings of the runtime path ([`ServiceSettings::for_bench`]).
    pub fn open(node: &Node<Ipc>, side: Side, event: bool) -> Result<Self, BenchError> {
        let n = P::SIZE;
        let settings = (
            ServiceSettings::for_bench(&BenchTopic::Ping(n)),
            ServiceSettings::for_bench(&BenchTopic::PingWake(n)),
        );
        Self::open_with(node, side, event, settings)
    }

    /// As [`RawLink::open`], with the given service settings of the
    /// (pub-sub, event) services.
    pub fn open_with(
        node: &Node<Ipc>,
        side: Side,
        event: bool,
        (pubsub_settings, event_settings): (ServiceSettings, ServiceSettings),
    ) -> Result<Self, BenchError> {
        let n = P::SIZE;
        let (tx_name, rx_name) = side.route("ping", "pong");
        let (tx_wake, rx_wake) = side.route("ping-wake", "pong-wake");
        let service_name = |stream: &str| {
            ServiceName::new(&format!("raw/bench/{n}/{stream}")).map_err(made("service name"))
        };
        let pubsub = |stream: &str| {
            let s = pubsub_settings;
            let name = service_name(stream)?;
            retry("open publish-subscribe service", || {
                node.service_builder(&name)
                    .publish_subscribe::<P>()
                    .max_publishers(s.max_senders)
                    .max_subscribers(s.max_receivers)
                    .max_nodes(s.max_nodes)
                    .subscriber_max_buffer_size(s.buffer)
                    .history_size(s.history)
                    .subscriber_max_borrowed_samples(2)
                    .enable_safe_overflow(true)
                    .open_or_create()
            })
        };
        let events = |stream: &str| {
            let s = event_settings;
            let name = service_name(stream)?;
            retry("open event service", || {
                node.service_builder(&name)
                    .event()
                    .max_notifiers(s.max_senders)
                    .max_listeners(s.max_receivers)
                    .max_nodes(s.max_nodes)
                    .open_or_create()
            })
        };
        let tx = pubsub(tx_name)?.publisher_builder().create().map_err(made("create publisher"))?;
        let rx =
            pubsub(rx_name)?.subscriber_builder().create().map_err(made("create subscriber"))?;
        let wake = if event {
            Some((
                events(tx_wake)?.notifier_builder().create().map_err(made("create notifier"))?,
                events(rx_wake)?.listener_builder().create().map_err(made("create listener"))?,
            ))
        } else {
            None
        };
        Ok(Self { tx, rx, wake })
    }
}

impl<P: BenchPayload> Link for RawLink<P> {
    fn send(&self, header: BenchHeader) -> Result<(), BenchError> {
        self.send_with(header, true)
    }

    fn recv(&self, deadline: Instant) -> Result<Option<BenchHeader>, BenchError> {
        self.recv_with(deadline, true)
    }
}

impl<P: BenchPayload> RawLink<P> {
    /// [`Link::send`], notifying only when `notify` and the link has
    /// events (a link opened with events also serves as a spinning one,
    /// [`crate::wake`]).
    pub fn send_with(&self, header: BenchHeader, notify: bool) -> Result<(), BenchError> {
        let mut sample = self.tx.loan_uninit().map_err(|e| raw_err("loan", e))?;
        let slot = sample.payload_mut().as_mut_ptr();
        // SAFETY: `slot` is the freshly loaned, uninitialised payload, sized
        // and aligned for `P` by iceoryx2, as `placement_default` requires;
        // it initialises every field, so `assume_init` is sound. (The same
        // in-place write as the runtime's `Publisher::publish_in_place`.)
        #[allow(unsafe_code)]
        let mut sample = unsafe {
            P::placement_default(slot);
            sample.assume_init()
        };
        *sample.payload_mut().header_mut() = header;
        sample.send().map_err(|e| raw_err("send", e))?;
        if let Some((notifier, _)) = self.wake.as_ref().filter(|_| notify) {
            notifier.notify().map_err(|e| raw_err("notify", e))?;
        }
        Ok(())
    }

    /// [`Link::recv`], sleeping on the event only when `wait` and the link
    /// has events (else spinning).
    pub fn recv_with(
        &self,
        deadline: Instant,
        wait: bool,
    ) -> Result<Option<BenchHeader>, BenchError> {
        let receive = || match self.rx.receive() {
            Ok(sample) => Ok(sample.map(|s| *s.payload().header())),
            Err(e) => Err(raw_err("receive", e)),
        };
        let wait = self.wake.as_ref().filter(|_| wait).map(|(_, listener)| {
            move |left: Duration| {
                // iceoryx2 blocks forever on a timeout under 1 µs.
                match listener.timed_wait(|_| {}, left.max(Duration::from_micros(1))) {
                    Ok(_) | Err(iceoryx2::port::listener::ListenerWaitError::InterruptSignal) => {
                        Ok(())
                    }
                    Err(e) => Err(raw_err("wait", e)),
                }
            }
        });
        poll_until(deadline, receive, wait)
    }
}
