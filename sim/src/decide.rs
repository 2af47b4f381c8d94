//! Re-deciding a recorded run offline (`swarm replay --decide`): the
//! recorded robot states go through the same [`RunObserver`] and
//! [`Station`] as the live station, as fast as they can be read, and the
//! crossings and episodes the station would have raised are set beside the
//! requests it did raise.
//!
//! What [`Decider`] guarantees:
//!
//! * **Same parameters, same decisions.** With the recorded scenario, seed
//!   and trigger (all from the recording's metadata) it raises exactly the
//!   recorded requests: the station is a pure function of each robot's
//!   samples in sequence order, and its decision noise is seeded per robot
//!   from the run seed.
//! * **Each robot's samples in sequence order.** Every decision of the
//!   station (Z, firing, episodes) reads only that robot's monitor, so the
//!   order across robots does not matter; within a robot, samples are fed in
//!   `seq` order whatever order the file holds them in, through a reorder
//!   window of [`REORDER_WINDOW`] samples (a sample displaced further is fed
//!   late and the station drops it as stale, as a live station would). The
//!   order across robots changes only the request numbering and the closest
//!   robot-to-robot approach, neither of which is a decision.
//! * **Post-intervention is marked.** The recorded trajectory already holds
//!   the operator's help: a crossing or episode at or after a robot's first
//!   recorded human task (its state's `human` first `Running`, or its first
//!   applied command acknowledgement) is marked post-intervention, because
//!   without the recorded intervention the trajectory would differ. A
//!   closed-loop what-if is `swarm sim` with the other parameters.
//! * **Bounded memory**: per robot a window of samples and the lists it
//!   reports; nothing grows with the number of samples.

use std::collections::VecDeque;
use std::fmt;
use std::path::Path;

use serde::Serialize;
use swarm_recording::{ReadError, RecordedMessage, RecordingReader, RunMetadata};
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{
    AckOutcome, HumanTaskStatus, InterventionRequest, RequestAction, RobotState,
};
use swarm_runtime::scenario::{Scenario, ScenarioError};
use swarm_runtime::topic::{Topic, TopicKind};
use swarm_station::episode::InterventionEpisode;
use swarm_station::threshold::ThresholdError;
use swarm_station::{MessageCounts, Station, TriggerKind};

use crate::observe::RunObserver;
use crate::record::{EventRow, TraceRow, TriggerTimes};

/// Samples of one robot held back to put them in sequence order.
pub const REORDER_WINDOW: usize = 64;

/// What to change from the recorded run's parameters.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Overrides {
    /// Compare Z with this threshold (m) instead of the designed one.
    pub threshold: Option<f64>,
    /// Design the threshold with this error cost c2 instead of the scenario's.
    pub c2: Option<f64>,
    /// Raise requests with this rule instead of the recorded one.
    pub trigger: Option<TriggerKind>,
}

/// Why a recording could not be re-decided.
#[derive(Debug, thiserror::Error)]
pub enum DecideError {
    /// The recording could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// The recorded scenario does not load in this build.
    #[error("the recorded scenario: {0}")]
    Scenario(#[from] ScenarioError),
    /// The recorded trigger is not one this build knows.
    #[error("the recorded trigger: {0}")]
    Trigger(String),
    /// No threshold can be designed from the (overridden) parameters.
    #[error("no threshold: {0}")]
    Threshold(#[from] ThresholdError),
    /// An override is out of range.
    #[error("{0}")]
    BadOverride(String),
}

/// A rising edge of the trigger in force.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Crossing {
    /// Sim time of the sample (s).
    pub t: f64,
    /// At or after the robot's first recorded human task.
    pub post_intervention: bool,
}

/// An episode the re-decided station opened.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct DecidedEpisode {
    /// The episode.
    #[serde(flatten)]
    pub episode: InterventionEpisode,
    /// Opened at or after the robot's first recorded human task.
    pub post_intervention: bool,
}

/// A request (raise or withdraw) of one robot, recorded or re-decided.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct RequestMark {
    /// Sim time of the sample that raised or withdrew it (s).
    pub t: f64,
    /// The robot's episode, 1-based.
    pub episode: u32,
    /// `raise`, `withdraw`, `forecast` or `forecast-cleared`.
    pub action: &'static str,
    /// Decision information Z then (m).
    pub decision_info: f64,
    /// The threshold Z was compared with (m).
    pub threshold: f64,
}

