//! The position the station judges: the sample's, plus seeded Gaussian
//! noise of `sigma` per axis (`[hddm] position_noise`; none at 0).
//!
//! Guarantees: the noise of robot `id` in a run seeded `run_seed` is one
//! stream of its own ([`Stream::PositionNoise`]), drawn once per accepted
//! sample, two numbers (x then y) each: whoever replays the same samples
//! with the same seed (a re-decision, the study's offline rules) sees the
//! same positions. With `sigma` 0 nothing is drawn.
//!
//! ```
//! use nalgebra::Vector2;
//! use swarm_station::seen::SeenPosition;
//!
//! let (mut a, mut b) = (SeenPosition::new(0.02, 7, 1), SeenPosition::new(0.02, 7, 1));
//! let p = Vector2::new(3.0, 4.0);
//! assert_eq!(a.of(p), b.of(p));
//! assert_eq!(SeenPosition::new(0.0, 7, 1).of(p), p);
//! ```

use nalgebra::Vector2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use swarm_runtime::seed::{self, Stream};

/// The noise on one robot's positions.
#[derive(Debug, Clone)]
pub struct SeenPosition {
    sigma: f64,
    rng: ChaCha8Rng,
}

impl SeenPosition {
    /// Robot `id`'s noise of `sigma` (m per axis) in a run seeded `run_seed`.
    pub fn new(sigma: f64, run_seed: u64, id: u32) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(seed::derive(run_seed, Stream::PositionNoise(id)));
        Self { sigma, rng }
    }

    /// Where the station sees a robot reported at `p`.
    pub fn of(&mut self, p: Vector2<f64>) -> Vector2<f64> {
        if self.sigma <= 0.0 {
            return p;
        }
        let (x, y): (f64, f64) = (self.rng.sample(StandardNormal), self.rng.sample(StandardNormal));
        p + Vector2::new(x, y) * self.sigma
    }
}
