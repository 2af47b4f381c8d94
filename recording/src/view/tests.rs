use std::path::Path;

use foxglove::Decode;
use foxglove::messages::log::Level;
use foxglove::messages::{Pose, SceneEntity};
use swarm_runtime::msg::{
    ActionCode, ActionReply, AlertCause, AlertId, AlertStateCode, AlertUpdate, ChangeCode,
    CommandAck, CommandAction, Header, HumanTaskStatus, InterventionCommand, InterventionRequest,
    OperatorName, RefusalCode, RequestAction, ResponseCode, RetractCode, StationStatus, Tier,
};

use super::*;
use swarm_runtime::scenario::Point;

/// A sink that keeps everything written to it.
#[derive(Default)]
struct Collect {
    channels: Vec<ChannelSpec>,
    messages: Vec<(ChannelId, Stamp, Vec<u8>)>,
}

impl Collect {
    fn on(&self, topic: &str) -> Vec<&[u8]> {
        let id = self.channels.iter().position(|c| c.topic == topic).expect(topic);
        let id = ChannelId(id as u16);
        self.messages.iter().filter(|m| m.0 == id).map(|m| m.2.as_slice()).collect()
    }

    fn scenes(&self) -> Vec<SceneUpdate> {
        let scenes = self.on(SCENE_TOPIC).into_iter();
        scenes.map(|b| SceneUpdate::decode(b).unwrap()).collect()
    }

    fn logs(&self) -> Vec<Log> {
        self.on(LOG_TOPIC).into_iter().map(|b| Log::decode(b).unwrap()).collect()
    }
}

impl Sink for Collect {
    type Error = std::convert::Infallible;

    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<ChannelId, Self::Error> {
        self.channels.push(spec.clone());
        Ok(ChannelId(self.channels.len() as u16 - 1))
    }

    fn write(&mut self, channel: ChannelId, stamp: Stamp, data: &[u8]) -> Result<(), Self::Error> {
        self.messages.push((channel, stamp, data.to_vec()));
        Ok(())
    }
}

fn paper() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    Scenario::load(&path).unwrap()
}

fn declared() -> (View, Collect) {
    let mut view = View::new(&paper());
    let mut sink = Collect::default();
    view.declare(&mut sink).unwrap();
    (view, sink)
}

fn state(robot: u32, position: Point, velocity: Point) -> Payload {
    Payload::RobotState(RobotState {
        header: Header { robot, ..Header::default() },
        position,
        velocity,
        human: HumanTaskStatus::Idle,
        goal_reached: false,
        holding: false,
        command_id: 0,
        human_since: f64::NAN,
    })
}

fn entity<'a>(scene: &'a SceneUpdate, id: &str) -> &'a SceneEntity {
    scene.entities.iter().find(|e| e.id == id).unwrap_or_else(|| panic!("no entity {id}"))
}

fn xy(pose: &Option<Pose>) -> (f64, f64) {
    let p = pose.unwrap().position.unwrap();
    (p.x, p.y)
}

#[test]
fn the_channels_are_foxglove_protobuf_schemas() {
    let (_, sink) = declared();
    let topics: Vec<_> = sink.channels.iter().map(|c| c.topic.as_str()).collect();
    assert_eq!(
        topics,
        [SCENE_TOPIC, LOG_TOPIC, "/view/robot/1/pose", "/view/robot/2/pose", "/view/robot/3/pose"]
    );
    let names: Vec<_> = sink.channels.iter().map(|c| c.schema.name.as_str()).collect();
    assert_eq!(names[..3], ["foxglove.SceneUpdate", "foxglove.Log", "foxglove.PoseInFrame"]);
    for c in &sink.channels {
        assert_eq!((c.message_encoding, c.schema.encoding), ("protobuf", "protobuf"));
        // A FileDescriptorSet (field 1: files) naming the message's .proto.
        assert_eq!(c.schema.data[0], 0x0a, "{}", c.topic);
        let file = format!("foxglove/{}.proto", &c.schema.name["foxglove.".len()..]);
        let data = String::from_utf8_lossy(&c.schema.data);
        assert!(data.contains(&file), "{} lacks {file}", c.topic);
    }
}

