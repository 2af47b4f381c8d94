//! The station's alert arbiter: the one authority over alerts and the
//! commands their answers produce.
//!
//! [`Arbiter`] is fed episode events (it never decides a crossing: the HDDM
//! stays a pure function of the samples), robot losses, operator actions and
//! time ticks, each with the caller's `now`. It guarantees:
//! - **Time is passed in and never runs back.** Every call first applies
//!   what is due by `now` (lease expiries, then escalations); an earlier or
//!   NaN `now` counts as the latest time seen. After every call no lease is
//!   past due and no alert waits open past its escalation deadline.
//! - **At most one unanswered alert per robot.** A newer alert about a robot
//!   supersedes its unanswered one (retracted, naming the new id), keeps its
//!   tier if higher (an escalation is never undone) and, within one episode,
//!   keeps its claim (the same decision is still pending for the same person).
//! - **First valid response wins.** Respond is allowed on an open alert (it
//!   claims and answers at once: a person who sees an alert nobody holds
//!   need not claim first) and on an alert the operator holds; on an alert
//!   another operator holds it is refused. Claims belong to the operator's
//!   name, so an operator restarted under its name keeps them.
//! - **One command per accepted response**, numbered from the arbiter's own
//!   counter, and one hold command per robot for hold-all / release-all.
//! - **Every state change is published once** ([`Outputs::changes`]), and
//!   every action is answered once per call (a repeat gets the first answer).
//!
//! Escalation: an open alert below error tier whose raise is older than the
//! escalation delay becomes error tier, once. The deadline runs from the
//! raise, not from the last release: a claim that lapses on an old alert is
//! exactly what a supervisor should see at once.
//!
//! A hold (the e-stop) does not stop arbitration: answers given while every
//! robot holds are accepted and their commands sent, and the robot keeps
//! holding until release-all (the hold outranks every task), so operators
//! can line up their decisions during a freeze. Any operator may release a
//! hold: whoever sees that it is safe to go on.
//!
//! A tick that changes nothing allocates nothing (the station's hot path
//! stays allocation-free); a change clones the alert once, for publishing.
//!
//! A robot lost with an unanswered alert gets an error-tier alert of the same
//! episode in its place; a robot lost while running a human task the station
//! commanded gets an error-tier alert offering to cancel it (retracted when
//! the task ends). A robot lost with no pending decision raises nothing: the
//! station status already marks it lost, and an alert asks for a decision.

use std::collections::{HashMap, VecDeque};

use swarm_runtime::scenario::{HumanTaskConfig, Point, Scenario};

use super::action::ActionReply;
use super::alert::{
    Alert, AlertId, AlertParameters, AlertRecord, AlertState, AllowedResponses, Cause,
    ResponseKind, RetractReason, TaskFailure, Tier,
};
use super::output::{AlertChange, ChangeKind, HoldStatus, Outputs, Snapshot};
mod actions;

use super::text;
use super::time::Seconds;
use super::waypoint::WaypointRules;

/// How long a claim lasts unless renewed.
pub const DEFAULT_LEASE: Seconds = Seconds(30.0);

/// How long an alert may wait unclaimed before it escalates: long enough
/// for a person who is watching to notice and claim it (HRI reaction times
/// are a few seconds), short against the lease, so a neglected robot is
/// shouted about well before a forgotten claim lapses.
pub const DEFAULT_ESCALATION_DELAY: Seconds = Seconds(15.0);

/// Task tolerance when the scenario gives the robot no human task (m), as
/// the console uses.
const DEFAULT_EPS: f64 = 0.075;

/// Answers kept for repeats. Re-sends of one request arrive within seconds
/// (the outbox's re-send interval); people act a few times a minute, so
/// this bounds memory against a flooding peer without forgetting a repeat.
const REMEMBERED_REQUESTS: usize = 4096;

/// How an arbiter is set up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArbiterConfig {
    /// The deployment's common start instant (wall ns); part of every alert id.
    pub deployment_start_ns: u64,
    /// The station shard this arbiter is ([`swarm_runtime::shard::Shard`]'s
    /// number, 0 for an unsharded station); part of every alert id.
    pub shard: u16,
    /// How long a claim lasts unless renewed.
    pub lease: Seconds,
    /// How long an alert may wait unclaimed before it escalates.
    pub escalation_delay: Seconds,
    /// The first command id. A robot applies a command id once, so a station
    /// that restarts must not count from the same start: pass a value above
    /// every id the deployment used (e.g. the station's own start in ns).
    pub first_command_id: u64,
}

