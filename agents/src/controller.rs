//! The tracking controller (eq. 22-27): `u = v_d + kappa e`, `e = p_d - p`,
//! where `p_d` integrates the desired velocity `v_d` from the start position.
//!
//! Without disturbance `e` stays zero and `u = v_d`; with wind, `kappa e`
//! pulls the robot back onto the path its tasks asked for.

use nalgebra::Vector2;

/// Tracking controller state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackingController {
    kappa: f64,
    desired_position: Vector2<f64>,
}

impl TrackingController {
    /// A controller with gain `kappa` whose reference starts at `start`.
    pub fn new(kappa: f64, start: Vector2<f64>) -> Self {
        Self { kappa, desired_position: start }
    }

    /// The command for desired velocity `v_d` at measured position `p`;
    /// advances the reference by `v_d dt`.
    pub fn command(&mut self, v_d: Vector2<f64>, p: Vector2<f64>, dt: f64) -> Vector2<f64> {
        let u = v_d + (self.desired_position - p) * self.kappa;
        self.desired_position += v_d * dt;
        u
    }

    /// The reference position `p_d` (m).
    pub fn desired_position(&self) -> Vector2<f64> {
        self.desired_position
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tracking_error_decays_under_constant_disturbance_free_motion() {
        let mut c = TrackingController::new(2.0, Vector2::zeros());
        let mut p = Vector2::new(0.5, -0.5);
        let dt = 0.01;
        for _ in 0..1000 {
            let u = c.command(Vector2::new(1.0, 0.0), p, dt);
            p += u * dt;
        }
        assert!((c.desired_position() - p).norm() < 1e-6);
    }

    #[test]
    fn no_error_means_command_is_the_desired_velocity() {
        let mut c = TrackingController::new(2.0, Vector2::new(1.0, 1.0));
        let u = c.command(Vector2::new(0.3, 0.4), Vector2::new(1.0, 1.0), 0.01);
        assert_eq!(u, Vector2::new(0.3, 0.4));
    }
}
