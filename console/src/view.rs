//! What the web console shows of a swarm: the arena, every robot's latest
//! state and recent trail, the station's decision per robot (Z against its
//! threshold), the alerts, the recently settled ones and an event log.
//!
//! The view is fed by the console's bus loop (samples, decisions, alert
//! updates, replies, acknowledgements, the station's status) and read as two
//! JSON documents: [`Init`] (the layout and the trails, sent once per page
//! connection) and [`Frame`] (everything that changes, sent at most
//! [`FRAME_RATE`] times a second). Guarantees:
//! - bounded memory whatever the run's length: trails, settled alerts and
//!   the log are rings of fixed size;
//! - a sample or decision naming a robot outside the scenario, or with a
//!   non-finite position, is counted in [`ConsoleView::dropped`] and
//!   changes nothing;
//! - every number in the JSON is finite or `null` (JSON has no NaN).
//!
//! ```
//! use swarm_console::ConsoleView;
//! use swarm_operator::AlertBoard;
//! use swarm_runtime::msg::{Header, HumanTaskStatus, OperatorName, RobotState};
//!
//! let text = include_str!("../../deploy/scenarios/paper.toml");
//! let scenario = swarm_runtime::Scenario::parse(text, "paper.toml".as_ref()).unwrap();
//! let mut view = ConsoleView::new(&scenario, OperatorName::new("ana").unwrap());
//! let header = Header { robot: 2, t: 0.01, ..Header::default() };
//! let sample = RobotState {
//!     header,
//!     position: [1.0, 2.0],
//!     velocity: [0.0; 2],
//!     human: HumanTaskStatus::Idle,
//!     goal_reached: false,
//!     holding: false,
//!     command_id: 0,
//!     human_since: f64::NAN,
//! };
//! view.observe_state(&sample, 0);
//! let frame = view.frame(&AlertBoard::default(), 0);
//! assert_eq!(frame.robots[1].position, Some([1.0, 2.0]));
//! ```

use std::collections::VecDeque;

use serde::Serialize;
use swarm_operator::AlertBoard;
use swarm_operator::console::{describe_reply, describe_update, snake_case};
use swarm_runtime::Scenario;
use swarm_runtime::msg::{
    AckOutcome, ActionReply, AlertStateCode, AlertUpdate, CommandAck, DecisionState,
    HumanTaskStatus, OperatorName, ResponseCode, RobotState, StationStatus, Tier,
};

/// Most frames a page gets per second, whatever the number of robots.
pub const FRAME_RATE: u32 = 20;
/// Sim seconds between two points of a robot's trail.
pub const TRAIL_PERIOD: f64 = 0.1;
/// Points kept per trail (30 s at [`TRAIL_PERIOD`]).
pub const TRAIL_POINTS: usize = 300;
/// Settled alerts kept for the page.
const CLOSED_KEPT: usize = 20;
/// Log lines kept for the page.
const EVENTS_KEPT: usize = 100;

/// A number for JSON: `None` (written `null`) unless finite.
fn num(x: f64) -> Option<f64> {
    x.is_finite().then_some(x)
}

/// A point for JSON: `None` unless both coordinates are finite.
fn point(p: [f64; 2]) -> Option<[f64; 2]> {
    (p[0].is_finite() && p[1].is_finite()).then_some(p)
}

/// The layout and the trails: what a page needs once per connection.
#[derive(Debug, Clone, Serialize)]
pub struct Init {
    /// The console's operator name.
    pub operator: String,
    /// The scenario's layout.
    pub scenario: Layout,
    /// Robot `i + 1`'s recent path, oldest first.
    pub trails: Vec<Vec<[f64; 2]>>,
}

/// The scenario as the map draws it.
#[derive(Debug, Clone, Serialize)]
pub struct Layout {
    /// Scenario name.
    pub name: String,
    /// Control period (s).
    pub dt: f64,
    /// Simulated duration (s).
    pub horizon: f64,
    /// The arena rectangle.
    pub arena: ArenaView,
    /// Obstacle safety distance D (m): waypoints must keep it.
    pub safety_distance: f64,
    /// The obstacles.
    pub obstacles: Vec<ObstacleView>,
    /// The robots' starts and goals.
    pub robots: Vec<RobotLayout>,
}

