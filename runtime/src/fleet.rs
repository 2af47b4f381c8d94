//! The robots of one agent process: a [`RobotRange`] of consecutive robot
//! ids, written `N` (one robot, the default everywhere) or `A-B` (a fleet,
//! `swarm agent --robots A-B`, for scale runs).
//!
//! Guarantees: a range is never empty and never holds robot 0 (ids are
//! 1-based), whatever text it was parsed from; its text form parses back to
//! the same range; [`RobotRange::split`] cuts a host's robots into ranges
//! that hold each robot exactly once, none longer than asked and none
//! spanning a robot the list leaves out (another host's).

use std::fmt;
use std::str::FromStr;

use serde::{Serialize, Serializer};

/// Robots `first..=last`, `1 <= first <= last`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RobotRange {
    first: u32,
    last: u32,
}

/// Why a text is no robot range.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RangeError {
    /// A bound is not a whole number.
    #[error("`{0}` is not a robot id (a whole number from 1)")]
    NotAnId(String),
    /// Robot 0: ids start at 1.
    #[error("robot ids start at 1")]
    Zero,
    /// `A-B` with A after B.
    #[error("{first}-{last} is empty: the first robot comes after the last")]
    Reversed {
        /// The first id given.
        first: u32,
        /// The last id given.
        last: u32,
    },
}

impl RobotRange {
    /// Robots `first..=last`.
    pub fn new(first: u32, last: u32) -> Result<Self, RangeError> {
        if first == 0 {
            return Err(RangeError::Zero);
        }
        if first > last {
            return Err(RangeError::Reversed { first, last });
        }
        Ok(Self { first, last })
    }

    /// Robot `id` alone.
    pub fn one(id: u32) -> Result<Self, RangeError> {
        Self::new(id, id)
    }

    /// The lowest id.
    pub fn first(&self) -> u32 {
        self.first
    }

    /// The highest id.
    pub fn last(&self) -> u32 {
        self.last
    }

    /// How many robots.
    pub fn len(&self) -> usize {
        (self.last - self.first) as usize + 1
    }

    /// Never: a range holds at least one robot (for clippy's `len` rule).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Whether it is one robot (a process per robot).
    pub fn is_single(&self) -> bool {
        self.first == self.last
    }

    /// Whether robot `id` is in it.
    pub fn contains(&self, id: u32) -> bool {
        (self.first..=self.last).contains(&id)
    }

    /// Its ids, lowest first.
    pub fn ids(&self) -> std::ops::RangeInclusive<u32> {
        self.first..=self.last
    }

    /// `robots` (ascending, as a host's share lists them) as ranges of at
    /// most `per_range` consecutive ids, in order; a gap in `robots` ends a
    /// range. `per_range` 0 is taken as 1.
    pub fn split(robots: &[u32], per_range: usize) -> Vec<Self> {
        let per_range = per_range.max(1);
        let mut ranges: Vec<Self> = Vec::new();
        for &id in robots.iter().filter(|&&id| id > 0) {
            match ranges.last_mut() {
                Some(r) if r.last + 1 == id && r.len() < per_range => r.last = id,
                _ => ranges.push(Self { first: id, last: id }),
            }
        }
        ranges
    }
}

impl fmt::Display for RobotRange {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_single() {
            write!(f, "{}", self.first)
        } else {
            write!(f, "{}-{}", self.first, self.last)
        }
    }
}

impl FromStr for RobotRange {
    type Err = RangeError;

    /// `N` or `A-B`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let id = |t: &str| t.trim().parse::<u32>().map_err(|_| RangeError::NotAnId(t.to_owned()));
        match s.split_once('-') {
            Some((first, last)) => Self::new(id(first)?, id(last)?),
            None => Self::one(id(s)?),
        }
    }
}

/// As its text: `"3"` or `"1-64"`.
impl Serialize for RobotRange {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_str(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_parse_print_and_refuse_what_is_no_range() {
        let r: RobotRange = "2-5".parse().unwrap();
        assert_eq!((r.first(), r.last(), r.len()), (2, 5, 4));
        assert!(r.contains(2) && r.contains(5) && !r.contains(1) && !r.contains(6));
        assert_eq!(r.to_string(), "2-5");
        assert_eq!("7".parse::<RobotRange>().unwrap().to_string(), "7");
        assert_eq!(
            "3-3".parse::<RobotRange>().unwrap().to_string(),
            "3",
            "one robot prints as one"
        );
        assert_eq!("5-3".parse::<RobotRange>(), Err(RangeError::Reversed { first: 5, last: 3 }));
        assert_eq!("0-3".parse::<RobotRange>(), Err(RangeError::Zero));
        assert_eq!("0".parse::<RobotRange>(), Err(RangeError::Zero));
        for bad in ["", "-", "1-", "-3", "a-b", "1-2-3", "-1-2", "1.5", "99999999999"] {
            assert!(matches!(bad.parse::<RobotRange>(), Err(RangeError::NotAnId(_))), "{bad}");
        }
        assert_eq!(serde_json::to_value(r).unwrap(), "2-5");
    }

    #[test]
    fn a_hosts_robots_split_into_ranges_that_hold_each_once() {
        let ids = |rs: &[RobotRange]| rs.iter().map(ToString::to_string).collect::<Vec<_>>();
        let all: Vec<u32> = (1..=10).collect();
        assert_eq!(ids(&RobotRange::split(&all, 4)), ["1-4", "5-8", "9-10"]);
        assert_eq!(ids(&RobotRange::split(&all, 1)).len(), 10, "one per process");
        assert_eq!(ids(&RobotRange::split(&all, 0)).len(), 10, "0 taken as 1");
        assert_eq!(ids(&RobotRange::split(&all, 64)), ["1-10"]);
        // Another host's robots (4, 5) are left out: no range spans them.
        assert_eq!(ids(&RobotRange::split(&[1, 2, 3, 6, 7], 8)), ["1-3", "6-7"]);
        assert!(RobotRange::split(&[], 8).is_empty());
        let split = RobotRange::split(&all, 3);
        let covered: Vec<u32> = split.iter().flat_map(RobotRange::ids).collect();
        assert_eq!(covered, all);
    }
}
