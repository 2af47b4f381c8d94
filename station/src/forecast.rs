//! The intervention forecast: how likely a robot's decision information Z
//! is to reach the threshold within 5 s and 10 s, and when (ETA p10, p50,
//! p90), from the first-passage time of a drift-diffusion fitted to Z's
//! recent increments.
//!
//! Model: from now on Z moves as `dZ = mu dt + sigma dW`. Both are
//! estimated from Z's own increments, not from the design: the drift `mu`
//! as an exponentially weighted mean of the increments' rate over about
//! [`SMOOTHING`] (a plain running mean until that much has been seen), and
//! `sigma^2` from the same increments' squared residuals. The drift is
//! uncertain: its estimate is Gaussian around the true drift with a
//! variance the weights give exactly (`sigma^2 * sum w_i^2 / dt_i`), and the
//! forecast averages the first-passage law over that spread. For a
//! Gaussian drift `N(m, s^2)` the average has a closed form (see
//! [`first_passage_cdf`]); its total mass is below one when the drift may
//! be negative (a *defective* law), so a recovering robot gets a small
//! probability and no ETA rather than a late one.
//!
//! Guarantees: a forecast is a pure function of the samples fed to its
//! [`Trend`]; every output is finite or NaN, never a panic, for any input
//! (non-finite or non-increasing samples are ignored); quantiles beyond
//! [`HORIZON`] are "no ETA" (NaN); the cost is a fixed number of
//! evaluations of the closed form (no allocation).
//!
//! ```
//! use swarm_station::forecast::Trend;
//!
//! // Z climbing at 0.5 m/s, 1 m below the threshold, no noise.
//! let mut trend = Trend::default();
//! for k in 0..=200 {
//!     trend.update(k as f64 * 0.01, 0.5 * k as f64 * 0.01);
//! }
//! let f = trend.forecast(2.0).expect("two seconds of samples");
//! assert!((f.eta[1] - 2.0).abs() < 1e-6, "{f:?}");
//! assert_eq!(f.p_within, [1.0, 1.0]);
//! ```

use std::f64::consts::{FRAC_1_SQRT_2, PI};

/// The time over which the drift and diffusion are estimated (s).
pub const SMOOTHING: f64 = 1.0;
/// The lead times of [`Forecast::p_within`] (s).
pub const LEADS: [f64; 2] = [5.0, 10.0];
/// The quantiles of [`Forecast::eta`].
pub const QUANTILES: [f64; 3] = [0.1, 0.5, 0.9];
/// The latest ETA a forecast gives (s): a quantile beyond it is no ETA.
pub const HORIZON: f64 = 60.0;
/// How often the station forecasts each robot (s of sim time: 10 Hz).
pub const PERIOD: f64 = 0.1;

/// A forecast of when Z reaches the threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Forecast {
    /// The sim time it was made at, that of the last sample (s).
    pub at: f64,
    /// P(Z reaches the threshold within each of [`LEADS`]).
    pub p_within: [f64; 2],
    /// Time from `at` to the threshold at each of [`QUANTILES`] (s); NaN
    /// where that quantile lies beyond [`HORIZON`] (no ETA).
    pub eta: [f64; 3],
}

impl Forecast {
    /// No forecast: every field NaN.
    pub const NONE: Forecast =
        Forecast { at: f64::NAN, p_within: [f64::NAN; 2], eta: [f64::NAN; 3] };
}

/// One robot's forecasts, one every [`PERIOD`] of sim time: its [`Trend`]
/// and when the next forecast is due.
#[derive(Debug, Clone, Copy)]
pub struct Forecaster {
    trend: Trend,
    next: f64,
}

impl Default for Forecaster {
    fn default() -> Self {
        Self { trend: Trend::default(), next: f64::NEG_INFINITY }
    }
}

