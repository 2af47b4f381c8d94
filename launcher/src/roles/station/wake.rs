//! `swarm station --wake predictive`: the station stops sleeping shortly
//! before a robot's next sample is due and spins until it comes, instead of
//! being woken by the agent's event (a cross-core wake-up, tens of
//! microseconds here). Opt-in; the default is the event alone.
//!
//! Per robot a [`Predictor`] learns the period and phase from the samples'
//! send stamps (`header.sent_ns`, wall time of the agent's host: on one
//! host the station's own clock), so the station's own wake-up delay never
//! enters the prediction. Each wait ([`Wake::wait`]) then:
//!
//! 1. takes the earliest window of any robot (the predictor's spread of
//!    errors and margins); without one, or with none before the wait's
//!    timeout, it sleeps on the event exactly as the event mode does;
//! 2. sleeps on the event, to the microsecond ([`Listener::wait_ids_precise`],
//!    with this thread's timer slack at 1 ns), until the window opens less
//!    the lead: the measured lateness of these sleeps ([`Lateness`]: the
//!    median of the last 32, at most the spin budget);
//! 3. spins on the queues of the robots whose window is open
//!    ([`Subscriber::has_samples`]: shared memory, no system call) until
//!    one has a sample (a hit: the robot is handed to the wake-up as if its
//!    event had come) or every open window closed (a miss: back to 1; the
//!    event takes the sample).
//!
//! What it guarantees:
//!
//! * **The same decisions.** It changes only when the station looks, never
//!   what it takes: every sample still goes through the same drain, and the
//!   event, the sweep ([`super::woken`]) and the wait's timeout stay as
//!   they are. An agent's notification of a sample a hit already took is
//!   dropped, unless its robot's queue holds another sample (so a hit does
//!   not cost a second, empty wake-up).
//! * **Bounded spinning.** A spin lasts one window plus the lead, each at
//!   most 1.5 % of the robot's period ([`swarm_runtime::wake::SPIN_PERMILLE`],
//!   150 µs at 100 Hz: a machine whose agents jitter more gets hits only
//!   near the expected instant, not a longer spin); a robot
//!   whose windows missed [`QUIET_AFTER`] times in a row (a robot on
//!   another host, whose stamps are not this clock's, or whose agent
//!   stalls) gets no window for [`QUIET_FOR`]; a silent robot gets none
//!   after a few periods (the predictor's rule).
//! * **Counted.** Samples, hits (taken from a spin), misses (windows closed
//!   empty), windows spun in and their width: the station's log and
//!   `summary.json` (`wake`).
//!
//! While it spins the station does not look at its event, so another
//! robot's sample or an operator's action waits at most one window; the
//! spin is where the time goes, so the CPU it costs is the windows' width
//! times their rate (README, Performance).

use std::time::Duration;

use swarm_runtime::bus::{Listener, Subscriber, tighten_timer_slack};
use swarm_runtime::clock::now_ns;
use swarm_runtime::msg::RobotState;
use swarm_runtime::wake::{Lateness, Predictor, WakeCounts};
use swarm_sim::summary::WakeSummary;

use super::woken::WokenRobots;
use crate::roles::RoleError;

/// Whether robot `i + 1`'s queue holds a sample (`false` for a robot this
/// shard does not open).
fn has_samples(states: &[Option<Subscriber<RobotState>>], i: usize) -> Result<bool, RoleError> {
    Ok(match states.get(i) {
        Some(Some(sub)) => sub.has_samples()?,
        _ => false,
    })
}

/// Consecutive missed windows after which a robot goes quiet.
pub const QUIET_AFTER: u32 = 8;
/// How long a robot that went quiet gets no window.
pub const QUIET_FOR: Duration = Duration::from_secs(1);
/// Queue polls between two clock reads while spinning.
const SPIN_CLOCK_EVERY: u32 = 8;

/// How the station waits for samples (`--wake`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WakeMode {
    /// Sleep on the station wake event (the default).
    #[default]
    Event,
    /// Predict each robot's next sample and spin for it.
    Predictive,
}

