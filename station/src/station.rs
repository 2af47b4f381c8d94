//! The data-processing station: one [`RobotMonitor`] per robot, fed with the
//! robots' state samples, raising and withdrawing intervention requests.
//!
//! The station is a pure function of the samples it is given (plus its seed
//! for decision noise): it never reads a clock, so the same samples give the
//! same decisions in the lockstep simulator and in a multi-process run.
//! Samples are checked before they touch any state, against the scenario's
//! [`Bounds`]: a sample for an unknown robot or published on another robot's
//! topic, with a non-finite value, a sim time outside the horizon, a
//! position or speed outside the arena's margin, a sequence number or time
//! that does not move forward, or a sequence number that jumps further than
//! the elapsed sim time allows is dropped and counted under its reason
//! ([`MessageCounts`]), so no sample can panic the station or lock out the
//! later real ones. Sequence gaps are counted.

use nalgebra::Vector2;
use serde::Serialize;
use swarm_runtime::bounds::Bounds;
use swarm_runtime::msg::{Header, InterventionRequest, RequestAction, RobotState};
use swarm_runtime::scenario::{Evidence, Scenario};
use swarm_runtime::seed::{self, Stream};

use crate::episode::{EpisodeEvent, EpisodeOutcome, EpisodeTracker};
use crate::forecast::{Forecast, Forecaster};
use crate::hddm::{DecisionAccumulator, PresetTrajectory};
use crate::pre_alert::{PreAlert, PreAlertChange};
use crate::seen::SeenPosition;
use crate::speed::SpeedEstimate;
use crate::threshold::{ThresholdDesign, ThresholdError, ThresholdSolution};
use crate::trigger::{FiringLog, LagCusum, SlowSpeedRule, TriggerKind};

/// Counters of what the station received: accepted, missed, and dropped
/// per reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct MessageCounts {
    /// Samples accepted.
    pub received: u64,
    /// Samples never seen: the sum of sequence-number jumps.
    pub gaps: u64,
    /// Samples dropped, per reason.
    pub dropped: DropCounts,
}

/// Samples the station dropped, per reason (one [`Dropped`] variant each).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct DropCounts {
    /// Samples whose sequence number or time is not past one already accepted.
    pub stale: u64,
    /// Samples for a robot the scenario does not have.
    pub unknown_robot: u64,
    /// Samples with non-finite time, position or velocity.
    pub malformed: u64,
    /// Samples whose header names another robot than their topic.
    pub wrong_topic: u64,
    /// Samples with a sim time outside `[0, horizon + slack]`.
    pub beyond_horizon: u64,
    /// Samples with a position or speed outside the arena's margin.
    pub outside_arena: u64,
    /// Samples whose sequence number jumps further than the elapsed sim time allows.
    pub seq_jump: u64,
    /// Samples refused before they were a state: a one-byte field (an
    /// enum, a bool) held a byte that is no value of its type.
    pub invalid_field: u64,
    /// Samples dated after the latest sim time the live station admits
    /// ([`Station::admit_until`]): ahead of the run's own clock.
    pub future: u64,
    /// Samples valid in every other way from a writer that is not the
    /// deployment's own ([`Station::refuse_foreign`]).
    pub foreign_writer: u64,
}

impl DropCounts {
    /// Samples dropped, all reasons.
    pub fn total(&self) -> u64 {
        self.stale
            + self.unknown_robot
            + self.malformed
            + self.wrong_topic
            + self.beyond_horizon
            + self.outside_arena
            + self.seq_jump
            + self.invalid_field
            + self.future
            + self.foreign_writer
    }

