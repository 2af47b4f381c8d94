//! One-way latencies: one histogram type, in one unit, for every process
//! and benchmark that measures them.
//!
//! [`LatencyHistogram`] records nanoseconds from 1 ns to 600 s with three
//! significant digits (every value is kept to within 0.1 %, so the benches'
//! sub-microsecond figures survive). Recording never fails and never
//! panics: a value outside the range (a send stamp from the future, a
//! latency of hours) is clamped to it. Histograms merge, read their
//! quantiles in ns or µs, and round-trip through a file in HdrHistogram's
//! V2 format. [`LatencySummary`] is the whole-microsecond digest the run
//! summaries print.

use std::fs::File;
use std::io::{BufReader, BufWriter, Write as _};
use std::path::Path;
use std::time::Duration;

use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer as _, V2Serializer};
use serde::Serialize;

/// Lowest trackable latency (ns).
const LOWEST_NS: u64 = 1;
/// Highest trackable latency (ns): 600 s, far beyond any run's horizon.
const HIGHEST_NS: u64 = 600_000_000_000;
/// Significant decimal digits kept per value.
const SIGNIFICANT_DIGITS: u8 = 3;

/// A histogram of one-way latencies in nanoseconds (1 ns to 600 s, three
/// significant digits).
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyHistogram {
    hist: Histogram<u64>,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self::new()
    }
}

impl LatencyHistogram {
    /// An empty histogram.
    pub fn new() -> Self {
        let hist = Histogram::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGNIFICANT_DIGITS)
            .expect("constant bounds are valid");
        Self { hist }
    }

    /// Records a latency of `ns` nanoseconds, clamped to the trackable range.
    pub fn record_ns(&mut self, ns: u64) {
        self.hist.saturating_record(ns.max(LOWEST_NS));
    }

    /// Records a latency of `latency`, clamped to the trackable range.
    pub fn record(&mut self, latency: Duration) {
        self.record_ns(u64::try_from(latency.as_nanos()).unwrap_or(u64::MAX));
    }

    /// Records the latency of a message stamped `sent_ns` and received at
    /// `received_ns` (both ns on one clock, e.g. [`crate::clock::now_ns`]);
    /// a stamp after the receipt (clock skew, garbage) counts as the
    /// shortest latency.
    pub fn record_stamps(&mut self, sent_ns: u64, received_ns: u64) {
        self.record_ns(received_ns.saturating_sub(sent_ns));
    }

    /// Adds every sample of `other`; values beyond the range are clamped.
    pub fn merge(&mut self, other: &LatencyHistogram) {
        self.merge_hist(&other.hist);
    }

    fn merge_hist(&mut self, other: &Histogram<u64>) {
        if self.hist.add(other).is_err() {
            // Only a histogram read from a file with wider bounds gets here.
            for v in other.iter_recorded() {
                self.hist.saturating_record_n(v.value_iterated_to(), v.count_at_value());
            }
        }
    }

    /// Number of samples.
    pub fn count(&self) -> u64 {
        self.hist.len()
    }

    /// Whether nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.hist.is_empty()
    }

    /// The value (ns) at quantile `q` in `[0, 1]` (0 when empty; `q` outside
    /// the interval is treated as its nearest end).
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.is_empty() {
            return 0;
        }
        self.hist.value_at_quantile(q)
    }

    /// The largest recorded value (ns; 0 when empty).
    pub fn max_ns(&self) -> u64 {
        self.hist.max()
    }

    /// [`LatencyHistogram::quantile_ns`] in µs, rounded to two decimals
    /// (the benches' tables).
    pub fn quantile_us(&self, q: f64) -> f64 {
        ns_to_us_2dp(self.quantile_ns(q))
    }

    /// [`LatencyHistogram::max_ns`] in µs, rounded to two decimals.
    pub fn max_us(&self) -> f64 {
        ns_to_us_2dp(self.max_ns())
    }

    /// The whole-microsecond digest of this histogram.
    pub fn summary(&self) -> LatencySummary {
        LatencySummary::of(self)
    }

    /// Writes the histogram to `path` in HdrHistogram's V2 format; an error
    /// names the path.
    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        let named = |e: &dyn std::fmt::Display| {
            std::io::Error::other(format!("writing {}: {e}", path.display()))
        };
        let mut w = BufWriter::new(File::create(path).map_err(|e| named(&e))?);
        V2Serializer::new().serialize(&self.hist, &mut w).map_err(|e| named(&format!("{e:?}")))?;
        w.flush().map_err(|e| named(&e))
    }

    /// Reads a histogram written by [`LatencyHistogram::write`]; an error
    /// names the path.
    pub fn read(path: &Path) -> std::io::Result<Self> {
        let named = |e: &dyn std::fmt::Display| {
            std::io::Error::other(format!("reading {}: {e}", path.display()))
        };
        let mut r = BufReader::new(File::open(path).map_err(|e| named(&e))?);
        let read: Histogram<u64> =
            Deserializer::new().deserialize(&mut r).map_err(|e| named(&format!("{e:?}")))?;
        let mut h = Self::new();
        h.merge_hist(&read);
        Ok(h)
    }
}