impl WakeMode {
    /// Every mode, for parsers.
    pub const ALL: [WakeMode; 2] = [WakeMode::Event, WakeMode::Predictive];

    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            WakeMode::Event => "event",
            WakeMode::Predictive => "predictive",
        }
    }
}

/// One robot's prediction and what the spin found of it.
#[derive(Debug, Default)]
struct Robot {
    predictor: Predictor,
    /// A spin found its sample; the drain has not taken it yet.
    hit: bool,
    /// Its notification is still to come (after a hit).
    notified_late: bool,
    misses_in_row: u32,
    quiet_until_ns: u64,
}

/// The predictive waiter of the station's loop.
#[derive(Debug)]
pub struct Wake {
    robots: Vec<Robot>,
    /// Lateness of the precise sleeps.
    late: Lateness,
    counts: WakeCounts,
    /// Event ids of the last wake-up, before they are handed on.
    ids: Vec<usize>,
    /// The robots (indices) of the current spin.
    open: Vec<usize>,
}

impl Wake {
    /// The waiter of `mode` for `n` robots: `None` for the event mode.
    pub fn new(mode: WakeMode, n: usize) -> Result<Option<Self>, RoleError> {
        if mode == WakeMode::Event {
            return Ok(None);
        }
        tighten_timer_slack().map_err(|e| {
            RoleError::BadInput(format!("--wake predictive cannot set the timer slack: {e}"))
        })?;
        let robots = (0..n).map(|_| Robot::default()).collect();
        Ok(Some(Self {
            robots,
            late: Lateness::default(),
            counts: WakeCounts::default(),
            ids: Vec::with_capacity(n),
            open: Vec::with_capacity(n),
        }))
    }

    /// Waits at most `timeout` for a wake-up, handing the robots it names to
    /// `woken`: on the event alone without a waiter, else as the module
    /// docs say.
    pub fn wait(
        wake: &mut Option<Self>,
        listener: &Listener,
        states: &[Option<Subscriber<RobotState>>],
        timeout: Duration,
        woken: &mut WokenRobots,
    ) -> Result<(), RoleError> {
        match wake {
            None => {
                listener.wait_ids(timeout, |id| woken.wake(id))?;
                Ok(())
            }
            Some(w) => w.wait_predictive(listener, states, timeout, woken),
        }
    }

    /// Learns from a sample of `robot` (1-based) the drain took.
    pub fn heard(wake: &mut Option<Self>, robot: u32, s: &RobotState) {
        let Some(w) = wake else { return };
        let Some(r) = w.robots.get_mut(robot as usize - 1) else { return };
        w.counts.samples += 1;
        if std::mem::take(&mut r.hit) {
            w.counts.hits += 1;
        }
        if s.header.sent_ns > 0 {
            r.predictor.observe(s.header.sent_ns);
        }
    }

    /// What it counted, for `summary.json` (`None` in the event mode); logged.
    pub fn summary(wake: &Option<Self>) -> Option<WakeSummary> {
        let w = wake.as_ref()?;
        let c = &w.counts;
        let lead = w.robots.iter().map(|r| w.late.lead_ns(&r.predictor)).max();
        let lead_us = lead.unwrap_or(0) as f64 / 1000.0;
        tracing::info!(
            samples = c.samples,
            hits = c.hits,
            misses = c.misses,
            windows = c.windows,
            hit_rate = c.hit_rate().unwrap_or(0.0),
            window_us = c.mean_window_us().unwrap_or(0.0),
            lead_us,
            "predictive wake"
        );
        Some(WakeSummary {
            samples: c.samples,
            hits: c.hits,
            hit_rate: c.hit_rate(),
            misses: c.misses,
            windows: c.windows,
            window_us: c.mean_window_us(),
            lead_us,
        })
    }

    /// When to wake for robot `r`'s next window at `now` (its opening less
    /// the lead) and when it closes; `None` for none or a quiet robot.
    fn wake_at(&self, r: &Robot, now: u64) -> Option<(u64, u64)> {
        let w = r.predictor.next_window(now).filter(|_| r.quiet_until_ns <= now)?;
        Some((w.open_ns.saturating_sub(self.late.lead_ns(&r.predictor)), w.close_ns))
    }

