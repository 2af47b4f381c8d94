//! The rows of one run as the figures need them: per robot, sorted by time,
//! with the robots of the scenario and of the rows and the time axis shared
//! by the time plots. Rows with an unusable time are left out.

use std::collections::BTreeMap;

use swarm_runtime::Scenario;

use crate::plots::kit::{sane_range, usable};
use crate::record::{EpisodeSpan, TraceRow};

/// The rows of one run, grouped and sorted, and what the plots share.
pub struct Run<'a> {
    pub scenario: &'a Scenario,
    /// Rows with a usable time, per robot, sorted by time.
    pub by_robot: BTreeMap<u32, Vec<TraceRow>>,
    /// Robot ids of the scenario and of the rows, ascending.
    pub robots: Vec<u32>,
    pub episodes: &'a [EpisodeSpan],
    /// Time axis of the time plots (s).
    pub t_range: (f64, f64),
}

impl<'a> Run<'a> {
    pub fn new(scenario: &'a Scenario, rows: &[TraceRow], episodes: &'a [EpisodeSpan]) -> Self {
        let mut by_robot: BTreeMap<u32, Vec<TraceRow>> = BTreeMap::new();
        for row in rows.iter().filter(|r| usable(r.t)) {
            by_robot.entry(row.robot).or_default().push(*row);
        }
        for rows in by_robot.values_mut() {
            rows.sort_by(|a, b| a.t.total_cmp(&b.t));
        }
        let count = u32::try_from(scenario.robots.len()).unwrap_or(u32::MAX);
        let mut robots: Vec<u32> = (1..=count).chain(by_robot.keys().copied()).collect();
        robots.sort_unstable();
        robots.dedup();
        let (lo, hi) = by_robot
            .values()
            .filter_map(|r| Some((r.first()?.t, r.last()?.t)))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (a, b)| (lo.min(a), hi.max(b)));
        let t_range = if lo <= hi { sane_range(lo, hi) } else { sane_range(0.0, scenario.horizon) };
        Run { scenario, by_robot, robots, episodes, t_range }
    }

    pub fn has_rows(&self) -> bool {
        !self.by_robot.is_empty()
    }

    /// `f` of each row of `robot` as a time series; unusable values become NaN breaks.
    pub fn series(&self, robot: u32, f: impl Fn(&TraceRow) -> f64) -> Vec<(f64, f64)> {
        self.by_robot
            .get(&robot)
            .map(|rows| rows.iter().map(|r| (r.t, f(r))).collect())
            .unwrap_or_default()
    }
}
