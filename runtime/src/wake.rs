//! Predictive wake: when the next sample of a periodic sender is due, so a
//! receiver can stop sleeping shortly before it and spin until it comes.
//!
//! Waking a sleeping receiver across cores costs tens of microseconds
//! (README, Performance); a receiver already spinning sees a sample within a
//! microsecond. Spinning all the time burns a core. A robot publishes once
//! per control period at a fixed phase (its tick), so a receiver that knows
//! the period and phase can sleep until just before the next sample and
//! spin only a short window around it. [`Predictor`] learns both from the
//! instants samples were sent or arrived; it reads no clock (every instant
//! is passed in), so it is tested without a bus.
//!
//! What it guarantees:
//!
//! * **Learned, not configured.** The period is the first gap between two
//!   samples, then a running mean of the gaps divided by how many periods
//!   they span (the gap rounded to whole periods), so a missed or lost
//!   sample does not double it; an outlier moves the estimate no further
//!   than the edge of the current window. A sample more than a quarter
//!   period off where the phase puts it is ignored; at [`RELEARN`] of the
//!   last 8 (a restarted sender, another rate, a first gap that spanned a
//!   lost sample) period and phase are learned afresh.
//! * **A window from the measured spread.** The window of an expected
//!   sample spans the spread of the last [`SPREAD`] prediction errors (the
//!   second smallest to the second largest), widened by [`MARGIN_NS`] on
//!   each side; the sample is expected at their median (wake-up jitter is
//!   one-sided: the mean sits late of where most samples come), and at most [`SPIN_PERMILLE`] of the period wide; no
//!   window is offered before [`LEARNING`] errors were seen. How early the
//!   receiver must wake to be spinning at the window's start is its
//!   timer's measured lateness ([`Lateness`]: the median, at most the same
//!   budget).
//! * **Silence costs nothing.** A window that closed without its sample is
//!   skipped for the next one, and after [`MAX_SKIPPED`] skipped windows
//!   none is offered until the sender is heard again: a finished or lost
//!   robot is left to the event path.
//!
//! Why these choices: the mean of the gaps, not a fit over all samples,
//! because a sender's period is fixed and its noise is its wake-up jitter,
//! which a running mean averages away in a few samples at no cost per
//! sample; quantiles of recent errors, not a standard deviation, because
//! wake-up jitter is one-sided and heavy-tailed (a sender is late, rarely
//! early); the second-extreme values of 32, not the extremes, so one stall
//! does not widen every window after it for 32 samples.

/// Prediction errors kept per sender.
pub const SPREAD: usize = 32;
/// Prediction errors seen before a window is offered.
pub const LEARNING: usize = 4;
/// Added to each side of a window (ns): the transit from send stamp to
/// receipt and the receiver's own clock reads.
pub const MARGIN_NS: i64 = 5_000;
/// Samples of the last 8 off the grid (more than a quarter period from
/// where the phase puts them) at which period and phase are learned afresh.
pub const RELEARN: u32 = 3;
/// The most a window may last, in thousandths of the period: 15 is 150 µs
/// at 100 Hz, 75 µs at a 5 ms period. A sender whose jitter is wider gets
/// this much around its expected instant, and its late samples come by
/// the event: the spin's cost is bounded whatever the machine's load.
pub const SPIN_PERMILLE: u64 = 15;
/// Windows skipped without a sample before the predictor goes quiet.
pub const MAX_SKIPPED: u64 = 3;

/// The last [`SPREAD`] values of a signed quantity (ns) and their spread.
#[derive(Debug, Clone)]
pub struct Spread {
    values: [i64; SPREAD],
    len: usize,
    next: usize,
}

impl Default for Spread {
    fn default() -> Self {
        Self { values: [0; SPREAD], len: 0, next: 0 }
    }
}

