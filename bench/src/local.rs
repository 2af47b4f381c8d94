//! The runtime bus's end of the on-host paths: the bus and the raw
//! iceoryx2 node of one benchmark process ([`Endpoints`]) and the runtime
//! link ([`RuntimeLink`]) the `local-*` and `bridged` paths measure.
//!
//! What it guarantees: the runtime link does the same work per message as
//! the raw one ([`crate::raw`]): build the header in the loaned slot,
//! send, notify when it has events; receive with the shared loop
//! ([`poll_until`]).

use std::time::{Duration, Instant};

use swarm_runtime::bus::{Bus, BusConfig, Listener, Notifier, Publisher, Subscriber};
use swarm_runtime::topic::BenchTopic;

use crate::error::BenchError;
use crate::link::{Link, Side, poll_until};
use crate::payload::{BenchHeader, BenchPayload};
use crate::raw;

/// The bus and the raw node of one process.
pub struct Endpoints {
    pub(crate) bus: Bus,
    pub(crate) raw: iceoryx2::node::Node<iceoryx2::service::ipc::Service>,
}

impl Endpoints {
    /// Opens both in `domain`.
    pub fn open(domain: &str, name: &str) -> Result<Self, BenchError> {
        Self::open_split(domain, domain, name)
    }

    /// The bus in `bus_domain`, the raw node in `raw_domain` (the peer of
    /// `bridged` meets the initiator through the bridges on the bus, and
    /// directly for the raw iceoryx2 leg).
    pub fn open_split(bus_domain: &str, raw_domain: &str, name: &str) -> Result<Self, BenchError> {
        Ok(Self {
            bus: Bus::open(&BusConfig::new(bus_domain, "bench", 1), name)?,
            raw: raw::node(raw_domain)?,
        })
    }
}

/// The runtime bus end of `side` (with events when `event`).
pub(crate) fn runtime_link<P: BenchPayload>(
    ends: &Endpoints,
    side: Side,
    event: bool,
) -> Result<RuntimeLink<P>, BenchError> {
    let n = P::SIZE;
    let (tx, rx) = side.route(BenchTopic::Ping(n), BenchTopic::Pong(n));
    let (tx_wake, rx_wake) = side.route(BenchTopic::PingWake(n), BenchTopic::PongWake(n));
    Ok(RuntimeLink::<P> {
        tx: ends.bus.publisher(&tx)?,
        rx: ends.bus.subscriber(&rx)?,
        wake: if event {
            Some((ends.bus.notifier(&tx_wake)?, ends.bus.listener(&rx_wake)?))
        } else {
            None
        },
    })
}

/// The runtime's end: [`Publisher::publish_in_place`], then
/// [`Subscriber::try_recv_with`] in a spin loop or after [`Listener::wait`].
pub(crate) struct RuntimeLink<P: BenchPayload> {
    pub(crate) tx: Publisher<P>,
    pub(crate) rx: Subscriber<P>,
    pub(crate) wake: Option<(Notifier, Listener)>,
}

impl<P: BenchPayload> Link for RuntimeLink<P> {
    fn send(&self, header: BenchHeader) -> Result<(), BenchError> {
        self.tx.publish_in_place(|m| *m.header_mut() = header)?;
        if let Some((notifier, _)) = &self.wake {
            notifier.notify()?;
        }
        Ok(())
    }

    fn recv(&self, deadline: Instant) -> Result<Option<BenchHeader>, BenchError> {
        let receive = || Ok(self.rx.try_recv_with(|m| *m.header())?);
        let wait = self.wake.as_ref().map(|(_, listener)| {
            move |left: Duration| -> Result<(), BenchError> {
                listener.wait(left)?;
                Ok(())
            }
        });
        poll_until(deadline, receive, wait)
    }
}