/// `ns` in µs, rounded to two decimals.
fn ns_to_us_2dp(ns: u64) -> f64 {
    (ns as f64 / 10.0).round() / 100.0
}

/// `ns` in whole µs, rounded down, at least 1: a recorded latency is never
/// reported as zero.
fn ns_to_whole_us(ns: u64) -> u64 {
    (ns / 1000).max(1)
}

/// Percentiles of one latency histogram (whole µs, rounded down, at least 1
/// when there are samples); all zero without samples.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq)]
pub struct LatencySummary {
    /// Number of samples.
    pub samples: u64,
    /// Median (µs).
    pub p50_us: u64,
    /// 99th percentile (µs).
    pub p99_us: u64,
    /// Largest (µs).
    pub max_us: u64,
}

impl LatencySummary {
    /// The summary of `h`.
    pub fn of(h: &LatencyHistogram) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            samples: h.count(),
            p50_us: ns_to_whole_us(h.quantile_ns(0.5)),
            p99_us: ns_to_whole_us(h.quantile_ns(0.99)),
            max_us: ns_to_whole_us(h.max_ns()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_ns_durations_and_stamps_in_one_unit() {
        let mut h = LatencyHistogram::new();
        h.record_ns(1_500);
        h.record(Duration::from_nanos(1_500));
        h.record_stamps(10_000, 11_500);
        assert_eq!(h.count(), 3);
        assert_eq!(h.quantile_ns(0.5), 1_500);
        assert_eq!(h.max_ns(), 1_500);
        assert_eq!(h.quantile_us(0.5), 1.5);
        assert_eq!(h.max_us(), 1.5);
    }

    #[test]
    fn garbage_is_clamped_never_a_panic() {
        let mut h = LatencyHistogram::new();
        h.record_stamps(u64::MAX, 0);
        h.record_ns(0);
        h.record_ns(u64::MAX);
        h.record(Duration::MAX);
        assert_eq!(h.count(), 4);
        assert_eq!(h.quantile_ns(0.0), 1);
        assert!(h.max_ns() >= HIGHEST_NS && h.max_ns() < HIGHEST_NS + HIGHEST_NS / 500);
        for q in [-1.0, 2.0, f64::NAN] {
            let _ = h.quantile_ns(q);
        }
    }

    #[test]
    fn sub_microsecond_figures_keep_two_decimals() {
        let mut h = LatencyHistogram::new();
        for ns in [412, 437, 455, 998] {
            h.record_ns(ns);
        }
        assert_eq!(h.quantile_us(0.5), 0.44);
        assert_eq!(h.max_us(), 1.0);
    }

    #[test]
    fn merge_adds_every_sample() {
        let (mut a, mut b) = (LatencyHistogram::new(), LatencyHistogram::new());
        for v in 1..=100 {
            a.record_ns(v * 1_000);
            b.record_ns(v * 2_000);
        }
        a.merge(&b);
        assert_eq!(a.count(), 200);
        assert_eq!(a.summary().max_us, 200);
    }

    #[test]
    fn summary_is_in_whole_microseconds() {
        assert_eq!(LatencyHistogram::new().summary(), LatencySummary::default());
        let mut h = LatencyHistogram::new();
        for us in 1..=100 {
            h.record_ns(us * 1_000 + 400);
        }
        h.record_ns(20);
        let s = h.summary();
        assert_eq!((s.samples, s.p50_us, s.p99_us, s.max_us), (101, 50, 99, 100));
        let mut tiny = LatencyHistogram::new();
        tiny.record_ns(20);
        assert_eq!(tiny.summary().p50_us, 1, "a sample is never reported as 0 µs");
        let json = serde_json::to_value(s).unwrap();
        assert_eq!(
            json,
            serde_json::json!({"samples": 101, "p50_us": 50, "p99_us": 99, "max_us": 100})
        );
    }

    #[test]
    fn a_file_round_trips_and_names_its_path() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("agent-1.hgrm");
        let mut h = LatencyHistogram::new();
        for ns in [900, 25_000, 3_000_000] {
            h.record_ns(ns);
        }
        h.write(&path).unwrap();
        assert_eq!(LatencyHistogram::read(&path).unwrap(), h);
        let missing = dir.path().join("none.hgrm");
        let err = LatencyHistogram::read(&missing).unwrap_err();
        assert!(err.to_string().contains("none.hgrm"), "{err}");
        std::fs::write(&missing, b"not a histogram").unwrap();
        assert!(LatencyHistogram::read(&missing).unwrap_err().to_string().contains("none.hgrm"));
    }
}