impl Spread {
    /// Keeps `v`, forgetting the oldest beyond [`SPREAD`].
    pub fn push(&mut self, v: i64) {
        self.values[self.next] = v;
        self.next = (self.next + 1) % SPREAD;
        self.len = (self.len + 1).min(SPREAD);
    }

    /// How many values are kept.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether none is kept.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Forgets every value.
    pub fn clear(&mut self) {
        self.len = 0;
        self.next = 0;
    }

    /// The value at quantile `q` (0 to 1, nearest rank below) of those
    /// kept; `None` when empty.
    pub fn quantile(&self, q: f64) -> Option<i64> {
        let mut sorted = self.values;
        let kept = &mut sorted[..self.len];
        kept.sort_unstable();
        let last = kept.len().checked_sub(1)?;
        Some(kept[((last as f64) * q.clamp(0.0, 1.0)) as usize])
    }

    /// (second smallest, second largest) of the values kept (the only one
    /// twice when there is one); `None` when empty.
    pub fn range(&self) -> Option<(i64, i64)> {
        let mut sorted = self.values;
        let kept = &mut sorted[..self.len];
        kept.sort_unstable();
        let n = kept.len();
        match n {
            0 => None,
            1 | 2 => Some((kept[0], kept[n - 1])),
            _ => Some((kept[1], kept[n - 2])),
        }
    }
}

/// Where the next sample of a sender is expected (wall ns).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Start spinning here.
    pub open_ns: u64,
    /// The predicted instant (the errors' median); a clipped window keeps
    /// the part around it.
    pub expected_ns: u64,
    /// Give up here and fall back to the event.
    pub close_ns: u64,
}

impl Window {
    /// Its width (ns).
    pub fn width_ns(&self) -> u64 {
        self.close_ns - self.open_ns
    }

    /// At most `max_ns` wide: both sides of the expected instant shrunk in
    /// proportion.
    pub fn clipped(self, max_ns: u64) -> Window {
        let width = self.width_ns();
        if width <= max_ns {
            return self;
        }
        let before = self.expected_ns - self.open_ns;
        let keep_before = (u128::from(before) * u128::from(max_ns) / u128::from(width)) as u64;
        Window {
            open_ns: self.expected_ns - keep_before,
            expected_ns: self.expected_ns,
            close_ns: self.expected_ns + (max_ns - keep_before),
        }
    }
}

/// How late a receiver's timed sleeps end (ns), and so how early it must
/// ask to be woken for a window: the median of the last [`SPREAD`], at most
/// the spin budget (a loaded machine's scheduling delays of milliseconds
/// would otherwise turn every window into a spin of milliseconds).
#[derive(Debug, Clone, Default)]
pub struct Lateness(Spread);

impl Lateness {
    /// One sleep that was to end at `target_ns` ended at `woke_ns`.
    pub fn woke(&mut self, target_ns: u64, woke_ns: u64) {
        self.0.push(woke_ns as i64 - target_ns as i64);
    }

    /// How early to wake for a window of a sender of `predictor` (ns).
    pub fn lead_ns(&self, predictor: &Predictor) -> u64 {
        let median = self.0.quantile(0.5).map_or(0, |v| v.max(0) as u64);
        median.min(predictor.spin_budget_ns())
    }
}

/// The period and phase of one periodic sender (see the module docs).
#[derive(Debug, Clone, Default)]
pub struct Predictor {
    /// Learned period (ns); 0 before the second sample.
    period_ns: u64,
    /// Where the phase puts the last sample heard (ns).
    phase_ns: Option<u64>,
    errors: Spread,
    /// The last 8 samples, newest in bit 0: 1 for one off the grid.
    off_grid: u8,
}

impl Predictor {
    /// A predictor that has heard nothing.
    pub fn new() -> Self {
        Self::default()
    }

    /// The learned period (ns), if any.
    pub fn period_ns(&self) -> Option<u64> {
        (self.period_ns > 0).then_some(self.period_ns)
    }