impl ArbiterConfig {
    /// Defaults for the deployment started at `deployment_start_ns`.
    pub fn new(deployment_start_ns: u64) -> Self {
        Self {
            deployment_start_ns,
            shard: 0,
            lease: DEFAULT_LEASE,
            escalation_delay: DEFAULT_ESCALATION_DELAY,
            first_command_id: 1,
        }
    }
}

/// A configuration the arbiter cannot run with.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The lease is not a positive finite span.
    #[error("the claim lease {0} is not a positive finite span")]
    Lease(Seconds),
    /// The escalation delay is not a positive finite span.
    #[error("the escalation delay {0} is not a positive finite span")]
    EscalationDelay(Seconds),
    /// Command id 0 means "no command".
    #[error("the first command id must not be 0 (0 means no command)")]
    CommandIdZero,
}

/// What the station read about a robot when an episode changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Decision information Z (m).
    pub decision_info: f64,
    /// Threshold Z is compared with (m).
    pub threshold: f64,
    /// The robot's position (m).
    pub position: Point,
}

/// How a human task ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TaskEnd {
    /// Reached its waypoint.
    Completed,
    /// Cancelled by an operator.
    Cancelled,
    /// Timed out, or the robot refused the command.
    Failed(TaskFailure),
}

/// An episode event, as the station's episode tracker and acks report it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EpisodeInput {
    /// Episode `episode` (1-based) of `robot` opened: raise an alert.
    Opened {
        /// Robot, 1-based.
        robot: u32,
        /// Episode, 1-based.
        episode: u32,
        /// The readings at the crossing.
        reading: Reading,
    },
    /// The robot recovered before anyone answered: retract.
    Withdrawn {
        /// Robot, 1-based.
        robot: u32,
        /// Episode, 1-based.
        episode: u32,
    },
    /// The forecast says episode `episode` (the one to come) is likely
    /// soon: an info-tier pre-alert, unless a decision about the robot is
    /// already pending.
    Forecast {
        /// Robot, 1-based.
        robot: u32,
        /// The episode foretold, 1-based.
        episode: u32,
        /// The readings when the forecast reached its level.
        reading: Reading,
        /// P(Z reaches the threshold within 5 s).
        p_within_5s: f64,
    },
    /// The forecast of `episode` fell back: its pre-alert is retracted.
    ForecastCleared {
        /// Robot, 1-based.
        robot: u32,
        /// The episode foretold, 1-based.
        episode: u32,
    },
    /// The human task answering `episode` ended; a failure raises an
    /// error-tier alert if `episode` is the robot's latest.
    TaskEnded {
        /// Robot, 1-based.
        robot: u32,
        /// Episode, 1-based.
        episode: u32,
        /// How it ended.
        end: TaskEnd,
        /// The readings when it ended.
        reading: Reading,
    },
}

/// A robot's human task as the scenario describes it.
#[derive(Debug, Clone, Copy)]
struct HumanTask {
    suggested: Option<Point>,
    gain: f64,
    eps: f64,
    timeout: f64,
}

/// A human task the arbiter commanded that may still be running.
#[derive(Debug, Clone, Copy)]
struct RunningTask {
    episode: u32,
    parameters: AlertParameters,
}

/// A robot's human tasks as the scenario describes them: one per episode
/// it names, and one for every other episode.
#[derive(Debug, Clone)]
struct HumanTasks {
    by_episode: Vec<(u32, HumanTask)>,
    other: HumanTask,
}

impl HumanTasks {
    fn of(scenario: &Scenario, robot: u32) -> Self {
        let task = |t: Option<&HumanTaskConfig>| HumanTask {
            suggested: t.map(|t| t.waypoint),
            gain: t.and_then(|t| t.gain).unwrap_or(scenario.control.lambda_human),
            eps: t.map_or(DEFAULT_EPS, |t| t.eps),
            timeout: t.and_then(|t| t.timeout).unwrap_or(0.0),
        };
        let of_robot = || scenario.operator.tasks.iter().filter(|t| t.robot == robot);
        Self {
            by_episode: of_robot().filter_map(|t| Some((t.episode?, task(Some(t))))).collect(),
            other: task(of_robot().find(|t| t.episode.is_none())),
        }
    }

