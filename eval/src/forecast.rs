//! How well the station's intervention forecast is calibrated on a study's
//! trials: the forecasts the station would make (its [`Forecaster`], a
//! pure function of Z) along each trial's no-intervention run, judged
//! against when that run's Z actually reached the threshold.
//!
//! Per forecast made at `at`, with `T` the time from `at` to the first
//! sample of Z at or above the threshold (unobserved if the run ends
//! first):
//! - its [p10, p90] interval holds `T` or not, judged when `T` is observed
//!   or the run goes on past `at + p90` (a censored passage beyond the
//!   interval is outside it); forecasts without an ETA p90 are not judged;
//!   the same per lead time (the median ETA's band, [`LEAD_BANDS`]);
//! - `T <= p50` (the median's share), judged likewise;
//! - the coarse probability integral transform the three published
//!   quantiles allow: which of `T < p10`, `p10 <= T <= p50`, `p50 < T <= p90`
//!   and `T > p90` held, judged as the interval (a calibrated forecast puts
//!   10 / 40 / 40 / 10 % there);
//! - for each lead `H` of [`LEADS`], the Brier score of P(within H) and
//!   that of the naive forecast (1 if distance / drift <= H with a positive
//!   drift estimate, else 0), judged when `T <= H` is known, and its
//!   reliability: the same forecasts binned by P(within H) in tenths, each
//!   bin's mean forecast against the share of its passages within H.
//!
//! Forecasts made with Z at or above the threshold are not counted (they
//! say "now").

use serde::Serialize;
use swarm_station::forecast::{Forecaster, LEADS};

/// The shares of passages a calibrated forecast puts below p10, in
/// [p10, p50], in (p50, p90] and beyond p90.
pub const PIT_EXPECTED: [f64; 4] = [0.1, 0.4, 0.4, 0.1];

/// Bins of P(within H) the reliability is split into (tenths).
pub const RELIABILITY_BINS: usize = 10;

/// The bands of the median ETA that coverage is split by (s).
pub const LEAD_BANDS: [(f64, f64); 4] = [(0.0, 2.0), (2.0, 5.0), (5.0, 10.0), (10.0, 60.0)];

/// What the forecasts along one or more runs scored.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ForecastTally {
    /// Forecasts made below the threshold.
    pub forecasts: u64,
    /// Intervals judged and those holding the passage, per [`LEAD_BANDS`]
    /// band.
    pub interval: [(u64, u64); 4],
    /// Medians judged, and passages at or before them.
    pub median: (u64, u64),
    /// Passages below p10, in [p10, p50], in (p50, p90] and beyond p90,
    /// over the judged intervals ([`PIT_EXPECTED`]).
    pub pit: [u64; 4],
    /// Per [`LEADS`] entry: judged, sum of squared errors, and the naive
    /// forecast's.
    pub brier: [(u64, f64, f64); 2],
    /// Per [`LEADS`] entry and [`RELIABILITY_BINS`] bin of P(within H):
    /// judged, sum of P, passages within H.
    pub reliability: [[(u64, f64, u64); RELIABILITY_BINS]; 2],
}

impl Default for ForecastTally {
    fn default() -> Self {
        Self {
            forecasts: 0,
            interval: [(0, 0); 4],
            median: (0, 0),
            pit: [0; 4],
            brier: [(0, 0.0, 0.0); 2],
            reliability: [[(0, 0.0, 0); RELIABILITY_BINS]; 2],
        }
    }
}

impl ForecastTally {
    /// The tally of the forecasts along one run's Z, `(t, z)` per sample,
    /// against `threshold`.
    pub fn of_run(z: &[(f64, f64)], threshold: f64) -> Self {
        let mut tally = Self::default();
        let Some(&(end, _)) = z.last() else { return tally };
        // The first sample at or above the threshold from each index on.
        let mut next_passage = vec![f64::INFINITY; z.len() + 1];
        for (i, &(t, value)) in z.iter().enumerate().rev() {
            next_passage[i] = if value >= threshold { t } else { next_passage[i + 1] };
        }
        let mut forecaster = Forecaster::default();
        for (i, &(t, value)) in z.iter().enumerate() {
            let Some(f) = forecaster.sample(t, value, threshold) else { continue };
            if value >= threshold {
                continue;
            }
            tally.forecasts += 1;
            let passage = next_passage[i + 1] - t;
            // Whether T <= x is known, and if so its answer.
            let by = |x: f64| (passage.is_finite() || t + x <= end).then_some(passage <= x);
            let [p10, p50, p90] = f.eta;
            if let Some(within_p90) = by(p90).filter(|_| !p90.is_nan()) {
                let band = LEAD_BANDS.iter().position(|&(lo, hi)| (lo..hi).contains(&p50));
                let slot = &mut tally.interval[band.unwrap_or(LEAD_BANDS.len() - 1)];
                slot.0 += 1;
                slot.1 += u64::from(within_p90 && passage >= p10);
                let pit = match (within_p90, passage) {
                    (false, _) => 3,
                    (true, t) if t < p10 => 0,
                    (true, t) if t <= p50 => 1,
                    (true, _) => 2,
                };
                tally.pit[pit] += 1;
            }
            if let Some(within) = by(p50).filter(|_| !p50.is_nan()) {
                tally.median.0 += 1;
                tally.median.1 += u64::from(within);
            }
            let drift = forecaster.trend().drift();
            for (k, (&lead, &p)) in LEADS.iter().zip(&f.p_within).enumerate() {
                let Some(within) = by(lead) else { continue };
                let outcome = f64::from(u8::from(within));
                let naive = f64::from(u8::from(drift > 0.0 && (threshold - value) / drift <= lead));
                let slot = &mut tally.brier[k];
                slot.0 += 1;
                slot.1 += (p - outcome).powi(2);
                slot.2 += (naive - outcome).powi(2);
                let bin = &mut tally.reliability[k][reliability_bin(p)];
                *bin = (bin.0 + 1, bin.1 + p, bin.2 + u64::from(within));
            }
        }
        tally
    }

