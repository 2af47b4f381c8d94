//! Re-send until acknowledged: the delivery rule of commands.
//!
//! A message sent on the bus can be lost while iceoryx2 connects a late
//! subscriber, so a sender that must be heard keeps every message in an
//! [`Outbox`] and sends it again every `resend` interval until its
//! acknowledgement arrives. Re-sends carry the same key (the command id),
//! which is how the receiver recognises a duplicate and applies a message
//! once; an acknowledgement whose key is no longer pending (a duplicate
//! ack) changes nothing.
//!
//! The outbox never reads a clock and never assigns keys: the caller passes
//! `now` and decides what identifies a message, so it is tested without a
//! bus and the same outbox serves any sender.

use std::time::Duration;

/// A message waiting for its acknowledgement.
#[derive(Debug, Clone, PartialEq)]
struct Pending<K, M> {
    key: K,
    message: M,
    /// When it was last sent (ns, the caller's clock).
    last_sent_ns: u64,
    /// How often it was sent.
    sends: u32,
}

/// What an acknowledgement settled.
#[derive(Debug, Clone, PartialEq)]
pub struct Delivered<M> {
    /// The message, as last sent.
    pub message: M,
    /// How often it was sent before the acknowledgement arrived.
    pub sends: u32,
}

/// Messages keyed by `K` that are re-sent every `resend` until acknowledged,
/// oldest first.
#[derive(Debug, Clone)]
pub struct Outbox<K, M> {
    resend_ns: u64,
    pending: Vec<Pending<K, M>>,
}

impl<K: PartialEq, M> Outbox<K, M> {
    /// An empty outbox that re-sends an unacknowledged message after `resend`.
    pub fn new(resend: Duration) -> Self {
        Self {
            resend_ns: u64::try_from(resend.as_nanos()).unwrap_or(u64::MAX),
            pending: Vec::new(),
        }
    }

    /// Queues `message` under `key`; it is due at once. Returns `false` (and
    /// queues nothing) if a message with `key` is already pending.
    pub fn push(&mut self, key: K, message: M) -> bool {
        if self.pending.iter().any(|p| p.key == key) {
            return false;
        }
        self.pending.push(Pending { key, message, last_sent_ns: 0, sends: 0 });
        true
    }

    /// Queues `message` under `key` as sent once already at `sent_ns` (by
    /// a sender this one took over from): due again only `resend` later,
    /// unless acknowledged first. Returns `false` as [`Outbox::push`].
    pub fn push_sent(&mut self, key: K, message: M, sent_ns: u64) -> bool {
        if self.pending.iter().any(|p| p.key == key) {
            return false;
        }
        self.pending.push(Pending { key, message, last_sent_ns: sent_ns, sends: 1 });
        true
    }

    /// Hands every due message (never sent, or last sent at least `resend`
    /// before `now_ns`), oldest first, to `send` with the number this send
    /// will have (1 for the first). `send` may update the message (stamps,
    /// sequence numbers) and returns whether it sent it: `Ok(false)` leaves
    /// the message due. The first error stops the pass and is returned; the
    /// failed message stays due.
    pub fn send_due<E>(
        &mut self,
        now_ns: u64,
        mut send: impl FnMut(&mut M, u32) -> Result<bool, E>,
    ) -> Result<(), E> {
        for p in &mut self.pending {
            let due = p.sends == 0 || now_ns.saturating_sub(p.last_sent_ns) >= self.resend_ns;
            if due && send(&mut p.message, p.sends + 1)? {
                p.last_sent_ns = now_ns;
                p.sends += 1;
            }
        }
        Ok(())
    }

    /// Settles the message of `key`: removes and returns it with its send
    /// count; `None` if no message of `key` is pending (a duplicate or
    /// foreign acknowledgement).
    pub fn acknowledge(&mut self, key: &K) -> Option<Delivered<M>> {
        let i = self.pending.iter().position(|p| p.key == *key)?;
        let p = self.pending.remove(i);
        Some(Delivered { message: p.message, sends: p.sends })
    }

