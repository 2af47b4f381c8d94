//! One autonomous robot: sensors, the NSBC task stack, the human task slot,
//! the controller and the plant, stepped at a fixed `dt`.
//!
//! The robot never waits for anyone (the paper's Assumption 1): [`Robot::step`]
//! needs only its own state and the latest peer positions it has. Human
//! commands arrive through [`Robot::handle_command`], which validates them and
//! is idempotent per command id within the station's incarnation: it
//! remembers the last [`RECENT_COMMANDS`] `(incarnation, id)` pairs it
//! applied, whatever their order, so a command re-sent after later ones
//! (an outbox re-sends every unacknowledged command) is applied once, and a
//! command of another incarnation (a forged one) never makes the station's
//! own a duplicate. A human task's gain, eps and timeout must lie within
//! the scenario's [`Bounds`](swarm_runtime::bounds::Bounds), so no command can drive the state to NaN. A
//! step allocates nothing.
//!
//! A hold (the e-stop of a hold-all) outranks every task, the human task
//! included: from the step that follows the [`CommandAction::Hold`] (the
//! same lockstep tick) until a [`CommandAction::Release`], the top of the
//! stack is a full-rank position-hold task, `v = kappa (p_hold - p)`
//! saturated at `v_max`: move-to-target with the hold point as its goal and
//! the tracking controller's gain `kappa`. Being full rank, nothing below it
//! moves the robot. The tracking controller integrates that velocity as for
//! any other, which acts as integral action: a steady wind is rejected
//! entirely, so the robot stays at the hold point instead of drifting
//! downwind, and gusts move it by centimetres. The tasks below keep their
//! state: a human task stays as it was, its timeout keeps running on sim
//! time (so it can end `Aborted` during a hold), and it drives the robot
//! again after the release. Every sample reports [`RobotState::holding`]
//! while the hold is in force.

use std::sync::Arc;

use nalgebra::Vector2;
use swarm_runtime::msg::{CommandAction, Header, HumanTaskStatus, InterventionCommand, RobotState};
use swarm_runtime::scenario::{Scenario, TaskKind};
use swarm_runtime::seed::{self, Stream};

use crate::controller::TrackingController;
use crate::nsbc::{TaskOutput, fuse};
use crate::plant::{GustWind, Plant};
use crate::sensor::ObstacleSensor;
use crate::tasks::{DistanceAvoidance, HumanIntervention, MoveToTarget};

/// What became of a command.
#[derive(Debug, Clone, PartialEq)]
pub enum CommandOutcome {
    /// Taken: an intervention starts at the next step, a cancel ends the
    /// running task, a hold holds from the next step, a release ends the hold.
    Applied,
    /// Already handled under this id; nothing changed.
    Duplicate,
    /// Refused, with the reason.
    Rejected(String),
}

/// A robot id that the scenario does not have.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("robot {id} does not exist: the scenario has robots 1..={count}")]
pub struct UnknownRobot {
    /// The id asked for.
    pub id: u32,
    /// Number of robots in the scenario.
    pub count: usize,
}

#[derive(Debug, Clone, Copy)]
struct ActiveHumanTask {
    task: HumanIntervention,
    timeout: Option<f64>,
    started_at: Option<f64>,
}

/// One robot of a scenario.
#[derive(Debug, Clone)]
pub struct Robot {
    id: u32,
    dt: f64,
    scenario: Arc<Scenario>,
    plant: Plant,
    controller: TrackingController,
    target: MoveToTarget,
    obstacle_avoidance: DistanceAvoidance,
    robot_avoidance: Option<DistanceAvoidance>,
    obstacles: Vec<Vector2<f64>>,
    /// Whether each obstacle's row is on (for the avoidance's hysteresis).
    obstacle_rows: Vec<bool>,
    sensor: ObstacleSensor,
    human: Option<ActiveHumanTask>,
    /// The hold task while a hold is in force.
    hold: Option<MoveToTarget>,
    /// `(incarnation, id)` applied lately, oldest overwritten first; id 0 is a free slot.
    recent_commands: [(u64, u64); RECENT_COMMANDS],
    next_recent: usize,
    /// Id of the latest human-task command (intervene, supervise, cancel),
    /// reported in [`RobotState::command_id`]; holds and releases leave it,
    /// so the station still sees how the human task it sent ends.
    human_command: u64,
    status: HumanTaskStatus,
    human_since: f64,
    goal_reached_at: Option<f64>,
    seq: u64,
}

