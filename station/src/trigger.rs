//! Triggers: the rules that decide a robot needs a person.
//!
//! - [`TriggerKind::Hddm`]: the decision information reaches the Bayes-risk
//!   threshold (free response: the request is raised at the first sample at
//!   or above it, with no fixed decision time);
//! - [`TriggerKind::Baseline`]: the rule-based trigger the paper compares
//!   against (its ref. [20]), [`SlowSpeedRule`]: the robot has moved slower than
//!   a bound for a dwell time without being at its goal;
//! - [`TriggerKind::CusumLag`]: [`LagCusum`], Page's CUSUM on the rate of
//!   the signed lag along the path (`[cusum]`), the classical change
//!   detector the study compares beside them;
//! - [`TriggerKind::None`]: never ask (the no-intervention counterfactual).
//!
//! The station evaluates every rule on every sample, so a run reports when
//! each rule would have fired beside the one that drove the episodes.

use std::fmt;
use std::str::FromStr;

use serde::Serialize;
use swarm_runtime::scenario::CusumConfig;

/// Which rule raises intervention requests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TriggerKind {
    /// Decision information reaches the HDDM threshold.
    Hddm,
    /// Speed below a bound for a dwell time.
    Baseline,
    /// The CUSUM of the lag rate reaches its height.
    CusumLag,
    /// Never raise a request.
    None,
}

impl TriggerKind {
    /// The name used on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Hddm => "hddm",
            Self::Baseline => "baseline",
            Self::CusumLag => "cusum-lag",
            Self::None => "none",
        }
    }
}

impl fmt::Display for TriggerKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for TriggerKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "hddm" => Ok(Self::Hddm),
            "baseline" => Ok(Self::Baseline),
            "cusum-lag" => Ok(Self::CusumLag),
            "none" => Ok(Self::None),
            other => {
                Err(format!("unknown trigger `{other}`: use hddm, baseline, cusum-lag or none"))
            }
        }
    }
}

/// The baseline: fires once the robot has been slower than `speed_below`
/// for `dwell` seconds of sim time, away from its goal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlowSpeedRule {
    speed_below: f64,
    dwell: f64,
    slow_since: Option<f64>,
}

impl SlowSpeedRule {
    /// A rule with bound `speed_below` (m/s) and `dwell` (s).
    pub fn new(speed_below: f64, dwell: f64) -> Self {
        Self { speed_below, dwell, slow_since: None }
    }

    /// Whether the rule fires at sample time `t`.
    pub fn update(&mut self, t: f64, speed: f64, at_goal: bool) -> bool {
        let slow = speed < self.speed_below;
        if at_goal || !slow {
            self.slow_since = None;
            return false;
        }
        let since = *self.slow_since.get_or_insert(t);
        t - since >= self.dwell
    }
}

/// Page's CUSUM on the rate of the signed lag `L` along the path:
/// `S_k = max(0, S_(k-1) + (dL/dt - allowance) dt)`, firing while
/// `S >= height`. A robot falling behind its schedule faster than the
/// allowance piles up evidence; one keeping up (or catching up, after a
/// rescue) drains it, so the rule re-arms by itself. At the goal it forgets.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagCusum {
    allowance: f64,
    height: f64,
    /// The previous sample's `(t, lag)`.
    last: Option<(f64, f64)>,
    sum: f64,
}

impl LagCusum {
    /// The CUSUM `config` describes.
    pub fn new(config: CusumConfig) -> Self {
        Self { allowance: config.allowance, height: config.height, last: None, sum: 0.0 }
    }

    /// Whether the rule fires at sample time `t` with signed lag `lag` (m);
    /// a non-finite rate adds nothing.
    pub fn update(&mut self, t: f64, lag: f64, at_goal: bool) -> bool {
        if at_goal {
            (self.last, self.sum) = (None, 0.0);
            return false;
        }
        if let Some((t0, lag0)) = self.last.replace((t, lag)) {
            let rate = (lag - lag0) / (t - t0);
            if rate.is_finite() {
                self.sum = (self.sum + (rate - self.allowance) * (t - t0)).max(0.0);
            }
        }
        self.sum >= self.height
    }
}

/// Rising edges of a rule, with the same re-arm rule as episodes: after a
/// firing, the next counts only once the rule has stopped firing.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FiringLog {
    times: Vec<f64>,
    firing: bool,
}

impl FiringLog {
    /// Records the verdict at `t`.
    pub fn record(&mut self, t: f64, firing: bool) {
        if firing && !self.firing {
            self.times.push(t);
        }
        self.firing = firing;
    }

    /// Times at which the rule started firing.
    pub fn times(&self) -> &[f64] {
        &self.times
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slow_rule_needs_the_full_dwell() {
        let mut r = SlowSpeedRule::new(0.05, 0.5);
        assert!(!r.update(0.0, 0.01, false));
        assert!(!r.update(0.49, 0.01, false));
        assert!(r.update(0.5, 0.01, false));
        assert!(!r.update(0.6, 0.2, false));
        assert!(!r.update(0.7, 0.01, false));
    }

    #[test]
    fn slow_rule_ignores_robots_at_goal_and_nan() {
        let mut r = SlowSpeedRule::new(0.05, 0.5);
        assert!(!r.update(0.0, 0.0, true));
        assert!(!r.update(1.0, 0.0, true));
        assert!(!r.update(2.0, f64::NAN, false));
    }

    /// Falling behind at 1 m/s with an allowance of 0.25 m/s piles up
    /// 0.75 m of evidence per second: 1.5 m after 2 s; catching up drains it.
    #[test]
    fn the_cusum_fires_on_a_lag_rate_above_its_allowance_and_re_arms() {
        let mut c = LagCusum::new(CusumConfig { allowance: 0.25, height: 1.5 });
        let fired: Vec<bool> =
            (0..=16).map(|k| f64::from(k) * 0.125).map(|t| c.update(t, t, false)).collect();
        assert_eq!(fired.iter().position(|&f| f), Some(16), "{fired:?}");
        assert!(!c.update(2.125, 1.0, false), "catching up drains the sum below the height");
        assert!(!c.update(2.25, f64::NAN, false) && !c.update(2.375, 1.0, true));
        assert!(!c.update(2.5, 100.0, false), "forgotten at the goal: no rate yet");
    }

    #[test]
    fn firing_log_keeps_rising_edges() {
        let mut log = FiringLog::default();
        for (t, f) in [(0.0, false), (1.0, true), (2.0, true), (3.0, false), (4.0, true)] {
            log.record(t, f);
        }
        assert_eq!(log.times(), &[1.0, 4.0]);
    }

    #[test]
    fn trigger_names_round_trip() {
        for k in
            [TriggerKind::Hddm, TriggerKind::Baseline, TriggerKind::CusumLag, TriggerKind::None]
        {
            assert_eq!(k.name().parse::<TriggerKind>().unwrap(), k);
        }
        assert!("rule".parse::<TriggerKind>().is_err());
    }
}