/// The arena's corners.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ArenaView {
    /// Lower-left corner (m).
    pub min: [f64; 2],
    /// Upper-right corner (m).
    pub max: [f64; 2],
}

/// One obstacle.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct ObstacleView {
    /// Centre (m).
    pub position: [f64; 2],
    /// Physical radius (m).
    pub radius: f64,
}

/// One robot's start and goal.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RobotLayout {
    /// Robot id, 1-based.
    pub id: u32,
    /// Start (m).
    pub start: [f64; 2],
    /// Goal (m).
    pub goal: [f64; 2],
}

/// Everything that changes, as one page update.
#[derive(Debug, Clone, Serialize)]
pub struct Frame {
    /// Frame counter.
    pub seq: u64,
    /// Latest sim time seen (s).
    pub t: Option<f64>,
    /// Wall clock when the frame was made (ns since the Unix epoch).
    pub wall_ns: u64,
    /// Whether the console has stopped (the run is over).
    pub ended: bool,
    /// Every robot, by id.
    pub robots: Vec<RobotView>,
    /// The station's latest decision per robot, by id.
    pub decisions: Vec<DecisionView>,
    /// The open alerts, oldest raise first.
    pub alerts: Vec<AlertView>,
    /// The last settled alerts, newest last.
    pub closed: Vec<ClosedView>,
    /// The hold-all.
    pub hold: HoldView,
    /// The last log lines, `seq` increasing.
    pub events: Vec<EventLine>,
}

/// One robot now.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RobotView {
    /// Robot id.
    pub id: u32,
    /// Latest position (m); null before its first sample.
    pub position: Option<[f64; 2]>,
    /// Latest velocity (m/s).
    pub velocity: Option<[f64; 2]>,
    /// Whether it holds on a hold-all.
    pub holding: bool,
    /// Its human task: idle, running, done, aborted or cancelled.
    pub human: &'static str,
    /// Whether it has reached its goal.
    pub goal_reached: bool,
    /// The running human task's waypoint, if the console saw the answer.
    pub waypoint: Option<[f64; 2]>,
    /// Whether the station reports it lost.
    pub lost: bool,
}

/// The station's latest decision over one robot.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct DecisionView {
    /// Robot id.
    pub id: u32,
    /// Decision information Z (m).
    pub z: Option<f64>,
    /// The threshold Z is compared with (m).
    pub threshold: Option<f64>,
    /// The robot's latest episode, 1-based; 0 before the first.
    pub episode: u32,
    /// Whether that episode is open.
    pub episode_open: bool,
    /// The station's forecast: P(Z reaches the threshold within 5 s).
    pub p_within_5s: Option<f64>,
    /// The forecast's median time until Z reaches the threshold (s after
    /// the forecast); none: later than a minute or never.
    pub eta_p50_s: Option<f64>,
    /// How far the robot is beside its preset path (m, positive to the
    /// left of its direction of travel).
    pub sideways_offset: Option<f64>,
}

/// One open alert, with what this operator may do about it.
#[derive(Debug, Clone, Serialize)]
pub struct AlertView {
    /// The alert id as the consoles show it (`r2-e1`).
    pub id: String,
    /// Its robot.
    pub robot: u32,
    /// info, warning or error.
    pub tier: String,
    /// What raised it.
    pub cause: String,
    /// open or claimed.
    pub state: String,
    /// The holder of the claim; empty when open.
    pub by: String,
    /// Whether this console's operator holds it.
    pub mine: bool,
    /// When the claim's lease runs out (s).
    pub until: Option<f64>,
    /// Whether it was escalated for waiting unclaimed.
    pub escalated: bool,
    /// When it was raised (s).
    pub raised_at: Option<f64>,
    /// Z when it was raised (m).
    pub z: Option<f64>,
    /// The threshold then (m).
    pub threshold: Option<f64>,
    /// The robot's position then (m).
    pub position: Option<[f64; 2]>,
    /// The scenario's suggested waypoint, if any (m).
    pub suggested: Option<[f64; 2]>,
    /// The answers the station accepts.
    pub allowed: Vec<String>,
    /// One line for people.
    pub title: String,
    /// The details.
    pub message: String,
}

