//! What an operator knows of the alerts: the latest update of every alert
//! not final yet.
//!
//! Every [`AlertUpdate`] carries the whole alert after its change, so
//! [`AlertBoard::apply`] is an upsert by id: updates can arrive twice (a
//! snapshot overlapping the live stream) or a snapshot entry after a newer
//! change, and the board keeps the newest (by the station's change time,
//! then arrival). A final alert leaves the board. Two operators that saw
//! the same updates show the same alerts.

use std::time::Duration;

use swarm_runtime::msg::{AlertId, AlertUpdate, ChangeCode};

/// One alert on the board.
#[derive(Debug, Clone, Copy)]
struct Entry {
    update: AlertUpdate,
    /// When it was last shown (wall ns); 0 before it was shown.
    shown_ns: u64,
}

/// The alerts not final yet, oldest raise first.
#[derive(Debug, Clone, Default)]
pub struct AlertBoard {
    open: Vec<Entry>,
    /// Alerts seen final, so a late snapshot entry does not bring them back.
    settled: Vec<AlertId>,
}

/// Most settled ids remembered (a run has a handful of alerts per robot).
const SETTLED_KEPT: usize = 4096;

impl AlertBoard {
    /// Applies one update; returns whether it changed what the board shows
    /// (a stale snapshot entry or a repeat does not).
    pub fn apply(&mut self, u: &AlertUpdate) -> bool {
        if self.settled.contains(&u.id) {
            return false;
        }
        let at = self.open.iter().position(|e| e.update.id == u.id);
        if let Some(i) = at {
            let old = &self.open[i].update;
            let stale = u.change == ChangeCode::Snapshot && old.header.t > u.header.t;
            if stale || same(old, u) {
                return false;
            }
        }
        if u.is_final() {
            if let Some(i) = at {
                self.open.remove(i);
            }
            if self.settled.len() == SETTLED_KEPT {
                self.settled.remove(0);
            }
            self.settled.push(u.id);
            return true;
        }
        match at {
            Some(i) => self.open[i].update = *u,
            None => {
                self.open.push(Entry { update: *u, shown_ns: 0 });
                self.open.sort_by(|a, b| a.update.raised_at.total_cmp(&b.update.raised_at));
            }
        }
        true
    }

    /// The open alerts, oldest raise first.
    pub fn iter(&self) -> impl Iterator<Item = &AlertUpdate> {
        self.open.iter().map(|e| &e.update)
    }

    /// Whether no alert is open.
    pub fn is_empty(&self) -> bool {
        self.open.is_empty()
    }

    /// The open alert `id`.
    pub fn get(&self, id: AlertId) -> Option<&AlertUpdate> {
        self.iter().find(|u| u.id == id)
    }

    /// The newest open alert about `robot`.
    pub fn of_robot(&self, robot: u32) -> Option<&AlertUpdate> {
        self.iter().filter(|u| u.id.robot == robot).last()
    }

    /// Hands `show` every alert not shown yet (`again` false) or last shown
    /// at least `every` before wall instant `now_ns` (`again` true), and
    /// notes it shown at `now_ns`.
    pub fn remind(
        &mut self,
        now_ns: u64,
        every: Duration,
        mut show: impl FnMut(&AlertUpdate, bool),
    ) {
        let every_ns = u64::try_from(every.as_nanos()).unwrap_or(u64::MAX);
        for e in &mut self.open {
            if e.shown_ns == 0 || now_ns.saturating_sub(e.shown_ns) >= every_ns {
                show(&e.update, e.shown_ns != 0);
                e.shown_ns = now_ns;
            }
        }
    }
}

/// Whether `b` repeats `a` (the same change of the same alert at the same
/// time; float fields may be NaN, so not `==`).
fn same(a: &AlertUpdate, b: &AlertUpdate) -> bool {
    a.change == b.change
        && a.state == b.state
        && a.tier == b.tier
        && a.by == b.by
        && a.header.t.to_bits() == b.header.t.to_bits()
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::msg::{AlertStateCode, Header};

    fn update(robot: u32, t: f64, change: ChangeCode, state: AlertStateCode) -> AlertUpdate {
        AlertUpdate {
            header: Header { robot, t, ..Header::default() },
            id: AlertId { deployment_start_ns: 1, robot, episode: 1, revision: 0, shard: 0 },
            change,
            state,
            raised_at: robot as f64,
            ..AlertUpdate::default()
        }
    }

    #[test]
    fn updates_upsert_and_final_alerts_leave_for_good() {
        let mut b = AlertBoard::default();
        assert!(b.apply(&update(2, 6.0, ChangeCode::Raised, AlertStateCode::Open)));
        assert!(b.apply(&update(1, 6.0, ChangeCode::Raised, AlertStateCode::Open)));
        assert_eq!(b.iter().map(|u| u.id.robot).collect::<Vec<_>>(), [1, 2], "oldest raise first");
        let claimed = update(2, 7.0, ChangeCode::Claimed, AlertStateCode::Claimed);
        assert!(b.apply(&claimed));
        assert!(!b.apply(&claimed), "a repeat changes nothing");
        // A snapshot entry older than what the board has is stale.
        assert!(!b.apply(&update(2, 6.5, ChangeCode::Snapshot, AlertStateCode::Open)));
        assert_eq!(b.of_robot(2).unwrap().state, AlertStateCode::Claimed);
        assert!(b.apply(&update(2, 8.0, ChangeCode::Responded, AlertStateCode::Responded)));
        assert!(b.of_robot(2).is_none());
        assert!(!b.apply(&update(2, 9.0, ChangeCode::Snapshot, AlertStateCode::Open)));
        assert_eq!(b.iter().count(), 1);
    }

    #[test]
    fn unanswered_alerts_are_shown_again_after_the_reminder_interval() {
        let mut b = AlertBoard::default();
        b.apply(&update(2, 6.0, ChangeCode::Raised, AlertStateCode::Open));
        let mut shown = Vec::new();
        let every = Duration::from_secs(5);
        for now in [100, 101, 100 + 5_000_000_000, 100 + 6_000_000_000] {
            b.remind(now, every, |u, again| shown.push((now, u.id.robot, again)));
        }
        assert_eq!(shown, [(100, 2, false), (5_000_000_100, 2, true)]);
    }
}
