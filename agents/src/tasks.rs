//! The elementary robot tasks of the paper and the human intervention task.
//!
//! Each task turns the robot's position (and what it senses) into a
//! [`TaskOutput`] for [`crate::nsbc::fuse`]. None allocates: the avoidance
//! tasks take their obstacles as an iterator and accumulate the stacked rows
//! in a fixed 2x2 form.

use nalgebra::Vector2;
use swarm_runtime::scenario::Activation;

use crate::nsbc::{DistanceRows, TaskOutput};

/// Move-to-target (eq. 6-8): `rho = p`, `J = I`, `v = Lambda_m (p_goal - p)`,
/// speed saturated at `v_max`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MoveToTarget {
    /// Goal position (m).
    pub goal: Vector2<f64>,
    /// Gain Lambda_m (1/s).
    pub gain: f64,
    /// Speed limit (m/s).
    pub v_max: f64,
}

impl MoveToTarget {
    /// The saturated move-to-target velocity at `p`.
    pub fn velocity(&self, p: Vector2<f64>) -> Vector2<f64> {
        let v = (self.goal - p) * self.gain;
        let speed = v.norm();
        if speed > self.v_max { v * (self.v_max / speed) } else { v }
    }

    /// Task output: full-rank `J = I`, so `N = 0`.
    pub fn output(&self, p: Vector2<f64>) -> TaskOutput {
        TaskOutput::full_rank(self.velocity(p))
    }
}

/// Keeps a safety distance from points (eq. 9-11): every point closer than
/// `safety_distance` is a row `rho_i = ||p - p_i||`, `rho_d = D`, `J_i = r_i^T`;
/// all active rows are stacked into one task. Used for obstacles and, with
/// other robots' positions as the points, for inter-robot avoidance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DistanceAvoidance {
    /// Safety distance D (m).
    pub safety_distance: f64,
    /// Gain Lambda_a (1/s).
    pub gain: f64,
    /// Which close points become rows.
    pub activation: Activation,
    /// Hysteresis h (m): a latched point's row stays on until d >= D + h
    /// ([`DistanceAvoidance::output_latched`]); 0 switches at D.
    pub hysteresis: f64,
}

impl DistanceAvoidance {
    /// Task output at `p` for `points`; `heading` is the move-to-target
    /// velocity, used by set-based activation (a point is active only while
    /// the robot heads into it, `r . heading < 0`). Stateless: a row is on
    /// exactly while d < D.
    pub fn output(
        &self,
        p: Vector2<f64>,
        points: impl IntoIterator<Item = Vector2<f64>>,
        heading: Vector2<f64>,
    ) -> TaskOutput {
        let mut rows = DistanceRows::default();
        for q in points {
            self.push_row(&mut rows, p, q, heading, &mut false);
        }
        rows.output()
    }

    /// Like [`DistanceAvoidance::output`] with each point's on/off state
    /// kept by the caller: a row switches on at d < D and off at d >= D + h.
    /// Between D and D + h it holds the distance (task velocity 0) while
    /// the robot heads into the point and lets go once it heads away, so a
    /// robot pressed against a trap no longer loses the row for a step and
    /// jumps, and a robot passing by is not held.
    pub fn output_latched<'a>(
        &self,
        p: Vector2<f64>,
        points: impl IntoIterator<Item = (Vector2<f64>, &'a mut bool)>,
        heading: Vector2<f64>,
    ) -> TaskOutput {
        let mut rows = DistanceRows::default();
        for (q, on) in points {
            self.push_row(&mut rows, p, q, heading, on);
        }
        rows.output()
    }

    /// Updates the state `on` of point `q` and, if its row is on, adds it.
    fn push_row(
        &self,
        rows: &mut DistanceRows,
        p: Vector2<f64>,
        q: Vector2<f64>,
        heading: Vector2<f64>,
        on: &mut bool,
    ) {
        let offset = p - q;
        let d = offset.norm();
        let reach = if *on { self.safety_distance + self.hysteresis } else { self.safety_distance };
        // A point exactly on the robot has no direction to push along.
        *on = d < reach && d > f64::EPSILON;
        if !*on {
            return;
        }
        let r = offset / d;
        let heads_away = r.dot(&heading) >= 0.0;
        if d >= self.safety_distance && heads_away {
            // In the band the row only stops the robot from closing in: it
            // lets go as soon as the robot's target takes it away.
            *on = false;
            return;
        }
        if self.activation == Activation::SetBased && heads_away {
            return;
        }
        rows.push(r, self.gain * (self.safety_distance - d).max(0.0));
    }
}

/// The human intervention task (eq. 18-21): `rho_h = p`, `J_h = I`, `N_h = 0`,
/// velocity `Lambda_h (p_hd - p)` without a speed limit. While it runs, every
/// robot task below it is filtered out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanIntervention {
    /// Where the person sends the robot (m).
    pub waypoint: Vector2<f64>,
    /// Gain Lambda_h (1/s).
    pub gain: f64,
    /// The task ends within this distance of the waypoint (m).
    pub eps: f64,
}

impl HumanIntervention {
    /// Whether the task has reached its waypoint at `p`.
    pub fn finished(&self, p: Vector2<f64>) -> bool {
        (self.waypoint - p).norm() < self.eps
    }

