//! Restarting a process of the deployment that dies: the policy (`swarm up --restart never |
//! on-failure | always`), at most `max_restarts` within a window, and a
//! back-off that doubles from 0.5 s to 8 s and resets once the agent has
//! run 10 s without dying. A stop the launcher makes (the end, Ctrl-C) never
//! restarts anything: only a death the watch sees during the run does.
//!
//! A restarted agent (`swarm agent --resume`) goes on from its checkpoint on
//! the deployment's original `--start-at`: same position, the next sequence
//! number, the current step. A restarted operator rejoins under its name
//! and sees every open alert again (the station's alert snapshot); the
//! station resumes from the run's recording, the recorder in its next split
//! file, the bridge with a new zenoh session. `swarm systemd` writes the
//! same policy into systemd units (`crate::units`).
//!
//! Each role has its mode: `swarm up --restart MODE` sets every role's;
//! without it the deployment manifest's `[restart]` table says, per role
//! (`agent`, `station`, `operator`, `recorder`, `bridge`); without either,
//! `never`.

use std::collections::VecDeque;
use std::process::ExitStatus;
use std::time::{Duration, Instant};

pub use swarm_runtime::deployment::{RestartMode, RoleRestarts};

/// The restart policy of a deployment's processes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RestartPolicy {
    /// When to restart, per role.
    pub modes: RoleRestarts,
    /// The most restarts of one agent within `window`.
    pub max_restarts: u32,
    /// The window `max_restarts` counts in.
    pub window: Duration,
}

impl Default for RestartPolicy {
    fn default() -> Self {
        Self { modes: RoleRestarts::default(), max_restarts: 5, window: Duration::from_secs(60) }
    }
}

/// The first back-off.
pub const FIRST_DELAY: Duration = Duration::from_millis(500);
/// The longest back-off.
pub const MAX_DELAY: Duration = Duration::from_secs(8);
/// An agent that ran this long without dying gets the first back-off again.
pub const STABLE: Duration = Duration::from_secs(10);

/// One agent's restarts so far.
#[derive(Debug, Clone)]
pub(super) struct Backoff {
    restarts: VecDeque<Instant>,
    delay: Duration,
    started: Instant,
}

impl Backoff {
    pub fn new(now: Instant) -> Self {
        Self { restarts: VecDeque::new(), delay: FIRST_DELAY, started: now }
    }

    /// The delay before restarting a process of `role` that ended with
    /// `status` at `now`, or `None` when the policy says no (or its limit
    /// is reached).
    pub fn next(
        &mut self,
        role: &str,
        policy: &RestartPolicy,
        status: ExitStatus,
        now: Instant,
    ) -> Option<Duration> {
        let wanted = policy.modes.of(role).wants(status.success());
        if !wanted {
            return None;
        }
        while self.restarts.front().is_some_and(|&t| now.duration_since(t) > policy.window) {
            self.restarts.pop_front();
        }
        if self.restarts.len() >= policy.max_restarts as usize {
            return None;
        }
        if now.duration_since(self.started) >= STABLE {
            self.delay = FIRST_DELAY;
        }
        let delay = self.delay;
        self.delay = (self.delay * 2).min(MAX_DELAY);
        self.restarts.push_back(now);
        Some(delay)
    }

    /// The agent was started again at `now`.
    pub fn started(&mut self, now: Instant) {
        self.started = now;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::ExitStatusExt;

    fn killed() -> ExitStatus {
        ExitStatus::from_raw(9)
    }

    #[test]
    fn the_back_off_doubles_to_its_cap_resets_when_stable_and_the_limit_binds() {
        let policy = RestartPolicy {
            modes: RoleRestarts::all(RestartMode::OnFailure),
            max_restarts: 6,
            window: Duration::from_secs(600),
        };
        let t0 = Instant::now();
        let mut b = Backoff::new(t0);
        let delays: Vec<_> = (0..6)
            .map(|i| b.next("agent", &policy, killed(), t0 + Duration::from_millis(i)).unwrap())
            .collect();
        let ms: Vec<u128> = delays.iter().map(Duration::as_millis).collect();
        assert_eq!(ms, [500, 1000, 2000, 4000, 8000, 8000]);
        assert_eq!(
            b.next("agent", &policy, killed(), t0 + Duration::from_millis(7)),
            None,
            "the limit"
        );
        let mut b = Backoff::new(t0);
        b.next("agent", &policy, killed(), t0);
        b.next("agent", &policy, killed(), t0);
        b.started(t0);
        assert_eq!(
            b.next("agent", &policy, killed(), t0 + STABLE),
            Some(FIRST_DELAY),
            "reset when stable"
        );
    }

    #[test]
    fn the_mode_decides_and_the_window_forgets() {
        let t0 = Instant::now();
        let ok = ExitStatus::from_raw(0);
        let never = RestartPolicy::default();
        assert_eq!(Backoff::new(t0).next("agent", &never, killed(), t0), None);
        let on_failure =
            RestartPolicy { modes: RoleRestarts::all(RestartMode::OnFailure), ..never };
        assert_eq!(Backoff::new(t0).next("agent", &on_failure, ok, t0), None);
        let always = RestartPolicy {
            modes: RoleRestarts::all(RestartMode::Always),
            max_restarts: 1,
            window: Duration::from_secs(1),
        };
        let mut b = Backoff::new(t0);
        assert!(b.next("agent", &always, ok, t0).is_some());
        assert_eq!(b.next("agent", &always, ok, t0), None);
        assert!(
            b.next("agent", &always, ok, t0 + Duration::from_secs(2)).is_some(),
            "the window moved on"
        );
        // Each role its own mode; a name that is no role never restarts.
        let station_only = RestartPolicy {
            modes: RoleRestarts { station: RestartMode::OnFailure, ..RoleRestarts::default() },
            ..never
        };
        assert!(Backoff::new(t0).next("station", &station_only, killed(), t0).is_some());
        assert_eq!(Backoff::new(t0).next("agent", &station_only, killed(), t0), None);
        let all = RestartPolicy { modes: RoleRestarts::all(RestartMode::Always), ..never };
        assert!(Backoff::new(t0).next("bridge", &all, killed(), t0).is_some());
        assert_eq!(Backoff::new(t0).next("console", &all, killed(), t0), None);
        assert_eq!("on-failure".parse::<RestartMode>(), Ok(RestartMode::OnFailure));
        assert!("sometimes".parse::<RestartMode>().is_err());
    }
}