/// The robot tasks a stack may hold plus the human and hold slots.
const MAX_TASKS: usize = 5;

/// Applied command ids a robot remembers to recognise re-sends. A station
/// has a few commands per robot in flight at once (an answer, a hold, its
/// release), so 16 is plenty.
pub const RECENT_COMMANDS: usize = 16;

impl Robot {
    /// Robot `id` (1-based) of `scenario`; `run_seed` seeds its wind.
    pub fn new(scenario: Arc<Scenario>, id: u32, run_seed: u64) -> Result<Self, UnknownRobot> {
        let config =
            *scenario.robot(id).ok_or(UnknownRobot { id, count: scenario.robot_count() })?;
        let c = &scenario.control;
        let start = Vector2::from(config.start);
        let wind = scenario
            .wind
            .as_ref()
            .map(|w| GustWind::new(w, scenario.dt, seed::derive(run_seed, Stream::Wind(id))));
        Ok(Self {
            id,
            dt: scenario.dt,
            plant: Plant::new(start, wind),
            controller: TrackingController::new(c.kappa, start),
            target: MoveToTarget {
                goal: Vector2::from(config.goal),
                gain: c.lambda_move,
                v_max: c.v_max,
            },
            obstacle_avoidance: DistanceAvoidance {
                safety_distance: c.safety_distance,
                gain: c.lambda_avoid,
                activation: c.activation,
                hysteresis: c.avoidance_hysteresis,
            },
            robot_avoidance: scenario.inter_robot.map(|ir| DistanceAvoidance {
                safety_distance: ir.safety_distance,
                gain: ir.gain,
                activation: c.activation,
                hysteresis: 0.0,
            }),
            obstacles: scenario.obstacles.iter().map(|o| Vector2::from(o.position)).collect(),
            obstacle_rows: vec![false; scenario.obstacles.len()],
            sensor: ObstacleSensor { range: c.sensor_range },
            human: None,
            hold: None,
            recent_commands: [(0, 0); RECENT_COMMANDS],
            next_recent: 0,
            human_command: 0,
            status: HumanTaskStatus::Idle,
            human_since: f64::NAN,
            goal_reached_at: None,
            seq: 0,
            scenario,
        })
    }

    /// Robot `id` going on from where an earlier process of it stopped: at
    /// `position`, its next sample numbered `seq`, its goal reached at
    /// `goal_reached_at` if it was. A restarted agent so neither teleports
    /// back to its start nor reuses a sequence number. (A human task or
    /// hold in force when it stopped is not resumed: the station sees the
    /// robot idle and decides again.)
    pub fn resume(
        scenario: Arc<Scenario>,
        id: u32,
        run_seed: u64,
        position: [f64; 2],
        seq: u64,
        goal_reached_at: Option<f64>,
    ) -> Result<Self, UnknownRobot> {
        let mut robot = Self::new(scenario, id, run_seed)?;
        let p = Vector2::from(position);
        robot.plant.place(p);
        robot.controller = TrackingController::new(robot.scenario.control.kappa, p);
        robot.seq = seq;
        robot.goal_reached_at = goal_reached_at;
        Ok(robot)
    }

    /// The robot's id, 1-based.
    pub fn id(&self) -> u32 {
        self.id
    }

    /// Current position (m).
    pub fn position(&self) -> Vector2<f64> {
        self.plant.position()
    }

    /// Sim time the goal was first within tolerance.
    pub fn goal_reached_at(&self) -> Option<f64> {
        self.goal_reached_at
    }

