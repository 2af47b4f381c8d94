//! Publish-subscribe ports: typed [`Publisher`]s and [`Subscriber`]s of the
//! wire types ([`Message`]), zero copy through shared memory.

use std::cell::Cell;
use std::fmt;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use super::config::Ipc;
use super::endpoint::Endpoint;
use super::error::BusError;
use crate::msg::{
    ActionReply, AlertUpdate, ByteChecked, CommandAck, DecisionState, InterventionCommand,
    InterventionRequest, InvalidByte, OperatorAction, ProcessEvent, Raw, RobotState, StationStatus,
};

/// Most samples one [`Subscriber::drain`] call hands out, so a publisher
/// that outpaces the reader cannot trap it in the loop.
const DRAIN_LIMIT: usize = 4096;

/// A message type that can travel on the bus.
///
/// Implemented for the wire types of [`crate::msg`] (and the
/// benchmarks' payloads). `KIND` is a short stable name (also used as the
/// message kind of the zenoh envelope); `TYPE_NAME` the versioned name
/// iceoryx2 compares (`swarm.RobotState.v1`), which recordings also give
/// the message's schema. A subscriber checks every sample's one-byte
/// fields ([`ByteChecked`]) before it becomes a `T`.
pub trait Message: ZeroCopySend + ByteChecked + fmt::Debug + 'static {
    /// Stable short name of the message kind, e.g. `"RobotState"`.
    const KIND: &'static str;
    /// The versioned type name, e.g. `"swarm.RobotState.v1"`.
    const TYPE_NAME: &'static str;
}

macro_rules! message {
    ($($ty:ident => $name:literal),* $(,)?) => {$(
        impl Message for $ty {
            const KIND: &'static str = stringify!($ty);
            const TYPE_NAME: &'static str = $name;
        }
    )*};
}

// The names must equal the `#[type_name]` of each type in `crate::msg`
// (a test below checks it).
message! {
    RobotState => "swarm.RobotState.v3",
    InterventionRequest => "swarm.InterventionRequest.v3",
    InterventionCommand => "swarm.InterventionCommand.v4",
    CommandAck => "swarm.CommandAck.v2",
    StationStatus => "swarm.StationStatus.v4",
    DecisionState => "swarm.DecisionState.v4",
    AlertUpdate => "swarm.AlertUpdate.v5",
    OperatorAction => "swarm.OperatorAction.v3",
    ActionReply => "swarm.ActionReply.v3",
    ProcessEvent => "swarm.ProcessEvent.v2",
}

/// The publish-subscribe service of `T` a port belongs to: it carries
/// [`Raw<T>`], `T`'s bytes under `T`'s type name, so nothing read from it
/// is a `T` before it is checked.
pub(super) type PubSub<S, T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, Raw<T>, ()>;

/// Publishes `T` on one topic. Not `Send`.
pub struct Publisher<T: Message, S: Service = Ipc>(
    pub(super) Endpoint<iceoryx2::port::publisher::Publisher<S, Raw<T>, ()>, PubSub<S, T>>,
);

impl<T: Message, S: Service> Publisher<T, S> {
    /// Copies `msg` into a loaned shared-memory slot and sends it to every
    /// connected subscriber (a full subscriber queue drops its oldest
    /// sample). Also connects subscribers that appeared since the last call
    /// and hands them the history. After an error the publisher stays
    /// usable.
    pub fn publish(&self, msg: &T) -> Result<(), BusError> {
        let sample = self.0.port.loan_uninit().map_err(|e| self.0.id.error("publish", e))?;
        sample.write_payload(Raw::new(*msg)).send().map_err(|e| self.0.id.error("publish", e))?;
        Ok(())
    }

    /// Like [`Publisher::publish`], but builds the message in the loaned
    /// slot: it starts as `T::default()` and `fill` sets its fields.
    pub fn publish_with(&self, fill: impl FnOnce(&mut T)) -> Result<(), BusError>
    where
        T: Default,
    {
        let sample = self.0.port.loan_uninit().map_err(|e| self.0.id.error("publish", e))?;
        let mut sample = sample.write_payload(Raw::new(T::default()));
        // SAFETY: the payload was just written from a valid `T`.
        #[allow(unsafe_code)]
        fill(unsafe { sample.payload_mut().assume_init_mut() });
        sample.send().map_err(|e| self.0.id.error("publish", e))?;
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
        let mut sample = self.0.port.loan_uninit().map_err(|e| self.0.id.error("publish", e))?;
        let slot = sample.payload_mut().as_mut_ptr().cast::<T>();
        // SAFETY: `slot` points at the freshly loaned, not yet initialised
        // payload of this sample, which iceoryx2 allocates with the size and
        // alignment of `Raw<T>`, `T`'s (`repr(transparent)`); that is
        // exactly what `placement_default` requires. Afterwards every field
        // of the payload is initialised (the derive initialises each field
        // recursively), so `assume_init` and `assume_init_mut` are sound.
        #[allow(unsafe_code)]
        let mut sample = unsafe {
            T::placement_default(slot);
            sample.assume_init()
        };
        #[allow(unsafe_code)]
        fill(unsafe { sample.payload_mut().assume_init_mut() });
        sample.send().map_err(|e| self.0.id.error("publish", e))?;
        Ok(())
    }

