//! The study's statistics: percentiles, percentile-bootstrap
//! confidence intervals over trials, and McNemar's exact test between two
//! triggers judged on the same trials.
//!
//! Both are deterministic: the bootstrap draws from a `ChaCha8Rng` seeded
//! by the caller (the study seed and the trigger), so a study's outputs
//! depend on its seed only.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Resamples of a bootstrap interval.
pub const RESAMPLES: usize = 1000;

/// The 95 % percentile-bootstrap interval of `statistic` over `items`
/// (resampled with replacement, [`RESAMPLES`] times, seeded by `seed`);
/// `None` if the statistic is undefined on the data itself.
pub fn bootstrap_ci95<T: Copy>(
    items: &[T],
    seed: u64,
    statistic: impl Fn(&[T]) -> Option<f64>,
) -> Option<[f64; 2]> {
    statistic(items)?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut sample = Vec::with_capacity(items.len());
    let mut values = Vec::with_capacity(RESAMPLES);
    for _ in 0..RESAMPLES {
        sample.clear();
        sample.extend((0..items.len()).map(|_| items[rng.random_range(0..items.len())]));
        values.extend(statistic(&sample));
    }
    let lo = percentile(&mut values, 0.025)?;
    let hi = percentile(&mut values, 0.975)?;
    Some([lo, hi])
}

/// Linear-interpolation percentile of `values` (sorted in place); `q` in [0, 1].
pub fn percentile(values: &mut [f64], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    values.sort_by(f64::total_cmp);
    let h = (values.len() - 1) as f64 * q;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    Some(values[lo] + (h - lo as f64) * (values[hi] - values[lo]))
}
/// McNemar's exact test of two triggers on the same trials.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedTest {
    /// The first trigger.
    pub a: String,
    /// The second.
    pub b: String,
    /// Trials only `a` judged right.
    pub a_only: u32,
    /// Trials only `b` judged right.
    pub b_only: u32,
    /// Two-sided exact p-value of "both are right equally often".
    pub p_value: f64,
}

/// McNemar's exact test of `a` against `b`, one `right` flag per trial
/// each, in the same trial order.
pub fn mcnemar(a: (&str, &[bool]), b: (&str, &[bool])) -> PairedTest {
    let (mut a_only, mut b_only) = (0u32, 0u32);
    for (&x, &y) in a.1.iter().zip(b.1) {
        a_only += u32::from(x && !y);
        b_only += u32::from(y && !x);
    }
    PairedTest {
        a: a.0.to_string(),
        b: b.0.to_string(),
        a_only,
        b_only,
        p_value: binomial_two_sided(a_only.min(b_only), a_only + b_only),
    }
}

/// `P(X <= k) * 2` (at most 1) for `X ~ Binomial(n, 1/2)`, summed in logs
/// so that thousands of discordant trials do not underflow term by term.
fn binomial_two_sided(k: u32, n: u32) -> f64 {
    if n == 0 {
        return 1.0;
    }
    let ln_half_n = n as f64 * 0.5f64.ln();
    let mut ln_choose = 0.0; // ln C(n, 0)
    let mut sum = 0.0;
    for i in 0..=k {
        if i > 0 {
            ln_choose += ((n - i + 1) as f64).ln() - (i as f64).ln();
        }
        sum += (ln_choose + ln_half_n).exp();
    }
    (2.0 * sum).min(1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mcnemar_matches_the_binomial_by_hand() {
        // 1 against 9 discordant trials: 2 * (1 + 10) / 1024.
        let a = [true, false, false, false, false, false, false, false, false, false, true];
        let b = [false, true, true, true, true, true, true, true, true, true, true];
        let t = mcnemar(("a", &a), ("b", &b));
        assert_eq!((t.a_only, t.b_only), (1, 9));
        assert!((t.p_value - 22.0 / 1024.0).abs() < 1e-12, "{}", t.p_value);
        // No discordant trial, or an even split: nothing to tell them apart.
        assert_eq!(mcnemar(("a", &[true, false]), ("b", &[true, false])).p_value, 1.0);
        let even = mcnemar(("a", &[true, false]), ("b", &[false, true]));
        assert_eq!(even.p_value, 1.0);
        // Thousands of discordant trials, all one way: tiny, not NaN or 0 by underflow.
        let many = binomial_two_sided(0, 1000);
        assert!(many > 0.0 && many < 1e-290, "{many}");
    }

    #[test]
    fn the_bootstrap_interval_holds_the_rate_and_narrows_with_more_trials() {
        let rate = |xs: &[bool]| Some(xs.iter().filter(|&&x| x).count() as f64 / xs.len() as f64);
        let few: Vec<bool> = (0..40).map(|i| i % 4 == 0).collect();
        let many: Vec<bool> = (0..4000).map(|i| i % 4 == 0).collect();
        let [a, b] = bootstrap_ci95(&few, 1, rate).unwrap();
        let [c, d] = bootstrap_ci95(&many, 1, rate).unwrap();
        assert!(a < 0.25 && 0.25 < b && c < 0.25 && 0.25 < d, "{a} {b} {c} {d}");
        assert!(d - c < (b - a) / 5.0, "{a} {b} {c} {d}");
        assert_eq!(bootstrap_ci95(&few, 1, rate), bootstrap_ci95(&few, 1, rate), "seeded");
        assert_eq!(bootstrap_ci95::<bool>(&[], 1, |_| None), None);
    }
}
