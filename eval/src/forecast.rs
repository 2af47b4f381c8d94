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
//!
//! **Intervals.** Every share (coverage, per lead band, below the median,
//! each PIT bin, each reliability bin's observed share) has two: the 99 %
//! binomial interval around its target (`target_ci99`), which treats every
//! forecast as an independent trial, and the 95 % percentile bootstrap of
//! the share resampling whole *trials* (`ci95`, a cluster bootstrap: a
//! trial's forecasts are drawn together). The forecasts along one run are
//! made every step about one and the same passage, so they are strongly
//! autocorrelated and the binomial interval is far too narrow to say whether
//! a share is off its target; the cluster interval is the one to read. It
//! is seeded by the study seed and the condition, so deterministic.

use serde::Serialize;
use swarm_station::forecast::{Forecaster, LEADS};

use crate::inference::bootstrap_ci95;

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
    /// Its 95 % bootstrap interval resampling trials.
    pub observed_ci95: Option<[f64; 2]>,
}

/// The reliability diagram of P(within H) at one lead.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Reliability {
    /// The lead H (s).
    pub lead_s: f64,
    /// [`RELIABILITY_BINS`] bins, lowest first.
    pub bins: Vec<ReliabilityBin>,
}

/// A share with its intervals (module docs: read `ci95`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Share {
    /// Judged.
    pub judged: u64,
    /// The share that held (`None` when nothing was judged).
    pub share: Option<f64>,
    /// 99 % interval of a binomial share around the target with `judged`
    /// independent trials: too narrow for autocorrelated forecasts.
    pub target_ci99: Option<[f64; 2]>,
    /// 95 % percentile-bootstrap interval of the share resampling trials.
    pub ci95: Option<[f64; 2]>,
}

/// `held / judged` over `slots`, one `(judged, held)` per trial.
fn pooled(slots: &[(u64, u64)]) -> Option<f64> {
    let (judged, held) = slots.iter().fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1));
    (judged > 0).then(|| held as f64 / judged as f64)
}

