//! The swarm as one `foxglove.SceneUpdate`: the arena's border, every
//! obstacle with its safety disc, every robot's goal, every robot (body,
//! heading, label) and, while a human task is commanded, its waypoint with
//! a line from the robot to it.
//!
//! The update is built once from the scenario and then changed in place:
//! a robot's state moves its primitives, a command shows its waypoint, so
//! publishing a scene allocates nothing. Every publication carries the
//! whole scene (a few hundred bytes per robot and obstacle), so a viewer
//! that joins late or seeks in a recording needs no earlier message.

use foxglove::messages::{
    ArrowPrimitive, Color, CubePrimitive, CylinderPrimitive, LinePrimitive, Point3, Pose,
    Quaternion, SceneEntity, SceneUpdate, SpherePrimitive, TextPrimitive, Timestamp, Vector3,
    line_primitive,
};
use swarm_runtime::msg::{CommandAction, HumanTaskStatus, InterventionCommand, RobotState};
use swarm_runtime::scenario::{Point, Scenario};

use super::frame::{FRAME_ID, heading};

/// Diameter of a robot's body (m); the robots of a scenario are points.
const ROBOT_DIAMETER: f64 = 0.3;
/// Diameter of a goal's marker (m).
const GOAL_DIAMETER: f64 = 0.25;
/// Edge of a waypoint's marker (m).
const WAYPOINT_EDGE: f64 = 0.25;
/// Height of the flat shapes (obstacles, discs) above the arena's floor (m).
const FLAT: f64 = 0.02;

/// Colours of robots 1, 2, ...; robot `n` takes colour `(n - 1) % 8`.
const PALETTE: [[f64; 3]; 8] = [
    [0.12, 0.47, 0.71],
    [1.00, 0.50, 0.05],
    [0.17, 0.63, 0.17],
    [0.58, 0.40, 0.74],
    [0.55, 0.34, 0.29],
    [0.89, 0.47, 0.76],
    [0.50, 0.50, 0.50],
    [0.74, 0.74, 0.13],
];

/// Where a robot's entity keeps its human-task primitives while no task
/// is shown (swapped in and out, so showing one allocates nothing).
#[derive(Debug)]
struct Parked {
    cubes: Vec<CubePrimitive>,
    lines: Vec<LinePrimitive>,
}

/// The human task a robot was last commanded, while it is shown.
#[derive(Debug, Clone, Copy)]
struct Waypoint {
    command_id: u64,
    at: Point,
}

/// One robot's part of the scene.
#[derive(Debug)]
struct RobotPart {
    /// Index of the robot's entity in the update.
    entity: usize,
    parked: Parked,
    waypoint: Option<Waypoint>,
    /// The latest command whose task ended or was refused (0: none).
    finished: u64,
    position: Point,
    yaw: f64,
}

/// How a shown human task ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct TaskEnd {
    /// The command whose task ended.
    pub command_id: u64,
    /// How it ended (done, aborted or cancelled).
    pub status: HumanTaskStatus,
}

/// The scene of one scenario, updated in place.
#[derive(Debug)]
pub(super) struct Scene {
    update: SceneUpdate,
    robots: Vec<RobotPart>,
}

