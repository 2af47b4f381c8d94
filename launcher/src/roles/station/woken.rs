//! Which robots a wake-up is about: the station drains only their topics.
//!
//! Agents (and the bridge, for a robot on another host) wake the station
//! with the robot's id as the event id, so a wake-up costs the station the
//! robots that published, not all N subscribers: at 256 robots and 100 Hz,
//! draining every subscriber on every wake-up was O(robots) per sample.
//! [`WokenRobots`] guarantees:
//! - each robot is drained at most once per wake-up, in robot order (the
//!   station's decisions do not depend on the order notifications came in);
//! - every robot is drained at least every [`SWEEP`]: a sample whose
//!   notification was lost, or that came without one (a tool publishing
//!   by hand, a peer of an older build), waits at most that long. The
//!   subscriber keeps 16 samples, 160 ms at 100 Hz, so nothing is lost in
//!   between;
//! - event id 0 (an operator's action) and ids beyond the swarm wake the
//!   station without naming a robot;
//! - a station shard drains only the robots it supervises
//!   ([`WokenRobots::supervise`]): another shard's robot that wakes it (the
//!   event is the host's) is not drained.

/// How often every robot's topics are drained whatever woke the station.
pub const SWEEP: std::time::Duration = std::time::Duration::from_millis(100);

/// The robots of one wake-up; the buffers are reused across wake-ups.
#[derive(Debug)]
pub struct WokenRobots {
    flagged: Vec<bool>,
    supervised: Vec<bool>,
    robots: Vec<u32>,
    next_sweep_ns: u64,
}

impl WokenRobots {
    /// For a swarm of `n` robots, of which the station supervises those
    /// `supervised` says yes to; the first wake-up sweeps.
    pub fn new(n: usize, supervised: impl Fn(u32) -> bool) -> Self {
        Self {
            flagged: vec![false; n],
            supervised: (1..=n as u32).map(supervised).collect(),
            robots: Vec::with_capacity(n),
            next_sweep_ns: 0,
        }
    }

    /// Drains `robot` from now on (a shard took it over).
    pub fn supervise(&mut self, robot: u32) {
        if let Some(s) = (robot as usize).checked_sub(1).and_then(|i| self.supervised.get_mut(i)) {
            *s = true;
        }
    }

    /// Takes event id `id` from the wake-up.
    pub fn wake(&mut self, id: usize) {
        let Some(i) = id.checked_sub(1).filter(|&i| self.supervised.get(i) == Some(&true)) else {
            return;
        };
        if let Some(flag) = self.flagged.get_mut(i)
            && !*flag
        {
            *flag = true;
            self.robots.push(id as u32);
        }
    }

    /// Settles the robots to drain at wall `now_ns` ([`WokenRobots::robots`]):
    /// every robot when a sweep is due, else those woken since the last
    /// call, in robot order. Costs the robots woken, not the swarm, except
    /// at a sweep.
    pub fn take(&mut self, now_ns: u64) {
        if now_ns >= self.next_sweep_ns {
            self.next_sweep_ns = now_ns + SWEEP.as_nanos() as u64;
            self.flagged.fill(false);
            self.robots.clear();
            let supervised = (1u32..).zip(&self.supervised).filter(|(_, s)| **s);
            self.robots.extend(supervised.map(|(robot, _)| robot));
            return;
        }
        self.robots.sort_unstable();
        for &robot in &self.robots {
            self.flagged[robot as usize - 1] = false;
        }
    }

    /// The robots [`WokenRobots::take`] settled.
    pub fn robots(&self) -> &[u32] {
        &self.robots
    }

    /// Forgets the robots taken, keeping the buffers.
    pub fn clear(&mut self) {
        self.robots.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wake_up_names_its_robots_once_in_order_and_a_sweep_names_all() {
        let mut w = WokenRobots::new(4, |_| true);
        assert_eq!(taken(&mut w, 0), [1, 2, 3, 4], "the first wake-up sweeps");
        for id in [3, 1, 3, 0, 9] {
            w.wake(id);
        }
        assert_eq!(taken(&mut w, 1_000), [1, 3], "0 and 9 name no robot; 3 once");
        assert!(taken(&mut w, 2_000).is_empty(), "nothing woke it");
        w.wake(3);
        assert_eq!(taken(&mut w, 3_000), [3], "a robot taken is woken again");
        w.wake(2);
        assert_eq!(taken(&mut w, SWEEP.as_nanos() as u64), [1, 2, 3, 4], "a sweep is due");
    }

    fn taken(w: &mut WokenRobots, now: u64) -> Vec<u32> {
        w.take(now);
        let robots = w.robots().to_vec();
        w.clear();
        robots
    }

    #[test]
    fn a_shard_drains_only_its_robots_and_those_it_took_over() {
        let mut w = WokenRobots::new(4, |robot| robot <= 2);
        assert_eq!(taken(&mut w, 0), [1, 2], "the sweep of a shard");
        for id in [4, 2, 3] {
            w.wake(id);
        }
        assert_eq!(taken(&mut w, 1_000), [2]);
        w.supervise(4);
        w.wake(4);
        assert_eq!(taken(&mut w, 2_000), [4]);
        assert_eq!(taken(&mut w, SWEEP.as_nanos() as u64), [1, 2, 4]);
    }
}