    /// Adds `other`'s counts.
    pub fn add(&mut self, other: &Self) {
        self.forecasts += other.forecasts;
        for (a, b) in self.interval.iter_mut().zip(&other.interval) {
            *a = (a.0 + b.0, a.1 + b.1);
        }
        self.median = (self.median.0 + other.median.0, self.median.1 + other.median.1);
        for (a, b) in self.pit.iter_mut().zip(&other.pit) {
            *a += b;
        }
        for (a, b) in self.brier.iter_mut().zip(&other.brier) {
            *a = (a.0 + b.0, a.1 + b.1, a.2 + b.2);
        }
        for (a, b) in self.reliability.iter_mut().flatten().zip(other.reliability.iter().flatten())
        {
            *a = (a.0 + b.0, a.1 + b.1, a.2 + b.2);
        }
    }
}

/// The reliability bin of a probability: tenths, 1 in the last.
fn reliability_bin(p: f64) -> usize {
    // A NaN casts to 0: the first bin, never out of range.
    ((p * RELIABILITY_BINS as f64) as usize).min(RELIABILITY_BINS - 1)
}

/// One bin of a reliability diagram.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ReliabilityBin {
    /// The bin's lower bound of P(within H).
    pub p_from: f64,
    /// Forecasts judged in the bin.
    pub judged: u64,
    /// Their mean P(within H).
    pub mean_forecast: Option<f64>,
    /// The share of them whose passage came within H.
    pub observed: Option<f64>,
}

/// The reliability diagram of P(within H) at one lead.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reliability {
    /// The lead H (s).
    pub lead_s: f64,
    /// [`RELIABILITY_BINS`] bins, lowest first.
    pub bins: Vec<ReliabilityBin>,
}

/// A share with its 99 % binomial interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Share {
    /// Judged.
    pub judged: u64,
    /// The share that held (`None` when nothing was judged).
    pub share: Option<f64>,
    /// 99 % interval of a binomial share around the target with `judged`
    /// trials.
    pub target_ci99: Option<[f64; 2]>,
}

impl Share {
    fn of((judged, held): (u64, u64), target: f64) -> Self {
        let half = 2.576 * (target * (1.0 - target) / judged as f64).sqrt();
        Self {
            judged,
            share: (judged > 0).then(|| held as f64 / judged as f64),
            target_ci99: (judged > 0).then_some([target - half, target + half]),
        }
    }
}

/// The Brier score of P(within H) beside the naive forecast's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Brier {
    /// The lead H (s).
    pub lead_s: f64,
    /// Forecasts judged.
    pub judged: u64,
    /// Mean squared error of P(within H).
    pub brier: Option<f64>,
    /// The same for the naive forecast (distance / drift <= H).
    pub naive_brier: Option<f64>,
    /// `1 - brier / naive_brier`: above 0, better than the naive one.
    pub skill: Option<f64>,
}

/// The calibration of one condition, in `eval.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ForecastCalibration {
    /// Which runs: `decision noise S, calm|windy`.
    pub condition: String,
    /// Forecasts made below the threshold.
    pub forecasts: u64,
    /// [p10, p90] coverage (target 80 %).
    pub coverage: Share,
    /// The same per median-ETA band, [`LEAD_BANDS`] order.
    pub coverage_by_lead: Vec<Share>,
    /// Passages at or before the median ETA (target 50 %).
    pub below_median: Share,
    /// The coarse PIT histogram: shares of the judged passages below p10,
    /// in [p10, p50], in (p50, p90] and beyond p90, each against
    /// [`PIT_EXPECTED`].
    pub pit: Vec<Share>,
    /// Per [`LEADS`] entry.
    pub brier: Vec<Brier>,
    /// Per [`LEADS`] entry.
    pub reliability: Vec<Reliability>,
}

