//! Time: the wall clock used for send stamps and the schedule that maps
//! sim time onto it.
//!
//! Every process of a deployment gets the same start instant, so
//! `SimClock::deadline_ns(k)` agrees across processes and the robots' sim
//! clocks line up (step `k` is due at the same wall time in every process,
//! so their samples of one sim time are taken together). Sim time itself
//! never depends on the wall clock: samples carry `k dt`; the wall clock
//! only paces steps.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

/// Wall-clock now, in ns since the Unix epoch.
pub fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// The real-time schedule of a run: step `k` is due at `start + k dt / speed`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimClock {
    start_ns: u64,
    dt: f64,
    speed: f64,
}

impl SimClock {
    /// A schedule starting at wall time `start_ns`, stepping `dt` sim seconds,
    /// `speed` times faster than real time.
    pub fn new(start_ns: u64, dt: f64, speed: f64) -> Self {
        Self { start_ns, dt, speed }
    }

    /// The common start instant (ns since the epoch).
    pub fn start_ns(&self) -> u64 {
        self.start_ns
    }

    /// Wall time at which step `k` is due (ns since the epoch).
    pub fn deadline_ns(&self, k: u64) -> u64 {
        self.start_ns + (k as f64 * self.dt / self.speed * 1e9).round() as u64
    }

    /// Wall duration of one step.
    pub fn period(&self) -> Duration {
        Duration::from_secs_f64(self.dt / self.speed)
    }

    /// Sim time corresponding to wall time `wall_ns` (negative before the start).
    pub fn sim_time(&self, wall_ns: u64) -> f64 {
        (wall_ns as f64 - self.start_ns as f64) * 1e-9 * self.speed
    }

    /// Wall time corresponding to sim time `t` (ns since the epoch).
    pub fn wall_ns(&self, t: f64) -> u64 {
        (self.start_ns as f64 + t / self.speed * 1e9).max(0.0) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schedule_maps_steps_to_wall_time_and_back() {
        let c = SimClock::new(1_000_000_000, 0.01, 10.0);
        assert_eq!(c.deadline_ns(0), 1_000_000_000);
        assert_eq!(c.deadline_ns(10), 1_010_000_000);
        assert!((c.sim_time(1_010_000_000) - 0.1).abs() < 1e-12);
        assert_eq!(c.wall_ns(0.1), 1_010_000_000);
        assert_eq!(c.period(), Duration::from_millis(1));
    }

    #[test]
    fn now_is_after_2020() {
        assert!(now_ns() > 1_577_836_800_000_000_000);
    }
}