    /// The task of `episode`.
    fn of_episode(&self, episode: u32) -> HumanTask {
        self.by_episode.iter().find(|(e, _)| *e == episode).map_or(self.other, |(_, t)| *t)
    }
}

/// What the arbiter keeps per robot.
#[derive(Debug, Clone)]
struct RobotBook {
    tasks: HumanTasks,
    latest_episode: u32,
    running: Option<RunningTask>,
}

/// The alert arbiter of one deployment.
#[derive(Debug, Clone)]
pub struct Arbiter {
    config: ArbiterConfig,
    rules: WaypointRules,
    robots: Vec<RobotBook>,
    alerts: Vec<Alert>,
    now: Seconds,
    /// The station's command numbering. Not `swarm_operator::CommandIds`:
    /// the station does not depend on the operator crate, and its ids must
    /// start where the config says (a restart must not reuse them); once
    /// the station is the one authority, the operator numbers nothing.
    next_command_id: u64,
    commands_sent: u64,
    hold: Option<HoldStatus>,
    answered: HashMap<(String, u64), ActionReply>,
    answered_order: VecDeque<(String, u64)>,
    dropped_inputs: u64,
}

impl Arbiter {
    /// The arbiter of a deployment of `scenario`.
    pub fn new(scenario: &Scenario, config: ArbiterConfig) -> Result<Self, ConfigError> {
        let positive = |s: Seconds| s.0.is_finite() && s.0 > 0.0;
        if !positive(config.lease) {
            return Err(ConfigError::Lease(config.lease));
        }
        if !positive(config.escalation_delay) {
            return Err(ConfigError::EscalationDelay(config.escalation_delay));
        }
        if config.first_command_id == 0 {
            return Err(ConfigError::CommandIdZero);
        }
        let robots = (1..=scenario.robot_count() as u32)
            .map(|id| RobotBook {
                tasks: HumanTasks::of(scenario, id),
                latest_episode: 0,
                running: None,
            })
            .collect();
        Ok(Self {
            config,
            rules: WaypointRules::new(scenario),
            robots,
            alerts: Vec::new(),
            now: Seconds(f64::NEG_INFINITY),
            next_command_id: config.first_command_id,
            commands_sent: 0,
            hold: None,
            answered: HashMap::new(),
            answered_order: VecDeque::new(),
            dropped_inputs: 0,
        })
    }

    /// The latest time seen (negative infinity before the first call).
    pub fn now(&self) -> Seconds {
        self.now
    }

    /// Every alert so far, oldest first.
    pub fn alerts(&self) -> &[Alert] {
        &self.alerts
    }

    /// The alert `id`.
    pub fn alert(&self, id: AlertId) -> Option<&Alert> {
        self.alerts.iter().find(|a| a.id == id)
    }

    /// The hold in force, if any.
    pub fn hold(&self) -> Option<&HoldStatus> {
        self.hold.as_ref()
    }

    /// Episode inputs and losses for robots the scenario does not have.
    pub fn dropped_inputs(&self) -> u64 {
        self.dropped_inputs
    }

    /// What a console joining now needs: every unanswered alert and the hold.
    pub fn snapshot(&self) -> Snapshot {
        Snapshot {
            at: self.now,
            alerts: self.alerts.iter().filter(|a| !a.state.is_final()).cloned().collect(),
            hold: self.hold.clone(),
        }
    }

    /// The record of every alert, oldest first.
    pub fn records(&self) -> Vec<AlertRecord> {
        self.alerts.iter().map(Alert::record).collect()
    }

    /// Applies what is due by `now`: lease expiries, then escalations.
    pub fn tick(&mut self, now: Seconds, out: &mut Outputs) {
        self.advance(now, out);
    }

