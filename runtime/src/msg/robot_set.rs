//! A set of robots in a fixed-size wire form: one bit per robot id the
//! scenario validator admits.
//!
//! What it guarantees:
//!
//! * **Every robot of a valid scenario fits.** [`RobotSet::CAPACITY`] is
//!   [`MAX_ROBOTS`], the most robots [`Scenario::load`](crate::Scenario::load)
//!   accepts, so no robot of a run is ever left out of a set; an id outside
//!   `1..=CAPACITY` (only a forged or corrupted value can name one) is never
//!   a member and cannot be made one.
//! * **Fixed size, no pointers.** 4,096 bits are 512 bytes: the whole set
//!   travels in every sample, so a reader knows every member from any one
//!   sample (a late joiner from the topic's history alone). Raising
//!   [`MAX_ROBOTS`] changes the layout of every message holding a set:
//!   bump their versions.
//! * **Readable text form.** serde writes the members, lowest id first (`[3,
//!   17]`), not 64 words of mostly zeros, and reads only ids in
//!   `1..=CAPACITY`: anything else is an error, never a panic or a dropped
//!   member.

use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::de::{Error as _, SeqAccess, Visitor};
use serde::ser::SerializeSeq;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

use crate::scenario::MAX_ROBOTS;

/// Bits per word of a [`RobotSet`].
const WORD_BITS: u32 = u64::BITS;
/// Words of a [`RobotSet`].
const WORDS: usize = MAX_ROBOTS.div_ceil(WORD_BITS as usize);

/// A set of robot ids (1-based), at most [`RobotSet::CAPACITY`].
#[repr(C)]
#[derive(Clone, Copy, PartialEq, Eq, Hash, ZeroCopySend)]
#[type_name("swarm.RobotSet.v1")]
pub struct RobotSet {
    /// Bit `(id - 1) % 64` of word `(id - 1) / 64` set: robot `id` is a member.
    words: [u64; WORDS],
}

impl RobotSet {
    /// The highest robot id a set can hold (ids run from 1).
    pub const CAPACITY: u32 = MAX_ROBOTS as u32;

    /// The empty set.
    pub const fn new() -> Self {
        Self { words: [0; WORDS] }
    }

    /// Whether robot `robot` is a member; false outside `1..=CAPACITY`.
    pub fn contains(&self, robot: u32) -> bool {
        Self::bit(robot).is_some_and(|(word, bit)| self.words[word] & bit != 0)
    }

    /// Makes robot `robot` a member (`member`) or not; returns false, and
    /// changes nothing, for an id outside `1..=CAPACITY`.
    pub fn set(&mut self, robot: u32, member: bool) -> bool {
        let Some((word, bit)) = Self::bit(robot) else { return false };
        if member {
            self.words[word] |= bit;
        } else {
            self.words[word] &= !bit;
        }
        true
    }

    /// The members, lowest id first.
    pub fn iter(&self) -> impl Iterator<Item = u32> + '_ {
        self.words.iter().zip(0u32..).flat_map(|(&word, w)| {
            (0..WORD_BITS).filter(move |b| word >> b & 1 == 1).map(move |b| w * WORD_BITS + b + 1)
        })
    }

    /// How many robots are members.
    pub fn len(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// Whether no robot is a member.
    pub fn is_empty(&self) -> bool {
        self.words.iter().all(|&w| w == 0)
    }

    /// The robots in exactly one of the two sets (what changed between them).
    pub fn symmetric_difference(&self, other: &RobotSet) -> RobotSet {
        let mut out = *self;
        out.words.iter_mut().zip(&other.words).for_each(|(a, b)| *a ^= b);
        out
    }

    /// The word and bit of robot `robot`, if it fits.
    fn bit(robot: u32) -> Option<(usize, u64)> {
        let index = robot.checked_sub(1).filter(|&i| i < Self::CAPACITY)?;
        Some(((index / WORD_BITS) as usize, 1u64 << (index % WORD_BITS)))
    }
}