    /// Connects subscribers that appeared since the last call and delivers
    /// the history to them. `publish` does this too; a publisher that
    /// publishes rarely (status, requests) should call this every loop
    /// tick so late joiners get the latest value promptly.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.0.port.update_connections().map_err(|e| self.0.id.error("update connections", e))
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        self.0.topic()
    }
}

/// Receives `T` from one topic. Not `Send`.
///
/// A sample whose one-byte fields do not all hold a value (a forged or
/// corrupt one) is never handed out: it is counted, and
/// [`Subscriber::take_invalid`] tells how many and the last one's fault.
/// The first of each subscriber is also logged as a warning.
pub struct Subscriber<T: Message, S: Service = Ipc> {
    pub(super) endpoint:
        Endpoint<iceoryx2::port::subscriber::Subscriber<S, Raw<T>, ()>, PubSub<S, T>>,
    invalid: Cell<InvalidSamples>,
    /// Whether a refusal has been logged.
    warned: Cell<bool>,
    /// The publishers whose process [`Subscriber::drain_with_writer`] last
    /// looked up, `(publisher id, pid)`, the newest at `writers_next - 1`
    /// (modulo the length):
    /// a sample read after its publisher left the service still names its
    /// writer (an agent's last samples, read after it exited), and the
    /// publisher list is walked once per publisher, not per sample. An id
    /// is unique for good, so an entry never goes stale.
    writers: Cell<[Option<(u128, u32)>; WRITERS_REMEMBERED]>,
    writers_next: Cell<usize>,
}

/// Publishers a [`Subscriber`] remembers the process of: the most a
/// service of this crate admits (a robot's state, its agent and a bridge)
/// and the restarts of both, with room to spare.
const WRITERS_REMEMBERED: usize = 8;

/// Samples a [`Subscriber`] refused since it was last asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct InvalidSamples {
    /// How many.
    pub count: u64,
    /// The last one's fault.
    pub last: Option<InvalidByte>,
}

impl<T: Message, S: Service> Subscriber<T, S> {
    pub(super) fn new(
        endpoint: Endpoint<iceoryx2::port::subscriber::Subscriber<S, Raw<T>, ()>, PubSub<S, T>>,
    ) -> Self {
        Self {
            endpoint,
            invalid: Cell::default(),
            warned: Cell::new(false),
            writers: Cell::new([None; WRITERS_REMEMBERED]),
            writers_next: Cell::new(0),
        }
    }

    /// Hands every queued valid sample, oldest first, to `f` and returns
    /// how many there were. Stops after 4096 samples (valid or not) so a
    /// fast publisher cannot trap the caller.
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, BusError> {
        self.drain_samples(|_, v| f(v))
    }

    /// Like [`Subscriber::drain`], handing `f` also the process id of each
    /// sample's publisher, as iceoryx2 records it for the publisher's node
    /// (`None` when the publisher left the service before this subscriber
    /// read any of its samples, or its id names no process), so the
    /// receiver can tell whose the writer is.
    pub fn drain_with_writer(&self, mut f: impl FnMut(Option<u32>, &T)) -> Result<usize, BusError> {
        self.drain_samples(|sample, v| f(self.writer_pid(sample.header().publisher_id()), v))
    }

    /// The loop of [`Subscriber::drain`]: hands every queued valid sample,
    /// with the iceoryx2 sample it came in (its header), to `f`.
    fn drain_samples(
        &self,
        mut f: impl FnMut(&iceoryx2::sample::Sample<S, Raw<T>, ()>, &T),
    ) -> Result<usize, BusError> {
        let mut count = 0;
        for _ in 0..DRAIN_LIMIT {
            let Some(sample) = self.receive()? else { break };
            if self.with_checked(sample.payload(), |v| f(&sample, v)).is_some() {
                count += 1;
            }
        }
        Ok(count)
    }