    /// Whether a human task is running.
    pub fn human_task_running(&self) -> bool {
        self.human.is_some()
    }

    /// Whether a hold is in force.
    pub fn holding(&self) -> bool {
        self.hold.is_some()
    }

    /// Takes a human command; see [`CommandOutcome`].
    ///
    /// A [`CommandAction::Hold`] holds the robot where it is now; a hold
    /// while already holding is applied and keeps the first hold point, so
    /// a repeated hold-all never creeps. A [`CommandAction::Release`] while
    /// not holding is applied and changes nothing rather than rejected: a
    /// release-all goes to every robot, and one that joined or restarted
    /// after the hold already is where the release wants it (free), so a
    /// rejection would only raise a false alarm, as re-pressing an e-stop
    /// reset does nothing. The waypoint, gain, eps and timeout of both are
    /// unused and not checked.
    pub fn handle_command(&mut self, cmd: &InterventionCommand) -> CommandOutcome {
        if cmd.header.robot != self.id {
            return CommandOutcome::Rejected(format!(
                "command {} is for robot {}, this is robot {}",
                cmd.command_id, cmd.header.robot, self.id
            ));
        }
        if cmd.command_id == 0 {
            return CommandOutcome::Rejected("command id 0 is reserved".into());
        }
        if self.recent_commands.contains(&(cmd.incarnation, cmd.command_id)) {
            return CommandOutcome::Duplicate;
        }
        match cmd.action {
            CommandAction::Intervene => {
                if let Some(problem) = self.scenario.waypoint_problem(cmd.waypoint) {
                    return CommandOutcome::Rejected(format!("waypoint {problem}"));
                }
                let bounds = self.scenario.bounds();
                let problem = bounds
                    .gain_problem(cmd.gain)
                    .or_else(|| bounds.eps_problem(cmd.eps))
                    .or_else(|| bounds.timeout_problem(cmd.timeout));
                if let Some(problem) = problem {
                    return CommandOutcome::Rejected(problem);
                }
                self.human = Some(ActiveHumanTask {
                    task: HumanIntervention {
                        waypoint: Vector2::from(cmd.waypoint),
                        gain: cmd.gain,
                        eps: cmd.eps,
                    },
                    timeout: (cmd.timeout > 0.0).then_some(cmd.timeout),
                    started_at: None,
                });
            }
            CommandAction::Cancel => {
                if self.human.take().is_some() {
                    self.status = HumanTaskStatus::Cancelled;
                }
            }
            CommandAction::Supervise => {}
            CommandAction::Hold => {
                let point = self.plant.position();
                let gain = self.scenario.control.kappa;
                self.hold.get_or_insert(MoveToTarget { goal: point, gain, ..self.target });
            }
            CommandAction::Release => self.hold = None,
        }
        if !matches!(cmd.action, CommandAction::Hold | CommandAction::Release) {
            self.human_command = cmd.command_id;
        }
        self.recent_commands[self.next_recent] = (cmd.incarnation, cmd.command_id);
        self.next_recent = (self.next_recent + 1) % RECENT_COMMANDS;
        CommandOutcome::Applied
    }