/// One settled alert.
#[derive(Debug, Clone, Serialize)]
pub struct ClosedView {
    /// The alert id.
    pub id: String,
    /// Its robot.
    pub robot: u32,
    /// responded, retracted or expired.
    pub state: String,
    /// Who answered (responded).
    pub by: String,
    /// The answer (responded), else `none`.
    pub response: String,
    /// When it settled (s).
    pub settled_at: Option<f64>,
}

/// The hold-all as the station reports it.
#[derive(Debug, Clone, Copy, Serialize, Default)]
pub struct HoldView {
    /// Whether every robot is told to hold.
    pub holding: bool,
}

/// One line of the event log.
#[derive(Debug, Clone, Serialize)]
pub struct EventLine {
    /// Increasing across the console's life.
    pub seq: u64,
    /// Sim time (s), if known.
    pub t: Option<f64>,
    /// info, warning or error.
    pub level: &'static str,
    /// What happened.
    pub text: String,
}

/// How serious a log line is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Level {
    /// Normal.
    Info,
    /// Worth a look.
    Warning,
    /// Something failed.
    Error,
}

impl Level {
    fn word(self) -> &'static str {
        match self {
            Level::Info => "info",
            Level::Warning => "warning",
            Level::Error => "error",
        }
    }

    fn of_tier(tier: Tier) -> Self {
        match tier {
            Tier::Info => Level::Info,
            Tier::Warning => Level::Warning,
            Tier::Error => Level::Error,
        }
    }
}

/// One robot as the console tracks it.
#[derive(Debug, Clone, Default)]
struct Track {
    state: Option<RobotState>,
    decision: Option<DecisionState>,
    trail: VecDeque<[f64; 2]>,
    /// Sim time of the trail's last point.
    trail_t: f64,
    /// The waypoint of the robot's latest human command, with its id.
    waypoint: Option<(u64, [f64; 2])>,
    lost: bool,
}

/// What the console knows of the swarm.
#[derive(Debug, Clone)]
pub struct ConsoleView {
    operator: OperatorName,
    layout: Layout,
    tracks: Vec<Track>,
    closed: VecDeque<ClosedView>,
    events: VecDeque<EventLine>,
    next_event: u64,
    frames: u64,
    t: f64,
    hold: HoldView,
    ended: bool,
    changed: bool,
    dropped: u64,
}

impl ConsoleView {
    /// An empty view of `scenario` for the operator `operator`.
    pub fn new(scenario: &Scenario, operator: OperatorName) -> Self {
        let robots = scenario
            .robots
            .iter()
            .zip(1..)
            .map(|(r, id)| RobotLayout { id, start: r.start, goal: r.goal })
            .collect();
        let layout = Layout {
            name: scenario.name.clone(),
            dt: scenario.dt,
            horizon: scenario.horizon,
            arena: ArenaView { min: scenario.arena.min, max: scenario.arena.max },
            safety_distance: scenario.control.safety_distance,
            obstacles: scenario
                .obstacles
                .iter()
                .map(|o| ObstacleView { position: o.position, radius: o.radius })
                .collect(),
            robots,
        };
        Self {
            operator,
            layout,
            tracks: vec![Track::default(); scenario.robot_count()],
            closed: VecDeque::new(),
            events: VecDeque::new(),
            next_event: 1,
            frames: 0,
            t: f64::NAN,
            hold: HoldView::default(),
            ended: false,
            changed: true,
            dropped: 0,
        }
    }

    /// Samples and decisions refused: a robot outside the scenario, or a
    /// non-finite position or time.
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// Whether anything changed since the last [`ConsoleView::frame`].
    pub fn changed(&self) -> bool {
        self.changed
    }

    fn track(&mut self, robot: u32) -> Option<&mut Track> {
        let i = usize::try_from(robot).ok()?.checked_sub(1)?;
        self.tracks.get_mut(i)
    }

    /// Takes a robot's state sample.
    pub fn observe_state(&mut self, s: &RobotState, _now_ns: u64) {
        let valid = s.header.t.is_finite() && point(s.position).is_some();
        let Some(track) = self.track(s.header.robot).filter(|_| valid) else {
            self.dropped += 1;
            return;
        };
        // Within a thousandth of a period: sim times are sums of dt.
        if track.trail.is_empty() || s.header.t - track.trail_t >= TRAIL_PERIOD * 0.999 {
            if track.trail.len() == TRAIL_POINTS {
                track.trail.pop_front();
            }
            track.trail.push_back(s.position);
            track.trail_t = s.header.t;
        }
        track.state = Some(*s);
        self.t = self.t.max(s.header.t);
        self.changed = true;
    }