    /// Counts one drop under its reason.
    fn count(&mut self, dropped: Dropped) {
        *match dropped {
            Dropped::UnknownRobot(_) => &mut self.unknown_robot,
            Dropped::Malformed(_) => &mut self.malformed,
            Dropped::Stale(_) => &mut self.stale,
            Dropped::WrongTopic { .. } => &mut self.wrong_topic,
            Dropped::BeyondHorizon(_) => &mut self.beyond_horizon,
            Dropped::OutsideArena(_) => &mut self.outside_arena,
            Dropped::SeqJump(_) => &mut self.seq_jump,
            Dropped::InvalidField(_) => &mut self.invalid_field,
            Dropped::Future(_) => &mut self.future,
            Dropped::ForeignWriter(_) => &mut self.foreign_writer,
        } += 1;
    }
}

/// What the station knows about one robot.
#[derive(Debug, Clone)]
pub struct RobotMonitor {
    id: u32,
    preset: PresetTrajectory,
    accumulator: DecisionAccumulator,
    baseline: SlowSpeedRule,
    /// The speed the baseline reads.
    speed: SpeedEstimate,
    cusum: LagCusum,
    tracker: EpisodeTracker,
    hddm_log: FiringLog,
    baseline_log: FiringLog,
    cusum_log: FiringLog,
    last_seq: Option<u64>,
    received: u64,
    gaps: u64,
    last_z: f64,
    max_z: f64,
    last_t: f64,
    /// The noise on the positions the station judges.
    seen: SeenPosition,
    /// Z's trend and when the next forecast is due.
    forecaster: Forecaster,
    /// The latest forecast ([`Forecast::NONE`] before the first).
    forecast: Forecast,
    /// The forecast's pre-alert, if the scenario asks for one.
    pre_alert: Option<PreAlert>,
}

impl RobotMonitor {
    /// Robot id, 1-based.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Counts an accepted sample `seq` at `t` that left Z at `z`; returns
    /// how many samples its sequence number says were missed before it.
    fn accept(&mut self, seq: u64, t: f64, z: f64) -> u64 {
        let gap = seq - self.last_seq.map_or(0, |last| last + 1);
        self.gaps += gap;
        self.received += 1;
        self.last_seq = Some(seq);
        self.last_t = t;
        self.last_z = z;
        self.max_z = if self.max_z.is_nan() { z } else { self.max_z.max(z) };
        gap
    }

    /// The episode tracker.
    pub fn episodes(&self) -> &EpisodeTracker {
        &self.tracker
    }

    /// This robot's samples accepted, and never seen (the sum of its
    /// sequence-number jumps): its share of [`Station::counts`].
    pub fn received_and_gaps(&self) -> (u64, u64) {
        (self.received, self.gaps)
    }

    /// Latest decision information (m); NaN before the first sample.
    pub fn decision_info(&self) -> f64 {
        self.last_z
    }

    /// Largest decision information seen (m); NaN before the first sample.
    pub fn max_decision_info(&self) -> f64 {
        self.max_z
    }

    /// Sim time of the latest accepted sample; NaN before the first.
    pub fn last_sample_time(&self) -> f64 {
        self.last_t
    }

    /// The latest intervention forecast, renewed every
    /// [`crate::forecast::PERIOD`] of sim time ([`Forecast::NONE`] until a second
    /// of samples).
    pub fn forecast(&self) -> &Forecast {
        &self.forecast
    }

    /// The preset leaves again from `p` at `t`; Z falls back with it, which
    /// is no diffusion, so the forecast starts anew.
    fn retime(&mut self, p: Vector2<f64>, t: f64) {
        self.preset = self.preset.retimed(p, t);
        self.forecaster = Forecaster::default();
        self.forecast = Forecast::NONE;
    }

    /// Times the HDDM rule started firing.
    pub fn hddm_firings(&self) -> &[f64] {
        self.hddm_log.times()
    }

    /// Times the baseline rule started firing.
    pub fn baseline_firings(&self) -> &[f64] {
        self.baseline_log.times()
    }

    /// Times the CUSUM rule started firing.
    pub fn cusum_firings(&self) -> &[f64] {
        self.cusum_log.times()
    }