impl Default for RobotSet {
    fn default() -> Self {
        Self::new()
    }
}

impl FromIterator<u32> for RobotSet {
    /// The set of the ids in `1..=CAPACITY` among `robots`.
    fn from_iter<I: IntoIterator<Item = u32>>(robots: I) -> Self {
        let mut set = Self::new();
        for robot in robots {
            set.set(robot, true);
        }
        set
    }
}

impl std::fmt::Debug for RobotSet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_set().entries(self.iter()).finish()
    }
}

impl Serialize for RobotSet {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut seq = serializer.serialize_seq(Some(self.len()))?;
        for robot in self.iter() {
            seq.serialize_element(&robot)?;
        }
        seq.end()
    }
}

/// Reads a list of ids; an id outside `1..=CAPACITY` fails the decode.
impl<'de> Deserialize<'de> for RobotSet {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct Ids;
        impl<'de> Visitor<'de> for Ids {
            type Value = RobotSet;

            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "a list of robot ids in 1..={}", RobotSet::CAPACITY)
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RobotSet, A::Error> {
                let mut set = RobotSet::new();
                while let Some(robot) = seq.next_element::<u32>()? {
                    if !set.set(robot, true) {
                        return Err(A::Error::custom(format!(
                            "robot id {robot} is outside 1..={}",
                            RobotSet::CAPACITY
                        )));
                    }
                }
                Ok(set)
            }
        }
        deserializer.deserialize_seq(Ids)
    }
}

impl JsonSchema for RobotSet {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "RobotSet".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "type": "array",
            "items": { "type": "integer", "minimum": 1, "maximum": RobotSet::CAPACITY },
            "uniqueItems": true
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_robot_of_a_valid_scenario_fits_and_none_beyond() {
        let mut set = RobotSet::new();
        for robot in [1, 64, 65, 256, 257, 1024, RobotSet::CAPACITY] {
            assert!(set.set(robot, true), "{robot}");
        }
        assert_eq!(set.iter().collect::<Vec<_>>(), [1, 64, 65, 256, 257, 1024, 4096]);
        assert_eq!(set.len(), 7);
        for outside in [0, RobotSet::CAPACITY + 1, u32::MAX] {
            assert!(!set.set(outside, true) && !set.contains(outside), "{outside}");
        }
        assert!(set.set(257, false) && !set.contains(257) && set.contains(256));
        assert_eq!(RobotSet::CAPACITY as usize, MAX_ROBOTS);
        assert_eq!(size_of::<RobotSet>() * 8, MAX_ROBOTS);
    }

    #[test]
    fn the_text_form_lists_the_members_and_refuses_ids_outside() {
        let set: RobotSet = [1024, 3, 257].into_iter().collect();
        let json = serde_json::to_string(&set).unwrap();
        assert_eq!(json, "[3,257,1024]");
        assert_eq!(serde_json::from_str::<RobotSet>(&json).unwrap(), set);
        assert!(serde_json::from_str::<RobotSet>("[]").unwrap().is_empty());
        for bad in ["[0]", "[4097]", "[-1]", "[1.5]", "{}"] {
            assert!(serde_json::from_str::<RobotSet>(bad).is_err(), "{bad}");
        }
        let err = serde_json::from_str::<RobotSet>("[2,4097]").unwrap_err().to_string();
        assert!(err.contains("robot id 4097 is outside 1..=4096"), "{err}");
        let bytes = postcard::to_allocvec(&set).unwrap();
        assert_eq!(postcard::from_bytes::<RobotSet>(&bytes).unwrap(), set);
    }

    #[test]
    fn the_difference_names_what_changed() {
        let before: RobotSet = [1, 300].into_iter().collect();
        let now: RobotSet = [300, 1000].into_iter().collect();
        let changed = now.symmetric_difference(&before);
        assert_eq!(changed.iter().collect::<Vec<_>>(), [1, 1000]);
        assert_eq!(format!("{changed:?}"), "{1, 1000}");
    }
}