impl RequestMark {
    fn of(req: &InterventionRequest) -> Self {
        Self {
            t: req.header.t,
            episode: req.episode,
            action: match req.action {
                RequestAction::Raise => "raise",
                RequestAction::Withdraw => "withdraw",
                RequestAction::Forecast => "forecast",
                RequestAction::ForecastCleared => "forecast-cleared",
            },
            decision_info: req.decision_info,
            threshold: req.threshold,
        }
    }

    /// The same request: time, episode and action (Z and the threshold
    /// follow from them for the same parameters).
    fn same(&self, other: &Self) -> bool {
        self.t == other.t && self.episode == other.episode && self.action == other.action
    }
}

/// What re-deciding found for one robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobotDecisions {
    /// Robot id, 1-based.
    pub id: u32,
    /// Sim time of the robot's first recorded human task, if any.
    pub intervention_at: Option<f64>,
    /// Rising edges of the trigger in force (the HDDM's for `none`).
    pub crossings: Vec<Crossing>,
    /// Episodes the re-decided station opened.
    pub episodes: Vec<DecidedEpisode>,
    /// Requests the re-decided station raised or withdrew.
    pub requests: Vec<RequestMark>,
    /// Requests the recorded station raised or withdrew.
    pub recorded: Vec<RequestMark>,
    /// Whether both lists of requests are the same.
    pub same_as_recorded: bool,
    /// Rising edges of both rules.
    pub trigger_times: TriggerTimes,
}

/// What re-deciding a recording found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecideReport {
    /// The recorded scenario's name.
    pub scenario: String,
    /// The run seed (decision noise).
    pub seed: u64,
    /// The recorded trigger.
    pub recorded_trigger: String,
    /// The trigger re-decided with.
    pub trigger: &'static str,
    /// The threshold re-decided with (m).
    pub threshold: f64,
    /// The threshold the recorded scenario designs (m).
    pub designed_threshold: f64,
    /// Recorded states fed to the station.
    pub states: u64,
    /// States the file held out of sequence order (put back in order).
    pub reordered: u64,
    /// Messages of the file that did not decode (skipped).
    pub undecodable: u64,
    /// The station's counters (received, gaps, stale, ...).
    pub station: MessageCounts,
    /// The file ended without its footer; what was before the cut was read.
    pub truncated: bool,
    /// Per robot, robot 1 first.
    pub robots: Vec<RobotDecisions>,
}

/// What the decider knows of one robot's recording.
#[derive(Debug, Default)]
struct RobotLog {
    /// Samples held back, in `seq` order.
    window: VecDeque<RobotState>,
    intervention_at: Option<f64>,
    requests: Vec<RequestMark>,
    recorded: Vec<RequestMark>,
}

/// The recorded messages of one run, re-decided one at a time.
#[derive(Debug)]
pub struct Decider {
    observer: RunObserver,
    scenario: String,
    recorded_trigger: String,
    designed_threshold: f64,
    seed: u64,
    robots: Vec<RobotLog>,
    states: u64,
    reordered: u64,
    undecodable: u64,
    // The observer's per-sample outputs; cleared after each sample.
    rows: Vec<TraceRow>,
    events: Vec<EventRow>,
    requests: Vec<InterventionRequest>,
}

impl Decider {
    /// A decider for the run `metadata` describes, with `overrides`.
    pub fn for_recording(
        metadata: &RunMetadata,
        overrides: &Overrides,
    ) -> Result<Self, DecideError> {
        let origin = Path::new("recording:swarm.scenario");
        let scenario = Scenario::parse(&metadata.scenario_toml, origin)?;
        let trigger = match overrides.trigger {
            Some(t) => t,
            None => metadata.trigger.parse().map_err(DecideError::Trigger)?,
        };
        let mut decider = Self::new(&scenario, metadata.seed, trigger, overrides)?;
        decider.recorded_trigger.clone_from(&metadata.trigger);
        Ok(decider)
    }

