//! The human drift-diffusion model's evidence: decision information `Z`.
//!
//! `Z` is the position error `p~ = ||p_rd(t) - p(t)||` between a robot's
//! preset trajectory and its actual position (eq. 12-13), integrated on the
//! samples' sim time so the decision timeline does not depend on delivery
//! jitter. With decision noise `sigma_noise > 0` the accumulator models a
//! person's noisy reading as a random walk (a DDM):
//! `Z_{k+1} = Z_k + (p~_{k+1} - p~_k) + sigma_noise sqrt(t_{k+1} - t_k) N(0,1)`.
//! Its spread grows like `sigma_noise sqrt(t)`, so a long run sees more
//! false alarms than a short one. A *leaky* accumulator
//! ([`DecisionAccumulator::leaky`], time constant `tau`) forgets instead:
//! the noise `N = Z - p~` is an Ornstein-Uhlenbeck process,
//! `N_{k+1} = a N_k + sigma_noise sqrt(tau/2 (1 - a^2)) N(0,1)` with
//! `a = exp(-dt / tau)`, exact for any step, whose spread settles at
//! `sigma_noise sqrt(tau / 2)`; for `dt << tau` it is the random walk.
//!
//! Crossing detection is that of the continuous-time process: between two
//! samples that both lie below a level, the path is taken to cross with the
//! Brownian-bridge probability `exp(-2 (b - z0)(b - z1) / (s^2 dt))`, so the
//! first-passage times match the diffusion's instead of overshooting by
//! `O(s sqrt(dt))` as plain Euler sampling does. Without noise no random
//! number is drawn and `Z` is the position error itself.

use nalgebra::Vector2;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// The preset trajectory `p_rd(t)`: the straight line from start to goal at
/// the preset speed, leaving at a departure time (0 unless re-timed) and
/// parked at the goal once reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PresetTrajectory {
    start: Vector2<f64>,
    goal: Vector2<f64>,
    direction: Vector2<f64>,
    length: f64,
    speed: f64,
    departure: f64,
}

impl PresetTrajectory {
    /// Preset from `start` to `goal` at `speed` (m/s), leaving at 0.
    pub fn new(start: Vector2<f64>, goal: Vector2<f64>, speed: f64) -> Self {
        let length = (goal - start).norm();
        let direction = if length > 0.0 { (goal - start) / length } else { Vector2::zeros() };
        Self { start, goal, direction, length, speed, departure: 0.0 }
    }

    /// The same mission re-timed: from `from`, leaving at sim time `t`
    /// (a human task left the robot there then), at the same speed.
    pub fn retimed(&self, from: Vector2<f64>, t: f64) -> Self {
        Self { departure: t, ..Self::new(from, self.goal, self.speed) }
    }

    /// Where the robot should be at sim time `t` (m).
    pub fn position(&self, t: f64) -> Vector2<f64> {
        let travelled = self.speed * (t - self.departure).max(0.0);
        self.start + self.direction * travelled.min(self.length)
    }

    /// How far `p` lags behind the preset position at `t`, along the path
    /// (m; negative ahead of it). A path of length 0 has no direction: 0.
    pub fn lag(&self, t: f64, p: Vector2<f64>) -> f64 {
        (self.position(t) - p).dot(&self.direction)
    }

    /// How far `p` is beside the path, signed: positive to the left of the
    /// direction of travel (m). It does not depend on time, so it is the
    /// part of the error that neither lateness nor the schedule explains:
    /// a robot pushed sideways around an obstacle, not one held back by it.
    /// A path of length 0 has no direction: 0.
    pub fn offset(&self, p: Vector2<f64>) -> f64 {
        let left = Vector2::new(-self.direction.y, self.direction.x);
        (p - self.start).dot(&left)
    }

    /// Sim time at which the preset parks at the goal (s).
    pub fn arrival(&self) -> f64 {
        self.departure + self.length / self.speed
    }
}