    /// Takes the station's decision after one sample.
    pub fn observe_decision(&mut self, d: &DecisionState) {
        let Some(track) = self.track(d.header.robot) else {
            self.dropped += 1;
            return;
        };
        track.decision = Some(*d);
        self.changed = true;
    }

    /// Takes the station's status (lost robots, the hold).
    pub fn observe_status(&mut self, s: &StationStatus) {
        for (track, id) in self.tracks.iter_mut().zip(1..) {
            track.lost = s.lost.contains(id);
        }
        if self.hold.holding != s.holding {
            self.hold.holding = s.holding;
            let text = if s.holding {
                format!("every robot holds (hold-all by {})", s.hold_by)
            } else {
                "hold released: the robots move on".into()
            };
            self.log(Level::Warning, s.header.t, text);
        }
        self.changed = true;
    }

    /// Takes one alert update that changed the board (`changed`: what
    /// [`AlertBoard::apply`] returned; repeats add no log line).
    pub fn observe_update(&mut self, u: &AlertUpdate, changed: bool) {
        if !changed {
            return;
        }
        self.log(Level::of_tier(u.tier), u.header.t, describe_update(u, false));
        if u.state == AlertStateCode::Responded {
            let waypoint = match u.response {
                ResponseCode::InterveneAt => point(u.waypoint),
                ResponseCode::InterveneSuggested => point(u.suggested_waypoint),
                _ => None,
            };
            if let Some(track) = self.track(u.id.robot) {
                track.waypoint = waypoint.map(|w| (u.command_id, w));
            }
        }
        if u.is_final() {
            if self.closed.len() == CLOSED_KEPT {
                self.closed.pop_front();
            }
            self.closed.push_back(ClosedView {
                id: u.id.to_string(),
                robot: u.id.robot,
                state: snake_case(&format!("{:?}", u.state)),
                by: u.by.as_str().to_string(),
                response: snake_case(&format!("{:?}", u.response)),
                settled_at: num(u.settled_at),
            });
        }
        self.changed = true;
    }

    /// Takes the station's reply to one of this console's actions.
    pub fn observe_reply(&mut self, r: &ActionReply) {
        let level = if r.accepted { Level::Info } else { Level::Warning };
        self.log(level, r.header.t, describe_reply(r));
    }

    /// Takes a robot's acknowledgement of a command.
    pub fn observe_ack(&mut self, a: &CommandAck) {
        let (level, text) = match a.outcome {
            AckOutcome::Applied => {
                (Level::Info, format!("robot {} applied command {}", a.header.robot, a.command_id))
            }
            AckOutcome::Rejected => (
                Level::Error,
                format!(
                    "robot {} REJECTED command {}: {}",
                    a.header.robot,
                    a.command_id,
                    a.reason_str()
                ),
            ),
            AckOutcome::Duplicate => return,
        };
        self.log(level, a.header.t, text);
    }

    /// Adds a line to the event log at sim time `t` (NaN if unknown).
    pub fn log(&mut self, level: Level, t: f64, text: String) {
        if self.events.len() == EVENTS_KEPT {
            self.events.pop_front();
        }
        self.events.push_back(EventLine {
            seq: self.next_event,
            t: num(t),
            level: level.word(),
            text,
        });
        self.next_event += 1;
        self.changed = true;
    }

    /// Marks the console stopped: the next frame says so.
    pub fn end(&mut self) {
        self.ended = true;
        self.changed = true;
    }

    /// The layout and trails, for a page that connects.
    pub fn init(&self) -> Init {
        Init {
            operator: self.operator.as_str().to_string(),
            scenario: self.layout.clone(),
            trails: self.tracks.iter().map(|t| t.trail.iter().copied().collect()).collect(),
        }
    }