#[test]
fn the_paper_scene_holds_four_obstacles_three_robots_and_their_goals() {
    let (mut view, mut sink) = declared();
    view.on_message(&state(2, [10.0, 10.0], [0.0, 1.0]), 1_000, &mut sink).unwrap();
    let scenes = sink.scenes();
    assert_eq!(scenes.len(), 1);
    let scene = &scenes[0];
    let robots: Vec<_> = scene.entities.iter().filter(|e| e.id.starts_with("robot ")).collect();
    assert_eq!(robots.len(), 3);
    // Each obstacle: its body and its safety disc (2 x 1.5 m across).
    let obstacles = &entity(scene, "obstacles").cylinders;
    assert_eq!(obstacles.len(), 8);
    let safety: Vec<_> = obstacles.iter().filter(|c| c.size.unwrap().x == 3.0).collect();
    assert_eq!(safety.len(), 4);
    assert_eq!(xy(&safety[0].pose), (13.0, 10.5));
    assert_eq!(entity(scene, "goals").spheres.len(), 3);
    assert!(scene.entities.iter().all(|e| e.frame_id == FRAME_ID));
    let robot2 = entity(scene, "robot 2");
    assert_eq!(xy(&robot2.spheres[0].pose), (10.0, 10.0));
    // Heading +y: a quarter turn about z.
    let q = robot2.arrows[0].pose.unwrap().orientation.unwrap();
    assert!((q.z - std::f64::consts::FRAC_PI_4.sin()).abs() < 1e-12, "{q:?}");
    assert_eq!(robot2.texts[0].text, "robot 2");
    assert!(robot2.cubes.is_empty() && robot2.lines.is_empty());
    // Robot 1 has not reported: it stands at its start.
    assert_eq!(xy(&entity(scene, "robot 1").spheres[0].pose), (8.78, 13.5));
    assert_eq!(scene.entities[0].timestamp.unwrap().total_nanos(), 1_000);
}

#[test]
fn scenes_and_poses_are_published_at_most_at_20_hz_of_log_time() {
    let (mut view, mut sink) = declared();
    // One second of three robots at 100 Hz.
    for step in 0..100u64 {
        for robot in 1..=3 {
            let at = 5_000_000_000 + step * 10_000_000;
            view.on_message(&state(robot, [1.0, step as f64], [0.0, 1.0]), at, &mut sink).unwrap();
        }
    }
    assert_eq!(sink.scenes().len(), 20);
    let poses = sink.on("/view/robot/3/pose");
    assert_eq!(poses.len(), 20);
    let last = PoseInFrame::decode(poses[19]).unwrap();
    assert_eq!(xy(&last.pose), (1.0, 95.0));
    assert_eq!(last.frame_id, FRAME_ID);
    // Sequence numbers count per channel; log and publish time are the log time.
    let scene_id = ChannelId(0);
    let stamps: Vec<_> = sink.messages.iter().filter(|m| m.0 == scene_id).map(|m| m.1).collect();
    assert_eq!(stamps[1].sequence, 1);
    assert_eq!(stamps[1].log_time_ns, 5_050_000_000);
    assert_eq!(stamps[1].publish_time_ns, 5_050_000_000);
    // A clock that jumps back publishes at once.
    view.on_message(&state(1, [0.0, 0.0], [0.0, 0.0]), 1_000, &mut sink).unwrap();
    assert_eq!(sink.scenes().len(), 21);
}

fn command(robot: u32, id: u64, waypoint: Point) -> Payload {
    Payload::Command(InterventionCommand {
        header: Header { robot, ..Header::default() },
        command_id: id,
        episode: 1,
        action: CommandAction::Intervene,
        waypoint,
        gain: 1.0,
        eps: 0.075,
        timeout: 0.0,
        incarnation: 0,
    })
}