impl ForecastCalibration {
    /// The calibration of `tally` under `condition`.
    pub fn of(condition: String, tally: &ForecastTally) -> Self {
        let total = tally.interval.iter().fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
        let mean = |sum: f64, n: u64| (n > 0).then(|| sum / n as f64);
        Self {
            condition,
            forecasts: tally.forecasts,
            coverage: Share::of(total, 0.8),
            coverage_by_lead: tally.interval.iter().map(|&slot| Share::of(slot, 0.8)).collect(),
            below_median: Share::of(tally.median, 0.5),
            pit: tally
                .pit
                .iter()
                .zip(PIT_EXPECTED)
                .map(|(&n, expected)| Share::of((total.0, n), expected))
                .collect(),
            brier: LEADS
                .iter()
                .zip(&tally.brier)
                .map(|(&lead_s, &(judged, sum, naive))| {
                    let (brier, naive_brier) = (mean(sum, judged), mean(naive, judged));
                    Brier {
                        lead_s,
                        judged,
                        brier,
                        naive_brier,
                        skill: brier
                            .zip(naive_brier)
                            .filter(|(_, n)| *n > 0.0)
                            .map(|(b, n)| 1.0 - b / n),
                    }
                })
                .collect(),
            reliability: LEADS
                .iter()
                .zip(&tally.reliability)
                .map(|(&lead_s, bins)| Reliability {
                    lead_s,
                    bins: bins
                        .iter()
                        .enumerate()
                        .map(|(i, &(judged, sum, hits))| ReliabilityBin {
                            p_from: i as f64 / RELIABILITY_BINS as f64,
                            judged,
                            mean_forecast: mean(sum, judged),
                            observed: mean(hits as f64, judged),
                        })
                        .collect(),
                })
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn forecasts_are_judged_against_the_run_and_a_censored_passage_is_outside() {
        // Z climbing at 0.5 m/s to a threshold of 4 m, reached at 8 s: every
        // forecast from 1 s on is judged, and P(within H), certain with no
        // diffusion, is right but for the forecasts right at H before 8 s.
        let climb: Vec<(f64, f64)> =
            (0..1000).map(|k| (k as f64 * 0.01, 0.5 * k as f64 * 0.01)).collect();
        let t = ForecastTally::of_run(&climb, 4.0);
        assert!(t.forecasts >= 60, "{t:?}");
        assert_eq!(t.interval.iter().map(|s| s.0).sum::<u64>(), t.forecasts, "{t:?}");
        assert_eq!((t.brier[0].0, t.brier[1].0), (t.forecasts, t.forecasts));
        assert!(t.brier[0].1 <= 1.0 && t.brier[1].1 <= 1.0, "{t:?}");
        // The same climb stopping at 5 s (Z 2.5 m) for 20 s: the forecasts
        // before the stop said about 8 s and the run shows no passage by
        // then, so they are judged and every one misses.
        let stop: Vec<(f64, f64)> =
            (0..2500).map(|k| (k as f64 * 0.01, 0.5 * (k as f64 * 0.01).min(5.0))).collect();
        let s = ForecastTally::of_run(&stop, 4.0);
        let judged: u64 = s.interval.iter().map(|b| b.0).sum();
        assert!(judged >= 35, "{s:?}");
        assert_eq!(s.interval.iter().map(|b| b.1).sum::<u64>(), 0, "{s:?}");
        assert_eq!(s.median, (s.median.0, 0), "{s:?}");
        // Each judged interval's passage is in exactly one PIT bin; the
        // climb's passages are all inside or beyond the band, the stop's
        // all beyond it.
        assert_eq!(t.pit.iter().sum::<u64>(), t.interval.iter().map(|b| b.0).sum::<u64>());
        assert_eq!(s.pit, [0, 0, 0, judged], "{s:?}");
        // Flat Z: no ETA, so no interval is judged; P(within H) is 0 and
        // nothing passes, a perfect Brier score, and the naive one agrees.
        let flat: Vec<(f64, f64)> = (0..3000).map(|k| (k as f64 * 0.01, 1.0)).collect();
        let f = ForecastTally::of_run(&flat, 4.0);
        assert_eq!(f.interval.iter().map(|b| b.0).sum::<u64>(), 0, "{f:?}");
        assert!(f.brier[0].0 > 0 && f.brier[0].1 == 0.0 && f.brier[0].2 == 0.0, "{f:?}");
        let mut both = s;
        both.add(&f);
        assert_eq!(both.forecasts, s.forecasts + f.forecasts);
        let c = ForecastCalibration::of("stop and flat".into(), &both);
        assert_eq!((c.coverage.judged, c.coverage.share), (judged, Some(0.0)));
        assert_eq!(c.pit[3].share, Some(1.0));
        assert_eq!(c.brier.len(), 2);
        // Every Brier-judged forecast is in one reliability bin; flat Z's
        // P = 0 forecasts are in the first, with no passage.
        for (k, bins) in both.reliability.iter().enumerate() {
            assert_eq!(bins.iter().map(|b| b.0).sum::<u64>(), both.brier[k].0);
        }
        assert!(f.reliability[0][0].0 == f.brier[0].0 && f.reliability[0][0].2 == 0, "{f:?}");
        let r = &c.reliability[0];
        assert_eq!((r.bins.len(), r.bins[9].p_from), (RELIABILITY_BINS, 0.9));
        assert_eq!(reliability_bin(1.0), 9);
        assert_eq!(reliability_bin(f64::NAN), 0);
    }
}
