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
}

impl DistanceAvoidance {
    /// Task output at `p` for `points`; `heading` is the move-to-target
    /// velocity, used by set-based activation (a point is active only while
    /// the robot heads into it, `r . heading < 0`).
    pub fn output(
        &self,
        p: Vector2<f64>,
        points: impl IntoIterator<Item = Vector2<f64>>,
        heading: Vector2<f64>,
    ) -> TaskOutput {
        let mut rows = DistanceRows::default();
        for q in points {
            let offset = p - q;
            let d = offset.norm();
            // A point exactly on the robot has no direction to push along.
            if d >= self.safety_distance || d <= f64::EPSILON {
                continue;
            }
            let r = offset / d;
            if self.activation == Activation::SetBased && r.dot(&heading) >= 0.0 {
                continue;
            }
            rows.push(r, self.gain * (self.safety_distance - d));
        }
        rows.output()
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
        DistanceAvoidance { safety_distance: 1.5, gain: 2.0, activation: Activation::Stacked }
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
    fn human_task_ends_within_eps() {
        let h = HumanIntervention { waypoint: Vector2::new(14.0, 9.0), gain: 1.0, eps: 0.075 };
        assert!(!h.finished(Vector2::new(13.9, 9.0)));
        assert!(h.finished(Vector2::new(13.95, 9.0)));
        // Not speed-limited: 5 m away gives 5 m/s.
        assert!((h.output(Vector2::new(9.0, 9.0)).velocity.norm() - 5.0).abs() < 1e-12);
    }
}
