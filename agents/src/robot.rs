//! One autonomous robot: sensors, the NSBC task stack, the human task slot,
//! the controller and the plant, stepped at a fixed `dt`.
//!
//! The robot never waits for anyone (the paper's Assumption 1): [`Robot::step`]
//! needs only its own state and the latest peer positions it has. Human
//! commands arrive through [`Robot::handle_command`], which validates them and
//! is idempotent per command id, so a re-sent command is applied once. A
//! step allocates nothing.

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
    /// Taken: an intervention starts at the next step, a cancel ends the running task.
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
    sensor: ObstacleSensor,
    human: Option<ActiveHumanTask>,
    last_command: u64,
    status: HumanTaskStatus,
    human_since: f64,
    goal_reached_at: Option<f64>,
    seq: u64,
}

/// The robot tasks a stack may hold plus the human slot.
const MAX_TASKS: usize = 4;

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
            },
            robot_avoidance: scenario.inter_robot.map(|ir| DistanceAvoidance {
                safety_distance: ir.safety_distance,
                gain: ir.gain,
                activation: c.activation,
            }),
            obstacles: scenario.obstacles.iter().map(|o| Vector2::from(o.position)).collect(),
            sensor: ObstacleSensor { range: c.sensor_range },
            human: None,
            last_command: 0,
            status: HumanTaskStatus::Idle,
            human_since: f64::NAN,
            goal_reached_at: None,
            seq: 0,
            scenario,
        })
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

    /// Takes a human command; see [`CommandOutcome`].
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
        if cmd.command_id == self.last_command {
            return CommandOutcome::Duplicate;
        }
        match cmd.action {
            CommandAction::Intervene => {
                if let Some(problem) = self.scenario.waypoint_problem(cmd.waypoint) {
                    return CommandOutcome::Rejected(format!("waypoint {problem}"));
                }
                if !(cmd.gain.is_finite() && cmd.gain > 0.0) {
                    return CommandOutcome::Rejected(format!(
                        "gain {} must be finite and > 0",
                        cmd.gain
                    ));
                }
                if !(cmd.eps.is_finite() && cmd.eps > 0.0) {
                    return CommandOutcome::Rejected(format!(
                        "eps {} must be finite and > 0",
                        cmd.eps
                    ));
                }
                if cmd.timeout.is_nan() {
                    return CommandOutcome::Rejected("timeout is not a number".into());
                }
                self.human = Some(ActiveHumanTask {
                    task: HumanIntervention {
                        waypoint: Vector2::from(cmd.waypoint),
                        gain: cmd.gain,
                        eps: cmd.eps,
                    },
                    timeout: (cmd.timeout > 0.0 && cmd.timeout.is_finite()).then_some(cmd.timeout),
                    started_at: None,
                });
            }
            CommandAction::Cancel => {
                if self.human.take().is_some() {
                    self.status = HumanTaskStatus::Cancelled;
                }
            }
            CommandAction::Supervise => {}
        }
        self.last_command = cmd.command_id;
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
        if let Some(mut h) = self.human.take() {
            let started = *h.started_at.get_or_insert(t);
            self.human_since = started;
            self.status = if h.task.finished(p) {
                HumanTaskStatus::Done
            } else if h.timeout.is_some_and(|limit| t - started >= limit) {
                HumanTaskStatus::Aborted
            } else {
                outputs[0] = h.task.output(p);
                n = 1;
                self.human = Some(h);
                HumanTaskStatus::Running
            };
        }
        let heading = self.target.velocity(p);
        for kind in &self.scenario.control.priority {
            outputs[n] = match kind {
                TaskKind::Obstacles => self.obstacle_avoidance.output(
                    p,
                    self.sensor.sense(p, &self.obstacles),
                    heading,
                ),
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
            command_id: self.last_command,
            human_since: self.human_since,
        };
        self.seq += 1;
        state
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
        }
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
}