    /// A decider for `scenario` run with `seed` and `trigger` (the recorded
    /// trigger is taken to be `trigger`), with the threshold overrides of
    /// `overrides` (its trigger is not looked at).
    pub fn new(
        scenario: &Scenario,
        seed: u64,
        trigger: TriggerKind,
        overrides: &Overrides,
    ) -> Result<Self, DecideError> {
        let designed_threshold = Station::new(scenario, trigger, seed)?.threshold().threshold;
        let station = match (overrides.threshold, overrides.c2) {
            (Some(_), Some(_)) => {
                return Err(DecideError::BadOverride(
                    "give either a threshold or a c2 to design one with, not both".into(),
                ));
            }
            (Some(z), None) if z.is_finite() && z > 0.0 => {
                Station::new(scenario, trigger, seed)?.with_threshold(z)
            }
            (Some(z), None) => {
                return Err(DecideError::BadOverride(format!("threshold {z} must be > 0")));
            }
            (None, Some(c2)) => {
                let mut redesigned = scenario.clone();
                redesigned.hddm.c2 = c2;
                Station::new(&redesigned, trigger, seed)?
            }
            (None, None) => Station::new(scenario, trigger, seed)?,
        };
        let n = scenario.robot_count();
        Ok(Self {
            observer: RunObserver::new(scenario, station),
            scenario: scenario.name.clone(),
            recorded_trigger: trigger.name().to_owned(),
            designed_threshold,
            seed,
            robots: (0..n)
                .map(|_| RobotLog {
                    window: VecDeque::with_capacity(REORDER_WINDOW + 1),
                    ..RobotLog::default()
                })
                .collect(),
            states: 0,
            reordered: 0,
            undecodable: 0,
            rows: Vec::with_capacity(1),
            events: Vec::with_capacity(4),
            requests: Vec::with_capacity(4),
        })
    }

    /// Takes in one recorded message: robot states are decided on (in each
    /// robot's sequence order), recorded requests and acknowledgements are
    /// noted, everything else is ignored.
    pub fn message(&mut self, topic: &Topic, payload: &Payload) {
        match (topic, payload) {
            (Topic::RobotState(_), Payload::RobotState(state)) => self.state(state),
            (Topic::Request(_), Payload::Request(req)) => {
                if let Some(log) = self.robot_log(req.header.robot) {
                    log.recorded.push(RequestMark::of(req));
                }
            }
            (Topic::CommandAck(_), Payload::CommandAck(ack))
                if ack.outcome == AckOutcome::Applied =>
            {
                if let Some(log) = self.robot_log(ack.header.robot) {
                    log.intervention_at =
                        Some(log.intervention_at.map_or(ack.header.t, |t| t.min(ack.header.t)));
                }
            }
            _ => {}
        }
    }

    /// Counts a message of the file that did not decode.
    pub fn undecodable(&mut self) {
        self.undecodable += 1;
    }

    fn robot_log(&mut self, robot: u32) -> Option<&mut RobotLog> {
        (robot as usize).checked_sub(1).and_then(|i| self.robots.get_mut(i))
    }

    /// Puts `state` into its robot's window in `seq` order and feeds the
    /// oldest sample once the window is full.
    fn state(&mut self, state: &RobotState) {
        let robot = state.header.robot;
        let Some(i) = (robot as usize).checked_sub(1).filter(|&i| i < self.robots.len()) else {
            // Not a robot of the scenario: the station counts and drops it.
            self.feed(state);
            return;
        };
        let log = &mut self.robots[i];
        let t = state.header.t;
        if state.human == HumanTaskStatus::Running && log.intervention_at.is_none_or(|at| t < at) {
            log.intervention_at = Some(t);
        }
        let seq = state.header.seq;
        if log.window.back().is_none_or(|last| last.header.seq <= seq) {
            log.window.push_back(*state);
        } else {
            let at = log.window.partition_point(|s| s.header.seq <= seq);
            log.window.insert(at, *state);
            self.reordered += 1;
        }
        if log.window.len() > REORDER_WINDOW
            && let Some(oldest) = log.window.pop_front()
        {
            self.feed(&oldest);
        }
    }

    /// Feeds one sample to the observer and notes the requests it made.
    fn feed(&mut self, state: &RobotState) {
        self.states += 1;
        let ok = self.observer.observe(
            state.header.robot,
            state,
            &mut self.rows,
            &mut self.events,
            &mut self.requests,
        );
        if ok.is_ok() {
            let i = state.header.robot as usize - 1;
            for req in &self.requests {
                self.robots[i].requests.push(RequestMark::of(req));
            }
        }
        self.rows.clear();
        self.events.clear();
        self.requests.clear();
    }