    /// The current frame, with the open alerts of `board`, made at wall
    /// `now_ns`; clears [`ConsoleView::changed`].
    pub fn frame(&mut self, board: &AlertBoard, now_ns: u64) -> Frame {
        self.changed = false;
        self.frames += 1;
        let robots = self.tracks.iter().zip(1..).map(|(track, id)| robot_view(track, id)).collect();
        let decisions = self
            .tracks
            .iter()
            .zip(1..)
            .map(|(track, id)| {
                let d = track.decision.unwrap_or_default();
                DecisionView {
                    id,
                    z: num(d.decision_info),
                    threshold: num(d.threshold),
                    episode: d.episode,
                    episode_open: d.episode_open,
                    p_within_5s: num(d.p_within_5s),
                    eta_p50_s: num(d.eta_p50_s),
                    sideways_offset: num(d.sideways_offset),
                }
            })
            .collect();
        Frame {
            seq: self.frames,
            t: num(self.t),
            wall_ns: now_ns,
            ended: self.ended,
            robots,
            decisions,
            alerts: board.iter().map(|u| alert_view(u, self.operator)).collect(),
            closed: self.closed.iter().cloned().collect(),
            hold: self.hold,
            events: self.events.iter().cloned().collect(),
        }
    }
}

fn robot_view(track: &Track, id: u32) -> RobotView {
    let s = track.state;
    let human = s.map_or(HumanTaskStatus::Idle, |s| s.human);
    let running = human == HumanTaskStatus::Running;
    let waypoint = track
        .waypoint
        .filter(|(command, _)| running && s.is_some_and(|s| s.command_id == *command))
        .map(|(_, w)| w);
    RobotView {
        id,
        position: s.and_then(|s| point(s.position)),
        velocity: s.and_then(|s| point(s.velocity)),
        holding: s.is_some_and(|s| s.holding),
        human: match human {
            HumanTaskStatus::Idle => "idle",
            HumanTaskStatus::Running => "running",
            HumanTaskStatus::Done => "done",
            HumanTaskStatus::Aborted => "aborted",
            HumanTaskStatus::Cancelled => "cancelled",
        },
        goal_reached: s.is_some_and(|s| s.goal_reached),
        waypoint,
        lost: track.lost,
    }
}

