//! The robot's body: a first-order plant `p_dot = u + w` (eq. 1) with an
//! optional seeded wind disturbance `w`.
//!
//! The wind is a mean plus an Ornstein-Uhlenbeck gust per axis, stepped with
//! its exact discretisation, so its statistics do not depend on `dt` and a
//! seed reproduces it bit for bit.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use swarm_runtime::scenario::WindConfig;

/// Seeded gusty wind.
#[derive(Debug, Clone)]
pub struct GustWind {
    mean: Vector2<f64>,
    gust: Vector2<f64>,
    decay: f64,
    kick: f64,
    rng: ChaCha8Rng,
}

impl GustWind {
    /// Wind of `config` stepped every `dt`, its gust drawn from the stationary law.
    pub fn new(config: &WindConfig, dt: f64, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let decay = (-dt / config.gust_tau).exp();
        let gust = Vector2::new(normal(&mut rng), normal(&mut rng)) * config.gust_sigma;
        Self {
            mean: Vector2::from(config.mean),
            gust,
            decay,
            kick: config.gust_sigma * (1.0 - decay * decay).sqrt(),
            rng,
        }
    }

    /// The wind velocity for the next step (m/s).
    pub fn step(&mut self) -> Vector2<f64> {
        let w = self.mean + self.gust;
        let noise = Vector2::new(normal(&mut self.rng), normal(&mut self.rng));
        self.gust = self.gust * self.decay + noise * self.kick;
        w
    }
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
}

/// First-order plant: integrates the commanded velocity plus the wind.
#[derive(Debug, Clone)]
pub struct Plant {
    position: Vector2<f64>,
    wind: Option<GustWind>,
}

impl Plant {
    /// A plant at `position`, with optional wind.
    pub fn new(position: Vector2<f64>, wind: Option<GustWind>) -> Self {
        Self { position, wind }
    }

    /// Puts the plant at `position` (a robot resumed from a checkpoint).
    pub fn place(&mut self, position: Vector2<f64>) {
        self.position = position;
    }

    /// Current position (m).
    pub fn position(&self) -> Vector2<f64> {
        self.position
    }

    /// Applies `u` for `dt` seconds; returns the actual velocity `u + w`.
    pub fn step(&mut self, u: Vector2<f64>, dt: f64) -> Vector2<f64> {
        let v = u + self.wind.as_mut().map_or_else(Vector2::zeros, GustWind::step);
        self.position += v * dt;
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config() -> WindConfig {
        WindConfig { mean: [0.2, -0.1], gust_sigma: 0.3, gust_tau: 0.5 }
    }

    #[test]
    fn same_seed_same_wind_other_seed_other_wind() {
        let sample = |seed| {
            let mut w = GustWind::new(&config(), 0.01, seed);
            (0..100).map(|_| w.step()).collect::<Vec<_>>()
        };
        assert_eq!(sample(1), sample(1));
        assert_ne!(sample(1), sample(2));
    }

    #[test]
    fn gust_statistics_match_the_configuration() {
        let mut w = GustWind::new(&config(), 0.01, 42);
        let n = 200_000;
        let (mut sum, mut sq) = (Vector2::zeros(), Vector2::zeros());
        for _ in 0..n {
            let v = w.step();
            sum += v;
            sq += v.component_mul(&v);
        }
        let mean = sum / n as f64;
        let var = sq / n as f64 - mean.component_mul(&mean);
        // Correlated samples: 2000 s of wind over a 0.5 s correlation time.
        assert!((mean - Vector2::new(0.2, -0.1)).norm() < 0.03, "mean {mean}");
        for s in [var.x.sqrt(), var.y.sqrt()] {
            assert!((s - 0.3).abs() < 0.03, "std {s}");
        }
    }

    #[test]
    fn calm_plant_integrates_exactly() {
        let mut p = Plant::new(Vector2::new(1.0, 2.0), None);
        let v = p.step(Vector2::new(0.5, -1.0), 0.1);
        assert_eq!(v, Vector2::new(0.5, -1.0));
        assert!((p.position() - Vector2::new(1.05, 1.9)).norm() < 1e-15);
    }
}