    /// The most a window of this sender lasts ([`SPIN_PERMILLE`] of its
    /// period; 0 before one is learned).
    pub fn spin_budget_ns(&self) -> u64 {
        self.period_ns * SPIN_PERMILLE / 1000
    }

    /// Learns from a sample sent (or arrived) at `at_ns`; samples must come
    /// in order, and one not after the last is ignored.
    pub fn observe(&mut self, at_ns: u64) {
        let Some(phase) = self.phase_ns else {
            self.relearn(at_ns);
            return;
        };
        if at_ns <= phase {
            return;
        }
        let gap = at_ns - phase;
        if self.period_ns == 0 {
            self.period_ns = gap;
            self.phase_ns = Some(at_ns);
            return;
        }
        let periods = (gap + self.period_ns / 2) / self.period_ns;
        let expected = phase + periods * self.period_ns;
        let error = at_ns as i64 - expected as i64;
        let off = periods == 0 || error.unsigned_abs() * 4 > self.period_ns;
        // The last 8 samples, one bit each: off the grid or not.
        self.off_grid = (self.off_grid << 1) | u8::from(off);
        if off {
            // An outlier, or with RELEARN of the last 8 a new phase or
            // period (a restarted sender, another rate, a first gap that
            // spanned a lost sample).
            if self.off_grid.count_ones() >= RELEARN {
                self.relearn(at_ns);
            }
            return;
        }
        // An outlier (a stall) moves the estimate no further than the
        // edge of the current window.
        let step = match self.errors.range() {
            Some((lo, hi)) if self.errors.len() >= LEARNING => {
                error.clamp(lo.min(0) - MARGIN_NS, hi.max(0) + MARGIN_NS)
            }
            _ => error,
        };
        self.errors.push(error);
        // Running means of the period and the phase: weight 1/2 while the
        // spread fills (a first period from one gap is rough), then 1/8;
        // the window is placed by the errors' quantiles against them.
        let gain = if self.errors.len() < SPREAD { 2 } else { 8 };
        let per_period = step / periods as i64;
        self.period_ns = (self.period_ns as i64 + per_period / gain) as u64;
        self.phase_ns = Some((expected as i64 + step / gain) as u64);
    }

    /// Everything is learned afresh from `at_ns` on.
    fn relearn(&mut self, at_ns: u64) {
        self.phase_ns = Some(at_ns);
        self.period_ns = 0;
        self.off_grid = 0;
        self.errors.clear();
    }

    /// The first window that has not closed at `now_ns`, if one is known:
    /// after [`LEARNING`] samples, and while at most [`MAX_SKIPPED`]
    /// windows passed since the sender was last heard.
    pub fn next_window(&self, now_ns: u64) -> Option<Window> {
        let phase = self.phase_ns?;
        let period = self.period_ns()?;
        if self.errors.len() < LEARNING {
            return None;
        }
        let (lo, hi) = self.errors.range()?;
        let median = self.errors.quantile(0.5)?;
        let before = lo.min(median).min(0).unsigned_abs() + MARGIN_NS as u64;
        let after = hi.max(median).max(0) as u64 + MARGIN_NS as u64;
        let window = |k: u64| {
            let grid = phase + k * period;
            Window {
                open_ns: grid.saturating_sub(before),
                expected_ns: grid.saturating_add_signed(median),
                close_ns: grid + after,
            }
            .clipped(self.spin_budget_ns())
        };
        // The first k >= 1 whose unclipped window has not closed; its
        // clipped one may have.
        let k = match now_ns.checked_sub(phase + after) {
            None => 1,
            Some(past) => (past / period + 1).max(1),
        };
        let k = if window(k).close_ns <= now_ns { k + 1 } else { k };
        (k <= MAX_SKIPPED + 1).then(|| window(k))
    }
}

/// What a receiver in predictive mode counts.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WakeCounts {
    /// Samples taken.
    pub samples: u64,
    /// Of them, taken while spinning in their window.
    pub hits: u64,
    /// Windows that closed without their sample (the event took it).
    pub misses: u64,
    /// Windows spun in.
    pub windows: u64,
    /// Their widths, summed (ns).
    pub window_ns: u64,
}

