//! The bounds every received sample and command is checked against, derived
//! from the scenario ([`crate::scenario::Scenario::bounds`]); the scenario
//! validator uses the same checks, so what a
//! scenario may ask of a robot is exactly what a robot accepts on the wire.
//!
//! Guarantees:
//!
//! * Every check is total: any `f64` (NaN, infinities, 1e300) or `u64`
//!   gives an answer, never a panic, and a non-finite value never passes.
//! * A position passes only within [`ARENA_MARGIN`] of the arena, a sim time
//!   only within `[0, horizon + HORIZON_SLACK]`.
//! * A sequence number passes only if it moves forward by at most the
//!   samples the elapsed sim time holds plus [`SEQ_SLACK`] (a link cut that
//!   loses samples moves both forward together, so it passes; a forged
//!   2^63 does not).
//! * A human task's gain lies in `(0, 1/dt]` (above it one step overshoots
//!   the waypoint), its eps in `(0, arena diagonal]` and its timeout is at
//!   most the horizon (0 or less means none).
//! * A scenario's horizon holds at most [`MAX_STEPS`] control steps, and no
//!   speed (a robot's limit, the wind's mean plus three gust deviations)
//!   moves a robot more than half the safety distance in one step.

use crate::shown::Shown;

/// How far outside the arena a measured position may lie (m): wind and
/// avoidance may push a robot past a border, never by this much.
pub const ARENA_MARGIN: f64 = 10.0;

/// How far past the horizon a sample's sim time may lie (s): the last
/// samples of a run, measured on a clock that runs slightly ahead.
pub const HORIZON_SLACK: f64 = 1.0;

/// Sequence numbers a sender may advance beyond what the elapsed sim time
/// holds (rounding, a sender stamping time a step late).
pub const SEQ_SLACK: u64 = 100;

/// The most control steps a scenario's horizon may hold: an hour at
/// 100 Hz. Beyond it a run's trajectory and recording outgrow what a run
/// folder is for (an hour of 32 robots is about 1 GB of CSV and MCAP).
pub const MAX_STEPS: u64 = 360_000;

/// The bounds of one scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    arena_min: [f64; 2],
    arena_max: [f64; 2],
    horizon: f64,
    dt: f64,
}

impl Bounds {
    /// The bounds of an arena `[min, max]`, a horizon (s) and a control
    /// period `dt` (s), all finite (a validated scenario's).
    pub fn new(arena_min: [f64; 2], arena_max: [f64; 2], horizon: f64, dt: f64) -> Self {
        Self { arena_min, arena_max, horizon, dt }
    }

    /// Whether `p` is finite and within [`ARENA_MARGIN`] of the arena.
    pub fn position_ok(&self, p: [f64; 2]) -> bool {
        (0..2).all(|i| {
            p[i] >= self.arena_min[i] - ARENA_MARGIN && p[i] <= self.arena_max[i] + ARENA_MARGIN
        })
    }

    /// Whether sim time `t` lies in `[0, horizon + HORIZON_SLACK]`.
    pub fn time_ok(&self, t: f64) -> bool {
        (0.0..=self.horizon + HORIZON_SLACK).contains(&t)
    }

    /// Whether a speed component `v` is finite and physically possible: no
    /// robot crosses the arena's diagonal plus margins in one step.
    pub fn velocity_ok(&self, v: [f64; 2]) -> bool {
        let limit = (self.diagonal() + 2.0 * ARENA_MARGIN) / self.dt;
        v.iter().all(|x| x.abs() <= limit)
    }

    /// Whether sequence number `seq` at sim time `t` may follow `last` (the
    /// previous accepted `(seq, t)` of the same sender, `None` for the
    /// first): it must be later and advance by at most the steps between
    /// the two times (from 0 for the first) plus [`SEQ_SLACK`]. The caller
    /// checks `t` first ([`Bounds::time_ok`]).
    pub fn seq_jump_ok(&self, last: Option<(u64, f64)>, seq: u64, t: f64) -> bool {
        let (from_seq, from_t) = last.map_or((0, 0.0), |(s, lt)| (s, lt));
        let Some(jump) = seq.checked_sub(from_seq) else { return false };
        let steps = ((t - from_t).max(0.0) / self.dt).ceil();
        // `steps` is at most (horizon + slack) / dt, which validation keeps below 1e8.
        (jump as f64) <= steps + SEQ_SLACK as f64
    }

    /// Why `gain` cannot be a human task's gain, if it cannot.
    pub fn gain_problem(&self, gain: f64) -> Option<String> {
        let max = 1.0 / self.dt;
        (!(gain > 0.0 && gain <= max))
            .then(|| format!("gain {} must be in (0, {}] (1/dt)", Shown(gain), Shown(max)))
    }