fn task(robot: u32, id: u64, human: HumanTaskStatus) -> Payload {
    let Payload::RobotState(mut s) = state(robot, [12.0, 9.0], [1.0, 0.0]) else { unreachable!() };
    (s.command_id, s.human) = (id, human);
    Payload::RobotState(s)
}

#[test]
fn a_commanded_waypoint_is_shown_until_the_human_task_ends() {
    let (mut view, mut sink) = declared();
    let s = PUBLISH_PERIOD_NS;
    view.on_message(&command(2, 3, [14.0, 9.0]), s, &mut sink).unwrap();
    view.on_message(&command(2, 3, [14.0, 9.0]), 2 * s, &mut sink).unwrap(); // a re-send
    view.on_message(&task(2, 3, HumanTaskStatus::Running), 3 * s, &mut sink).unwrap();
    view.on_message(&task(2, 3, HumanTaskStatus::Done), 4 * s, &mut sink).unwrap();
    view.on_message(&command(2, 3, [14.0, 9.0]), 5 * s, &mut sink).unwrap(); // a late re-send
    view.on_message(&task(2, 3, HumanTaskStatus::Done), 6 * s, &mut sink).unwrap();
    let scenes = sink.scenes();
    assert_eq!(scenes.len(), 3);
    let shown = entity(&scenes[0], "robot 2");
    assert_eq!(xy(&shown.cubes[0].pose), (14.0, 9.0));
    let line: Vec<_> = shown.lines[0].points.iter().map(|p| (p.x, p.y)).collect();
    assert_eq!(line, [(12.0, 9.0), (14.0, 9.0)]);
    for later in &scenes[1..] {
        let robot2 = entity(later, "robot 2");
        assert!(robot2.cubes.is_empty() && robot2.lines.is_empty(), "{robot2:?}");
    }
    let logs = sink.logs();
    let texts: Vec<_> = logs.iter().map(|l| (l.name.as_str(), l.message.as_str())).collect();
    assert_eq!(
        texts,
        [
            ("operator", "robot 2: command 3 episode 1: intervene to (14, 9) gain 1 eps 0.075"),
            ("robot 2", "human task of command 3 done: the waypoint is reached"),
        ]
    );
}

#[test]
fn a_rejected_command_shows_no_waypoint_and_logs_the_reason() {
    let (mut view, mut sink) = declared();
    view.on_message(&command(1, 4, [5.0, 5.0]), 10, &mut sink).unwrap();
    let Payload::Command(cmd) = command(1, 4, [5.0, 5.0]) else { unreachable!() };
    let mut ack =
        CommandAck::new(cmd.header, &cmd, AckOutcome::Rejected, 0, "waypoint in obstacle");
    view.on_message(&Payload::CommandAck(ack), 20, &mut sink).unwrap();
    ack.outcome = AckOutcome::Duplicate;
    view.on_message(&Payload::CommandAck(ack), 30, &mut sink).unwrap();
    view.on_message(&state(1, [1.0, 1.0], [0.0, 0.0]), 40, &mut sink).unwrap();
    assert!(entity(&sink.scenes()[0], "robot 1").cubes.is_empty());
    let logs = sink.logs();
    assert_eq!(logs.len(), 3);
    assert_eq!((logs[1].level, logs[1].name.as_str()), (Level::Error as i32, "robot 1"));
    assert_eq!(logs[1].message, "command 4 rejected: waypoint in obstacle");
    assert_eq!(logs[2].level, Level::Debug as i32);
    assert_eq!(logs[1].timestamp.unwrap().total_nanos(), 20);
}