    /// One control step at sim time `t`: measures, decides, acts. `peers` are
    /// the other robots' latest positions. Returns the state sample of `t`.
    pub fn step(&mut self, t: f64, peers: &[Vector2<f64>]) -> RobotState {
        let p = self.plant.position();
        if self.goal_reached_at.is_none()
            && (self.target.goal - p).norm() < self.scenario.control.goal_tolerance
        {
            self.goal_reached_at = Some(t);
        }

        let mut outputs = [TaskOutput::inactive(); MAX_TASKS];
        let mut n = 0;
        // Full rank on top: while it holds, nothing below moves the robot.
        if let Some(hold) = &self.hold {
            outputs[n] = hold.output(p);
            n += 1;
        }
        if let Some(human) = self.human_output(t, p) {
            outputs[n] = human;
            n += 1;
        }
        let heading = self.target.velocity(p);
        for kind in &self.scenario.control.priority {
            outputs[n] = match kind {
                TaskKind::Obstacles => {
                    let sensor = self.sensor;
                    // An obstacle out of range is off (and unlatched).
                    let seen = self.obstacles.iter().zip(self.obstacle_rows.iter_mut()).filter_map(
                        |(o, on)| {
                            *on &= sensor.sees(p, *o);
                            sensor.sees(p, *o).then_some((*o, on))
                        },
                    );
                    self.obstacle_avoidance.output_latched(p, seen, heading)
                }
                TaskKind::Robots => self.robot_avoidance.map_or_else(TaskOutput::inactive, |a| {
                    a.output(p, peers.iter().copied(), heading)
                }),
                TaskKind::Target => self.target.output(p),
            };
            n += 1;
        }
        let v_d = fuse(&outputs[..n]);
        let u = self.controller.command(v_d, p, self.dt);
        let velocity = self.plant.step(u, self.dt);

        let state = RobotState {
            header: Header { robot: self.id, seq: self.seq, t, sent_ns: 0 },
            position: p.into(),
            velocity: velocity.into(),
            human: self.status,
            goal_reached: self.goal_reached_at.is_some(),
            holding: self.hold.is_some(),
            command_id: self.human_command,
            human_since: self.human_since,
        };
        self.seq += 1;
        state
    }

