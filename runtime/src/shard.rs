//! Station shards: which station supervises a robot.
//!
//! A deployment's station may run as several shards, each supervising the
//! robots its manifest gives it (`[[shards]]`, see
//! [`crate::deployment::ShardConfig`]). A [`Shard`] is the number of one:
//! 1 for the manifest's first shard, 2 for the next, and [`Shard::WHOLE`]
//! (0) for the one station of a deployment that is not sharded. The number
//! names the shard's own station topics (`station/<k>/alerts`, ... for
//! shard k; `station/alerts`, ... for the whole station, as before shards
//! existed) and is part of every alert id the shard raises, so alerts of
//! two shards never share an id, even after a standby shard took over a
//! lost shard's robots and numbered their episodes anew.
//!
//! ```
//! use swarm_runtime::shard::Shard;
//! use swarm_runtime::topic::Topic;
//!
//! assert_eq!(Topic::Alerts(Shard::WHOLE).path("paper"), "swarm/paper/station/alerts");
//! let east = Shard::new(2).unwrap();
//! assert_eq!(Topic::Alerts(east).path("paper"), "swarm/paper/station/2/alerts");
//! assert_eq!(east.to_string(), "s2");
//! ```

use std::fmt;

/// The number of a station shard; [`Shard::WHOLE`] is the unsharded station.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub struct Shard(u16);

impl Shard {
    /// The one station of a deployment without shards.
    pub const WHOLE: Shard = Shard(0);
    /// Most shards a manifest may give: each is a station process on a
    /// host of its own, and every shard watches every other's status.
    pub const MAX: u16 = 64;

    /// Shard `k` (1-based, at most [`Shard::MAX`]); `None` otherwise.
    pub fn new(k: u16) -> Option<Shard> {
        (1..=Self::MAX).contains(&k).then_some(Shard(k))
    }

    /// The shard whose number is `k` on the wire (an alert id's `shard`):
    /// 0 is [`Shard::WHOLE`]; `None` above [`Shard::MAX`].
    pub fn from_wire(k: u16) -> Option<Shard> {
        (k <= Self::MAX).then_some(Shard(k))
    }

    /// The number on the wire (0 for [`Shard::WHOLE`]).
    pub fn number(self) -> u16 {
        self.0
    }

    /// Whether this is the unsharded station.
    pub fn is_whole(self) -> bool {
        self == Self::WHOLE
    }
}

impl fmt::Display for Shard {
    /// `s<k>`, or `station` for the unsharded station.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_whole() { write!(f, "station") } else { write!(f, "s{}", self.0) }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_numbers_are_1_to_max_and_0_is_the_whole_station() {
        assert_eq!(Shard::new(0), None);
        assert_eq!(Shard::new(Shard::MAX + 1), None);
        assert_eq!(Shard::new(1).map(Shard::number), Some(1));
        assert_eq!(Shard::from_wire(0), Some(Shard::WHOLE));
        assert_eq!(Shard::from_wire(Shard::MAX + 1), None);
        assert_eq!(Shard::WHOLE.to_string(), "station");
        assert_eq!(Shard::new(12).unwrap().to_string(), "s12");
    }
}