    /// Feeds the samples still held back and reports; `truncated` says the
    /// file was cut short.
    pub fn finish(mut self, truncated: bool) -> DecideReport {
        for i in 0..self.robots.len() {
            while let Some(state) = self.robots[i].window.pop_front() {
                self.feed(&state);
            }
        }
        let station = self.observer.station();
        let trigger = station.trigger();
        let robots = station
            .monitors()
            .iter()
            .zip(self.robots)
            .map(|(m, log)| {
                let post = |t: f64| log.intervention_at.is_some_and(|at| t >= at);
                let edges = m.firings(trigger);
                let same_as_recorded = log.requests.len() == log.recorded.len()
                    && log.requests.iter().zip(&log.recorded).all(|(a, b)| a.same(b));
                RobotDecisions {
                    id: m.id(),
                    intervention_at: log.intervention_at,
                    crossings: edges
                        .iter()
                        .map(|&t| Crossing { t, post_intervention: post(t) })
                        .collect(),
                    episodes: m
                        .episodes()
                        .episodes()
                        .iter()
                        .map(|e| DecidedEpisode { episode: *e, post_intervention: post(e.on) })
                        .collect(),
                    same_as_recorded,
                    requests: log.requests,
                    recorded: log.recorded,
                    trigger_times: TriggerTimes {
                        hddm: m.hddm_firings().to_vec(),
                        baseline: m.baseline_firings().to_vec(),
                    },
                }
            })
            .collect();
        DecideReport {
            scenario: self.scenario,
            seed: self.seed,
            recorded_trigger: self.recorded_trigger,
            trigger: trigger.name(),
            threshold: station.threshold().threshold,
            designed_threshold: self.designed_threshold,
            states: self.states,
            reordered: self.reordered,
            undecodable: self.undecodable,
            station: station.counts(),
            truncated,
            robots,
        }
    }
}

/// Messages handed from the reading thread to the deciding one at a time.
const BATCH: usize = 4096;

/// Re-decides the recording at `path` with `overrides`. A message that does
/// not decode is counted and skipped; a broken file structure ends the
/// reading with its error. One thread reads and decodes while this one
/// decides (the order of the messages is kept).
pub fn decide_recording(path: &Path, overrides: &Overrides) -> Result<DecideReport, DecideError> {
    let reader = RecordingReader::open(path)?;
    let metadata = reader.metadata();
    let mut decider = Decider::for_recording(metadata, overrides)?;
    std::thread::scope(|scope| {
        let (batches, received) = std::sync::mpsc::sync_channel(4);
        scope.spawn(|| read_batches(&reader, batches));
        for batch in received {
            for message in batch {
                match message {
                    Ok(m) => decider.message(&m.topic, &m.payload),
                    Err(ReadError::Decode { .. }) => decider.undecodable(),
                    Err(e) => return Err(DecideError::from(e)),
                }
            }
        }
        Ok(())
    })?;
    Ok(decider.finish(reader.truncated()))
}

/// What re-deciding reads: the states, the recorded requests beside the
/// re-decided ones, and the acks (a robot's first applied command marks
/// where its trajectory holds the operator's help). The decisions and views
/// are skipped undecoded.
const DECIDE_READS: [TopicKind; 3] =
    [TopicKind::RobotState, TopicKind::Request, TopicKind::CommandAck];

/// Reads `reader`'s messages into `batches` of [`BATCH`], until the end,
/// an error about the file's structure, or the receiver hanging up.
fn read_batches(
    reader: &RecordingReader,
    batches: std::sync::mpsc::SyncSender<Vec<Result<RecordedMessage, ReadError>>>,
) {
    let mut batch = Vec::with_capacity(BATCH);
    for message in reader.messages_of(&DECIDE_READS) {
        let fatal = matches!(&message, Err(e) if !matches!(e, ReadError::Decode { .. }));
        batch.push(message);
        if (batch.len() == BATCH || fatal)
            && batches.send(std::mem::replace(&mut batch, Vec::with_capacity(BATCH))).is_err()
        {
            return;
        }
        if fatal {
            return;
        }
    }
    // A send fails only when the decider stopped at an error: nothing is left to do.
    let _ = batches.send(batch);
}

