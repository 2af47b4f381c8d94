//! The statistics of the benchmarks: the figures every report prints from
//! a one-way latency histogram ([`LatencyHistogram`], nanoseconds, the
//! runtime's one histogram type).
//!
//! What it guarantees: one unit and one precision everywhere — histograms
//! hold nanoseconds, reports show microseconds with two decimals and ratios
//! with three, and a ratio is taken of the two reported (rounded) figures,
//! as the tables show them.

use serde::{Deserialize, Serialize};
use swarm_runtime::latency::LatencyHistogram;

/// `a / b` to three decimals; `None` if `b` is not positive.
pub fn ratio(a: f64, b: f64) -> Option<f64> {
    (b > 0.0).then(|| (a / b * 1000.0).round() / 1000.0)
}

/// The median of `values` (the mean of the middle two for an even count);
/// NaN for none. NaNs sort last.
pub fn median(mut values: Vec<f64>) -> f64 {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => f64::NAN,
        _ if n % 2 == 1 => values[n / 2],
        _ => (values[n / 2 - 1] + values[n / 2]) / 2.0,
    }
}

/// Rounds to two decimals for reports.
pub fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

/// A ratio as the tables print it: three decimals, `-` if there is none.
pub fn ratio_cell(r: Option<f64>) -> String {
    r.map_or_else(|| "-".to_string(), |r| format!("{r:.3}"))
}

/// Summary figures of one histogram (one-way, µs, two decimals).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Stats {
    /// Recorded messages.
    pub samples: u64,
    /// Median.
    pub p50_us: f64,
    /// 90th percentile.
    pub p90_us: f64,
    /// 99th percentile.
    pub p99_us: f64,
    /// 99.9th percentile.
    pub p999_us: f64,
    /// Largest.
    pub max_us: f64,
}

impl Stats {
    /// The figures of `h`.
    pub fn of(h: &LatencyHistogram) -> Self {
        Self {
            samples: h.count(),
            p50_us: h.quantile_us(0.5),
            p90_us: h.quantile_us(0.9),
            p99_us: h.quantile_us(0.99),
            p999_us: h.quantile_us(0.999),
            max_us: h.max_us(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_of_odd_even_and_none() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, 3.0, 2.0]), 2.5);
        assert!(median(Vec::new()).is_nan());
    }

    #[test]
    fn figures_are_ordered_and_ratios_come_from_rounded_cells() {
        let mut h = LatencyHistogram::new();
        for v in 1000..2000 {
            h.record_ns(v);
        }
        let s = Stats::of(&h);
        assert_eq!(s.samples, 1000);
        assert!(s.p50_us <= s.p90_us && s.p90_us <= s.p99_us && s.p99_us <= s.p999_us);
        assert!(s.p999_us <= s.max_us);
        assert_eq!(ratio(3.0, 2.0), Some(1.5));
        assert_eq!(ratio(1.0, 0.0), None);
        assert_eq!(ratio_cell(None), "-");
        assert_eq!(ratio_cell(Some(1.0)), "1.000");
        assert_eq!(round2(1.234_5), 1.23);
    }
}