    /// Why `eps` cannot be a human task's end distance, if it cannot.
    pub fn eps_problem(&self, eps: f64) -> Option<String> {
        self.distance_problem(eps).map(|why| format!("eps {why}"))
    }

    /// Why `d` cannot be a distance of the arena (a task's end distance, a
    /// safety distance), if it cannot: it must lie in `(0, diagonal]`;
    /// beyond the diagonal an avoidance task's push grows without bound.
    pub fn distance_problem(&self, d: f64) -> Option<String> {
        let max = self.diagonal();
        (!(d > 0.0 && d <= max))
            .then(|| format!("{} must be in (0, {}] (the arena's diagonal)", Shown(d), Shown(max)))
    }

    /// Why `timeout` cannot be a human task's timeout, if it cannot (0 or
    /// less means none and always passes).
    pub fn timeout_problem(&self, timeout: f64) -> Option<String> {
        (!(timeout <= 0.0 || timeout <= self.horizon)).then(|| {
            format!(
                "timeout {} must be at most the horizon {}",
                Shown(timeout),
                Shown(self.horizon)
            )
        })
    }

    /// Why a robot may not move at `speed` (m/s) among obstacles kept
    /// `safety_distance` (m) away, if it may not: one step at that speed must
    /// cover at most half the safety distance, or a robot crosses the
    /// avoidance zone in fewer than two steps and the avoidance task cannot
    /// act before it reaches the obstacle.
    pub fn speed_problem(&self, speed: f64, safety_distance: f64) -> Option<String> {
        let max = safety_distance / 2.0 / self.dt;
        (!(speed.is_finite() && speed.abs() <= max)).then(|| {
            format!(
                "{} m/s must be at most {} m/s (half of the safety distance {} m per step of \
                 dt = {} s)",
                Shown(speed),
                Shown(max),
                Shown(safety_distance),
                Shown(self.dt)
            )
        })
    }

    fn diagonal(&self) -> f64 {
        (self.arena_max[0] - self.arena_min[0]).hypot(self.arena_max[1] - self.arena_min[1])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bounds() -> Bounds {
        Bounds::new([0.0, 0.0], [20.0, 20.0], 10.0, 0.01)
    }

    #[test]
    fn positions_and_times() {
        let b = bounds();
        assert!(b.position_ok([-9.0, 29.0]));
        for p in [[1e300, 1.0], [f64::NAN, 1.0], [1.0, f64::NEG_INFINITY], [-10.5, 0.0]] {
            assert!(!b.position_ok(p), "{p:?}");
        }
        assert!(b.time_ok(0.0) && b.time_ok(10.9));
        for t in [1e6, -0.1, f64::NAN, f64::INFINITY] {
            assert!(!b.time_ok(t), "{t}");
        }
        assert!(b.velocity_ok([3.0, -3.0]) && !b.velocity_ok([1e300, 0.0]));
        assert!(!b.velocity_ok([f64::NAN, 0.0]));
    }

    #[test]
    fn sequence_rule() {
        let b = bounds();
        assert!(b.seq_jump_ok(None, 0, 0.0));
        assert!(b.seq_jump_ok(None, 623, 6.23));
        assert!(!b.seq_jump_ok(None, 1 << 63, 6.23));
        // A link cut losing 600 samples: time moved on with them.
        assert!(b.seq_jump_ok(Some((100, 1.0)), 701, 7.01));
        assert!(!b.seq_jump_ok(Some((100, 1.0)), 100 + (1 << 40), 1.02));
        assert!(!b.seq_jump_ok(Some((100, 1.0)), 99, 1.02));
        assert!(!b.seq_jump_ok(Some((100, 1.0)), u64::MAX, f64::NAN));
    }

    #[test]
    fn command_limits() {
        let b = bounds();
        assert!(b.gain_problem(1.2).is_none() && b.gain_problem(100.0).is_none());
        for g in [1e300, 0.0, -1.0, f64::NAN, f64::INFINITY, 100.5] {
            assert!(b.gain_problem(g).is_some(), "{g}");
        }
        assert!(b.eps_problem(0.075).is_none());
        for e in [0.0, 1e300, f64::NAN] {
            assert!(b.eps_problem(e).is_some(), "{e}");
        }
        assert!(b.timeout_problem(0.0).is_none() && b.timeout_problem(-1.0).is_none());
        assert!(b.timeout_problem(5.0).is_none());
        assert!(b.speed_problem(1.0, 1.5).is_none() && b.speed_problem(75.0, 1.5).is_none());
        for v in [75.1, -1e308, f64::NAN, f64::INFINITY] {
            assert!(b.speed_problem(v, 1.5).is_some(), "{v}");
        }
        for t in [1e300, f64::NAN, f64::INFINITY] {
            assert!(b.timeout_problem(t).is_some(), "{t}");
        }
    }
}