impl WakeCounts {
    /// Hits per sample taken; `None` before the first.
    pub fn hit_rate(&self) -> Option<f64> {
        (self.samples > 0).then(|| self.hits as f64 / self.samples as f64)
    }

    /// The mean width of the windows spun in (µs); `None` before the first.
    pub fn mean_window_us(&self) -> Option<f64> {
        (self.windows > 0).then(|| self.window_ns as f64 / self.windows as f64 / 1000.0)
    }

    /// One window spun in, of `width_ns`.
    pub fn spun(&mut self, width_ns: u64) {
        self.windows += 1;
        self.window_ns += width_ns;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    /// A sender of period 10 ms from 1 s, with jitter `j(k)` ns on sample k.
    fn feed(p: &mut Predictor, ks: impl Iterator<Item = u64>, j: impl Fn(u64) -> u64) {
        for k in ks {
            p.observe(1_000 * MS + k * 10 * MS + j(k));
        }
    }

    #[test]
    fn learns_the_period_and_phase_and_offers_a_window_only_after_learning() {
        let mut p = Predictor::new();
        assert_eq!(p.next_window(0), None);
        feed(&mut p, 0..4, |k| (k % 3) * 20_000);
        assert_eq!(p.next_window(0), None, "3 errors are not enough");
        feed(&mut p, 4..40, |k| (k % 3) * 20_000);
        let period = p.period_ns().unwrap();
        assert!(period.abs_diff(10 * MS) < 10_000, "period {period}");
        let last = 1_000 * MS + 39 * 10 * MS;
        let w = p.next_window(last + MS).unwrap();
        let due = last + 10 * MS;
        assert!(w.expected_ns.abs_diff(due) < 30_000, "{w:?} against {due}");
        // Jitter 0..40 µs late: the window covers it, plus the margins.
        assert!(w.open_ns <= due && w.close_ns >= due + 40_000, "{w:?}");
        assert!(w.width_ns() < 120_000, "{w:?}");
    }

    #[test]
    fn a_missed_sample_neither_doubles_the_period_nor_breaks_the_phase() {
        let mut p = Predictor::new();
        feed(&mut p, (0..30).filter(|k| *k != 12 && *k != 20 && *k != 21), |_| 0);
        assert_eq!(p.period_ns(), Some(10 * MS));
        let w = p.next_window(1_000 * MS + 29 * 10 * MS).unwrap();
        assert_eq!(w.expected_ns, 1_000 * MS + 30 * 10 * MS);
        assert_eq!(w.width_ns(), 2 * MARGIN_NS as u64, "no jitter: the margins only");
    }

    #[test]
    fn windows_that_pass_are_skipped_and_a_silent_sender_gets_none() {
        let mut p = Predictor::new();
        feed(&mut p, 0..10, |_| 0);
        let last = 1_000 * MS + 9 * 10 * MS;
        let first = p.next_window(last).unwrap();
        assert_eq!(first.expected_ns, last + 10 * MS);
        let after = p.next_window(first.close_ns).unwrap();
        assert_eq!(after.expected_ns, last + 20 * MS, "the closed window is skipped");
        assert!(p.next_window(last + 40 * MS).is_some());
        assert_eq!(p.next_window(last + 50 * MS), None, "silent for 4 windows: quiet");
        p.observe(last + 60 * MS);
        assert_eq!(p.next_window(last + 60 * MS).unwrap().expected_ns, last + 70 * MS);
    }

    #[test]
    fn a_restarted_sender_or_a_shorter_period_is_learned_afresh() {
        let mut p = Predictor::new();
        feed(&mut p, 0..10, |_| 0);
        // Shifted by 4 ms (a restart): one sample off the grid is ignored,
        // three in a row and everything is learned afresh.
        feed(&mut p, 10..11, |_| 4 * MS);
        assert!(p.next_window(0).is_some());
        feed(&mut p, 11..13, |_| 4 * MS);
        assert_eq!(p.next_window(0), None);
        feed(&mut p, 13..20, |_| 4 * MS);
        let w = p.next_window(1_000 * MS + 19 * 10 * MS + 4 * MS).unwrap();
        assert_eq!(w.expected_ns, 1_000 * MS + 20 * 10 * MS + 4 * MS);
        // Every 5 ms from now on; a first gap over a lost sample (10 ms) is
        // corrected as well.
        let start = w.expected_ns;
        for k in (0..12).filter(|k| *k != 1) {
            p.observe(start + k * 5 * MS);
        }
        assert_eq!(p.period_ns(), Some(5 * MS));
    }

    #[test]
    fn a_stall_widens_no_window_and_old_samples_are_ignored() {
        let mut p = Predictor::new();
        feed(&mut p, 0..20, |k| if k == 15 { 2 * MS } else { 0 });
        let w = p.next_window(1_000 * MS + 19 * 10 * MS).unwrap();
        assert!(w.width_ns() < 3 * MARGIN_NS as u64, "{w:?}");
        p.observe(0);
        assert_eq!(p.next_window(1_000 * MS + 19 * 10 * MS), Some(w));
    }

    #[test]
    fn a_wide_jitter_is_clipped_to_the_spin_budget_and_so_is_the_lead() {
        let mut p = Predictor::new();
        // 0 to 2 ms late at a 10 ms period: far wider than 1.5 % of it.
        feed(&mut p, 0..40, |k| (k * 7 % 5) * 500_000);
        let w = p.next_window(1_000 * MS + 39 * 10 * MS).unwrap();
        let budget = p.spin_budget_ns();
        assert!(budget.abs_diff(150_000) < 2_000, "{budget}");
        assert!(w.width_ns() <= budget && w.width_ns() + 10 >= budget, "{w:?}");
        assert!(w.open_ns <= w.expected_ns && w.expected_ns <= w.close_ns, "{w:?}");
        let mut late = Lateness::default();
        assert_eq!(late.lead_ns(&p), 0);
        for (k, v) in [40_000, 60_000, 50_000, 9_000_000, 8_000_000].into_iter().enumerate() {
            late.woke(k as u64 * MS, k as u64 * MS + v);
        }
        assert_eq!(late.lead_ns(&p), 60_000, "the median, not the stalls");
        for k in 0..10 {
            late.woke(0, 5 * MS + k);
        }
        assert_eq!(late.lead_ns(&p), budget, "at most the budget");
        let narrow = Window { open_ns: 10, expected_ns: 20, close_ns: 50 };
        assert_eq!(narrow.clipped(100), narrow);
        assert_eq!(narrow.clipped(20), Window { open_ns: 15, expected_ns: 20, close_ns: 35 });
    }

    #[test]
    fn spread_range_and_counts() {
        let mut s = Spread::default();
        assert_eq!(s.range(), None);
        s.push(7);
        assert_eq!(s.range(), Some((7, 7)));
        for v in [3, -5, 100, 1] {
            s.push(v);
        }
        assert_eq!(s.range(), Some((1, 7)));
        for v in 0..40 {
            s.push(v);
        }
        assert_eq!((s.len(), s.range()), (SPREAD, Some((9, 38))));
        assert_eq!(
            (s.quantile(0.0), s.quantile(0.5), s.quantile(1.0)),
            (Some(8), Some(23), Some(39))
        );
        let mut c = WakeCounts::default();
        assert_eq!((c.hit_rate(), c.mean_window_us()), (None, None));
        c.samples = 4;
        c.hits = 3;
        c.spun(10_000);
        c.spun(30_000);
        assert_eq!((c.hit_rate(), c.mean_window_us()), (Some(0.75), Some(20.0)));
    }
}