impl Scene {
    /// The scene of `scenario`: its arena, obstacles, goals and robots at
    /// their start positions, heading to their goals.
    pub fn new(scenario: &Scenario) -> Self {
        let mut update = SceneUpdate {
            deletions: Vec::new(),
            entities: vec![arena(scenario), obstacles(scenario), goals(scenario)],
        };
        let robots = scenario
            .robots
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let yaw = heading(r.goal, r.start);
                update.entities.push(robot(i, r.start, yaw));
                RobotPart {
                    entity: update.entities.len() - 1,
                    parked: Parked { cubes: vec![waypoint_cube()], lines: vec![waypoint_line(i)] },
                    waypoint: None,
                    finished: 0,
                    position: r.start,
                    yaw,
                }
            })
            .collect();
        Self { update, robots }
    }

    /// Robot `index`'s (0-based) latest position and heading, and the end
    /// of its shown human task if this state reports it.
    pub fn robot_state(&mut self, index: usize, state: &RobotState) -> Option<TaskEnd> {
        let part = &mut self.robots[index];
        part.position = state.position;
        let [vx, vy] = state.velocity;
        // A robot at rest keeps the heading it had.
        if vx.is_finite() && vy.is_finite() && vx.hypot(vy) > 1e-6 {
            part.yaw = vy.atan2(vx);
        }
        let ended = part.waypoint.filter(|w| {
            w.command_id == state.command_id
                && matches!(
                    state.human,
                    HumanTaskStatus::Done | HumanTaskStatus::Aborted | HumanTaskStatus::Cancelled
                )
        });
        if let Some(w) = ended {
            self.robots[index].finished = w.command_id;
            self.show_waypoint(index, None);
        }
        self.place_robot(index);
        ended.map(|w| TaskEnd { command_id: w.command_id, status: state.human })
    }

    /// Robot `index`'s heading (rad): the direction of its latest velocity.
    pub fn yaw(&self, index: usize) -> f64 {
        self.robots[index].yaw
    }

    /// Shows an `Intervene` command's waypoint until the robot's task ends.
    /// A late re-send of a command whose task already ended shows nothing.
    pub fn command(&mut self, index: usize, command: &InterventionCommand) {
        let shown = command.action == CommandAction::Intervene
            && command.command_id != self.robots[index].finished
            && command.waypoint.iter().all(|v| v.is_finite());
        if shown {
            let waypoint = Waypoint { command_id: command.command_id, at: command.waypoint };
            self.show_waypoint(index, Some(waypoint));
            self.place_robot(index);
        }
    }

    /// Hides the waypoint of `command_id` (the robot refused it).
    pub fn rejected(&mut self, index: usize, command_id: u64) {
        if self.robots[index].waypoint.is_some_and(|w| w.command_id == command_id) {
            self.robots[index].finished = command_id;
            self.show_waypoint(index, None);
        }
    }

    /// The whole scene, every entity stamped `at`.
    pub fn update(&mut self, at: Timestamp) -> &SceneUpdate {
        for entity in &mut self.update.entities {
            entity.timestamp = Some(at);
        }
        &self.update
    }

    fn show_waypoint(&mut self, index: usize, waypoint: Option<Waypoint>) {
        let part = &mut self.robots[index];
        let entity = &mut self.update.entities[part.entity];
        if part.waypoint.is_some() != waypoint.is_some() {
            std::mem::swap(&mut entity.cubes, &mut part.parked.cubes);
            std::mem::swap(&mut entity.lines, &mut part.parked.lines);
        }
        part.waypoint = waypoint;
    }

    /// Moves robot `index`'s primitives to its position, heading and waypoint.
    fn place_robot(&mut self, index: usize) {
        let part = &self.robots[index];
        let entity = &mut self.update.entities[part.entity];
        let body = pose(part.position, FLAT + ROBOT_DIAMETER / 2.0, 0.0);
        entity.spheres[0].pose = Some(body);
        entity.arrows[0].pose = Some(pose(part.position, FLAT + ROBOT_DIAMETER / 2.0, part.yaw));
        entity.texts[0].pose = Some(pose(part.position, FLAT + ROBOT_DIAMETER * 1.5, 0.0));
        if let Some(w) = part.waypoint {
            entity.cubes[0].pose = Some(pose(w.at, FLAT + WAYPOINT_EDGE / 2.0, 0.0));
            let points = &mut entity.lines[0].points;
            points[0] = point(part.position, FLAT);
            points[1] = point(w.at, FLAT);
        }
    }
}

fn entity(id: String) -> SceneEntity {
    SceneEntity { frame_id: FRAME_ID.to_owned(), id, ..SceneEntity::default() }
}

fn arena(scenario: &Scenario) -> SceneEntity {
    let [x0, y0] = scenario.arena.min;
    let [x1, y1] = scenario.arena.max;
    let corners = [[x0, y0], [x1, y0], [x1, y1], [x0, y1]];
    SceneEntity {
        lines: vec![LinePrimitive {
            r#type: line_primitive::Type::LineLoop as i32,
            pose: Some(pose([0.0, 0.0], 0.0, 0.0)),
            thickness: 2.0,
            scale_invariant: true,
            points: corners.iter().map(|&c| point(c, 0.0)).collect(),
            color: Some(rgba([0.3, 0.3, 0.3], 1.0)),
            ..LinePrimitive::default()
        }],
        ..entity("arena".to_owned())
    }
}