impl fmt::Display for DecideReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{}: {} states re-decided with trigger {} (recorded {}), threshold {:.4} m \
             (designed {:.4} m), seed {}",
            self.scenario,
            self.states,
            self.trigger,
            self.recorded_trigger,
            self.threshold,
            self.designed_threshold,
            self.seed
        )?;
        if self.truncated {
            writeln!(
                f,
                "warning: the recording was cut short; read up to its last complete chunk"
            )?;
        }
        if self.undecodable > 0 || self.reordered > 0 {
            writeln!(
                f,
                "{} messages did not decode, {} states out of order",
                self.undecodable, self.reordered
            )?;
        }
        for r in &self.robots {
            write_robot(f, r)?;
        }
        writeln!(
            f,
            "(* post-intervention: at or after the robot's first recorded human task, on a trajectory that already holds the operator's help)"
        )
    }
}

/// One robot's lines of the text report.
fn write_robot(f: &mut fmt::Formatter<'_>, r: &RobotDecisions) -> fmt::Result {
    let mark = |post: bool| if post { "*" } else { "" };
    let at = r.intervention_at.map_or_else(|| "none".to_owned(), |t| format!("{t:.2} s"));
    writeln!(f, "robot {}: first recorded human task {at}", r.id)?;
    let crossings: Vec<String> =
        r.crossings.iter().map(|c| format!("{:.2}{}", c.t, mark(c.post_intervention))).collect();
    writeln!(f, "  crossings:  {}", list(&crossings))?;
    let episodes: Vec<String> = r
        .episodes
        .iter()
        .map(|d| {
            let e = &d.episode;
            let off = e.off.map_or_else(|| "open".to_owned(), |t| format!("{t:.2}"));
            format!(
                "#{} on {:.2}{} off {off} ({:?})",
                e.number,
                e.on,
                mark(d.post_intervention),
                e.outcome
            )
        })
        .collect();
    writeln!(f, "  episodes:   {}", list(&episodes))?;
    let marks = |reqs: &[RequestMark]| -> Vec<String> {
        reqs.iter().map(|q| format!("{} #{} at {:.2}", q.action, q.episode, q.t)).collect()
    };
    writeln!(f, "  requests:   {}", list(&marks(&r.requests)))?;
    let same = if r.same_as_recorded { "same" } else { "different" };
    writeln!(f, "  recorded:   {} ({same})", list(&marks(&r.recorded)))
}

