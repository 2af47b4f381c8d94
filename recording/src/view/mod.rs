//! Foxglove views of the swarm, in Foxglove's own protobuf schemas, so the
//! Foxglove app shows a run (recorded or live) without a layout of ours:
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/view/scene` ([`SCENE_TOPIC`]) | `foxglove.SceneUpdate` | arena, obstacles with their safety discs, goals, robots, commanded waypoints |
//! | `/view/robot/<id>/pose` ([`pose_topic`]) | `foxglove.PoseInFrame` | each robot's pose, heading from its velocity |
//! | `/view/log` ([`LOG_TOPIC`]) | `foxglove.Log` | requests, commands, acks, human tasks ending, robots lost and back, alert changes, replies to operator actions |
//!
//! Every channel is `protobuf` with the SDK's `FileDescriptorSet` as its
//! schema, in frame [`FRAME_ID`] (the scenario's coordinates, metres).
//!
//! The decision series for the Plot panel is the bus's own decision topic
//! (`swarm/<s>/robot/<id>/decision`, JSON with its JSON Schema, recorded as
//! every bus topic is): Foxglove plots `.decision_info` against
//! `.threshold` from it as it is, so a protobuf copy would only double the
//! bytes; the view derives nothing from decisions.
//!
//! A robot state causes a scene (and a pose of its robot) only if the
//! last one is [`PUBLISH_PERIOD_NS`] of log time old (20 Hz): robots report
//! every control step (100 Hz each), far above what a viewer redraws; at
//! `v_max` (1 m/s in the shipped scenarios) a robot moves 5 cm between two
//! scenes; and a whole scene (about 3 kB for the paper scenario) at 20 Hz
//! is 60 kB/s, where one per state would be 900 kB/s. Events are written
//! as they happen. Log time is the caller's (wall clock live, sim time in
//! `swarm sim`), and a view message is stamped with it for both log and
//! publish time.
//!
//! The view is driven by [`View::on_message`] with the payloads a run
//! carries; messages about robots the scenario does not have, and states
//! with non-finite positions, are counted ([`View::ignored`]) and dropped.
//! An operator's action causes nothing: the station's reply repeats it
//! with its outcome, and the reply is logged.
//! After start-up the view allocates nothing per message: every view
//! message is kept and changed in place and encoded into one reused buffer
//! (what a sink does with the bytes is the sink's).

mod events;
mod frame;
mod poses;
mod scene;

use foxglove::Encode;
use foxglove::messages::{Log, PoseInFrame, SceneUpdate, Timestamp};
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{AckOutcome, RobotState};
use swarm_runtime::scenario::Scenario;

use crate::channel::{ChannelId, ChannelSpec, SchemaSpec, Sink, Stamp};
use events::EventLog;
use poses::Poses;
use scene::Scene;

pub use frame::FRAME_ID;

/// Topic of the scene.
pub const SCENE_TOPIC: &str = "/view/scene";
/// Topic of the event log.
pub const LOG_TOPIC: &str = "/view/log";

/// Shortest log time between two scenes, and between two poses of one
/// robot (ns): 20 Hz.
pub const PUBLISH_PERIOD_NS: u64 = 50_000_000;

/// Topic of robot `robot`'s pose.
pub fn pose_topic(robot: u32) -> String {
    format!("/view/robot/{robot}/pose")
}

/// The views of one scenario's run. Declare its channels once on the sink
/// it writes to ([`View::declare`]), then hand it every message of the run
/// ([`View::on_message`]).
#[derive(Debug)]
pub struct View {
    swarm: SwarmView,
    out: Output,
    ignored: u64,
}

/// What the view shows, changed in place by every message.
#[derive(Debug)]
struct SwarmView {
    scene: Scene,
    poses: Poses,
    events: EventLog,
    scene_throttle: Throttle,
    pose_throttles: Vec<Throttle>,
}

/// Where view messages go: the declared channels and the encode buffer.
#[derive(Debug)]
struct Output {
    outlets: Option<Outlets>,
    buf: Vec<u8>,
}

/// The view's channels in the sink they were declared on.
#[derive(Debug)]
struct Outlets {
    scene: Outlet,
    log: Outlet,
    poses: Vec<Outlet>,
}

impl View {
    /// The views of `scenario`'s run: its arena, obstacles, goals and
    /// robots at their start.
    pub fn new(scenario: &Scenario) -> Self {
        let robots = scenario.robot_count();
        let swarm = SwarmView {
            scene: Scene::new(scenario),
            poses: Poses::new(scenario),
            events: EventLog::new(robots),
            scene_throttle: Throttle::default(),
            pose_throttles: vec![Throttle::default(); robots],
        };
        Self { swarm, out: Output { outlets: None, buf: Vec::with_capacity(4096) }, ignored: 0 }
    }

    /// Declares the view's channels on `sink` (the scene, the log, one pose
    /// per robot). Messages handed over before this are taken into the
    /// view's state but not written.
    pub fn declare<S: Sink>(&mut self, sink: &mut S) -> Result<(), S::Error> {
        let mut outlet = |spec: ChannelSpec| sink.add_channel(&spec).map(Outlet::new);
        let scene = outlet(protobuf_channel::<SceneUpdate>(SCENE_TOPIC.to_owned()))?;
        let log = outlet(protobuf_channel::<Log>(LOG_TOPIC.to_owned()))?;
        let poses = (1..=self.swarm.robots() as u32)
            .map(|robot| outlet(protobuf_channel::<PoseInFrame>(pose_topic(robot))))
            .collect::<Result<_, _>>()?;
        self.out.outlets = Some(Outlets { scene, log, poses });
        Ok(())
    }

    /// Takes one message of the run, received at `log_time_ns`, and writes
    /// the view messages it causes to `sink`.
    pub fn on_message<S: Sink>(
        &mut self,
        payload: &Payload,
        log_time_ns: u64,
        sink: &mut S,
    ) -> Result<(), S::Error> {
        let now = Now { ns: log_time_ns, stamp: timestamp(log_time_ns) };
        if !self.swarm.handle(payload, now, &mut self.out, sink)? {
            self.ignored += 1;
        }
        Ok(())
    }

    /// Messages dropped so far: about a robot the scenario does not have,
    /// or a state with a non-finite position.
    pub fn ignored(&self) -> u64 {
        self.ignored
    }
}

/// A message's log time, in ns and as a protobuf timestamp.
#[derive(Debug, Clone, Copy)]
struct Now {
    ns: u64,
    stamp: Timestamp,
}

impl SwarmView {
    fn robots(&self) -> usize {
        self.pose_throttles.len()
    }

    /// The 0-based index of robot `robot`, if the scenario has it.
    fn index(&self, robot: u32) -> Option<usize> {
        (robot as usize).checked_sub(1).filter(|&i| i < self.robots())
    }

    /// Takes one message into the view and writes what it causes; false if
    /// the message was dropped.
    fn handle<S: Sink>(
        &mut self,
        payload: &Payload,
        now: Now,
        out: &mut Output,
        sink: &mut S,
    ) -> Result<bool, S::Error> {
        let logged = match payload {
            Payload::RobotState(state) => {
                let finite = state.position.iter().all(|v| v.is_finite());
                return match self.index(state.header.robot).filter(|_| finite) {
                    Some(i) => self.robot_state(i, state, now, out, sink).map(|()| true),
                    None => Ok(false),
                };
            }
            Payload::Command(command) => {
                let Some(i) = self.index(command.header.robot) else { return Ok(false) };
                self.scene.command(i, command);
                self.events.command(i, command, now.stamp)
            }
            Payload::CommandAck(ack) => {
                let Some(i) = self.index(ack.header.robot) else { return Ok(false) };
                if ack.outcome == AckOutcome::Rejected {
                    self.scene.rejected(i, ack.command_id);
                }
                self.events.ack(ack, now.stamp);
                true
            }
            Payload::Request(request) => {
                if self.index(request.header.robot).is_none() {
                    return Ok(false);
                }
                self.events.request(request, now.stamp);
                true
            }
            Payload::Status(status) => self.events.status(status, now.stamp),
            Payload::Alert(alert) => {
                if self.index(alert.header.robot).is_none() {
                    return Ok(false);
                }
                self.events.alert(alert, now.stamp)
            }
            Payload::Reply(reply) => self.events.reply(reply, now.stamp),
            Payload::Process(event) => {
                self.events.process(event, now.stamp);
                true
            }
            Payload::Decision(_) | Payload::Action(_) => false,
        };
        if logged {
            out.log(self.events.log(), now.ns, sink)?;
        }
        Ok(true)
    }

    fn robot_state<S: Sink>(
        &mut self,
        robot: usize,
        state: &RobotState,
        now: Now,
        out: &mut Output,
        sink: &mut S,
    ) -> Result<(), S::Error> {
        if let Some(end) = self.scene.robot_state(robot, state) {
            self.events.task_end(state.header.robot, end, now.stamp);
            out.log(self.events.log(), now.ns, sink)?;
        }
        if self.pose_throttles[robot].due(now.ns) {
            let pose = self.poses.robot(robot, state.position, self.scene.yaw(robot), now.stamp);
            out.pose(robot, pose, now.ns, sink)?;
        }
        if self.scene_throttle.due(now.ns) {
            out.scene(self.scene.update(now.stamp), now.ns, sink)?;
        }
        Ok(())
    }
}

impl Output {
    fn log<S: Sink>(&mut self, log: &Log, ns: u64, sink: &mut S) -> Result<(), S::Error> {
        match &mut self.outlets {
            Some(o) => o.log.write(log, &mut self.buf, ns, sink),
            None => Ok(()),
        }
    }

    fn pose<S: Sink>(
        &mut self,
        robot: usize,
        pose: &PoseInFrame,
        ns: u64,
        sink: &mut S,
    ) -> Result<(), S::Error> {
        match &mut self.outlets {
            Some(o) => o.poses[robot].write(pose, &mut self.buf, ns, sink),
            None => Ok(()),
        }
    }

    fn scene<S: Sink>(
        &mut self,
        scene: &SceneUpdate,
        ns: u64,
        sink: &mut S,
    ) -> Result<(), S::Error> {
        match &mut self.outlets {
            Some(o) => o.scene.write(scene, &mut self.buf, ns, sink),
            None => Ok(()),
        }
    }
}

/// One declared channel and its message count.
#[derive(Debug)]
struct Outlet {
    id: ChannelId,
    sequence: u32,
}

impl Outlet {
    fn new(id: ChannelId) -> Self {
        Self { id, sequence: 0 }
    }

    /// Encodes `message` into `buf` and writes it, stamped `log_time_ns`.
    fn write<M: Encode, S: Sink>(
        &mut self,
        message: &M,
        buf: &mut Vec<u8>,
        log_time_ns: u64,
        sink: &mut S,
    ) -> Result<(), S::Error> {
        buf.clear();
        // Encoding into a Vec cannot run out of room.
        message.encode(buf).expect("protobuf encodes into a growing Vec");
        let stamp = Stamp { log_time_ns, publish_time_ns: log_time_ns, sequence: self.sequence };
        self.sequence = self.sequence.wrapping_add(1);
        sink.write(self.id, stamp, buf)
    }
}

/// At most one publication per [`PUBLISH_PERIOD_NS`] of log time.
#[derive(Debug, Clone, Copy, Default)]
struct Throttle {
    next_ns: u64,
}

impl Throttle {
    /// Whether to publish at `now_ns`. Log time that jumps back by more
    /// than a period (another clock, a restarted run) publishes at once.
    fn due(&mut self, now_ns: u64) -> bool {
        let went_back = now_ns.saturating_add(PUBLISH_PERIOD_NS) < self.next_ns;
        if now_ns >= self.next_ns || went_back {
            self.next_ns = now_ns.saturating_add(PUBLISH_PERIOD_NS);
            return true;
        }
        false
    }
}

/// The channel of Foxglove message type `M` on `topic`: protobuf, with the
/// SDK's `FileDescriptorSet` as its schema.
fn protobuf_channel<M: Encode>(topic: String) -> ChannelSpec {
    let schema = M::get_schema().expect("every Foxglove message type has a schema");
    ChannelSpec {
        topic,
        message_encoding: "protobuf",
        schema: SchemaSpec {
            name: schema.name,
            encoding: "protobuf",
            data: schema.data.into_owned(),
        },
    }
}

/// `ns` since the Unix epoch as a protobuf timestamp (saturating in 2106).
fn timestamp(ns: u64) -> Timestamp {
    const NS_PER_S: u64 = 1_000_000_000;
    let sec = u32::try_from(ns / NS_PER_S).unwrap_or(u32::MAX);
    Timestamp::new(sec, (ns % NS_PER_S) as u32)
}

#[cfg(test)]
mod tests;
