//! Request ids: the one place an operator numbers its actions.
//!
//! The station applies an action once per (operator name, request id) and
//! answers a repeat with its first answer, so ids must never repeat under
//! one name, across the operator's restarts too. [`RequestIds::new`] starts
//! at a base the caller picks: 0 in a lockstep run (reproducible), the
//! process's start instant in ns live (a restarted operator under the same
//! name starts above every id its predecessor used, at any sane action
//! rate). Ids grow by one per action; a re-send keeps its id.

/// Hands out the request ids of one operator.
#[derive(Debug, Clone)]
pub struct RequestIds {
    next: u64,
}

impl RequestIds {
    /// Ids from `base + 1` on.
    pub fn new(base: u64) -> Self {
        Self { next: base.saturating_add(1) }
    }

    /// The next id.
    pub fn next_id(&mut self) -> u64 {
        let id = self.next;
        self.next = self.next.saturating_add(1);
        id
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_start_above_the_base_and_never_repeat() {
        let mut ids = RequestIds::new(0);
        assert_eq!([ids.next_id(), ids.next_id(), ids.next_id()], [1, 2, 3]);
        let mut live = RequestIds::new(1_700_000_000_000_000_000);
        assert_eq!(live.next_id(), 1_700_000_000_000_000_001);
    }
}