impl Share {
    /// The share of `slots` (one `(judged, held)` per trial) against
    /// `target`, its bootstrap drawn from `seed`.
    fn of(slots: &[(u64, u64)], target: f64, seed: u64) -> Self {
        let judged: u64 = slots.iter().map(|s| s.0).sum();
        let half = 2.576 * (target * (1.0 - target) / judged as f64).sqrt();
        Self {
            judged,
            share: pooled(slots),
            target_ci99: (judged > 0).then_some([target - half, target + half]),
            ci95: bootstrap_ci95(slots, seed, pooled),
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

/// The judged intervals of `t` and those holding the passage, over every band.
fn intervals(t: &ForecastTally) -> (u64, u64) {
    t.interval.iter().fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
}

impl ForecastCalibration {
    /// The calibration under `condition` of `tallies`, one per trial; the
    /// bootstrap intervals are drawn from `seed`.
    pub fn of(condition: String, tallies: &[ForecastTally], seed: u64) -> Self {
        let mut tally = ForecastTally::default();
        tallies.iter().for_each(|t| tally.add(t));
        let slots = |f: &dyn Fn(&ForecastTally) -> (u64, u64)| -> Vec<(u64, u64)> {
            tallies.iter().map(f).collect()
        };
        // One bootstrap stream per share.
        let stream = |k: usize| seed ^ ((k as u64) << 40);
        let mean = |sum: f64, n: u64| (n > 0).then(|| sum / n as f64);
        let bands = LEAD_BANDS.len();
        Self {
            condition,
            forecasts: tally.forecasts,
            coverage: Share::of(&slots(&intervals), 0.8, stream(0)),
            coverage_by_lead: (0..bands)
                .map(|b| Share::of(&slots(&|t| t.interval[b]), 0.8, stream(1 + b)))
                .collect(),
            below_median: Share::of(&slots(&|t| t.median), 0.5, stream(1 + bands)),
            pit: PIT_EXPECTED
                .iter()
                .enumerate()
                .map(|(b, &expected)| {
                    let pit = slots(&|t| (intervals(t).0, t.pit[b]));
                    Share::of(&pit, expected, stream(2 + bands + b))
                })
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
                .enumerate()
                .map(|(k, (&lead_s, bins))| Reliability {
                    lead_s,
                    bins: bins
                        .iter()
                        .enumerate()
                        .map(|(i, &(judged, sum, hits))| {
                            let bin = slots(&|t| (t.reliability[k][i].0, t.reliability[k][i].2));
                            let slot = 2 + bands + PIT_EXPECTED.len() + k * RELIABILITY_BINS + i;
                            ReliabilityBin {
                                p_from: i as f64 / RELIABILITY_BINS as f64,
                                judged,
                                mean_forecast: mean(sum, judged),
                                observed: mean(hits as f64, judged),
                                observed_ci95: bootstrap_ci95(&bin, stream(slot), pooled),
                            }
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
        let c = ForecastCalibration::of("stop and flat".into(), &[s, f], 1);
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

    /// One trial of 100 judged forecasts, `held` of them holding their
    /// passage (in the coverage, the PIT and the 0.8-0.9 reliability bin).
    fn trial(held: u64) -> ForecastTally {
        let mut t = ForecastTally { forecasts: 100, ..ForecastTally::default() };
        t.interval[1] = (100, held);
        t.pit = [0, held / 2, held - held / 2, 100 - held];
        t.reliability[0][8] = (100, 85.0, held);
        t
    }

    fn width(ci: Option<[f64; 2]>) -> f64 {
        let [lo, hi] = ci.expect("an interval");
        hi - lo
    }

    /// Trials whose forecasts all hold or all miss together (perfectly
    /// correlated within a trial) carry the information of 40 draws, not
    /// 4,000: the trial bootstrap is many times wider than the binomial
    /// interval, holds the share, narrows with more trials and is
    /// deterministic; trials that agree with each other give a narrow one.
    #[test]
    fn the_trial_bootstrap_is_wider_than_the_binomial_on_correlated_trials() {
        let correlated: Vec<ForecastTally> =
            (0..40).map(|i| trial(if i % 5 == 0 { 0 } else { 100 })).collect();
        let c = ForecastCalibration::of("correlated".into(), &correlated, 3);
        assert_eq!((c.coverage.judged, c.coverage.share), (4000, Some(0.8)));
        let [lo, hi] = c.coverage.ci95.unwrap();
        assert!(lo < 0.8 && 0.8 < hi, "{lo} {hi}");
        let binomial = width(c.coverage.target_ci99);
        assert!(width(c.coverage.ci95) > 4.0 * binomial, "{:?} vs {binomial}", c.coverage.ci95);
        let bin = c.reliability[0].bins[8];
        assert_eq!(bin.observed, Some(0.8));
        assert!(width(bin.observed_ci95) > 4.0 * binomial, "{bin:?}");
        assert!(width(c.pit[3].ci95) > 4.0 * width(c.pit[3].target_ci99), "{:?}", c.pit[3]);
        assert_eq!(c, ForecastCalibration::of("correlated".into(), &correlated, 3), "seeded");

        let many: Vec<ForecastTally> =
            (0..400).map(|i| trial(if i % 5 == 0 { 0 } else { 100 })).collect();
        let m = ForecastCalibration::of("many".into(), &many, 3);
        assert!(width(m.coverage.ci95) < 0.5 * width(c.coverage.ci95), "{:?}", m.coverage);

        let agreeing: Vec<ForecastTally> = (0..40).map(|_| trial(80)).collect();
        let a = ForecastCalibration::of("agreeing".into(), &agreeing, 3);
        assert_eq!(a.coverage.target_ci99, c.coverage.target_ci99);
        assert!(width(a.coverage.ci95) < 1e-12, "{:?}", a.coverage);
        // Nothing judged: no share and no interval.
        let empty = ForecastCalibration::of("empty".into(), &[ForecastTally::default()], 3);
        assert_eq!((empty.coverage.share, empty.coverage.ci95), (None, None));
    }
}