    /// Takes an episode event at `now`.
    pub fn episode(&mut self, now: Seconds, input: EpisodeInput, out: &mut Outputs) {
        self.advance(now, out);
        match input {
            EpisodeInput::Opened { robot, episode, reading } => {
                self.opened(robot, episode, reading, out);
            }
            EpisodeInput::Withdrawn { robot, episode } => {
                if self.book(robot).is_none() {
                    self.dropped_inputs += 1;
                } else if let Some(i) = self.pending_of(robot, Some(episode)) {
                    self.retract(i, RetractReason::Recovered, out);
                }
            }
            EpisodeInput::TaskEnded { robot, episode, end, reading } => {
                self.task_ended(robot, episode, end, reading, out);
            }
            EpisodeInput::Forecast { robot, episode, reading, p_within_5s } => {
                self.forecasted(robot, episode, reading, p_within_5s, out);
            }
            EpisodeInput::ForecastCleared { robot, episode } => {
                if self.book(robot).is_none() {
                    self.dropped_inputs += 1;
                } else if let Some(i) = self
                    .pending_of(robot, Some(episode))
                    .filter(|&i| self.alerts[i].cause == Cause::Forecast)
                {
                    self.retract(i, RetractReason::Recovered, out);
                }
            }
        }
    }

    /// `robot` was reported lost at `now`.
    pub fn robot_lost(&mut self, now: Seconds, robot: u32, out: &mut Outputs) {
        self.advance(now, out);
        let Some(book) = self.book(robot) else {
            self.dropped_inputs += 1;
            return;
        };
        let running = book.running;
        let (episode, parameters, allowed, waiting) = match self.pending_of(robot, None) {
            Some(i) if self.alerts[i].cause == Cause::Lost => return,
            Some(i) => {
                let a = &self.alerts[i];
                (a.id.episode, a.parameters, a.allowed, Some(a.id))
            }
            None => match running {
                Some(task) => {
                    let allowed =
                        AllowedResponses::of(&[ResponseKind::Cancel, ResponseKind::Supervise]);
                    (task.episode, task.parameters, allowed, None)
                }
                None => return,
            },
        };
        let (title, message) = text::lost(robot, episode, waiting);
        let draft = Draft { robot, episode, cause: Cause::Lost, tier: Tier::Error, title, message };
        self.raise(draft, parameters, allowed, out);
    }

    /// `robot`'s agent died beyond its restart policy at `now` (`how`: the
    /// launcher's words): an error-tier alert, once per robot, about its
    /// latest episode (superseding an alert still waiting), for a person
    /// to see to; the answer it allows is to supervise.
    pub fn robot_given_up(&mut self, now: Seconds, robot: u32, how: &str, out: &mut Outputs) {
        self.robot_gone(now, robot, text::given_up(robot, how), out);
    }

    /// `robot` is supervised by no station at `now` (`shard`: the lost
    /// shard that supervised it, which no standby took over): an
    /// error-tier alert as for [`Arbiter::robot_given_up`].
    pub fn robot_unsupervised(&mut self, now: Seconds, robot: u32, shard: &str, out: &mut Outputs) {
        self.robot_gone(now, robot, text::unsupervised(robot, shard), out);
    }

    /// `robot` went back to its own shard at `now`: this shard had taken
    /// it over, or named it unsupervised, while that shard was lost. Every
    /// alert of it not yet final is retracted, so what stands about the
    /// robot is its own shard's alone.
    pub fn robot_handed_back(&mut self, now: Seconds, robot: u32, out: &mut Outputs) {
        self.advance(now, out);
        for i in 0..self.alerts.len() {
            if self.alerts[i].id.robot == robot && !self.alerts[i].state.is_final() {
                self.retract(i, RetractReason::HandedBack, out);
            }
        }
    }

    /// The error-tier alert of a robot nobody sees to any more, with its
    /// `(title, message)`: once per title and robot (again only after it
    /// was handed back: its shard may be lost a second time).
    fn robot_gone(
        &mut self,
        now: Seconds,
        robot: u32,
        (title, message): (String, String),
        out: &mut Outputs,
    ) {
        self.advance(now, out);
        let Some(book) = self.book(robot) else {
            self.dropped_inputs += 1;
            return;
        };
        let handed_back = |a: &Alert| {
            matches!(a.state, AlertState::Retracted { reason: RetractReason::HandedBack, .. })
        };
        if self.alerts.iter().any(|a| a.id.robot == robot && a.title == title && !handed_back(a)) {
            return;
        }
        let episode = book.latest_episode.max(1);
        let parameters = match self.pending_of(robot, None) {
            Some(i) => self.alerts[i].parameters,
            None => parameters(
                Reading { decision_info: f64::NAN, threshold: f64::NAN, position: [f64::NAN; 2] },
                None,
            ),
        };
        let allowed = AllowedResponses::of(&[ResponseKind::Supervise]);
        let draft = Draft { robot, episode, cause: Cause::Lost, tier: Tier::Error, title, message };
        self.raise(draft, parameters, allowed, out);
    }

