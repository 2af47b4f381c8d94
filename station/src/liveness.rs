//! Which robots are lost: a robot whose samples stopped arriving for longer
//! than `lost_after` (wall time) is lost until its next sample arrives.
//!
//! [`Liveness`] never reads a clock: the caller passes every arrival instant
//! and every `now`, so its verdicts are a pure function of those instants. A
//! robot whose last sample (the one at the horizon) has arrived is finished
//! and never reported lost; before the common start nobody is. Each loss and
//! each return is reported once. A station shard watches only the robots it
//! supervises ([`Liveness::only`], [`Liveness::supervise`]): the others are
//! never lost, never awaited and never missing.

use std::time::Duration;

/// What [`Liveness`] knows of one robot.
#[derive(Debug, Clone, Copy)]
struct RobotLiveness {
    /// Wall instant (ns since the epoch) of its latest sample, or the start.
    last_wall_ns: u64,
    /// Sim time of its latest sample; NaN before the first.
    last_t: f64,
    /// Reported lost and not back yet.
    lost: bool,
    /// Whether this station supervises it (a station shard watches only
    /// its own robots, and those it took over).
    supervised: bool,
}

/// A robot newly reported lost.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LostRobot {
    /// Robot id, 1-based.
    pub robot: u32,
    /// How long it has been silent (wall ns).
    pub silent_ns: u64,
}

/// The liveness of every robot of a run.
#[derive(Debug, Clone)]
pub struct Liveness {
    robots: Vec<RobotLiveness>,
    start_ns: u64,
    lost_after_ns: u64,
    /// Sim time of a robot's last sample of the run.
    last_t: f64,
}

impl Liveness {
    /// `robots` robots starting at wall instant `start_ns`, lost when silent
    /// for longer than `lost_after`; a robot's sample at sim time `last_t`
    /// is its last one.
    pub fn new(robots: usize, start_ns: u64, lost_after: Duration, last_t: f64) -> Self {
        let robot = RobotLiveness {
            last_wall_ns: start_ns,
            last_t: f64::NAN,
            lost: false,
            supervised: true,
        };
        Self {
            robots: vec![robot; robots],
            start_ns,
            lost_after_ns: u64::try_from(lost_after.as_nanos()).unwrap_or(u64::MAX),
            last_t,
        }
    }

    /// Watches only the robots `supervised` says yes to.
    pub fn only(mut self, supervised: impl Fn(u32) -> bool) -> Self {
        for (robot, r) in (1u32..).zip(self.robots.iter_mut()) {
            r.supervised = supervised(robot);
        }
        self
    }

    /// Starts watching `robot` at wall instant `now_ns` (a shard took it
    /// over): silent from then on for longer than `lost_after`, it is lost.
    pub fn supervise(&mut self, robot: u32, now_ns: u64) {
        if let Some(r) = self.robot_mut(robot)
            && !r.supervised
        {
            r.supervised = true;
            r.last_wall_ns = r.last_wall_ns.max(now_ns);
        }
    }

    /// Stops watching `robot` (a shard handed it back to its own): never
    /// lost here from now on.
    pub fn unsupervise(&mut self, robot: u32) {
        if let Some(r) = self.robot_mut(robot) {
            (r.supervised, r.lost) = (false, false);
        }
    }

    /// Whether `robot` is watched.
    pub fn supervises(&self, robot: u32) -> bool {
        self.robot(robot).is_some_and(|r| r.supervised)
    }

    /// A sample of `robot` (1-based) at sim time `t` arrived at wall instant
    /// `arrived_ns`. Returns true when the robot was lost and is back.
    /// Unknown robots are ignored.
    pub fn heard(&mut self, robot: u32, t: f64, arrived_ns: u64) -> bool {
        let Some(r) = self.robot_mut(robot) else {
            return false;
        };
        let back = r.lost;
        r.lost = false;
        r.last_wall_ns = arrived_ns;
        r.last_t = t;
        back
    }

    /// Marks every robot silent for longer than `lost_after` at wall instant
    /// `now_ns` lost and hands each newly lost one to `lost`.
    pub fn check(&mut self, now_ns: u64, mut lost: impl FnMut(LostRobot)) {
        if now_ns <= self.start_ns {
            return;
        }
        let last_t = self.last_t;
        for (robot, r) in (1u32..).zip(self.robots.iter_mut()) {
            let silent_ns = now_ns.saturating_sub(r.last_wall_ns);
            if r.supervised && !r.lost && !finished(r, last_t) && silent_ns > self.lost_after_ns {
                r.lost = true;
                lost(LostRobot { robot, silent_ns });
            }
        }
    }

    /// Whether `robot` (1-based) is lost now.
    pub fn is_lost(&self, robot: u32) -> bool {
        self.robot(robot).is_some_and(|r| r.lost)
    }