    /// Advances the human task at `t`, position `p`: ends it if it reached
    /// its waypoint or ran out of time, else returns its output.
    fn human_output(&mut self, t: f64, p: Vector2<f64>) -> Option<TaskOutput> {
        let mut h = self.human.take()?;
        let started = *h.started_at.get_or_insert(t);
        self.human_since = started;
        if h.task.finished(p) {
            self.status = HumanTaskStatus::Done;
            None
        } else if h.timeout.is_some_and(|limit| t - started >= limit) {
            self.status = HumanTaskStatus::Aborted;
            None
        } else {
            self.status = HumanTaskStatus::Running;
            self.human = Some(h);
            Some(h.task.output(p))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    const SCENARIO: &str = r#"
name = "unit"
dt = 0.01
horizon = 10.0
arena = { min = [0.0, 0.0], max = [30.0, 20.0] }
[control]
safety_distance = 1.5
lambda_move = 1.0
v_max = 1.0
lambda_avoid = 2.0
lambda_human = 1.0
kappa = 2.0
goal_tolerance = 0.05
sensor_range = 4.0
[[obstacles]]
position = [20.0, 18.0]
[[robots]]
start = [2.0, 2.0]
goal = [8.0, 5.0]
[hddm]
drift = 1.0
sigma = 1.2
c1 = 1.0
c2 = 60.0
p0 = 0.1
[baseline]
speed_below = 0.05
dwell = 0.5
"#;

    fn robot() -> Robot {
        let s = Scenario::parse(SCENARIO, Path::new("unit.toml")).unwrap();
        Robot::new(Arc::new(s), 1, 0).unwrap()
    }

    /// The unit robot in a strong steady wind with the UAV scenario's gusts.
    fn windy_robot() -> Robot {
        let toml =
            format!("{SCENARIO}[wind]\nmean = [0.3, -0.2]\ngust_sigma = 0.08\ngust_tau = 1.5\n");
        let s = Scenario::parse(&toml, Path::new("windy.toml")).unwrap();
        Robot::new(Arc::new(s), 1, 3).unwrap()
    }

    fn hold_command(id: u64, action: CommandAction) -> InterventionCommand {
        InterventionCommand {
            header: Header { robot: 1, ..Header::default() },
            command_id: id,
            episode: 0,
            action,
            ..InterventionCommand::default()
        }
    }

    /// Steps `r` `steps` times from sim time `t0`; returns the samples.
    fn run(r: &mut Robot, t0: f64, steps: usize) -> Vec<RobotState> {
        (0..steps).map(|k| r.step(t0 + k as f64 * 0.01, &[])).collect()
    }

    fn distance(s: &RobotState, point: Vector2<f64>) -> f64 {
        (Vector2::from(s.position) - point).norm()
    }

    fn intervene(id: u64, waypoint: [f64; 2]) -> InterventionCommand {
        InterventionCommand {
            header: Header { robot: 1, ..Header::default() },
            command_id: id,
            episode: 1,
            action: CommandAction::Intervene,
            waypoint,
            gain: 1.0,
            eps: 0.075,
            timeout: 0.0,
            incarnation: 0,
        }
    }

    #[test]
    fn gains_eps_and_timeouts_beyond_the_scenario_bounds_are_rejected() {
        let mut r = robot();
        let mut huge = intervene(1, [4.0, 2.0]);
        huge.gain = 1e300;
        assert!(
            matches!(r.handle_command(&huge), CommandOutcome::Rejected(m) if m.contains("gain"))
        );
        huge = intervene(2, [4.0, 2.0]);
        huge.eps = 1e300;
        assert!(
            matches!(r.handle_command(&huge), CommandOutcome::Rejected(m) if m.contains("eps"))
        );
        huge = intervene(3, [4.0, 2.0]);
        huge.timeout = f64::INFINITY;
        assert!(matches!(r.handle_command(&huge), CommandOutcome::Rejected(_)));
        for s in run(&mut r, 0.0, 50) {
            assert!(s.position.iter().chain(&s.velocity).all(|v| v.is_finite()), "{s:?}");
        }
        assert!(!r.human_task_running());
    }

    #[test]
    fn a_forged_command_of_another_incarnation_does_not_make_the_real_one_a_duplicate() {
        let mut r = robot();
        let mut forged = intervene(1, [0.0, 0.0]);
        forged.action = CommandAction::Supervise;
        forged.incarnation = 99;
        assert_eq!(r.handle_command(&forged), CommandOutcome::Applied);
        let mut real = intervene(1, [4.0, 2.0]);
        real.incarnation = 1_766_000_000;
        assert_eq!(r.handle_command(&real), CommandOutcome::Applied);
        assert!(r.human_task_running());
        assert_eq!(r.handle_command(&real), CommandOutcome::Duplicate);
    }

    #[test]
    fn lyapunov_function_never_increases_in_free_space() {
        let mut r = robot();
        let goal = Vector2::new(8.0, 5.0);
        let mut v_prev = f64::INFINITY;
        for k in 0..1000 {
            let v = 0.5 * (goal - r.position()).norm_squared();
            assert!(v <= v_prev + 1e-12, "V_T rose at step {k}: {v_prev} -> {v}");
            v_prev = v;
            r.step(k as f64 * 0.01, &[]);
        }
        assert!(r.goal_reached_at().is_some());
    }

    #[test]
    fn unknown_robot_is_an_error() {
        let s = Scenario::parse(SCENARIO, Path::new("unit.toml")).unwrap();
        let e = Robot::new(Arc::new(s), 9, 0).unwrap_err();
        assert_eq!(e.to_string(), "robot 9 does not exist: the scenario has robots 1..=1");
    }

    #[test]
    fn human_task_runs_once_per_id_and_reports_done() {
        let mut r = robot();
        assert_eq!(r.handle_command(&intervene(7, [4.0, 2.0])), CommandOutcome::Applied);
        assert_eq!(r.handle_command(&intervene(7, [4.0, 2.0])), CommandOutcome::Duplicate);
        let first = r.step(0.0, &[]);
        assert_eq!(first.human, HumanTaskStatus::Running);
        assert_eq!(first.human_since, 0.0);
        let mut t = 0.0;
        let done = loop {
            t += 0.01;
            let s = r.step(t, &[]);
            if s.human != HumanTaskStatus::Running {
                break s;
            }
        };
        assert_eq!(done.human, HumanTaskStatus::Done);
        assert_eq!(done.human_since, 0.0);
        assert!((Vector2::from(done.position) - Vector2::new(4.0, 2.0)).norm() < 0.075);
        // ln(2 / 0.075) s at gain 1.
        assert!((t - (2.0f64 / 0.075).ln()).abs() < 0.02, "t = {t}");
        assert!(!r.human_task_running());
    }

    #[test]
    fn bad_waypoints_are_rejected() {
        let mut r = robot();
        for wp in [[f64::NAN, 1.0], [100.0, 1.0], [20.1, 18.0]] {
            assert!(matches!(r.handle_command(&intervene(3, wp)), CommandOutcome::Rejected(_)));
        }
        let mut other = intervene(4, [4.0, 2.0]);
        other.header.robot = 2;
        assert!(matches!(r.handle_command(&other), CommandOutcome::Rejected(_)));
    }

    #[test]
    fn cancel_ends_the_task_and_timeout_aborts_it() {
        let mut r = robot();
        r.handle_command(&intervene(1, [4.0, 2.0]));
        r.step(0.0, &[]);
        let mut cancel = intervene(2, [0.0, 0.0]);
        cancel.action = CommandAction::Cancel;
        assert_eq!(r.handle_command(&cancel), CommandOutcome::Applied);
        assert_eq!(r.step(0.01, &[]).human, HumanTaskStatus::Cancelled);

        let mut slow = intervene(3, [25.0, 15.0]);
        slow.timeout = 0.5;
        r.handle_command(&slow);
        let statuses: Vec<_> = (0..60).map(|k| r.step(1.0 + k as f64 * 0.01, &[]).human).collect();
        assert_eq!(statuses[0], HumanTaskStatus::Running);
        assert_eq!(statuses[59], HumanTaskStatus::Aborted);
    }

    #[test]
    fn hold_stops_a_moving_robot_in_the_wind_and_release_resumes() {
        let mut r = windy_robot();
        let moving = run(&mut r, 0.0, 100);
        assert!(Vector2::from(moving[99].velocity).norm() > 0.5, "not moving: {:?}", moving[99]);
        assert!(moving.iter().all(|s| !s.holding));
        let point = r.position();
        assert_eq!(
            r.handle_command(&hold_command(1, CommandAction::Hold)),
            CommandOutcome::Applied
        );
        assert!(r.holding());
        let held = run(&mut r, 1.0, 200);
        // The first held sample already has the hold controller's near-zero speed.
        let first = Vector2::from(held[0].velocity).norm();
        assert!(first < 0.1, "first held speed {first}");
        assert!(held.iter().all(|s| s.holding));
        let drift = held.iter().map(|s| distance(s, point)).fold(0.0, f64::max);
        // The mean wind alone would carry a robot 0.7 m in these 2 s.
        assert!(drift < 0.05, "drifted {drift} m in 2 s of wind");
        let speed =
            held[100..].iter().map(|s| Vector2::from(s.velocity).norm()).fold(0.0, f64::max);
        assert!(speed < 0.2, "held speed {speed}");
        assert_eq!(held[199].command_id, 0, "a hold is not a human-task command");

        let goal = Vector2::new(8.0, 5.0);
        let before = (goal - r.position()).norm();
        assert_eq!(
            r.handle_command(&hold_command(2, CommandAction::Release)),
            CommandOutcome::Applied
        );
        assert!(!r.holding());
        let released = run(&mut r, 3.0, 100);
        assert!(released.iter().all(|s| !s.holding));
        assert!((goal - r.position()).norm() < before - 0.5, "no progress after release");
        run(&mut r, 4.0, 1000);
        assert!(r.goal_reached_at().is_some());
    }

    #[test]
    fn hold_outranks_a_running_human_task_which_resumes_after_release() {
        let mut r = windy_robot();
        let waypoint = Vector2::new(4.0, 2.0);
        r.handle_command(&intervene(5, waypoint.into()));
        run(&mut r, 0.0, 50);
        assert!(distance(&r.step(0.5, &[]), waypoint) > 0.5);
        let point = r.position();
        r.handle_command(&hold_command(6, CommandAction::Hold));
        let held = run(&mut r, 0.51, 200);
        for s in &held {
            assert!(s.holding);
            assert_eq!((s.human, s.command_id, s.human_since), (HumanTaskStatus::Running, 5, 0.0));
            assert!(distance(s, point) < 0.05, "moved while held: {s:?}");
        }
        assert!(r.human_task_running());
        r.handle_command(&hold_command(7, CommandAction::Release));
        let done = run(&mut r, 2.51, 1000)
            .into_iter()
            .find(|s| s.human != HumanTaskStatus::Running)
            .expect("the human task ends after the release");
        assert_eq!((done.human, done.command_id, done.holding), (HumanTaskStatus::Done, 5, false));
        assert!(distance(&done, waypoint) < 0.075);
    }

    #[test]
    fn human_timeout_runs_on_during_a_hold() {
        let mut r = robot();
        let mut slow = intervene(1, [25.0, 15.0]);
        slow.timeout = 0.5;
        r.handle_command(&slow);
        r.step(0.0, &[]);
        r.handle_command(&hold_command(2, CommandAction::Hold));
        let held = run(&mut r, 0.01, 60);
        assert_eq!(held[0].human, HumanTaskStatus::Running);
        assert_eq!((held[59].human, held[59].holding), (HumanTaskStatus::Aborted, true));
        assert!(!r.human_task_running());
    }

    #[test]
    fn holds_and_releases_are_idempotent_per_id() {
        let mut r = robot();
        run(&mut r, 0.0, 50);
        let point = r.position();
        assert_eq!(
            r.handle_command(&hold_command(3, CommandAction::Hold)),
            CommandOutcome::Applied
        );
        assert_eq!(
            r.handle_command(&hold_command(3, CommandAction::Hold)),
            CommandOutcome::Duplicate
        );
        run(&mut r, 0.5, 50);
        // A second hold-all keeps the first hold point.
        assert_eq!(
            r.handle_command(&hold_command(4, CommandAction::Hold)),
            CommandOutcome::Applied
        );
        let held = run(&mut r, 1.0, 50);
        assert!(held.iter().all(|s| s.holding && distance(s, point) < 1e-9));
        assert_eq!(
            r.handle_command(&hold_command(5, CommandAction::Release)),
            CommandOutcome::Applied
        );
        // Late re-sends of the holds do not hold again.
        for id in [3, 4] {
            let resent = r.handle_command(&hold_command(id, CommandAction::Hold));
            assert_eq!(resent, CommandOutcome::Duplicate);
        }
        assert_eq!(
            r.handle_command(&hold_command(5, CommandAction::Release)),
            CommandOutcome::Duplicate
        );
        assert!(!r.holding());
        // A release while free is applied and changes nothing.
        assert_eq!(
            r.handle_command(&hold_command(6, CommandAction::Release)),
            CommandOutcome::Applied
        );
        assert!(!r.step(1.5, &[]).holding);
        let mut other = hold_command(7, CommandAction::Hold);
        other.header.robot = 2;
        assert!(matches!(r.handle_command(&other), CommandOutcome::Rejected(_)));
        assert!(matches!(
            r.handle_command(&hold_command(0, CommandAction::Hold)),
            CommandOutcome::Rejected(_)
        ));
        assert!(!r.holding());
    }

    #[test]
    fn an_intervention_re_sent_after_a_hold_is_a_duplicate() {
        let mut r = robot();
        r.handle_command(&intervene(1, [4.0, 2.0]));
        r.handle_command(&hold_command(2, CommandAction::Hold));
        assert_eq!(r.handle_command(&intervene(1, [4.0, 2.0])), CommandOutcome::Duplicate);
        assert_eq!(r.step(0.0, &[]).command_id, 1);
    }
}