/// Each obstacle as a dark disc of its radius inside a light disc of the
/// scenario's safety distance.
fn obstacles(scenario: &Scenario) -> SceneEntity {
    let safety = 2.0 * scenario.control.safety_distance;
    let disc = |at: Point, diameter: f64, z: f64, color: Color| CylinderPrimitive {
        pose: Some(pose(at, z, 0.0)),
        size: Some(Vector3 { x: diameter, y: diameter, z: FLAT }),
        bottom_scale: 1.0,
        top_scale: 1.0,
        color: Some(color),
    };
    let cylinders = scenario
        .obstacles
        .iter()
        .flat_map(|o| {
            [
                disc(o.position, safety, FLAT / 2.0, rgba([0.95, 0.6, 0.1], 0.2)),
                disc(o.position, 2.0 * o.radius, FLAT * 1.5, rgba([0.15, 0.15, 0.15], 1.0)),
            ]
        })
        .collect();
    SceneEntity { cylinders, ..entity("obstacles".to_owned()) }
}

fn goals(scenario: &Scenario) -> SceneEntity {
    let (spheres, texts) = scenario
        .robots
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let marker = SpherePrimitive {
                pose: Some(pose(r.goal, FLAT, 0.0)),
                size: Some(Vector3 { x: GOAL_DIAMETER, y: GOAL_DIAMETER, z: FLAT }),
                color: Some(robot_color(i, 0.5)),
            };
            (marker, label(r.goal, GOAL_DIAMETER, format!("goal {}", i + 1), robot_color(i, 1.0)))
        })
        .unzip();
    SceneEntity { spheres, texts, ..entity("goals".to_owned()) }
}

fn robot(index: usize, at: Point, yaw: f64) -> SceneEntity {
    let color = robot_color(index, 1.0);
    SceneEntity {
        spheres: vec![SpherePrimitive {
            pose: Some(pose(at, FLAT + ROBOT_DIAMETER / 2.0, 0.0)),
            size: Some(Vector3 { x: ROBOT_DIAMETER, y: ROBOT_DIAMETER, z: ROBOT_DIAMETER }),
            color: Some(color),
        }],
        arrows: vec![ArrowPrimitive {
            pose: Some(pose(at, FLAT + ROBOT_DIAMETER / 2.0, yaw)),
            shaft_length: 0.4,
            shaft_diameter: 0.05,
            head_length: 0.15,
            head_diameter: 0.12,
            color: Some(color),
        }],
        texts: vec![label(at, ROBOT_DIAMETER * 1.5, format!("robot {}", index + 1), color)],
        ..entity(format!("robot {}", index + 1))
    }
}

/// A waypoint is a red cube for every robot; the line to it carries the
/// robot's colour.
fn waypoint_cube() -> CubePrimitive {
    CubePrimitive {
        pose: None,
        size: Some(Vector3 { x: WAYPOINT_EDGE, y: WAYPOINT_EDGE, z: WAYPOINT_EDGE }),
        color: Some(rgba([0.85, 0.1, 0.1], 0.9)),
    }
}

fn waypoint_line(index: usize) -> LinePrimitive {
    LinePrimitive {
        r#type: line_primitive::Type::LineStrip as i32,
        pose: Some(pose([0.0, 0.0], 0.0, 0.0)),
        thickness: 2.0,
        scale_invariant: true,
        points: vec![Point3::default(); 2],
        color: Some(robot_color(index, 0.8)),
        ..LinePrimitive::default()
    }
}

fn label(at: Point, height: f64, text: String, color: Color) -> TextPrimitive {
    TextPrimitive {
        pose: Some(pose(at, FLAT + height, 0.0)),
        billboard: true,
        font_size: 14.0,
        scale_invariant: true,
        color: Some(color),
        text,
    }
}

fn robot_color(index: usize, alpha: f64) -> Color {
    rgba(PALETTE[index % PALETTE.len()], alpha)
}

fn rgba([r, g, b]: [f64; 3], a: f64) -> Color {
    Color { r, g, b, a }
}

fn point([x, y]: Point, z: f64) -> Point3 {
    Point3 { x, y, z }
}

/// The pose at `(x, y, z)` turned by `yaw` (rad) about the vertical axis.
pub(super) fn pose([x, y]: Point, z: f64, yaw: f64) -> Pose {
    let half = yaw / 2.0;
    Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(Quaternion { x: 0.0, y: 0.0, z: half.sin(), w: half.cos() }),
    }
}