    /// The run ended at `now`: every unanswered alert expires.
    pub fn finish(&mut self, now: Seconds, out: &mut Outputs) {
        self.advance(now, out);
        let now = self.now;
        for a in self.alerts.iter_mut().filter(|a| !a.state.is_final()) {
            a.state = AlertState::Expired { at: now };
            publish(out, ChangeKind::Expired, now, a);
        }
    }
}

/// What a new alert says and is about.
struct Draft {
    robot: u32,
    episode: u32,
    cause: Cause,
    tier: Tier,
    title: String,
    message: String,
}

impl Arbiter {
    fn advance(&mut self, now: Seconds, out: &mut Outputs) {
        if now > self.now {
            self.now = now;
        }
        let (now, delay) = (self.now, self.config.escalation_delay);
        for a in self.alerts.iter_mut().filter(|a| !a.state.is_final()) {
            if let AlertState::Claimed { until, .. } = a.state
                && until <= now
            {
                a.state = AlertState::Open;
                publish(out, ChangeKind::LeaseExpired, now, a);
            }
            // A pre-alert waits for nobody: the crossing decides.
            let due = now >= a.raised_at + delay && a.cause != Cause::Forecast;
            if a.state == AlertState::Open && a.tier < Tier::Error && !a.escalated && due {
                a.tier = Tier::Error;
                a.escalated = true;
                a.message.push_str(&text::escalated(delay));
                publish(out, ChangeKind::Escalated, now, a);
            }
        }
    }

    fn book(&self, robot: u32) -> Option<&RobotBook> {
        (robot as usize).checked_sub(1).and_then(|i| self.robots.get(i))
    }

    fn book_mut(&mut self, robot: u32) -> Option<&mut RobotBook> {
        (robot as usize).checked_sub(1).and_then(|i| self.robots.get_mut(i))
    }

    /// The robot's unanswered alert (of `episode`, if given).
    fn pending_of(&self, robot: u32, episode: Option<u32>) -> Option<usize> {
        self.alerts.iter().rposition(|a| {
            a.id.robot == robot && episode.is_none_or(|e| a.id.episode == e) && !a.state.is_final()
        })
    }

    /// What a person may answer about episode `episode` of the robot of
    /// `book` now.
    fn allowed_for(&self, book: &RobotBook, episode: u32) -> AllowedResponses {
        let mut allowed =
            AllowedResponses::of(&[ResponseKind::InterveneAt, ResponseKind::Supervise]);
        if book.tasks.of_episode(episode).suggested.is_some() {
            allowed = allowed.with(ResponseKind::InterveneSuggested);
        }
        if book.running.is_some() {
            allowed = allowed.with(ResponseKind::Cancel);
        }
        allowed
    }

    fn opened(&mut self, robot: u32, episode: u32, reading: Reading, out: &mut Outputs) {
        let Some(book) = self.book_mut(robot) else {
            self.dropped_inputs += 1;
            return;
        };
        // A repeated or older episode (a feed replayed after a restart) is
        // already known.
        if episode <= book.latest_episode {
            return;
        }
        book.latest_episode = episode;
        let book = &self.robots[robot as usize - 1];
        let parameters = parameters(reading, book.tasks.of_episode(episode).suggested);
        let allowed = self.allowed_for(book, episode);
        let (title, message) = text::crossing(robot, &parameters, self.now);
        let draft =
            Draft { robot, episode, cause: Cause::Crossing, tier: Tier::Warning, title, message };
        self.raise(draft, parameters, allowed, out);
    }

    /// A pre-alert asks a person to watch, not to act: the decision comes
    /// with the crossing, whose alert supersedes it (keeping a claim, as
    /// within one episode). Its one answer, supervise, says "seen".
    fn forecasted(
        &mut self,
        robot: u32,
        episode: u32,
        reading: Reading,
        p5: f64,
        out: &mut Outputs,
    ) {
        let Some(book) = self.book(robot) else {
            self.dropped_inputs += 1;
            return;
        };
        // A foretold episode that has opened (a feed replayed late), or any
        // pending alert about the robot, outranks a forecast.
        if episode <= book.latest_episode || self.pending_of(robot, None).is_some() {
            return;
        }
        let parameters = parameters(reading, book.tasks.of_episode(episode).suggested);
        let allowed = AllowedResponses::of(&[ResponseKind::Supervise]);
        let (title, message) = text::forecast(robot, episode, p5, &parameters, self.now);
        let draft =
            Draft { robot, episode, cause: Cause::Forecast, tier: Tier::Info, title, message };
        self.raise(draft, parameters, allowed, out);
    }

