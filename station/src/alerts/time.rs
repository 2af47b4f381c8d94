//! The arbiter's time: seconds on the caller's clock.
//!
//! The arbiter never reads a clock. Its caller passes every instant: sim
//! time in `swarm sim` and in replay (so leases and escalations replay
//! exactly), seconds since the deployment's start on the wall clock live.
//! One newtype serves instants and spans, both in seconds, so a lease
//! (`until = now + lease`) reads as the arithmetic it is.

use std::fmt;
use std::ops::{Add, Sub};

use serde::Serialize;

/// Seconds on the caller's clock: an instant (since the deployment's start)
/// or a span.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Default, Serialize)]
#[serde(transparent)]
pub struct Seconds(pub f64);

impl Add for Seconds {
    type Output = Seconds;
    fn add(self, span: Seconds) -> Seconds {
        Seconds(self.0 + span.0)
    }
}

impl Sub for Seconds {
    type Output = Seconds;
    fn sub(self, earlier: Seconds) -> Seconds {
        Seconds(self.0 - earlier.0)
    }
}

impl fmt::Display for Seconds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.2} s", self.0)
    }
}