    /// Times the rule `trigger` started firing (the HDDM's for
    /// [`TriggerKind::None`], which asks nobody but still decides).
    pub fn firings(&self, trigger: TriggerKind) -> &[f64] {
        match trigger {
            TriggerKind::Baseline => self.baseline_firings(),
            TriggerKind::CusumLag => self.cusum_firings(),
            TriggerKind::Hddm | TriggerKind::None => self.hddm_firings(),
        }
    }
}

/// The station.
#[derive(Debug, Clone)]
pub struct Station {
    trigger: TriggerKind,
    /// Whether a completed human task re-times the robot's preset
    /// (`[hddm] retime_after_intervention`).
    retime: bool,
    /// What Z accumulates (`[hddm] evidence`).
    evidence: Evidence,
    threshold: ThresholdSolution,
    bounds: Bounds,
    monitors: Vec<RobotMonitor>,
    counts: MessageCounts,
    /// The latest sim time a sample may claim (infinite unless a clock says).
    admit_until: f64,
    request_seq: u64,
    events: Vec<EpisodeEvent>,
    requests: Vec<InterventionRequest>,
}

/// What one sample produced.
#[derive(Debug, Clone, Copy)]
pub struct Ingested<'a> {
    /// The robot's decision information after the sample (m).
    pub decision_info: f64,
    /// Whether the HDDM rule fires at this sample.
    pub hddm_firing: bool,
    /// Whether the baseline rule fires at this sample.
    pub baseline_firing: bool,
    /// The robot's latest episode number (0 before the first) and whether it is open.
    pub episode: (u32, bool),
    /// Episode changes.
    pub events: &'a [EpisodeEvent],
    /// Requests to publish (raise or withdraw).
    pub requests: &'a [InterventionRequest],
    /// The robot's latest intervention forecast ([`RobotMonitor::forecast`]).
    pub forecast: Forecast,
    /// How far the robot is beside its preset path, as the station sees it
    /// (m, positive to the left; [`PresetTrajectory::offset`]): its own
    /// signal, whatever the evidence is.
    pub sideways_offset: f64,
}

/// Why a sample was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Dropped {
    /// No such robot.
    #[error("sample for unknown robot {0}")]
    UnknownRobot(u32),
    /// Non-finite values.
    #[error("sample of robot {0} has non-finite values")]
    Malformed(u32),
    /// Not newer than an accepted sample.
    #[error("stale sample of robot {0}")]
    Stale(u32),
    /// Published on robot `topic`'s topic, but its header names robot `header`.
    #[error("sample on robot {topic}'s topic names robot {header}")]
    WrongTopic {
        /// The robot of the topic.
        topic: u32,
        /// The robot of the header.
        header: u32,
    },
    /// Sim time outside the horizon.
    #[error("sample of robot {0} lies beyond the horizon")]
    BeyondHorizon(u32),
    /// Position or speed outside the arena's margin.
    #[error("sample of robot {0} lies outside the arena")]
    OutsideArena(u32),
    /// Sequence number further ahead than the elapsed sim time allows.
    #[error("sample of robot {0} jumps its sequence number")]
    SeqJump(u32),
    /// Refused by the receiver before it was a state (a one-byte field held
    /// a byte that is no value; see `swarm_runtime::msg::Raw`).
    #[error("sample on robot {0}'s topic holds a field that is no value")]
    InvalidField(u32),
    /// Dated after the latest sim time admitted ([`Station::admit_until`]).
    #[error("sample of robot {0} is dated ahead of the run's clock")]
    Future(u32),
    /// Valid, but written by a process that is not the deployment's writer
    /// of the topic ([`Station::refuse_foreign`]).
    #[error("sample on robot {0}'s topic comes from a writer outside the deployment")]
    ForeignWriter(u32),
}