    fn task_ended(
        &mut self,
        robot: u32,
        episode: u32,
        end: TaskEnd,
        reading: Reading,
        out: &mut Outputs,
    ) {
        let Some(book) = self.book_mut(robot) else {
            self.dropped_inputs += 1;
            return;
        };
        if book.running.is_some_and(|t| t.episode == episode) {
            book.running = None;
        }
        let latest = book.latest_episode == episode;
        let TaskEnd::Failed(failure) = end else {
            let lost = self
                .pending_of(robot, Some(episode))
                .filter(|&i| self.alerts[i].cause == Cause::Lost);
            if let Some(i) = lost {
                self.retract(i, RetractReason::TaskEnded, out);
            }
            return;
        };
        let cause = Cause::TaskFailed(failure);
        let known = self
            .alerts
            .iter()
            .any(|a| a.id.robot == robot && a.id.episode == episode && a.cause == cause);
        if !latest || known {
            return;
        }
        let book = &self.robots[robot as usize - 1];
        let parameters = parameters(reading, book.tasks.of_episode(episode).suggested);
        let allowed = self.allowed_for(book, episode);
        let (title, message) = text::task_failed(robot, episode, failure, &parameters);
        let draft = Draft { robot, episode, cause, tier: Tier::Error, title, message };
        self.raise(draft, parameters, allowed, out);
    }

    /// Raises the alert of `draft`, superseding the robot's unanswered one.
    fn raise(
        &mut self,
        draft: Draft,
        parameters: AlertParameters,
        allowed: AllowedResponses,
        out: &mut Outputs,
    ) {
        let Draft { robot, episode, cause, tier, title, mut message } = draft;
        let revision =
            self.alerts.iter().filter(|a| a.id.robot == robot && a.id.episode == episode).count();
        let id = AlertId {
            deployment_start_ns: self.config.deployment_start_ns,
            shard: self.config.shard,
            robot,
            episode,
            revision: u32::try_from(revision).unwrap_or(u32::MAX),
        };
        let now = self.now;
        let mut alert = Alert {
            id,
            tier,
            cause,
            escalated: false,
            title,
            message: String::new(),
            parameters,
            allowed,
            raised_at: now,
            first_claimed_at: None,
            state: AlertState::Open,
        };
        let superseded = self.pending_of(robot, None);
        if let Some(i) = superseded {
            let old = &self.alerts[i];
            alert.tier = alert.tier.max(old.tier);
            alert.escalated = old.escalated;
            if let AlertState::Claimed { by, until } = &old.state
                && old.id.episode == episode
            {
                alert.state = AlertState::Claimed { by: by.clone(), until: *until };
                alert.first_claimed_at = Some(now);
            }
            message.push_str(&text::supersedes(old.id, old.tier));
        }
        alert.message = message;
        publish(out, ChangeKind::Raised, now, &alert);
        self.alerts.push(alert);
        if let Some(i) = superseded {
            self.retract(i, RetractReason::Superseded { by: id }, out);
        }
    }

    fn retract(&mut self, i: usize, reason: RetractReason, out: &mut Outputs) {
        let now = self.now;
        let a = &mut self.alerts[i];
        a.state = AlertState::Retracted { reason, at: now };
        publish(out, ChangeKind::Retracted, now, a);
    }
}

/// The parameters of an alert raised on `reading`.
fn parameters(reading: Reading, suggested_waypoint: Option<Point>) -> AlertParameters {
    AlertParameters {
        decision_info: reading.decision_info,
        threshold: reading.threshold,
        position: reading.position,
        suggested_waypoint,
    }
}

/// Records one state change of `alert`.
fn publish(out: &mut Outputs, kind: ChangeKind, at: Seconds, alert: &Alert) {
    out.changes.push(AlertChange { kind, at, alert: alert.clone() });
}