#[test]
fn requests_and_lost_robots_are_logged_once_per_change() {
    let (mut view, mut sink) = declared();
    let mut request = InterventionRequest {
        header: Header { robot: 2, ..Header::default() },
        episode: 1,
        action: RequestAction::Raise,
        decision_info: 3.004,
        threshold: 3.0,
        position: [13.2, 9.1],
        p_within_5s: f64::NAN,
    };
    view.on_message(&Payload::Request(request), 1, &mut sink).unwrap();
    request.action = RequestAction::Withdraw;
    view.on_message(&Payload::Request(request), 2, &mut sink).unwrap();
    let forecast = InterventionRequest {
        episode: 2,
        action: RequestAction::Forecast,
        p_within_5s: 0.834,
        decision_info: 2.5,
        ..request
    };
    view.on_message(&Payload::Request(forecast), 2, &mut sink).unwrap();
    let cleared = InterventionRequest { action: RequestAction::ForecastCleared, ..forecast };
    view.on_message(&Payload::Request(cleared), 2, &mut sink).unwrap();
    let mut status = StationStatus { robot_count: 3, ..StationStatus::default() };
    view.on_message(&Payload::Status(status), 3, &mut sink).unwrap();
    status.lost.set(3, true);
    status.lost.set(1, true);
    view.on_message(&Payload::Status(status), 4, &mut sink).unwrap();
    view.on_message(&Payload::Status(status), 5, &mut sink).unwrap();
    status.lost.set(3, false);
    view.on_message(&Payload::Status(status), 6, &mut sink).unwrap();
    let logs = sink.logs();
    let lines: Vec<_> = logs.iter().map(|l| (l.level, l.message.as_str())).collect();
    let (warn, info) = (Level::Warning as i32, Level::Info as i32);
    assert_eq!(
        lines,
        [
            (
                warn,
                "robot 2 episode 1: request raised: Z 3.00 m reached the threshold 3.00 m at \
                 (13.20, 9.10)"
            ),
            (info, "robot 2 episode 1: request withdrawn, the robot recovered"),
            (info, "robot 2 episode 2: pre-alert: P(crossing within 5 s) 83 %, Z 2.50 m of 3.00 m"),
            (info, "robot 2 episode 2: pre-alert cleared, the forecast fell back"),
            (warn, "robot 1 lost (silent too long); robot 3 lost (silent too long)"),
            (info, "robot 3 back"),
        ]
    );
}

#[test]
fn messages_about_unknown_robots_or_without_a_position_are_counted_and_dropped() {
    let (mut view, mut sink) = declared();
    view.on_message(&state(9, [1.0, 1.0], [0.0, 0.0]), 1, &mut sink).unwrap();
    view.on_message(&state(0, [1.0, 1.0], [0.0, 0.0]), 1, &mut sink).unwrap();
    view.on_message(&state(1, [f64::NAN, 1.0], [0.0, 0.0]), 1, &mut sink).unwrap();
    view.on_message(&command(4, 1, [1.0, 1.0]), 1, &mut sink).unwrap();
    assert_eq!(view.ignored(), 4);
    assert!(sink.messages.is_empty());
}

#[test]
fn an_undeclared_view_keeps_its_state_and_writes_nothing() {
    let mut view = View::new(&paper());
    let mut sink = Collect::default();
    view.on_message(&command(2, 3, [14.0, 9.0]), 1, &mut sink).unwrap();
    assert!(sink.messages.is_empty());
    view.declare(&mut sink).unwrap();
    view.on_message(&state(2, [12.0, 9.0], [0.0, 0.0]), 2, &mut sink).unwrap();
    assert_eq!(xy(&entity(&sink.scenes()[0], "robot 2").cubes[0].pose), (14.0, 9.0));
}

fn alert(robot: u32, change: ChangeCode, tier: Tier) -> Payload {
    let mut alert = AlertUpdate {
        header: Header { robot, ..Header::default() },
        change,
        id: AlertId { deployment_start_ns: 1, robot, episode: 1, revision: 0, shard: 0 },
        tier,
        ..AlertUpdate::default()
    };
    alert.set_text("robot 2 may be stuck", "intervene, supervise or cancel");
    Payload::Alert(alert)
}