impl Station {
    /// A station for `scenario`, raising requests with `trigger`; `run_seed`
    /// seeds the decision noise.
    pub fn new(
        scenario: &Scenario,
        trigger: TriggerKind,
        run_seed: u64,
    ) -> Result<Self, ThresholdError> {
        let h = &scenario.hddm;
        let threshold = ThresholdDesign::of(h).solve()?;
        let monitors = scenario
            .robots
            .iter()
            .zip(1u32..)
            .map(|(r, id)| RobotMonitor {
                id,
                preset: PresetTrajectory::new(
                    r.start.into(),
                    r.goal.into(),
                    scenario.preset_speed(r),
                ),
                accumulator: DecisionAccumulator::new(
                    h.sigma_noise,
                    seed::derive(run_seed, Stream::DecisionNoise(id)),
                )
                .leaky(h.noise_time_constant),
                baseline: SlowSpeedRule::new(
                    scenario.baseline.speed_below,
                    scenario.baseline.dwell,
                ),
                speed: SpeedEstimate::new(&scenario.baseline, scenario.dt),
                cusum: LagCusum::new(scenario.cusum),
                tracker: EpisodeTracker::default(),
                hddm_log: FiringLog::default(),
                baseline_log: FiringLog::default(),
                cusum_log: FiringLog::default(),
                last_seq: None,
                received: 0,
                gaps: 0,
                last_z: f64::NAN,
                max_z: f64::NAN,
                last_t: f64::NAN,
                seen: SeenPosition::new(h.position_noise, run_seed, id),
                forecaster: Forecaster::default(),
                forecast: Forecast::NONE,
                // The forecast is of the HDDM's crossing: a station whose
                // episodes another rule drives foretells none of them.
                pre_alert: h.pre_alert.filter(|_| trigger == TriggerKind::Hddm).map(PreAlert::new),
            })
            .collect();
        Ok(Self {
            trigger,
            retime: h.retime_after_intervention,
            evidence: h.evidence,
            threshold,
            bounds: scenario.bounds(),
            monitors,
            counts: MessageCounts::default(),
            admit_until: f64::INFINITY,
            request_seq: 0,
            events: Vec::with_capacity(4),
            requests: Vec::with_capacity(4),
        })
    }

    /// The HDDM threshold design.
    pub fn threshold(&self) -> &ThresholdSolution {
        &self.threshold
    }

    /// The same station comparing Z with `threshold` (m) instead of the
    /// designed one (a what-if on a recording); the design's other figures
    /// (error rate, decision time, risk) stay those of the design.
    #[must_use]
    pub fn with_threshold(mut self, threshold: f64) -> Self {
        self.threshold.threshold = threshold;
        self
    }

    /// The trigger driving episodes.
    pub fn trigger(&self) -> TriggerKind {
        self.trigger
    }

    /// Message counters.
    pub fn counts(&self) -> MessageCounts {
        self.counts
    }

    /// All monitors, robot 1 first.
    pub fn monitors(&self) -> &[RobotMonitor] {
        &self.monitors
    }