impl Forecaster {
    /// Adds Z = `z` at sim time `t`; the forecast for `threshold` if one
    /// was due (`None` between them, and before a second of samples).
    pub fn sample(&mut self, t: f64, z: f64, threshold: f64) -> Option<Forecast> {
        self.trend.update(t, z);
        if t < self.next {
            return None;
        }
        // Slack of a millionth of the period, so that a sample period
        // dividing it lands on the due time despite rounding.
        self.next = t + PERIOD * (1.0 - 1e-6);
        self.trend.forecast(threshold)
    }

    /// The trend so far.
    pub fn trend(&self) -> &Trend {
        &self.trend
    }
}

/// The estimate of Z's drift and diffusion from its increments.
#[derive(Debug, Clone, Copy, Default)]
pub struct Trend {
    /// The last sample (sim s, Z).
    last: Option<(f64, f64)>,
    /// Increments seen.
    n: u64,
    /// Sim time the increments span (s).
    span: f64,
    /// Drift estimate (m/s).
    drift: f64,
    /// `sum w_i^2 / dt_i` of the drift estimate's weights (1/s): its
    /// variance is `sigma^2` times this.
    drift_weight: f64,
    /// Diffusion estimate `sigma^2` (m^2/s).
    diffusion: f64,
    /// Residuals the diffusion estimate has seen.
    residuals: u64,
}

impl Trend {
    /// Adds Z = `z` at sim time `t`. Non-finite values and samples not
    /// newer than the last are ignored; a non-finite Z also forgets the
    /// trend (nothing after it continues the path).
    pub fn update(&mut self, t: f64, z: f64) {
        if !(t.is_finite() && z.is_finite()) {
            if t.is_finite() {
                *self = Self::default();
            }
            return;
        }
        let Some((t0, z0)) = self.last else {
            self.last = Some((t, z));
            return;
        };
        let dt = t - t0;
        if dt <= 0.0 {
            return;
        }
        self.last = Some((t, z));
        let dz = z - z0;
        if !dz.is_finite() {
            *self = Self { last: Some((t, z)), ..Self::default() };
            return;
        }
        // The residual against the drift so far; its variance is
        // sigma^2 dt (1 + dt * drift_weight): divided out, it is unbiased.
        if self.n > 0 {
            self.residuals += 1;
            let r = dz - self.drift * dt;
            let sample = r * r / (dt * (1.0 + dt * self.drift_weight));
            let a = self.weight(dt, self.residuals);
            self.diffusion += a * (sample - self.diffusion);
        }
        self.n += 1;
        self.span += dt;
        let a = self.weight(dt, self.n);
        self.drift += a * (dz / dt - self.drift);
        self.drift_weight = (1.0 - a).powi(2) * self.drift_weight + a * a / dt;
    }

    /// The drift estimate (m/s); 0 before two samples.
    pub fn drift(&self) -> f64 {
        self.drift
    }

    /// The weight of the newest of `count` values, `dt` after the last: a
    /// running mean until [`SMOOTHING`] is covered, then exponential.
    fn weight(&self, dt: f64, count: u64) -> f64 {
        (dt / SMOOTHING).min(1.0).max(1.0 / count as f64)
    }

    /// The forecast for a threshold at `threshold`; `None` until the
    /// increments span [`SMOOTHING`].
    pub fn forecast(&self, threshold: f64) -> Option<Forecast> {
        let (at, z) = self.last?;
        if self.span < SMOOTHING || !threshold.is_finite() {
            return None;
        }
        let law = FirstPassage {
            distance: threshold - z,
            drift: self.drift,
            drift_var: self.diffusion * self.drift_weight,
            diffusion: self.diffusion,
        };
        let p_within = LEADS.map(|h| law.cdf(h));
        let reached = law.cdf(HORIZON);
        let eta = QUANTILES.map(|q| if reached >= q { law.quantile(q) } else { f64::NAN });
        Some(Forecast { at, p_within, eta })
    }
}

/// The first-passage law of `dZ = mu dt + sigma dW` from `distance` below
/// the threshold, `mu ~ N(drift, drift_var)`, `sigma^2 = diffusion`.
#[derive(Debug, Clone, Copy)]
struct FirstPassage {
    distance: f64,
    drift: f64,
    drift_var: f64,
    diffusion: f64,
}