    /// Task output: full rank, nothing below passes.
    pub fn output(&self, p: Vector2<f64>) -> TaskOutput {
        TaskOutput::full_rank((self.waypoint - p) * self.gain)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nsbc::fuse;

    fn avoid() -> DistanceAvoidance {
        DistanceAvoidance {
            safety_distance: 1.5,
            gain: 2.0,
            activation: Activation::Stacked,
            hysteresis: 0.0,
        }
    }

    #[test]
    fn move_to_target_saturates() {
        let t = MoveToTarget { goal: Vector2::new(10.0, 0.0), gain: 1.0, v_max: 1.0 };
        assert!((t.velocity(Vector2::zeros()).norm() - 1.0).abs() < 1e-12);
        assert!((t.velocity(Vector2::new(9.5, 0.0)) - Vector2::new(0.5, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn two_active_obstacles_cancel_move_to_target() {
        // The paper's local minimum: equidistant (1.5 m) from (13, 10.5) and (13, 8).
        let off = (1.5f64.powi(2) - 1.25f64.powi(2)).sqrt();
        let p = Vector2::new(13.0 - off, 9.25);
        let obstacles = [Vector2::new(13.0, 10.5), Vector2::new(13.0, 8.0)];
        // Slightly inside D so both rows are active.
        let p_in = p + Vector2::new(0.01, 0.0);
        let target = MoveToTarget { goal: Vector2::new(24.0, 10.24), gain: 1.0, v_max: 1.0 };
        let a = avoid().output(p_in, obstacles, target.velocity(p_in));
        assert_eq!(a.null_space, nalgebra::Matrix2::zeros());
        let with_target = fuse(&[a, target.output(p_in)]);
        let without = fuse(&[a]);
        assert!((with_target - without).norm() < 1e-12);
    }

    #[test]
    fn far_obstacles_are_inactive() {
        let out =
            avoid().output(Vector2::zeros(), [Vector2::new(5.0, 0.0)], Vector2::new(1.0, 0.0));
        assert_eq!(out, TaskOutput::inactive());
    }

    #[test]
    fn set_based_ignores_obstacles_behind() {
        let set = DistanceAvoidance { activation: Activation::SetBased, ..avoid() };
        let p = Vector2::zeros();
        let behind = [Vector2::new(-1.0, 0.0)];
        let ahead = [Vector2::new(1.0, 0.0)];
        let heading = Vector2::new(1.0, 0.0);
        assert_eq!(set.output(p, behind, heading), TaskOutput::inactive());
        assert_ne!(set.output(p, ahead, heading), TaskOutput::inactive());
        assert_ne!(avoid().output(p, behind, heading), TaskOutput::inactive());
    }

    #[test]
    fn a_latched_row_holds_the_distance_until_d_plus_h() {
        let latched = DistanceAvoidance { hysteresis: 0.2, ..avoid() };
        // The robot's target lies beyond the point: it heads into it.
        let heading = Vector2::new(-1.0, 0.0);
        let q = Vector2::new(0.0, 0.0);
        let at = |x: f64| Vector2::new(x, 0.0);
        let mut on = false;
        // Outside D: off; inside: on and pushing out.
        assert_eq!(
            latched.output_latched(at(1.6), [(q, &mut on)], heading),
            TaskOutput::inactive()
        );
        let inside = latched.output_latched(at(1.4), [(q, &mut on)], heading);
        assert!(on && inside.velocity.x > 0.0, "{inside:?}");
        // Between D and D + h: still on, holding (no velocity, the radial
        // direction blocked), never pulling in.
        let band = latched.output_latched(at(1.6), [(q, &mut on)], heading);
        assert!(on, "still on at 1.6 < 1.7");
        assert_eq!(band.velocity, Vector2::zeros());
        assert!(band.null_space[(0, 0)].abs() < 1e-12, "radial motion blocked: {band:?}");
        // At D + h it lets go.
        assert_eq!(
            latched.output_latched(at(1.7), [(q, &mut on)], heading),
            TaskOutput::inactive()
        );
        assert!(!on);
        // In the band a robot heading away is let go at once.
        let _ = latched.output_latched(at(1.4), [(q, &mut on)], heading);
        let band = latched.output_latched(at(1.6), [(q, &mut on)], -heading);
        assert_eq!(band, TaskOutput::inactive());
        assert!(!on, "let go while heading away");
        // Without hysteresis the same path drops the row at D.
        let mut on = false;
        let _ = avoid().output_latched(at(1.4), [(q, &mut on)], heading);
        assert_eq!(
            avoid().output_latched(at(1.6), [(q, &mut on)], heading),
            TaskOutput::inactive()
        );
        assert_eq!(avoid().output(at(1.4), [q], heading), latched.output(at(1.4), [q], heading));
    }

    #[test]
    fn human_task_ends_within_eps() {
        let h = HumanIntervention { waypoint: Vector2::new(14.0, 9.0), gain: 1.0, eps: 0.075 };
        assert!(!h.finished(Vector2::new(13.9, 9.0)));
        assert!(h.finished(Vector2::new(13.95, 9.0)));
        // Not speed-limited: 5 m away gives 5 m/s.
        assert!((h.output(Vector2::new(9.0, 9.0)).velocity.norm() - 5.0).abs() < 1e-12);
    }
}