fn list(items: &[String]) -> String {
    if items.is_empty() { "none".to_owned() } else { items.join(", ") }
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use nalgebra::Vector2;
    use swarm_agents::Robot;

    use super::*;

    /// The paper's scenario (deploy/scenarios/paper.toml).
    const PAPER: &str = include_str!("../../deploy/scenarios/paper.toml");
    const SEED: u64 = 3;

    fn paper() -> Scenario {
        Scenario::parse(PAPER, Path::new("paper.toml")).expect("test scenario parses")
    }

    /// The paper run with no operator: every robot's states for `seconds`,
    /// in time-major order (robot 1, 2, 3 of each step); robot 2 gets stuck.
    fn unhelped_run(seconds: f64) -> Vec<RobotState> {
        let scenario = Arc::new(paper());
        let mut robots: Vec<Robot> = (1..=3)
            .map(|id| Robot::new(scenario.clone(), id, SEED).expect("paper has robots 1-3"))
            .collect();
        let mut states = Vec::new();
        for k in 0..(seconds / scenario.dt) as u64 {
            let t = k as f64 * scenario.dt;
            let positions: Vec<Vector2<f64>> = robots.iter().map(Robot::position).collect();
            for (i, robot) in robots.iter_mut().enumerate() {
                let peers: Vec<Vector2<f64>> =
                    (0..3).filter(|&j| j != i).map(|j| positions[j]).collect();
                states.push(robot.step(t, &peers));
            }
        }
        states
    }

    fn decide(states: &[RobotState], overrides: &Overrides) -> DecideReport {
        let mut decider = Decider::new(&paper(), SEED, TriggerKind::Hddm, overrides)
            .expect("paper designs a threshold");
        for s in states {
            decider.message(&Topic::RobotState(s.header.robot), &Payload::RobotState(*s));
        }
        decider.finish(false)
    }

    #[test]
    fn raises_what_the_station_raises_on_the_same_states() {
        let states = unhelped_run(12.0);
        let report = decide(&states, &Overrides::default());
        let mut station = Station::new(&paper(), TriggerKind::Hddm, SEED).expect("threshold");
        let mut raised = Vec::new();
        for s in &states {
            let ingested = station.ingest(s).expect("simulated samples are valid");
            raised.extend(ingested.requests.iter().map(RequestMark::of));
        }
        let decided: Vec<RequestMark> =
            report.robots.iter().flat_map(|r| r.requests.iter().copied()).collect();
        assert_eq!(decided.len(), raised.len());
        assert!(decided.iter().zip(&raised).all(|(a, b)| a.same(b)), "{decided:?} vs {raised:?}");
        let robot2 = &report.robots[1];
        assert_eq!(robot2.episodes.len(), 1, "{report}");
        let on = robot2.episodes[0].episode.on;
        assert!((6.0..6.5).contains(&on), "robot 2 is stuck and crosses at {on}");
        assert_eq!(robot2.crossings, vec![Crossing { t: on, post_intervention: false }]);
        assert!(report.robots[0].episodes.is_empty() && report.robots[2].episodes.is_empty());
        assert_eq!((report.states, report.reordered), (states.len() as u64, 0));
    }

    #[test]
    fn order_across_robots_and_shuffles_within_the_window_change_no_decision() {
        let states = unhelped_run(10.0);
        let time_major = decide(&states, &Overrides::default());
        let mut robot_major = states.clone();
        robot_major.sort_by_key(|s| s.header.robot);
        // Each robot's samples swapped in pairs: out of order, within the window.
        let mut shuffled = robot_major.clone();
        for pair in shuffled.chunks_mut(2) {
            pair.reverse();
        }
        for other in
            [decide(&robot_major, &Overrides::default()), decide(&shuffled, &Overrides::default())]
        {
            for (a, b) in time_major.robots.iter().zip(&other.robots) {
                assert_eq!(
                    (&a.episodes, &a.crossings, &a.trigger_times),
                    (&b.episodes, &b.crossings, &b.trigger_times)
                );
                assert_eq!(a.requests.len(), b.requests.len());
                assert!(a.requests.iter().zip(&b.requests).all(|(x, y)| x.same(y)));
            }
        }
        assert!(decide(&shuffled, &Overrides::default()).reordered > 0);
    }

    #[test]
    fn crossings_at_or_after_the_first_human_task_are_post_intervention() {
        let mut states = unhelped_run(12.0);
        // Pretend the operator's task started for robot 2 at 6.5 s.
        for s in states.iter_mut().filter(|s| s.header.robot == 2 && s.header.t >= 6.5) {
            s.human = HumanTaskStatus::Running;
            s.command_id = 1;
            s.human_since = 6.5;
        }
        let designed = decide(&states, &Overrides::default());
        let late = decide(&states, &Overrides { threshold: Some(4.0), ..Overrides::default() });
        assert_eq!(designed.robots[1].intervention_at, Some(6.5));
        assert!(!designed.robots[1].crossings[0].post_intervention);
        let crossing = late.robots[1].crossings[0];
        assert!(crossing.t > 6.5 && crossing.post_intervention, "{late}");
        assert!(late.robots[1].episodes.iter().all(|e| e.post_intervention));
        assert_eq!(late.threshold, 4.0);
        assert!(format!("{late}").contains('*'));
    }

    #[test]
    fn a_redesigned_threshold_moves_the_crossing() {
        let states = unhelped_run(12.0);
        let designed = decide(&states, &Overrides::default());
        let costly = decide(&states, &Overrides { c2: Some(600.0), ..Overrides::default() });
        assert!(
            costly.threshold > designed.threshold,
            "{} vs {}",
            costly.threshold,
            designed.threshold
        );
        assert!(costly.robots[1].crossings[0].t > designed.robots[1].crossings[0].t);
        assert!(!costly.robots[1].same_as_recorded || costly.robots[1].recorded.is_empty());
    }

    #[test]
    fn bad_overrides_are_refused() {
        let both = Overrides { threshold: Some(3.0), c2: Some(10.0), trigger: None };
        let negative = Overrides { threshold: Some(-1.0), ..Overrides::default() };
        for o in [both, negative] {
            let e = Decider::new(&paper(), SEED, TriggerKind::Hddm, &o).unwrap_err();
            assert!(matches!(e, DecideError::BadOverride(_)), "{e}");
        }
    }

    #[test]
    fn recorded_requests_and_applied_acks_are_noted() {
        let states = unhelped_run(8.0);
        let mut decider = Decider::new(&paper(), SEED, TriggerKind::Hddm, &Overrides::default())
            .expect("threshold");
        let mut station = Station::new(&paper(), TriggerKind::Hddm, SEED).expect("threshold");
        for s in &states {
            decider.message(&Topic::RobotState(s.header.robot), &Payload::RobotState(*s));
            for req in station.ingest(s).expect("valid").requests {
                decider.message(
                    &Topic::Request(swarm_runtime::shard::Shard::WHOLE),
                    &Payload::Request(*req),
                );
            }
        }
        let report = decider.finish(false);
        assert!(report.robots.iter().all(|r| r.same_as_recorded), "{report}");
        assert_eq!(report.robots[1].recorded.len(), 1);
    }

    /// `robots` robots in lanes 0.29 m apart across the paper's obstacles,
    /// for `horizon` seconds.
    fn lanes(robots: u32, horizon: f64) -> (Scenario, String) {
        let head = PAPER.split("[[robots]]").next().expect("paper has robots");
        let tail = &PAPER[PAPER.find("[hddm]").expect("paper has [hddm]")..];
        let mut text = head.replace("horizon = 30.0", &format!("horizon = {horizon}"));
        for i in 0..robots {
            let y = 0.5 + 0.29 * f64::from(i);
            text.push_str(&format!("[[robots]]\nstart = [1.0, {y}]\ngoal = [29.0, {y}]\n"));
        }
        text.push_str(tail);
        (Scenario::parse(&text, Path::new("lanes.toml")).expect("lanes parse"), text)
    }

    /// Robot `id`'s state at step `k`: along its lane at 1 m/s to the goal,
    /// every eighth robot stuck at x = 10 (so its decision information grows).
    fn lane_state(scenario: &Scenario, id: u32, k: u64) -> RobotState {
        let r = &scenario.robots[id as usize - 1];
        let t = k as f64 * scenario.dt;
        let stop = if id.is_multiple_of(8) { 10.0 } else { r.goal[0] };
        let x = (r.start[0] + t).min(stop);
        let moving = x < stop;
        RobotState {
            header: swarm_runtime::msg::Header { robot: id, seq: k, t, sent_ns: 0 },
            position: [x, r.start[1]],
            velocity: [if moving { 1.0 } else { 0.0 }, 0.0],
            human: HumanTaskStatus::Idle,
            goal_reached: x >= r.goal[0],
            holding: false,
            command_id: 0,
            human_since: f64::NAN,
        }
    }

    /// The performance target: an hour of 64 robots at 100 Hz (23 million
    /// states) re-decided in under 60 s. Ignored by default (it writes a
    /// recording of several GB first); run with
    /// `cargo test -p swarm-sim --release decide::tests::an_hour -- --ignored --nocapture`.
    #[test]
    #[ignore = "writes a multi-GB recording; run by hand to measure"]
    fn an_hour_of_64_robots_is_re_decided_within_a_minute() {
        use swarm_recording::session::{Recording, RecordingOptions};
        let (scenario, toml) = lanes(64, 3600.0);
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("hour.mcap");
        let metadata = RunMetadata {
            scenario_name: scenario.name.clone(),
            scenario_toml: toml,
            seed: SEED,
            trigger: "hddm".into(),
            mode: "sim".into(),
            start_ns: 0,
            wire_versions: swarm_recording::wire_versions(),
            threshold: Default::default(),
            swarm_version: "test".into(),
        };
        let started = std::time::Instant::now();
        let mut recording =
            Recording::create(&path, &scenario, metadata, RecordingOptions::default())
                .expect("recording starts");
        for k in 0..scenario.steps() {
            for id in 1..=64 {
                let state = lane_state(&scenario, id, k);
                let log_ns = (state.header.t * 1e9).round() as u64;
                recording.record(Topic::RobotState(id), &state, log_ns).expect("recorded");
            }
        }
        let summary = recording.finish().expect("recording ends");
        eprintln!(
            "wrote {} states, {} MB, in {:.1} s",
            summary.messages,
            summary.bytes / 1_000_000,
            started.elapsed().as_secs_f64()
        );
        let started = std::time::Instant::now();
        let report = decide_recording(&path, &Overrides::default()).expect("re-decided");
        let secs = started.elapsed().as_secs_f64();
        eprintln!("re-decided {} states in {secs:.1} s", report.states);
        assert_eq!(report.states, 64 * 360_000);
        assert_eq!(report.robots.iter().filter(|r| !r.episodes.is_empty()).count(), 8);
        assert!(secs < 60.0, "re-deciding an hour of 64 robots took {secs:.1} s");
    }
}
