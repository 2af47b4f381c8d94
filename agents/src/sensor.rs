//! The simulated obstacle sensor: a robot perceives an obstacle only within
//! its sensing range (the paper's robot 2 "detects a new obstacle" as it
//! approaches). Allocation-free: it filters the world's obstacles lazily.

use nalgebra::Vector2;

/// Range-limited obstacle sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObstacleSensor {
    /// Sensing range (m), measured to the obstacle's centre.
    pub range: f64,
}

impl ObstacleSensor {
    /// The obstacles of `world` visible from `p`.
    pub fn sense<'a>(
        &self,
        p: Vector2<f64>,
        world: &'a [Vector2<f64>],
    ) -> impl Iterator<Item = Vector2<f64>> + 'a {
        let range = self.range;
        world.iter().copied().filter(move |o| (o - p).norm() <= range)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_obstacles_in_range_are_seen() {
        let world = [Vector2::new(1.0, 0.0), Vector2::new(5.0, 0.0)];
        let s = ObstacleSensor { range: 2.0 };
        let seen: Vec<_> = s.sense(Vector2::zeros(), &world).collect();
        assert_eq!(seen, vec![Vector2::new(1.0, 0.0)]);
    }
}