    /// The robot ids (1-based) with their lost flags (never lost unless
    /// watched).
    pub fn lost_flags(&self) -> impl Iterator<Item = (u32, bool)> + '_ {
        (1u32..).zip(self.robots.iter().map(|r| r.lost))
    }

    /// Whether every robot's last sample has arrived.
    pub fn all_finished(&self) -> bool {
        self.robots.iter().all(|r| !r.supervised || finished(r, self.last_t))
    }

    /// Samples never seen at the end of the streams, summed over the robots:
    /// a robot that sent nothing misses all `steps`, the others the steps
    /// of `dt` between their latest sample and the last one.
    pub fn missing_tail(&self, dt: f64, steps: u64) -> u64 {
        self.robots
            .iter()
            .filter(|r| r.supervised)
            .map(|r| {
                if r.last_t.is_nan() {
                    steps
                } else {
                    ((self.last_t - r.last_t) / dt).round().max(0.0) as u64
                }
            })
            .sum()
    }

    fn robot(&self, robot: u32) -> Option<&RobotLiveness> {
        (robot as usize).checked_sub(1).and_then(|i| self.robots.get(i))
    }

    fn robot_mut(&mut self, robot: u32) -> Option<&mut RobotLiveness> {
        (robot as usize).checked_sub(1).and_then(|i| self.robots.get_mut(i))
    }
}

/// Whether `r`'s last sample of the run (at sim time `last_t`) has arrived.
fn finished(r: &RobotLiveness, last_t: f64) -> bool {
    r.last_t >= last_t - 1e-9
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    fn liveness() -> Liveness {
        // Two robots, start at 10 s, lost after 0.5 s, last sample at t = 2 s.
        Liveness::new(2, 10 * S, Duration::from_millis(500), 2.0)
    }

    fn lost_at(l: &mut Liveness, now: u64) -> Vec<LostRobot> {
        let mut out = Vec::new();
        l.check(now, |r| out.push(r));
        out
    }

    #[test]
    fn nobody_is_lost_before_the_start_or_within_the_deadline() {
        let mut l = liveness();
        assert!(lost_at(&mut l, 5 * S).is_empty());
        assert!(lost_at(&mut l, 10 * S + S / 2).is_empty());
        assert!(!l.is_lost(1));
    }

    #[test]
    fn a_silent_robot_is_lost_once_and_back_at_its_next_sample() {
        let mut l = liveness();
        l.heard(1, 0.0, 10 * S);
        l.heard(2, 0.0, 10 * S + S / 2);
        assert_eq!(
            lost_at(&mut l, 10 * S + S / 2 + 1),
            [LostRobot { robot: 1, silent_ns: S / 2 + 1 }]
        );
        assert!(l.is_lost(1) && !l.is_lost(2));
        assert!(lost_at(&mut l, 12 * S).iter().all(|r| r.robot == 2), "robot 1 reported twice");
        assert!(l.heard(1, 0.5, 12 * S));
        assert!(!l.heard(1, 0.6, 12 * S + 1));
        assert_eq!(l.lost_flags().collect::<Vec<_>>(), [(1, false), (2, true)]);
    }

    #[test]
    fn a_finished_robot_is_never_lost() {
        let mut l = liveness();
        l.heard(1, 2.0, 10 * S);
        l.heard(2, 1.0, 10 * S);
        assert_eq!(lost_at(&mut l, 20 * S).iter().map(|r| r.robot).collect::<Vec<_>>(), [2]);
        assert!(!l.all_finished());
        l.heard(2, 2.0, 20 * S);
        assert!(l.all_finished());
    }

    #[test]
    fn the_missing_tail_counts_unsent_last_steps() {
        let mut l = liveness();
        assert_eq!(l.missing_tail(0.5, 5), 10);
        l.heard(1, 1.0, 10 * S);
        l.heard(2, 2.0, 10 * S);
        assert_eq!(l.missing_tail(0.5, 5), 2);
    }

    #[test]
    fn unknown_robots_are_ignored() {
        let mut l = liveness();
        assert!(!l.heard(0, 1.0, 10 * S));
        assert!(!l.heard(3, 1.0, 10 * S));
        assert!(!l.is_lost(3));
    }

    #[test]
    fn a_shard_watches_only_its_robots_until_it_takes_one_over() {
        let mut l = liveness().only(|robot| robot == 1);
        assert!(l.supervises(1) && !l.supervises(2));
        l.heard(1, 2.0, 10 * S);
        assert!(lost_at(&mut l, 20 * S).is_empty() && l.all_finished());
        assert_eq!(l.missing_tail(0.5, 5), 0);
        l.supervise(2, 30 * S);
        assert!(!l.all_finished() && l.missing_tail(0.5, 5) == 5);
        // Silent from the takeover on: lost after `lost_after`, not at once.
        assert!(lost_at(&mut l, 30 * S + S / 2).is_empty());
        assert_eq!(lost_at(&mut l, 40 * S).iter().map(|r| r.robot).collect::<Vec<_>>(), [2]);
    }
}
