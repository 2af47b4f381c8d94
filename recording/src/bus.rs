//! The bus side of a recording: one subscriber per recorded topic
//! ([`BusTap`]), drained into a [`Recording`], each message logged at the
//! instant it was taken from its queue: never before it was published (a
//! stamp taken once before a drain would date a message published during
//! the drain ahead of its publication, and a replay's pace from it too
//! high).
//!
//! A tap never waits on the bus's wake events (those belong to the station
//! and the operator); its owner drains it on its own timer, so recording
//! changes nothing for the deployment's processes. A robot's states and
//! commands are recorded only from the writers the deployment fixes for
//! them (see [`swarm_runtime::records`]): a recording is what the
//! deployment said, so a station resumed from it or a replay never takes a
//! forged sample. The others are counted ([`BusTap::foreign_writer`]).

use swarm_runtime::bus::{Bus, BusError, Message, Subscriber};
use swarm_runtime::clock::now_ns;
use swarm_runtime::envelope::Wire;
use swarm_runtime::records::{DeploymentWriters, Written};
use swarm_runtime::topic::Topic;

use crate::error::RecordError;
use crate::session::Recording;

/// One topic's subscriber.
trait TopicTap {
    /// Records every queued message that `writers` admits, each stamped
    /// when taken, and counts the others in `foreign`; how many there were
    /// in all.
    fn drain_into(
        &self,
        recording: &mut Recording,
        writers: &mut DeploymentWriters,
        foreign: &mut u64,
    ) -> Result<usize, RecordError>;
}

/// The subscriber of a topic carrying `T`.
struct Typed<T: Message> {
    topic: Topic,
    /// Whose messages these are, if the deployment fixes their writers.
    written: Option<Written>,
    subscriber: Subscriber<T>,
}

impl<T: Message + Wire> TopicTap for Typed<T> {
    fn drain_into(
        &self,
        recording: &mut Recording,
        writers: &mut DeploymentWriters,
        foreign: &mut u64,
    ) -> Result<usize, RecordError> {
        let mut failure = None;
        let mut record = |msg: &T| {
            if failure.is_none() {
                failure = recording.record(self.topic, msg, now_ns()).err();
            }
        };
        let count = match self.written {
            None => self.subscriber.drain(record)?,
            Some(topic) => self.subscriber.drain_with_writer(|writer, msg| {
                if writers.admits(topic, writer) {
                    record(msg);
                } else {
                    *foreign += 1;
                }
            })?,
        };
        failure.map_or(Ok(count), Err)
    }
}

/// Subscribers of every topic a recording holds.
pub struct BusTap {
    taps: Vec<Box<dyn TopicTap>>,
    writers: DeploymentWriters,
    foreign_writer: u64,
}

impl std::fmt::Debug for BusTap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BusTap")
            .field("topics", &self.taps.len())
            .field("foreign_writer", &self.foreign_writer)
            .finish()
    }
}

impl BusTap {
    /// Subscribes on `bus` to every topic of `recording`, taking robots'
    /// states and commands only from `writers`.
    pub fn open(
        bus: &Bus,
        recording: &Recording,
        writers: DeploymentWriters,
    ) -> Result<Self, BusError> {
        let mut taps = Vec::with_capacity(recording.topics().len());
        for topic in recording.topics() {
            let tap = swarm_runtime::by_message_type!(topic.kind(),
                T => Some(Box::new(Typed::<T> {
                    topic: *topic,
                    written: Written::of(topic),
                    subscriber: bus.subscriber(topic)?,
                }) as Box<dyn TopicTap>),
                events => None);
            taps.extend(tap);
        }
        Ok(Self { taps, writers, foreign_writer: 0 })
    }

    /// Messages not recorded because their writer is not the deployment's
    /// own.
    pub fn foreign_writer(&self) -> u64 {
        self.foreign_writer
    }

    /// Records every message queued on any topic, each stamped when taken;
    /// how many there were.
    pub fn drain_into(&mut self, recording: &mut Recording) -> Result<usize, RecordError> {
        let mut total = 0;
        for tap in &self.taps {
            let (writers, foreign) = (&mut self.writers, &mut self.foreign_writer);
            total += tap.drain_into(recording, writers, foreign)?;
        }
        Ok(total)
    }
}
