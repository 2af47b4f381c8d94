//! Whether a waypoint a person picked may be sent to a robot.
//!
//! [`WaypointRules::check`] accepts a point only if it is finite, inside the
//! arena (borders included) and at least the control safety distance from
//! every obstacle's centre. The safety distance, not the obstacle's radius
//! (the scenario's own rule for its files): a point typed by hand under time
//! pressure gets the conservative rule, since the human task runs at top
//! priority, above obstacle avoidance, and drives the robot straight there.
//! The scenario's suggested waypoint is not checked here: its author placed
//! it deliberately (the paper's (14, 9) is 1.41 m from an obstacle, inside
//! D = 1.5 m, to pull robot 2 past it) and scenario validation already
//! keeps it in the arena and out of every obstacle's body.

use serde::Serialize;
use swarm_runtime::scenario::{Arena, Point, Scenario, distance};

/// Why a picked waypoint is refused.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, thiserror::Error)]
#[serde(rename_all = "snake_case")]
pub enum WaypointProblem {
    /// A coordinate is NaN or infinite.
    #[error("({}, {}) is not a finite position", point[0], point[1])]
    NotFinite {
        /// The point.
        point: Point,
    },
    /// Outside the arena.
    #[error(
        "({}, {}) is outside the arena [{}, {}] x [{}, {}]",
        point[0], point[1], arena.min[0], arena.max[0], arena.min[1], arena.max[1]
    )]
    OutsideArena {
        /// The point.
        point: Point,
        /// The arena.
        arena: Arena,
    },
    /// Closer to an obstacle than the safety distance.
    #[error(
        "({}, {}) is {distance:.3} m from obstacles[{obstacle}] at ({}, {}), inside the safety distance {safety_distance} m",
        point[0], point[1], centre[0], centre[1]
    )]
    NearObstacle {
        /// The point.
        point: Point,
        /// Index of the obstacle in the scenario.
        obstacle: usize,
        /// The obstacle's centre.
        centre: Point,
        /// Distance from the point to the centre (m).
        distance: f64,
        /// The control safety distance D (m).
        safety_distance: f64,
    },
}

/// The arena and obstacles a picked waypoint is checked against.
#[derive(Debug, Clone, PartialEq)]
pub struct WaypointRules {
    arena: Arena,
    obstacles: Vec<Point>,
    safety_distance: f64,
}

impl WaypointRules {
    /// The rules of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        Self {
            arena: scenario.arena,
            obstacles: scenario.obstacles.iter().map(|o| o.position).collect(),
            safety_distance: scenario.control.safety_distance,
        }
    }

    /// Whether `point` may be a picked waypoint; the first problem found
    /// otherwise.
    pub fn check(&self, point: Point) -> Result<(), WaypointProblem> {
        if !point.iter().all(|v| v.is_finite()) {
            return Err(WaypointProblem::NotFinite { point });
        }
        if !self.arena.contains(point) {
            return Err(WaypointProblem::OutsideArena { point, arena: self.arena });
        }
        let near = self.obstacles.iter().enumerate().find_map(|(obstacle, &centre)| {
            let d = distance(point, centre);
            (d < self.safety_distance).then_some(WaypointProblem::NearObstacle {
                point,
                obstacle,
                centre,
                distance: d,
                safety_distance: self.safety_distance,
            })
        });
        near.map_or(Ok(()), Err)
    }
}
