//! The speed the baseline rule reads (`[baseline] speed`,
//! [`SpeedSource`]): the velocity the agent reports, or one estimated from
//! the positions the station sees.
//!
//! Guarantees: an estimate is NaN (which no slow-speed rule calls slow)
//! until it is defined: at the first sample for `differenced`, for the
//! first `window` seconds for `windowed`. It reads only samples the station
//! accepted (finite, in bounds, strictly newer), so the time between two is
//! never 0 and a dropped sample changes nothing. The window's buffer is
//! sized at creation for the scenario's period; it grows only if samples
//! come faster than that.
//!
//! ```
//! use nalgebra::Vector2;
//! use swarm_runtime::scenario::{BaselineConfig, SpeedSource};
//! use swarm_station::speed::SpeedEstimate;
//!
//! let config = BaselineConfig {
//!     speed_below: 0.05,
//!     dwell: 0.5,
//!     speed: SpeedSource::Windowed,
//!     window: Some(1.0),
//! };
//! let mut speed = SpeedEstimate::new(&config, 0.5);
//! let reported = Vector2::new(9.0, 0.0); // not read: the speed is the positions'
//! assert!(speed.update(0.0, reported, Vector2::new(0.0, 0.0)).is_nan());
//! assert!(speed.update(0.5, reported, Vector2::new(1.0, 0.0)).is_nan());
//! assert_eq!(speed.update(1.0, reported, Vector2::new(2.0, 0.0)), 2.0);
//! ```

use std::collections::VecDeque;

use nalgebra::Vector2;
use swarm_runtime::scenario::{BaselineConfig, SpeedSource};

/// One robot's speed as its baseline rule reads it.
#[derive(Debug, Clone)]
pub struct SpeedEstimate {
    source: SpeedSource,
    /// The window (s) of [`SpeedSource::Windowed`].
    window: f64,
    /// `(t, seen position)` of the samples the estimate still needs, oldest
    /// first: the latest one for `differenced`, the last `window` seconds'
    /// for `windowed`, none for `reported`.
    seen: VecDeque<(f64, Vector2<f64>)>,
}

impl SpeedEstimate {
    /// The estimate `config` asks for, for samples `dt` seconds apart.
    pub fn new(config: &BaselineConfig, dt: f64) -> Self {
        let window = config.window.unwrap_or(0.0);
        let capacity = match config.speed {
            SpeedSource::Reported => 0,
            SpeedSource::Differenced => 2,
            // A sample every dt across the window, the one just older, the newest.
            SpeedSource::Windowed => (window / dt).ceil().min(1e6) as usize + 2,
        };
        Self { source: config.speed, window, seen: VecDeque::with_capacity(capacity) }
    }

    /// The speed (m/s) at an accepted sample at `t` reporting velocity
    /// `reported`, seen at `seen`.
    pub fn update(&mut self, t: f64, reported: Vector2<f64>, seen: Vector2<f64>) -> f64 {
        let per_second = |(t0, p0): (f64, Vector2<f64>)| (seen - p0).norm() / (t - t0);
        match self.source {
            SpeedSource::Reported => reported.norm(),
            SpeedSource::Differenced => {
                let before = self.seen.pop_front();
                self.seen.push_back((t, seen));
                before.map_or(f64::NAN, per_second)
            }
            SpeedSource::Windowed => {
                self.seen.push_back((t, seen));
                // Keep the latest sample at least a window old.
                while self.seen.len() >= 2 && t - self.seen[1].0 >= self.window {
                    self.seen.pop_front();
                }
                let oldest = self.seen[0];
                if t - oldest.0 < self.window { f64::NAN } else { per_second(oldest) }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(speed: SpeedSource, window: Option<f64>) -> BaselineConfig {
        BaselineConfig { speed_below: 0.05, dwell: 0.5, speed, window }
    }

    #[test]
    fn the_reported_speed_is_the_velocity_s_norm() {
        let mut s = SpeedEstimate::new(&config(SpeedSource::Reported, None), 0.01);
        assert_eq!(s.update(0.0, Vector2::new(3.0, 4.0), Vector2::zeros()), 5.0);
    }

    #[test]
    fn the_differenced_speed_needs_two_samples() {
        let mut s = SpeedEstimate::new(&config(SpeedSource::Differenced, None), 0.1);
        let v = Vector2::new(9.0, 9.0);
        assert!(s.update(0.0, v, Vector2::new(0.0, 0.0)).is_nan());
        assert!((s.update(0.1, v, Vector2::new(0.0, 0.1)) - 1.0).abs() < 1e-12);
        assert!((s.update(0.3, v, Vector2::new(0.0, 0.1))).abs() < 1e-12);
    }

    /// The window reaches back to the latest sample at least a window old,
    /// whatever the spacing; before a window has passed, no speed.
    #[test]
    fn the_windowed_speed_spans_at_least_the_window() {
        let mut s = SpeedEstimate::new(&config(SpeedSource::Windowed, Some(1.0)), 0.25);
        let v = Vector2::zeros();
        for k in 0..4 {
            let t = 0.25 * f64::from(k);
            assert!(s.update(t, v, Vector2::new(t, 0.0)).is_nan(), "t = {t}");
        }
        assert!((s.update(1.0, v, Vector2::new(1.0, 0.0)) - 1.0).abs() < 1e-12);
        // Irregular: 1.6 - 0.5 >= 1 but 1.6 - 0.75 < 1, so from 0.5.
        let at = s.update(1.6, v, Vector2::new(1.0, 0.0));
        assert!((at - 0.5 / 1.1).abs() < 1e-12, "{at}");
        assert!(s.seen.len() <= 4, "{}", s.seen.len());
    }
}
