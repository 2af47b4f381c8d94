//! Triggers: the rules that decide a robot needs a person.
//!
//! - [`TriggerKind::Hddm`]: the decision information reaches the Bayes-risk
//!   threshold (free response: the request is raised at the first sample at
//!   or above it, with no fixed decision time);
//! - [`TriggerKind::Baseline`]: the rule-based trigger the paper compares
//!   against (its ref. [20]), [`SlowSpeedRule`]: the robot has moved slower than
//!   a bound for a dwell time without being at its goal;
//! - [`TriggerKind::None`]: never ask (the no-intervention counterfactual).
//!
//! The station evaluates every rule on every sample, so a run reports when
//! each rule would have fired beside the one that drove the episodes.

use std::fmt;
use std::str::FromStr;

use serde::Serialize;

/// Which rule raises intervention requests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TriggerKind {
    /// Decision information reaches the HDDM threshold.
    Hddm,
    /// Speed below a bound for a dwell time.
    Baseline,
    /// Never raise a request.
    None,
}

impl TriggerKind {
    /// The name used on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Self::Hddm => "hddm",
            Self::Baseline => "baseline",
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
            "none" => Ok(Self::None),
            other => Err(format!("unknown trigger `{other}`: use hddm, baseline or none")),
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
        for k in [TriggerKind::Hddm, TriggerKind::Baseline, TriggerKind::None] {
            assert_eq!(k.name().parse::<TriggerKind>().unwrap(), k);
        }
        assert!("rule".parse::<TriggerKind>().is_err());
    }
}