fn alert_view(u: &AlertUpdate, me: OperatorName) -> AlertView {
    let claimed = u.state == AlertStateCode::Claimed;
    AlertView {
        id: u.id.to_string(),
        robot: u.id.robot,
        tier: snake_case(&format!("{:?}", u.tier)),
        cause: snake_case(&format!("{:?}", u.cause)),
        state: snake_case(&format!("{:?}", u.state)),
        by: if claimed { u.by.as_str().to_string() } else { String::new() },
        mine: claimed && u.by == me,
        until: num(u.until),
        escalated: u.escalated,
        raised_at: num(u.raised_at),
        z: num(u.decision_info),
        threshold: num(u.threshold),
        position: point(u.position),
        suggested: point(u.suggested_waypoint),
        allowed: ResponseCode::ANSWERS
            .iter()
            .filter(|r| u.allows(**r))
            .map(|r| snake_case(&format!("{r:?}")))
            .collect(),
        title: u.title_str().to_string(),
        message: u.message_str().to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::msg::{AlertId, ChangeCode, Header};

    fn paper() -> Scenario {
        Scenario::parse(
            include_str!("../../deploy/scenarios/paper.toml"),
            std::path::Path::new("paper.toml"),
        )
        .unwrap()
    }

    fn me() -> OperatorName {
        OperatorName::new("ana").unwrap()
    }

    fn alert(change: ChangeCode, state: AlertStateCode, by: &str) -> AlertUpdate {
        let mut u = AlertUpdate {
            header: Header { robot: 2, t: 6.23, ..Header::default() },
            change,
            id: AlertId { deployment_start_ns: 1, robot: 2, episode: 1, revision: 0, shard: 0 },
            tier: Tier::Warning,
            state,
            by: OperatorName::new(by).unwrap_or_default(),
            allowed: ResponseCode::InterveneAt.bit() | ResponseCode::Supervise.bit(),
            raised_at: 6.23,
            ..AlertUpdate::default()
        };
        u.set_text("robot 2 may need help", "Z reached the threshold");
        u
    }

    /// A sample of `robot` at sim time `t` and `position`.
    fn sample(robot: u32, t: f64, position: [f64; 2]) -> RobotState {
        RobotState {
            header: Header { robot, t, ..Header::default() },
            position,
            velocity: [0.0; 2],
            human: HumanTaskStatus::Idle,
            goal_reached: false,
            holding: false,
            command_id: 0,
            human_since: f64::NAN,
        }
    }

    #[test]
    fn a_foreign_or_broken_sample_is_dropped_and_changes_nothing() {
        let mut view = ConsoleView::new(&paper(), me());
        let _ = view.frame(&AlertBoard::default(), 0);
        for (robot, position) in [(0, [1.0, 1.0]), (99, [1.0, 1.0]), (1, [f64::NAN, 1.0])] {
            view.observe_state(&sample(robot, 1.0, position), 0);
        }
        assert_eq!(view.dropped(), 3);
        assert!(!view.changed());
        assert!(view.frame(&AlertBoard::default(), 0).robots.iter().all(|r| r.position.is_none()));
    }

    #[test]
    fn trails_are_sampled_by_sim_time_and_bounded() {
        let mut view = ConsoleView::new(&paper(), me());
        for k in 0..10_000 {
            view.observe_state(&sample(1, k as f64 * 0.01, [k as f64 * 0.001, 0.0]), 0);
        }
        let init = view.init();
        assert_eq!(init.trails[0].len(), TRAIL_POINTS);
        let step = init.trails[0][1][0] - init.trails[0][0][0];
        assert!((step - TRAIL_PERIOD * 0.1).abs() < 1e-9, "one point per 0.1 s: {step}");
    }

    #[test]
    fn alerts_show_who_holds_them_and_what_may_be_answered() {
        let mut board = AlertBoard::default();
        let mut view = ConsoleView::new(&paper(), me());
        for (state, by, mine) in [
            (AlertStateCode::Open, "", false),
            (AlertStateCode::Claimed, "bo", false),
            (AlertStateCode::Claimed, "ana", true),
        ] {
            let u = alert(ChangeCode::Claimed, state, by);
            let changed = board.apply(&u);
            view.observe_update(&u, changed);
            let a = &view.frame(&board, 0).alerts[0];
            assert_eq!((a.state.as_str(), a.by.as_str(), a.mine), (u_state(state), by, mine));
            assert_eq!(a.allowed, ["intervene_at", "supervise"]);
            assert_eq!(a.id, "r2-e1");
        }
    }

    fn u_state(s: AlertStateCode) -> &'static str {
        if s == AlertStateCode::Open { "open" } else { "claimed" }
    }

    #[test]
    fn a_responded_alert_closes_and_the_waypoint_shows_while_the_task_runs() {
        let mut board = AlertBoard::default();
        let mut view = ConsoleView::new(&paper(), me());
        let raised = alert(ChangeCode::Raised, AlertStateCode::Open, "");
        let changed = board.apply(&raised);
        view.observe_update(&raised, changed);
        let mut done = alert(ChangeCode::Responded, AlertStateCode::Responded, "ana");
        done.response = ResponseCode::InterveneAt;
        done.waypoint = [13.0, 9.0];
        done.command_id = 7;
        done.settled_at = 7.0;
        let changed = board.apply(&done);
        view.observe_update(&done, changed);
        let running = RobotState {
            human: HumanTaskStatus::Running,
            command_id: 7,
            ..sample(2, 7.1, [5.0; 2])
        };
        view.observe_state(&running, 0);
        let frame = view.frame(&board, 0);
        assert!(frame.alerts.is_empty());
        assert_eq!(frame.closed[0].state, "responded");
        assert_eq!(frame.closed[0].response, "intervene_at");
        assert_eq!(frame.robots[1].waypoint, Some([13.0, 9.0]));
        assert!(frame.events.iter().any(|e| e.text.contains("r2-e1")));
        let json = serde_json::to_string(&frame).unwrap();
        assert!(!json.contains("NaN"), "{json}");
    }

    #[test]
    fn the_log_is_bounded_and_its_numbers_only_grow() {
        let mut view = ConsoleView::new(&paper(), me());
        for k in 0..500 {
            view.log(Level::Info, f64::NAN, format!("line {k}"));
        }
        let events = view.frame(&AlertBoard::default(), 0).events;
        assert_eq!(events.len(), EVENTS_KEPT);
        assert!(events.windows(2).all(|w| w[0].seq < w[1].seq));
        assert_eq!(events.last().map(|e| e.seq), Some(500));
    }
}