impl FirstPassage {
    /// P(first passage within `t`).
    fn cdf(&self, t: f64) -> f64 {
        first_passage_cdf(self.distance, self.drift, self.drift_var, self.diffusion, t)
    }

    /// The time by which the law's mass reaches `q` (the caller has checked
    /// that it does within [`HORIZON`]): bisection in log time.
    fn quantile(&self, q: f64) -> f64 {
        if self.distance <= 0.0 {
            return 0.0;
        }
        let (mut lo, mut hi) = ((1e-4f64).ln(), HORIZON.ln());
        if self.cdf(lo.exp()) >= q {
            return lo.exp();
        }
        // 32 halvings of a 13.3-wide log interval: 3e-9 relative.
        for _ in 0..32 {
            let mid = 0.5 * (lo + hi);
            if self.cdf(mid.exp()) < q {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        hi.exp()
    }
}

/// P(T <= t) for the first passage T of `dZ = mu dt + sigma dW` over a
/// level `d` above the start, averaged over `mu ~ N(m, s2)`, with
/// `sigma^2 = sigma2`. With `v = sigma2 t + s2 t^2`:
///
/// `Phi((m t - d) / sqrt v) + exp(2 m d / sigma2 + 2 d^2 s2 / sigma2^2) *
/// Phi(-((m + 2 d s2 / sigma2) t + d) / sqrt v)`,
///
/// the inverse-Gaussian law (s2 = 0) averaged over the drift: each term is
/// a Gaussian expectation of a normal CDF, the second after tilting the
/// drift's law by `exp(2 mu d / sigma2)`. Without diffusion the passage is
/// at `d / m` exactly. The result is clamped to [0, 1]; NaN only for NaN
/// input.
pub fn first_passage_cdf(d: f64, m: f64, s2: f64, sigma2: f64, t: f64) -> f64 {
    if d <= 0.0 {
        return 1.0;
    }
    if t <= 0.0 {
        return 0.0;
    }
    if sigma2.is_nan() || sigma2 <= 0.0 {
        // No diffusion (or none estimated): a straight line.
        return if m > 0.0 && d / m <= t { 1.0 } else { 0.0 };
    }
    let s2 = s2.max(0.0);
    let sd = (sigma2 * t + s2 * t * t).sqrt();
    let first = normal_cdf((m * t - d) / sd);
    let a = 2.0 * m * d / sigma2 + 2.0 * d * d * s2 / (sigma2 * sigma2);
    let b = ((m + 2.0 * d * s2 / sigma2) * t + d) / sd;
    // exp(a) Phi(-b): for b > 0 as exp(a - b^2/2) erfcx(b/sqrt 2) / 2, so
    // a huge exp(a) never meets a vanishing Phi(-b).
    let second = if b > 0.0 {
        (a - 0.5 * b * b).exp() * 0.5 * erfcx(b * FRAC_1_SQRT_2)
    } else {
        a.exp() * normal_cdf(-b)
    };
    let p = first + second;
    if p.is_nan() {
        // Only from scales beyond f64 (a distance or drift near 1e308, a
        // diffusion near 1e-308), where the law is the straight line.
        return if m > 0.0 && d / m <= t { 1.0 } else { 0.0 };
    }
    p.clamp(0.0, 1.0)
}

/// The standard normal CDF.
fn normal_cdf(x: f64) -> f64 {
    0.5 * libm::erfc(-x * FRAC_1_SQRT_2)
}

/// `exp(x^2) erfc(x)` for x >= 0, without overflow.
fn erfcx(x: f64) -> f64 {
    if x < 26.0 {
        (x * x).exp() * libm::erfc(x)
    } else {
        // The asymptotic series; its next term is below 1e-10 here.
        let y = 1.0 / (x * x);
        (1.0 - 0.5 * y + 0.75 * y * y - 1.875 * y * y * y) / (x * PI.sqrt())
    }
}

#[cfg(test)]
mod tests;
