//! The forecast's pre-alert: a warning, before anything has crossed, that a
//! robot's decision information is likely to reach the threshold soon.
//!
//! A [`PreAlert`] watches one robot's latest forecast of P(Z reaches the
//! threshold within 5 s). It guarantees:
//! - **Raised once per approach.** It is raised when the probability reaches
//!   the level while the robot has no open episode and Z is below the
//!   threshold, and stays raised until it is cleared; a forecast renewed at
//!   10 Hz that hovers at the level does not flicker, because clearing needs
//!   the probability below half the level (or no forecast at all).
//! - **Superseded, not cleared, by the crossing.** When the episode it
//!   foretold opens, the pre-alert ends without a clear: the crossing's own
//!   alert replaces it (the arbiter supersedes a robot's unanswered alert),
//!   so an operator sees one alert turn from info to warning.
//! - **Silent above the threshold.** A Z that stays above the threshold after
//!   a rescue (the paper's fixed schedule) is not an approach: no pre-alert,
//!   and one that was raised is cleared.
//!
//! It is a function of the forecasts alone, like the rest of the station.
//!
//! ```
//! use swarm_station::pre_alert::{PreAlert, PreAlertChange};
//!
//! // Level 0.8; no episode open, Z below the threshold.
//! let mut pre = PreAlert::new(0.8);
//! assert_eq!(pre.update(0.5, false, true), None);
//! assert_eq!(pre.update(0.85, false, true), Some(PreAlertChange::Raise));
//! assert_eq!(pre.update(0.5, false, true), None, "above half the level: still raised");
//! assert_eq!(pre.update(0.3, false, true), Some(PreAlertChange::Clear));
//! ```

/// What a forecast changed about the pre-alert.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreAlertChange {
    /// Raise it: the episode to come is likely soon.
    Raise,
    /// Clear it: the forecast fell back.
    Clear,
}

/// One robot's pre-alert at a level of P(within 5 s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreAlert {
    level: f64,
    raised: bool,
}

impl PreAlert {
    /// A pre-alert raised at `level` (a probability in (0, 1), checked by
    /// the scenario).
    pub fn new(level: f64) -> Self {
        Self { level, raised: false }
    }

    /// Whether it is raised.
    pub fn raised(&self) -> bool {
        self.raised
    }

    /// Takes the latest forecast's P(within 5 s) (`p`, NaN without one),
    /// whether an episode is open and whether Z is below the threshold.
    pub fn update(&mut self, p: f64, episode_open: bool, below: bool) -> Option<PreAlertChange> {
        if episode_open {
            self.raised = false;
            return None;
        }
        // A NaN (no forecast) clears and never raises.
        let fell_back = !below || p.is_nan() || p < self.level / 2.0;
        if self.raised && fell_back {
            self.raised = false;
            return Some(PreAlertChange::Clear);
        }
        if !self.raised && below && p >= self.level {
            self.raised = true;
            return Some(PreAlertChange::Raise);
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn it_rises_at_the_level_and_clears_below_half_of_it() {
        let mut pre = PreAlert::new(0.6);
        assert_eq!(pre.update(0.59, false, true), None);
        assert_eq!(pre.update(0.6, false, true), Some(PreAlertChange::Raise));
        assert_eq!(pre.update(0.9, false, true), None, "raised once");
        assert_eq!(pre.update(0.31, false, true), None, "above half the level");
        assert_eq!(pre.update(0.29, false, true), Some(PreAlertChange::Clear));
        assert!(!pre.raised());
        assert_eq!(pre.update(0.7, false, true), Some(PreAlertChange::Raise), "a new approach");
    }

    #[test]
    fn no_forecast_clears_and_never_raises() {
        let mut pre = PreAlert::new(0.5);
        assert_eq!(pre.update(f64::NAN, false, true), None);
        assert_eq!(pre.update(0.9, false, true), Some(PreAlertChange::Raise));
        assert_eq!(pre.update(f64::NAN, false, true), Some(PreAlertChange::Clear));
    }

    #[test]
    fn the_crossing_supersedes_it_without_a_clear() {
        let mut pre = PreAlert::new(0.5);
        assert_eq!(pre.update(0.9, false, true), Some(PreAlertChange::Raise));
        assert_eq!(pre.update(1.0, true, false), None, "the episode opened");
        assert!(!pre.raised());
        // After the episode, Z still above the threshold: no approach.
        assert_eq!(pre.update(1.0, false, false), None);
    }

    #[test]
    fn z_above_the_threshold_without_an_episode_clears_it() {
        let mut pre = PreAlert::new(0.5);
        assert_eq!(pre.update(0.9, false, true), Some(PreAlertChange::Raise));
        assert_eq!(pre.update(0.9, false, false), Some(PreAlertChange::Clear));
    }
}
