//! The bus side of a recording: one subscriber per recorded topic
//! ([`BusTap`]), drained into a [`Recording`] with the drain's instant as
//! every message's log time.
//!
//! A tap never waits on the bus's wake events (those belong to the station
//! and the operator); its owner drains it on its own timer, so recording
//! changes nothing for the deployment's processes.

use swarm_runtime::bus::{Bus, BusError, Message, Subscriber};
use swarm_runtime::envelope::Wire;
use swarm_runtime::topic::Topic;

use crate::error::RecordError;
use crate::session::Recording;

/// One topic's subscriber.
trait TopicTap {
    /// Records every queued message, stamped `log_time_ns`; how many there were.
    fn drain_into(&self, recording: &mut Recording, log_time_ns: u64)
    -> Result<usize, RecordError>;
}

/// The subscriber of a topic carrying `T`.
struct Typed<T: Message> {
    topic: Topic,
    subscriber: Subscriber<T>,
}

impl<T: Message + Wire> TopicTap for Typed<T> {
    fn drain_into(
        &self,
        recording: &mut Recording,
        log_time_ns: u64,
    ) -> Result<usize, RecordError> {
        let mut failure = None;
        let count = self.subscriber.drain(|msg| {
            if failure.is_none() {
                failure = recording.record(self.topic, msg, log_time_ns).err();
            }
        })?;
        failure.map_or(Ok(count), Err)
    }
}

/// Subscribers of every topic a recording holds.
pub struct BusTap {
    taps: Vec<Box<dyn TopicTap>>,
}

impl std::fmt::Debug for BusTap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BusTap").field("topics", &self.taps.len()).finish()
    }
}

impl BusTap {
    /// Subscribes on `bus` to every topic of `recording`.
    pub fn open(bus: &Bus, recording: &Recording) -> Result<Self, BusError> {
        let mut taps = Vec::with_capacity(recording.topics().len());
        for topic in recording.topics() {
            let tap = swarm_runtime::by_message_type!(topic.kind(),
                T => Some(Box::new(Typed::<T> { topic: *topic, subscriber: bus.subscriber(topic)? })
                    as Box<dyn TopicTap>),
                events => None);
            taps.extend(tap);
        }
        Ok(Self { taps })
    }

    /// Records every message queued on any topic, stamped `log_time_ns`;
    /// how many there were.
    pub fn drain_into(
        &self,
        recording: &mut Recording,
        log_time_ns: u64,
    ) -> Result<usize, RecordError> {
        let mut total = 0;
        for tap in &self.taps {
            total += tap.drain_into(recording, log_time_ns)?;
        }
        Ok(total)
    }
}