    /// Feeds one state sample that arrived on robot `topic`'s topic:
    /// dropped and counted as [`Dropped::WrongTopic`] if its header names
    /// another robot, else as [`Station::ingest`].
    pub fn ingest_from(&mut self, topic: u32, state: &RobotState) -> Result<Ingested<'_>, Dropped> {
        if state.header.robot != topic {
            let dropped = Dropped::WrongTopic { topic, header: state.header.robot };
            self.counts.dropped.count(dropped);
            return Err(dropped);
        }
        self.ingest(state)
    }

    /// Refuses a sample that arrived on robot `topic`'s topic from a writer
    /// the deployment does not know: counted under the first reason
    /// [`Station::ingest_from`] would have dropped it for, else as
    /// [`Dropped::ForeignWriter`]. Nothing but the counts changes, so a
    /// process that forges a robot's states cannot take over its sequence
    /// (a forged sample one step ahead would make the real one stale).
    pub fn refuse_foreign(&mut self, topic: u32, state: &RobotState) -> Dropped {
        let id = state.header.robot;
        let monitor = (id as usize).checked_sub(1).and_then(|i| self.monitors.get(i));
        let dropped = if id != topic {
            Dropped::WrongTopic { topic, header: id }
        } else if let Some(m) = monitor {
            Self::check(&self.bounds, self.admit_until, m, state)
                .err()
                .unwrap_or(Dropped::ForeignWriter(topic))
        } else {
            Dropped::UnknownRobot(id)
        };
        self.counts.dropped.count(dropped);
        dropped
    }

    /// Counts `samples` that arrived on robot `topic`'s topic but were
    /// refused before they were a state ([`Dropped::InvalidField`]).
    pub fn count_invalid(&mut self, topic: u32, samples: u64) {
        for _ in 0..samples {
            self.counts.dropped.count(Dropped::InvalidField(topic));
        }
    }

    /// From now on, drops a sample dated after sim time `t`
    /// ([`Dropped::Future`]). A live station calls it before each drain with
    /// its clock's sim time plus a slack: a forged sample dated ahead within
    /// the horizon (with a sequence number to match) would otherwise make
    /// every real sample after it stale. Without it (the lockstep
    /// simulator, re-decisions of a recording) nothing is too new, and the
    /// station stays a function of its samples alone.
    pub fn admit_until(&mut self, t: f64) {
        self.admit_until = t;
    }

    /// Feeds one state sample; a dropped one changes nothing but the counts.
    pub fn ingest(&mut self, state: &RobotState) -> Result<Ingested<'_>, Dropped> {
        self.events.clear();
        self.requests.clear();
        let id = state.header.robot;
        let Some(m) = (id as usize).checked_sub(1).and_then(|i| self.monitors.get_mut(i)) else {
            self.counts.dropped.count(Dropped::UnknownRobot(id));
            return Err(Dropped::UnknownRobot(id));
        };
        if let Err(dropped) = Self::check(&self.bounds, self.admit_until, m, state) {
            self.counts.dropped.count(dropped);
            return Err(dropped);
        }
        let (seq, t) = (state.header.seq, state.header.t);
        let p = Vector2::from(state.position);
        let seen = m.seen.of(p);
        let lag = m.preset.lag(t, seen);
        let error = match self.evidence {
            Evidence::Norm => (m.preset.position(t) - seen).norm(),
            Evidence::Lag => lag,
        };
        let sideways_offset = m.preset.offset(seen);
        // Finite, in bounds and newer: checked above; a `None` is counted, not a panic.
        let Some(evidence) = m.accumulator.update(t, error) else {
            self.counts.dropped.count(Dropped::Malformed(id));
            return Err(Dropped::Malformed(id));
        };
        self.counts.gaps += m.accept(seq, t, evidence.z);
        self.counts.received += 1;
        if let Some(f) = m.forecaster.sample(t, evidence.z, self.threshold.threshold) {
            m.forecast = f;
        }

        let hddm = m.accumulator.crossed_up(&evidence, self.threshold.threshold);
        let speed = m.speed.update(t, Vector2::from(state.velocity), seen);
        let baseline = m.baseline.update(t, speed, state.goal_reached);
        let cusum = m.cusum.update(t, lag, state.goal_reached);
        m.hddm_log.record(t, hddm);
        m.baseline_log.record(t, baseline);
        m.cusum_log.record(t, cusum);
        let firing = match self.trigger {
            TriggerKind::Hddm => hddm,
            TriggerKind::Baseline => baseline,
            TriggerKind::CusumLag => cusum,
            TriggerKind::None => false,
        };
        m.tracker.update(state, firing, evidence.z, &mut self.events);
        let completed = |ev: &EpisodeEvent| matches!(ev, EpisodeEvent::Closed(e) if e.outcome == EpisodeOutcome::Completed);
        if self.retime && self.events.iter().any(completed) {
            // The schedule starts again from where the person left the
            // robot: the next sample's error (and Z) falls back.
            m.retime(p, t);
        }
        let episode = (
            m.tracker.episodes().last().map_or(0, |e| e.number),
            m.tracker.open_episode().is_some(),
        );
        let below = evidence.z < self.threshold.threshold;
        // A pre-alert rises only on a forecast made at this sample, from a Z
        // below the threshold: one made while Z was above it (after a
        // rescue, the paper's schedule) foretells nothing once Z falls back.
        let fresh = m.forecast.at == t;
        let pre = m.pre_alert.as_mut().filter(|_| fresh || episode.1 || !below).and_then(|pre| {
            let p5 = m.forecast.p_within[0];
            pre.update(p5, episode.1, below).map(|change| (change, p5))
        });
        let request = InterventionRequest {
            header: Header { robot: id, seq: 0, t, sent_ns: 0 },
            episode: 0,
            action: RequestAction::Raise,
            decision_info: evidence.z,
            threshold: self.threshold.threshold,
            position: state.position,
            p_within_5s: f64::NAN,
        };
        self.push_requests(request, pre, episode.0 + 1);
        let m = &self.monitors[id as usize - 1];
        Ok(Ingested {
            decision_info: evidence.z,
            hddm_firing: hddm,
            baseline_firing: baseline,
            episode,
            events: &self.events,
            requests: &self.requests,
            forecast: m.forecast,
            sideways_offset,
        })
    }

    /// Queues the requests of this sample's episode events and of its
    /// pre-alert change (about episode `next_episode`, the one to come),
    /// each a copy of `request` with its own action and number.
    fn push_requests(
        &mut self,
        request: InterventionRequest,
        pre: Option<(PreAlertChange, f64)>,
        next_episode: u32,
    ) {
        let episodes = self.events.iter().filter_map(|ev| match ev {
            EpisodeEvent::Opened(e) => Some((e.number, RequestAction::Raise, f64::NAN)),
            EpisodeEvent::Closed(e) if e.outcome == EpisodeOutcome::Withdrawn => {
                Some((e.number, RequestAction::Withdraw, f64::NAN))
            }
            EpisodeEvent::Closed(_) | EpisodeEvent::Applied(_) => None,
        });
        let forecast = pre.map(|(change, p5)| match change {
            PreAlertChange::Raise => (next_episode, RequestAction::Forecast, p5),
            PreAlertChange::Clear => (next_episode, RequestAction::ForecastCleared, p5),
        });
        for (episode, action, p_within_5s) in episodes.chain(forecast) {
            let header = Header { seq: self.request_seq, ..request.header };
            self.requests.push(InterventionRequest {
                header,
                episode,
                action,
                p_within_5s,
                ..request
            });
            self.request_seq += 1;
        }
    }

    /// Why `state` may not be fed to monitor `m`, if it may not.
    fn check(
        bounds: &Bounds,
        admit_until: f64,
        m: &RobotMonitor,
        state: &RobotState,
    ) -> Result<(), Dropped> {
        let (id, seq, t) = (m.id, state.header.seq, state.header.t);
        let finite =
            t.is_finite() && state.position.iter().chain(&state.velocity).all(|v| v.is_finite());
        if !finite {
            return Err(Dropped::Malformed(id));
        }
        if !bounds.time_ok(t) {
            return Err(Dropped::BeyondHorizon(id));
        }
        if !(bounds.position_ok(state.position) && bounds.velocity_ok(state.velocity)) {
            return Err(Dropped::OutsideArena(id));
        }
        let last = m.last_seq.map(|s| (s, m.last_t));
        if last.is_some_and(|(s, lt)| seq <= s || t <= lt) {
            return Err(Dropped::Stale(id));
        }
        if !bounds.seq_jump_ok(last, seq, t) {
            return Err(Dropped::SeqJump(id));
        }
        // Last: a sample wrong in another way as well is counted for that.
        if t > admit_until {
            return Err(Dropped::Future(id));
        }
        Ok(())
    }
}