/// Probability that a Brownian bridge of variance `s^2 dt` from `z0` to `z1`,
/// both below `level`, touches `level` in between.
pub fn bridge_crossing_probability(level: f64, z0: f64, z1: f64, s: f64, dt: f64) -> f64 {
    if z0 >= level || z1 >= level {
        return 1.0;
    }
    if s <= 0.0 || dt <= 0.0 {
        return 0.0;
    }
    (-2.0 * (level - z0) * (level - z1) / (s * s * dt)).exp()
}

/// Decision-information accumulator of one robot.
#[derive(Debug, Clone)]
pub struct DecisionAccumulator {
    sigma_noise: f64,
    /// The leak's time constant (s); `None`: the random walk.
    leak: Option<f64>,
    rng: ChaCha8Rng,
    last: Option<Sample>,
}

#[derive(Debug, Clone, Copy)]
struct Sample {
    t: f64,
    error: f64,
    z: f64,
}

/// The accumulator after one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Evidence {
    /// Decision information Z (m).
    pub z: f64,
    /// Z at the previous sample; equal to `z` at the first.
    pub previous: f64,
    /// Sim time since the previous sample (s); 0 at the first.
    pub dt: f64,
}

impl DecisionAccumulator {
    /// An accumulator with decision noise `sigma_noise`, seeded by `seed`.
    pub fn new(sigma_noise: f64, seed: u64) -> Self {
        Self { sigma_noise, leak: None, rng: ChaCha8Rng::seed_from_u64(seed), last: None }
    }

    /// The same accumulator whose noise forgets with time constant `tau`
    /// (s; `None` keeps the random walk).
    pub fn leaky(self, tau: Option<f64>) -> Self {
        Self { leak: tau, ..self }
    }

    /// The standard deviation of the noise's increment over `dt`, and the
    /// factor its previous value keeps.
    fn noise_step(&self, dt: f64) -> (f64, f64) {
        match self.leak {
            None => (self.sigma_noise * dt.sqrt(), 1.0),
            // -expm1 keeps 1 - a^2 exact when dt/tau is tiny (a huge tau).
            Some(tau) => {
                let spread = (-(tau / 2.0) * (-2.0 * dt / tau).exp_m1()).sqrt();
                (self.sigma_noise * spread, (-dt / tau).exp())
            }
        }
    }

    /// Adds the position error `error` observed at sim time `t`. Samples not
    /// newer than the last one, and non-finite errors, are ignored (`None`).
    pub fn update(&mut self, t: f64, error: f64) -> Option<Evidence> {
        if !(t.is_finite() && error.is_finite()) {
            return None;
        }
        let evidence = match self.last {
            None => Evidence { z: error, previous: error, dt: 0.0 },
            Some(last) if t <= last.t => return None,
            Some(last) => {
                let dt = t - last.t;
                let mut z = last.z + (error - last.error);
                if self.sigma_noise > 0.0 {
                    let n: f64 = self.rng.sample(StandardNormal);
                    let (sd, keep) = self.noise_step(dt);
                    let noise = last.z - last.error;
                    // The leak: the noise so far decays by `keep` (an
                    // overflowed Z stays where it went, as without a leak).
                    if keep < 1.0 && noise.is_finite() {
                        z -= (1.0 - keep) * noise;
                    }
                    z += sd * n;
                }
                Evidence { z, previous: last.z, dt }
            }
        };
        self.last = Some(Sample { t, error, z: evidence.z });
        Some(evidence)
    }

    /// Whether the path between the last two samples reached `level` from below.
    pub fn crossed_up(&mut self, evidence: &Evidence, level: f64) -> bool {
        self.crossed(evidence.previous, evidence.z, level, evidence.dt)
    }

    /// Whether the path between the last two samples reached `level` from above.
    pub fn crossed_down(&mut self, evidence: &Evidence, level: f64) -> bool {
        self.crossed(-evidence.previous, -evidence.z, -level, evidence.dt)
    }

