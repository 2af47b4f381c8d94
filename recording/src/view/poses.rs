//! Each robot's pose as a `foxglove.PoseInFrame` on its own topic
//! (`/view/robot/<id>/pose`): the 3D panel draws it as an arrow (with a
//! trail if the panel keeps history), the Plot panel plots its position.
//! The heading is the direction of the robot's velocity; a robot at rest
//! keeps the heading it had. One `PoseInFrame` per robot is kept and
//! rewritten in place.

use foxglove::messages::{PoseInFrame, Timestamp};
use swarm_runtime::scenario::{Point, Scenario};

use super::frame::{FRAME_ID, heading};
use super::scene::pose;

/// The latest pose of every robot.
#[derive(Debug)]
pub(super) struct Poses {
    poses: Vec<PoseInFrame>,
}

impl Poses {
    /// Every robot of `scenario` at its start, heading to its goal.
    pub fn new(scenario: &Scenario) -> Self {
        let poses = scenario
            .robots
            .iter()
            .map(|r| PoseInFrame {
                timestamp: None,
                frame_id: FRAME_ID.to_owned(),
                pose: Some(pose(r.start, 0.0, heading(r.goal, r.start))),
            })
            .collect();
        Self { poses }
    }

    /// Robot `index` (0-based) at `position` heading `yaw` (rad), at `at`.
    pub fn robot(
        &mut self,
        index: usize,
        position: Point,
        yaw: f64,
        at: Timestamp,
    ) -> &PoseInFrame {
        let p = &mut self.poses[index];
        p.timestamp = Some(at);
        p.pose = Some(pose(position, 0.0, yaw));
        p
    }
}