    /// The process id of the node that owns publisher `id` of this service.
    fn writer_pid(&self, id: iceoryx2::identifiers::UniquePublisherId) -> Option<u32> {
        let mut seen = self.writers.get();
        if let Some((_, pid)) = seen.iter().flatten().find(|(known, _)| *known == id.value()) {
            return Some(*pid);
        }
        let pid = self.listed_writer_pid(id)?;
        let next = self.writers_next.get();
        seen[next % WRITERS_REMEMBERED] = Some((id.value(), pid));
        self.writers.set(seen);
        self.writers_next.set(next.wrapping_add(1));
        Some(pid)
    }

    /// [`Subscriber::writer_pid`] from the service's publisher list.
    fn listed_writer_pid(&self, id: iceoryx2::identifiers::UniquePublisherId) -> Option<u32> {
        let mut pid = None;
        self.endpoint.service.dynamic_config().list_publishers(|p| {
            if p.publisher_id == id {
                pid = p.node_id.pid::<S>().ok().and_then(|p| u32::try_from(p.value()).ok());
                return iceoryx2::prelude::CallbackProgression::Stop;
            }
            iceoryx2::prelude::CallbackProgression::Continue
        });
        pid
    }

    /// Hands the oldest queued valid sample to `f` and returns its result;
    /// `None` if no valid sample is queued. Zero copy when `T` has no byte
    /// to check (the receive path of large messages), one copy otherwise.
    pub fn try_recv_with<R>(&self, f: impl FnOnce(&T) -> R) -> Result<Option<R>, BusError> {
        let mut f = Some(f);
        for _ in 0..DRAIN_LIMIT {
            let Some(sample) = self.receive()? else { return Ok(None) };
            let once = |v: &T| f.take().map(|f| f(v));
            if let Some(r) = self.with_checked(sample.payload(), once) {
                return Ok(r);
            }
        }
        Ok(None)
    }

    /// Whether a sample is queued (valid or not), without taking it: what a
    /// receiver spinning for a predicted sample polls (shared memory only,
    /// no system call).
    pub fn has_samples(&self) -> Result<bool, BusError> {
        self.endpoint.port.has_samples().map_err(|e| self.endpoint.id.error("receive", e))
    }

    /// The oldest queued valid sample, copied out, if any.
    pub fn try_recv(&self) -> Result<Option<T>, BusError> {
        self.try_recv_with(|v| *v)
    }

    /// The samples refused since the last call (see the type's docs).
    pub fn take_invalid(&self) -> InvalidSamples {
        self.invalid.take()
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        self.endpoint.topic()
    }

    /// `f` of the sample `raw` holds if it is valid; counts it otherwise.
    fn with_checked<R>(&self, raw: &Raw<T>, f: impl FnOnce(&T) -> R) -> Option<R> {
        if let Some(value) = raw.as_any_bytes() {
            return Some(f(value));
        }
        match raw.read() {
            Ok(value) => Some(f(&value)),
            Err(fault) => {
                if !self.warned.replace(true) {
                    tracing::warn!(topic = self.topic(), kind = T::KIND, %fault, "sample refused");
                }
                let mut invalid = self.invalid.get();
                invalid.count += 1;
                invalid.last = Some(fault);
                self.invalid.set(invalid);
                None
            }
        }
    }

    /// The oldest queued sample, still in shared memory, if any.
    fn receive(&self) -> Result<Option<iceoryx2::sample::Sample<S, Raw<T>, ()>>, BusError> {
        self.endpoint.port.receive().map_err(|e| self.endpoint.id.error("receive", e))
    }
}

impl<T: Message, S: Service> fmt::Debug for Publisher<T, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.debug_struct(f, "Publisher").field("kind", &T::KIND).finish_non_exhaustive()
    }
}

impl<T: Message, S: Service> fmt::Debug for Subscriber<T, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.endpoint.debug_struct(f, "Subscriber").field("kind", &T::KIND).finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names_match<T: Message>() {
        // SAFETY: `type_name` only returns the `#[type_name]` literal.
        #[allow(unsafe_code)]
        let iceoryx = unsafe { <T as ZeroCopySend>::type_name() };
        assert_eq!(T::TYPE_NAME, iceoryx, "{}", T::KIND);
    }

    #[test]
    fn type_names_are_the_iceoryx2_type_names() {
        names_match::<RobotState>();
        names_match::<InterventionRequest>();
        names_match::<InterventionCommand>();
        names_match::<CommandAck>();
        names_match::<StationStatus>();
        names_match::<DecisionState>();
    }
}