    /// The pending messages, oldest first.
    pub fn pending(&self) -> impl Iterator<Item = (&K, &M)> {
        self.pending.iter().map(|p| (&p.key, &p.message))
    }

    /// Number of unacknowledged messages.
    pub fn len(&self) -> usize {
        self.pending.len()
    }

    /// Whether every message was acknowledged.
    pub fn is_empty(&self) -> bool {
        self.pending.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// Runs one pass at `now_ms` and returns what was sent, as (message, send number).
    fn pass(outbox: &mut Outbox<u64, &'static str>, now_ms: u64) -> Vec<(&'static str, u32)> {
        let mut sent = Vec::new();
        outbox
            .send_due(now_ms * MS, |m, n| {
                sent.push((*m, n));
                Ok::<_, ()>(true)
            })
            .unwrap();
        sent
    }

    #[test]
    fn a_message_is_sent_at_once_then_every_interval_until_acknowledged() {
        let mut outbox = Outbox::new(Duration::from_millis(100));
        assert!(outbox.push(7, "go"));
        assert_eq!(pass(&mut outbox, 1_000), [("go", 1)]);
        assert!(pass(&mut outbox, 1_050).is_empty());
        assert_eq!(pass(&mut outbox, 1_100), [("go", 2)]);
        assert_eq!(pass(&mut outbox, 1_250), [("go", 3)]);
        assert_eq!(outbox.acknowledge(&7), Some(Delivered { message: "go", sends: 3 }));
        assert!(outbox.is_empty());
        assert!(pass(&mut outbox, 2_000).is_empty());
    }

    #[test]
    fn duplicates_are_recognised_by_key() {
        let mut outbox = Outbox::new(Duration::from_millis(100));
        assert!(outbox.push(1, "a"));
        assert!(!outbox.push(1, "again"), "a pending key is not queued twice");
        assert!(outbox.push(2, "b"));
        assert_eq!(outbox.len(), 2);
        assert!(outbox.acknowledge(&1).is_some());
        assert_eq!(outbox.acknowledge(&1), None, "a duplicate ack changes nothing");
        assert_eq!(outbox.acknowledge(&9), None);
        assert_eq!(outbox.pending().collect::<Vec<_>>(), [(&2, &"b")]);
    }

    #[test]
    fn messages_go_oldest_first_and_an_unsent_one_stays_due() {
        let mut outbox = Outbox::new(Duration::from_millis(100));
        for (k, m) in [(1, "a"), (2, "b"), (3, "c")] {
            outbox.push(k, m);
        }
        let mut seen = Vec::new();
        outbox
            .send_due(0, |m, _| {
                seen.push(*m);
                Ok::<_, ()>(*m != "b")
            })
            .unwrap();
        assert_eq!(seen, ["a", "b", "c"]);
        assert_eq!(outbox.acknowledge(&1).map(|d| d.sends), Some(1));
        assert_eq!(pass(&mut outbox, 1), [("b", 1)], "b was not sent: due again at once");
    }

    #[test]
    fn an_error_stops_the_pass_and_leaves_the_message_due() {
        let mut outbox = Outbox::new(Duration::from_millis(100));
        outbox.push(1, "a");
        outbox.push(2, "b");
        let err = outbox.send_due(0, |m, _| if *m == "a" { Err("bus down") } else { Ok(true) });
        assert_eq!(err, Err("bus down"));
        assert_eq!(pass(&mut outbox, 1), [("a", 1), ("b", 1)]);
    }

    #[test]
    fn send_may_restamp_the_message_and_a_clock_step_back_is_harmless() {
        let mut outbox: Outbox<u64, u64> = Outbox::new(Duration::from_millis(100));
        outbox.push(1, 0);
        outbox
            .send_due(500 * MS, |stamp, _| {
                *stamp = 500;
                Ok::<_, ()>(true)
            })
            .unwrap();
        assert_eq!(outbox.pending().next(), Some((&1, &500)));
        let mut sent = 0;
        outbox
            .send_due(400 * MS, |_, _| {
                sent += 1;
                Ok::<_, ()>(true)
            })
            .unwrap();
        assert_eq!(sent, 0, "now before the last send: not due");
    }
}