#[test]
fn alert_changes_are_logged_at_the_level_they_call_for() {
    let (mut view, mut sink) = declared();
    let ana = OperatorName::new("ana").unwrap();
    let mut changes = vec![
        alert(2, ChangeCode::Raised, Tier::Warning),
        alert(2, ChangeCode::Snapshot, Tier::Warning),
        alert(2, ChangeCode::Escalated, Tier::Error),
        alert(2, ChangeCode::Claimed, Tier::Error),
        alert(2, ChangeCode::Renewed, Tier::Error),
        alert(2, ChangeCode::Responded, Tier::Error),
        alert(2, ChangeCode::Retracted, Tier::Warning),
        alert(2, ChangeCode::Expired, Tier::Warning),
    ];
    for change in &mut changes {
        let Payload::Alert(a) = change else { unreachable!() };
        a.cause = AlertCause::Crossing;
        a.by = ana;
        a.until = 12.5;
        a.response = ResponseCode::InterveneAt;
        a.waypoint = [14.0, 9.5];
        a.command_id = 3;
        a.retract = RetractCode::Superseded;
        a.superseded_by = AlertId { revision: 1, ..a.id };
        a.state = AlertStateCode::Open;
    }
    for (n, change) in changes.iter().enumerate() {
        view.on_message(change, n as u64, &mut sink).unwrap();
    }
    view.on_message(&alert(9, ChangeCode::Raised, Tier::Error), 20, &mut sink).unwrap();
    assert_eq!(view.ignored(), 1, "robot 9 is not in the scenario");
    let logs = sink.logs();
    let lines: Vec<_> = logs.iter().map(|l| (l.level, l.message.as_str())).collect();
    let (debug, info) = (Level::Debug as i32, Level::Info as i32);
    let (warn, error) = (Level::Warning as i32, Level::Error as i32);
    assert_eq!(
        lines,
        [
            (
                warn,
                "alert r2-e1 raised, warning tier, decision information crossed the threshold: \
                 robot 2 may be stuck - intervene, supervise or cancel"
            ),
            (error, "alert r2-e1 escalated to error tier: unclaimed too long"),
            (info, "alert r2-e1 claimed by ana until 12.5 s"),
            (debug, "alert r2-e1: claim by ana renewed until 12.5 s"),
            (info, "alert r2-e1 answered by ana: intervene at (14.00, 9.50) (command 3)"),
            (info, "alert r2-e1 retracted: superseded by r2-e1.1"),
            (warn, "alert r2-e1 expired: the run ended before anyone answered"),
        ]
    );
    assert!(logs.iter().all(|l| l.name == "station"));
}

#[test]
fn replies_are_logged_once_refusals_as_warnings() {
    let (mut view, mut sink) = declared();
    let ana = OperatorName::new("ana").unwrap();
    let bo = OperatorName::new("bo").unwrap();
    let id = AlertId { deployment_start_ns: 1, robot: 2, episode: 1, revision: 0, shard: 0 };
    let mut claim = ActionReply {
        operator: ana,
        request: 1,
        action: ActionCode::Claim,
        alert: id,
        accepted: true,
        ..ActionReply::default()
    };
    claim.set_text("ana holds r2-e1");
    let mut refused = ActionReply {
        operator: bo,
        request: 4,
        refusal: RefusalCode::ClaimedByOther,
        by: ana,
        ..claim
    };
    refused.accepted = false;
    refused.set_text("ana holds r2-e1");
    let hold = ActionReply { request: 2, action: ActionCode::HoldAll, ..claim };
    let mut resent = claim;
    resent.header.seq = 9; // the station answers a re-send alike
    for (n, reply) in [claim, refused, resent, hold].into_iter().enumerate() {
        view.on_message(&Payload::Reply(reply), n as u64, &mut sink).unwrap();
    }
    assert_eq!(view.ignored(), 0);
    let logs = sink.logs();
    let lines: Vec<_> =
        logs.iter().map(|l| (l.level, l.name.as_str(), l.message.as_str())).collect();
    let (info, warn) = (Level::Info as i32, Level::Warning as i32);
    assert_eq!(
        lines,
        [
            (info, "operator ana", "request 1: claim r2-e1 accepted: ana holds r2-e1"),
            (
                warn,
                "operator bo",
                "request 4: claim r2-e1 refused (ClaimedByOther): ana holds r2-e1"
            ),
            (info, "operator ana", "request 2: hold all robots accepted: ana holds r2-e1"),
        ]
    );
}