    fn crossed(&mut self, z0: f64, z1: f64, level: f64, dt: f64) -> bool {
        if z1 >= level {
            return true;
        }
        if self.sigma_noise <= 0.0 || dt <= 0.0 {
            return false;
        }
        // Over one short step the leaky noise moves like a random walk of
        // the same increment spread.
        let local_sigma = match self.leak {
            None => self.sigma_noise,
            Some(_) => self.noise_step(dt).0 / dt.sqrt(),
        };
        let p = bridge_crossing_probability(level, z0, z1, local_sigma, dt);
        // Skip the draw when the bridge cannot plausibly reach the level.
        p > 1e-12 && self.rng.random::<f64>() < p
    }

    /// The latest decision information, if any sample arrived.
    pub fn value(&self) -> Option<f64> {
        self.last.map(|s| s.z)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn preset_moves_at_speed_and_parks() {
        let p = PresetTrajectory::new(Vector2::new(8.78, 10.24), Vector2::new(24.0, 10.24), 1.0);
        assert!((p.position(2.0) - Vector2::new(10.78, 10.24)).norm() < 1e-12);
        assert!((p.position(100.0) - Vector2::new(24.0, 10.24)).norm() < 1e-12);
        assert!((p.arrival() - 15.22).abs() < 1e-12);
    }

    #[test]
    fn the_lag_counts_behind_and_ahead_along_the_path_and_not_beside_it() {
        let p = PresetTrajectory::new(Vector2::new(0.0, 0.0), Vector2::new(10.0, 0.0), 1.0);
        assert_eq!(p.lag(5.0, Vector2::new(3.0, 0.0)), 2.0, "behind");
        assert_eq!(p.lag(5.0, Vector2::new(6.5, 0.0)), -1.5, "ahead");
        assert_eq!(p.lag(5.0, Vector2::new(5.0, 4.0)), 0.0, "beside");
        assert_eq!(p.lag(5.0, Vector2::new(4.0, -3.0)), 1.0, "behind and beside");
        let still = PresetTrajectory::new(Vector2::new(1.0, 1.0), Vector2::new(1.0, 1.0), 1.0);
        assert_eq!(still.lag(5.0, Vector2::new(4.0, -3.0)), 0.0);
    }

    #[test]
    fn the_offset_is_signed_beside_the_path_and_blind_to_lateness() {
        // A path heading up and to the right at 45 degrees: left is up-left.
        let p = PresetTrajectory::new(Vector2::new(1.0, 1.0), Vector2::new(4.0, 4.0), 1.0);
        let left = Vector2::new(0.0, 2.0);
        assert!((p.offset(left) - 2f64.sqrt()).abs() < 1e-12, "left is positive");
        assert!((p.offset(Vector2::new(2.0, 0.0)) + 2f64.sqrt()).abs() < 1e-12, "right");
        assert!(p.offset(Vector2::new(3.0, 3.0)).abs() < 1e-12, "on the path");
        // Behind or ahead of schedule, beyond the goal: the same offset.
        assert!(
            (p.offset(Vector2::new(6.0, 7.0)) - p.offset(Vector2::new(0.0, 1.0))).abs() < 1e-12
        );
        let re = p.retimed(Vector2::new(1.0, 4.0), 3.0);
        assert!(re.offset(Vector2::new(4.0, 4.0)).abs() < 1e-12, "the re-timed path is new");
        let still = PresetTrajectory::new(Vector2::new(1.0, 1.0), Vector2::new(1.0, 1.0), 1.0);
        assert_eq!(still.offset(Vector2::new(4.0, -3.0)), 0.0);
    }

    #[test]
    fn a_retimed_preset_leaves_from_where_and_when_it_is_told() {
        let p = PresetTrajectory::new(Vector2::new(8.78, 10.24), Vector2::new(24.0, 10.24), 1.0);
        let r = p.retimed(Vector2::new(14.0, 9.0), 12.0);
        assert_eq!(r.position(5.0), Vector2::new(14.0, 9.0), "waits before it leaves");
        assert_eq!(r.position(12.0), Vector2::new(14.0, 9.0));
        let toward: Vector2<f64> =
            (Vector2::new(24.0, 10.24) - Vector2::new(14.0, 9.0)).normalize();
        let expected = Vector2::new(14.0, 9.0) + toward * 2.0;
        assert!((r.position(14.0) - expected).norm() < 1e-12);
        assert!((r.position(100.0) - Vector2::new(24.0, 10.24)).norm() < 1e-12, "parks");
        let length: f64 = (Vector2::new(24.0, 10.24) - Vector2::new(14.0, 9.0)).norm();
        assert!((r.arrival() - (12.0 + length)).abs() < 1e-12);
    }

    #[test]
    fn without_noise_z_is_the_error_itself() {
        let mut acc = DecisionAccumulator::new(0.0, 1);
        for (k, e) in [0.1, 0.5, 0.3, 2.0].iter().enumerate() {
            let ev = acc.update(k as f64 * 0.01, *e).unwrap();
            assert!((ev.z - e).abs() < 1e-15);
        }
    }

    #[test]
    fn stale_and_non_finite_samples_are_ignored() {
        let mut acc = DecisionAccumulator::new(0.0, 1);
        acc.update(1.0, 0.5).unwrap();
        assert!(acc.update(1.0, 0.7).is_none());
        assert!(acc.update(0.5, 0.7).is_none());
        assert!(acc.update(2.0, f64::NAN).is_none());
        assert_eq!(acc.value(), Some(0.5));
    }

    #[test]
    fn noise_spread_grows_like_sqrt_t() {
        let n = 4000;
        let mut finals = Vec::with_capacity(n);
        for seed in 0..n as u64 {
            let mut acc = DecisionAccumulator::new(0.5, seed);
            let mut z = 0.0;
            for k in 0..=400 {
                z = acc.update(k as f64 * 0.01, 1.0).unwrap().z;
            }
            finals.push(z);
        }
        let mean = finals.iter().sum::<f64>() / n as f64;
        let var = finals.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
        // Var = sigma^2 t = 0.25 * 4 = 1.
        assert!((mean - 1.0).abs() < 0.05, "mean {mean}");
        assert!((var - 1.0).abs() < 0.08, "var {var}");
    }

    /// The variance of the noise at `t` over many seeds, with the error
    /// held at 0.
    fn noise_variance(tau: Option<f64>, t: f64) -> f64 {
        let n = 4000;
        let finals: Vec<f64> = (0..n as u64)
            .map(|seed| {
                let mut acc = DecisionAccumulator::new(0.5, seed).leaky(tau);
                let steps = (t / 0.01) as usize;
                (0..=steps).map(|k| acc.update(k as f64 * 0.01, 0.0).unwrap().z).last().unwrap()
            })
            .collect();
        let mean = finals.iter().sum::<f64>() / n as f64;
        finals.iter().map(|z| (z - mean).powi(2)).sum::<f64>() / (n - 1) as f64
    }

    #[test]
    fn leaky_noise_settles_at_sigma_squared_tau_over_2() {
        // sigma^2 tau / 2 = 0.25 * 1 / 2, whether the run lasts 10 s or 30 s.
        for t in [10.0, 30.0] {
            let var = noise_variance(Some(1.0), t);
            assert!((var - 0.125).abs() < 0.01, "var at {t} s: {var}");
        }
        // A time constant far beyond the run is the random walk: 0.25 * 4.
        let var = noise_variance(Some(1e6), 4.0);
        assert!((var - 1.0).abs() < 0.08, "var {var}");
    }

    #[test]
    fn a_leaky_crossing_uses_the_steps_own_spread() {
        // Two samples just below the level: the bridge may touch it. With
        // a short time constant the spread is smaller, so fewer touch.
        let touches = |tau: Option<f64>| {
            (0..2000u64)
                .filter(|&seed| {
                    let mut acc = DecisionAccumulator::new(1.0, seed).leaky(tau);
                    let ev = Evidence { z: 0.9, previous: 0.9, dt: 0.5 };
                    acc.crossed_up(&ev, 1.0)
                })
                .count()
        };
        let (walk, leaky) = (touches(None), touches(Some(0.05)));
        assert!(walk > 1500 && leaky < walk, "random walk {walk}, leaky {leaky}");
    }
}
