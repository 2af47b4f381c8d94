//! Publish-subscribe ports: typed [`Publisher`]s and [`Subscriber`]s of the
//! wire types ([`Message`]), zero copy through shared memory.

use std::fmt;

use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;

use super::config::Ipc;
use super::endpoint::Endpoint;
use super::error::BusError;
use crate::msg::{
    ActionReply, AlertUpdate, CommandAck, DecisionState, InterventionCommand, InterventionRequest,
    OperatorAction, RobotState, StationStatus,
};

/// Most samples one [`Subscriber::drain`] call hands out, so a publisher
/// that outpaces the reader cannot trap it in the loop.
const DRAIN_LIMIT: usize = 4096;

/// A message type that can travel on the bus.
///
/// Implemented for the six wire types of [`crate::msg`] (and the
/// benchmarks' payloads). `KIND` is a short stable name (also used as the
/// message kind of the zenoh envelope); `TYPE_NAME` the versioned name
/// iceoryx2 compares (`swarm.RobotState.v1`), which recordings also give
/// the message's schema.
pub trait Message: ZeroCopySend + Copy + fmt::Debug + 'static {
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
    RobotState => "swarm.RobotState.v2",
    InterventionRequest => "swarm.InterventionRequest.v1",
    InterventionCommand => "swarm.InterventionCommand.v3",
    CommandAck => "swarm.CommandAck.v1",
    StationStatus => "swarm.StationStatus.v2",
    DecisionState => "swarm.DecisionState.v1",
    AlertUpdate => "swarm.AlertUpdate.v1",
    OperatorAction => "swarm.OperatorAction.v1",
    ActionReply => "swarm.ActionReply.v1",
}

/// The publish-subscribe service of `T` a port belongs to.
pub(super) type PubSub<S, T> =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<S, T, ()>;

/// Publishes `T` on one topic. Not `Send`.
pub struct Publisher<T: Message, S: Service = Ipc>(
    pub(super) Endpoint<iceoryx2::port::publisher::Publisher<S, T, ()>, PubSub<S, T>>,
);

impl<T: Message, S: Service> Publisher<T, S> {
    /// Copies `msg` into a loaned shared-memory slot and sends it to every
    /// connected subscriber (a full subscriber queue drops its oldest
    /// sample). Also connects subscribers that appeared since the last call
    /// and hands them the history. After an error the publisher stays
    /// usable.
    pub fn publish(&self, msg: &T) -> Result<(), BusError> {
        let sample = self.0.port.loan_uninit().map_err(|e| self.0.id.error("publish", e))?;
        sample.write_payload(*msg).send().map_err(|e| self.0.id.error("publish", e))?;
        Ok(())
    }

    /// Like [`Publisher::publish`], but builds the message in the loaned
    /// slot: it starts as `T::default()` and `fill` sets its fields.
    pub fn publish_with(&self, fill: impl FnOnce(&mut T)) -> Result<(), BusError>
    where
        T: Default,
    {
        let sample = self.0.port.loan_uninit().map_err(|e| self.0.id.error("publish", e))?;
        let mut sample = sample.write_payload(T::default());
        fill(sample.payload_mut());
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
pub struct Subscriber<T: Message, S: Service = Ipc>(
    pub(super) Endpoint<iceoryx2::port::subscriber::Subscriber<S, T, ()>, PubSub<S, T>>,
);

impl<T: Message, S: Service> Subscriber<T, S> {
    /// Hands every queued sample, oldest first, to `f` (borrowed straight
    /// from shared memory) and returns how many there were. Stops after
    /// 4096 samples so a fast publisher cannot trap the caller.
    pub fn drain(&self, mut f: impl FnMut(&T)) -> Result<usize, BusError> {
        let mut count = 0;
        while count < DRAIN_LIMIT {
            match self.receive()? {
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
        Ok(self.receive()?.map(|sample| f(sample.payload())))
    }

    /// The oldest queued sample, copied out, if any.
    pub fn try_recv(&self) -> Result<Option<T>, BusError> {
        Ok(self.receive()?.map(|sample| *sample.payload()))
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        self.0.topic()
    }

    /// The oldest queued sample, still in shared memory, if any.
    fn receive(&self) -> Result<Option<iceoryx2::sample::Sample<S, T, ()>>, BusError> {
        self.0.port.receive().map_err(|e| self.0.id.error("receive", e))
    }
}

impl<T: Message, S: Service> fmt::Debug for Publisher<T, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.debug_struct(f, "Publisher").field("kind", &T::KIND).finish_non_exhaustive()
    }
}

impl<T: Message, S: Service> fmt::Debug for Subscriber<T, S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.debug_struct(f, "Subscriber").field("kind", &T::KIND).finish_non_exhaustive()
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