    fn wait_predictive(
        &mut self,
        listener: &Listener,
        states: &[Option<Subscriber<RobotState>>],
        timeout: Duration,
        woken: &mut WokenRobots,
    ) -> Result<(), RoleError> {
        let deadline = now_ns() + timeout.as_nanos() as u64;
        loop {
            let now = now_ns();
            if now >= deadline {
                return Ok(());
            }
            let earliest = self.robots.iter().filter_map(|r| self.wake_at(r, now)).min();
            let Some(wake_at) = earliest.map(|(at, _)| at).filter(|at| *at < deadline) else {
                let left = Duration::from_nanos(deadline - now);
                if self.event(listener, states, left, false, woken)? {
                    return Ok(());
                }
                continue;
            };
            if now < wake_at {
                let nap = Duration::from_nanos(wake_at - now);
                if self.event(listener, states, nap, true, woken)? {
                    return Ok(());
                }
                continue;
            }
            if self.spin(states, woken)? {
                return Ok(());
            }
        }
    }

    /// Sleeps on the event for `left` (to the microsecond when `precise`,
    /// then counting its lateness); hands the robots it names on, less the
    /// late notifications of hits. Whether it handed any wake-up on.
    fn event(
        &mut self,
        listener: &Listener,
        states: &[Option<Subscriber<RobotState>>],
        left: Duration,
        precise: bool,
        woken: &mut WokenRobots,
    ) -> Result<bool, RoleError> {
        let ids = &mut self.ids;
        ids.clear();
        let got = if precise {
            let target = now_ns() + left.as_nanos() as u64;
            let got = listener.wait_ids_precise(left, |id| ids.push(id))?;
            if !got {
                self.late.woke(target, now_ns());
            }
            got
        } else {
            listener.wait_ids(left, |id| ids.push(id))?
        };
        let mut handed = false;
        for &id in &self.ids {
            // The notification of a sample a hit already took.
            let late = id.checked_sub(1).filter(|&i| {
                self.robots.get_mut(i).is_some_and(|r| std::mem::take(&mut r.notified_late))
            });
            if let Some(i) = late
                && !has_samples(states, i)?
            {
                continue;
            }
            woken.wake(id);
            handed = true;
        }
        Ok(got && handed)
    }

    /// Spins on the queues of the robots whose window is open until one has
    /// a sample (handed to `woken`; `true`) or every open window closed
    /// (misses; `false`).
    fn spin(
        &mut self,
        states: &[Option<Subscriber<RobotState>>],
        woken: &mut WokenRobots,
    ) -> Result<bool, RoleError> {
        let now = now_ns();
        let mut close = 0;
        self.open.clear();
        for (i, r) in self.robots.iter().enumerate() {
            let Some((at, closes)) = self.wake_at(r, now).filter(|(at, _)| *at <= now) else {
                continue;
            };
            close = close.max(closes);
            self.counts.spun(closes - at);
            self.open.push(i);
        }
        let mut polls = 0u32;
        loop {
            let mut found = false;
            for &i in &self.open {
                if has_samples(states, i)? {
                    let r = &mut self.robots[i];
                    (r.hit, r.notified_late, r.misses_in_row) = (true, true, 0);
                    woken.wake(i + 1);
                    found = true;
                }
            }
            if found {
                return Ok(true);
            }
            std::hint::spin_loop();
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(SPIN_CLOCK_EVERY) && now_ns() >= close {
                self.missed(close);
                return Ok(false);
            }
        }
    }

    /// Counts the robots spun for as misses (their windows closed by
    /// `close`); a robot that missed [`QUIET_AFTER`] in a row goes quiet.
    fn missed(&mut self, close: u64) {
        for &i in &self.open {
            let r = &mut self.robots[i];
            self.counts.misses += 1;
            r.misses_in_row += 1;
            if r.misses_in_row >= QUIET_AFTER {
                r.misses_in_row = 0;
                r.quiet_until_ns = close + QUIET_FOR.as_nanos() as u64;
            }
        }
    }
}
