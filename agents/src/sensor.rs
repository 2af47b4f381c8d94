//! The simulated obstacle sensor: a robot perceives an obstacle only within
//! its sensing range (the paper's robot 2 "detects a new obstacle" as it
//! approaches). Allocation-free: the robot asks it about each obstacle in turn.

use nalgebra::Vector2;

/// Range-limited obstacle sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleSensor {
    /// Sensing range (m), measured to the obstacle's centre.
    pub range: f64,
}

impl ObstacleSensor {
    /// Whether an obstacle at `o` is in range of `p`.
    pub fn sees(&self, p: Vector2<f64>, o: Vector2<f64>) -> bool {
        (o - p).norm() <= self.range
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_obstacles_in_range_are_seen() {
        let world = [Vector2::new(1.0, 0.0), Vector2::new(5.0, 0.0)];
        let s = ObstacleSensor { range: 2.0 };
        let seen: Vec<_> = world.into_iter().filter(|o| s.sees(Vector2::zeros(), *o)).collect();
        assert_eq!(seen, vec![Vector2::new(1.0, 0.0)]);
    }
}
