//! Wire types: the messages robots, station and operator exchange.
//!
//! Every message is a fixed-size `#[repr(C)]` value without heap pointers, so
//! the same struct can live in shared memory on one host and be encoded
//! field by field across hosts. Every message carries a [`Header`]: robot id
//! (1-based), sequence number, the sim time of the sample, and the wall-clock
//! send time used for latency measurements.

use serde::{Deserialize, Serialize};

/// Common header of every message.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// Robot the message is about, 1-based.
    pub robot: u32,
    /// Per-sender sequence number, starting at 0, +1 per message.
    pub seq: u64,
    /// Sim time of the sample (s).
    pub t: f64,
    /// Wall-clock send time (ns since the Unix epoch); 0 in lockstep simulation.
    pub sent_ns: u64,
}

/// Where the human task of the robot's latest command stands; the status
/// persists until the next command, so one lost sample loses nothing.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum HumanTaskStatus {
    /// No human task has been commanded yet.
    #[default]
    Idle = 0,
    /// The human task produced this sample's velocity.
    Running = 1,
    /// The human task reached its waypoint.
    Done = 2,
    /// The human task ran out of time before reaching its waypoint.
    Aborted = 3,
    /// The human task was cancelled by the operator.
    Cancelled = 4,
}

/// A robot's state, published every control step.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    /// Header; `t` is the sim time at which `position` was measured.
    pub header: Header,
    /// Position (m).
    pub position: [f64; 2],
    /// Actual velocity during the step that starts at `header.t` (m/s).
    pub velocity: [f64; 2],
    /// Status of the human task of command `command_id`.
    pub human: HumanTaskStatus,
    /// Whether the robot has been within the goal tolerance at some sample.
    pub goal_reached: bool,
    /// Id of the human command `human` refers to; 0 if none.
    pub command_id: u64,
    /// Sim time the human task of `command_id` started (s); NaN if none.
    pub human_since: f64,
}

/// Whether a request is raised or withdrawn.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum RequestAction {
    /// The station asks a person to look at this robot.
    #[default]
    Raise = 0,
    /// The robot recovered before anyone answered.
    Withdraw = 1,
}

/// The station asks for a human decision about one robot.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct InterventionRequest {
    /// Header; `t` is the sim time of the sample that crossed the threshold.
    pub header: Header,
    /// Episode number of this robot, 1-based.
    pub episode: u32,
    /// Raise or withdraw.
    pub action: RequestAction,
    /// Decision information Z at the crossing (m).
    pub decision_info: f64,
    /// Threshold Z was compared with (m).
    pub threshold: f64,
    /// The robot's position at the crossing (m).
    pub position: [f64; 2],
}

/// What a human command tells a robot to do.
#[repr(u8)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum CommandAction {
    /// Run a human task to `waypoint` at top priority.
    #[default]
    Intervene = 0,
    /// Leave the robot to its own tasks.
    Supervise = 1,
    /// End a running human task.
    Cancel = 2,
}

/// The operator's answer to a request.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct InterventionCommand {
    /// Header; `robot` is the robot the command is for, `t` the sim time it was decided.
    pub header: Header,
    /// Unique id of the command (non-zero); re-sends carry the same id.
    pub command_id: u64,
    /// The episode this answers.
    pub episode: u32,
    /// What to do.
    pub action: CommandAction,
    /// Human task waypoint (m), for `Intervene`.
    pub waypoint: [f64; 2],
    /// Human task gain Lambda_h (1/s), for `Intervene`.
    pub gain: f64,
    /// The task ends within this distance (m), for `Intervene`.
    pub eps: f64,
    /// Abort the task after this many seconds; 0 or less means never.
    pub timeout: f64,
}
