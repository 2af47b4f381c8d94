//! A recording written with `Recording` reads back with `RecordingReader`:
//! metadata, every message with its stamps, counts and gaps; a file cut
//! short reads up to its last flushed chunk; split files stand alone; bad
//! input is an error with its reason.

use std::path::{Path, PathBuf};

use swarm_recording::metadata::wire_versions;
use swarm_recording::{Recording, RecordingOptions, RecordingReader, RunMetadata, TopicFilter};
use swarm_runtime::Scenario;
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{
    ActionCode, ActionReply, AlertId, AlertUpdate, Header, OperatorName, RobotState, StationStatus,
    Tier,
};
use swarm_runtime::shard::Shard;
use swarm_runtime::topic::Topic;

fn scenario() -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
    Scenario::load(&path).unwrap()
}

fn metadata(scenario: &Scenario) -> RunMetadata {
    RunMetadata {
        scenario_name: scenario.name.clone(),
        scenario_toml: "name = \"paper\"".into(),
        seed: 42,
        trigger: "hddm".into(),
        mode: "record".into(),
        start_ns: 1_000,
        wire_versions: wire_versions(),
        threshold: serde_json::json!({"threshold": 3.0}),
        swarm_version: "test".into(),
    }
}

fn state(robot: u32, seq: u64) -> RobotState {
    RobotState {
        header: Header { robot, seq, t: seq as f64 * 0.01, sent_ns: 0 },
        position: [robot as f64, seq as f64],
        velocity: [0.5, f64::NAN],
        human: Default::default(),
        goal_reached: false,
        holding: false,
        command_id: 0,
        human_since: f64::NAN,
    }
}

const MS: u64 = 1_000_000;

/// Records `n` states of robot 1 at 10 ms apart (log time from 10 s on).
fn record_states(path: &Path, n: u64, options: RecordingOptions) -> Recording {
    let scenario = scenario();
    let mut recording = Recording::create(path, &scenario, metadata(&scenario), options).unwrap();
    for seq in 0..n {
        recording
            .record(Topic::RobotState(1), &state(1, seq), 10_000 * MS + seq * 10 * MS)
            .unwrap();
    }
    recording
}

fn read_all(path: &Path) -> (RecordingReader, Vec<swarm_recording::RecordedMessage>) {
    let reader = RecordingReader::open(path).unwrap();
    let messages = reader.messages().collect::<Result<Vec<_>, _>>().unwrap();
    (reader, messages)
}

#[test]
fn what_is_recorded_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let scenario = scenario();
    let mut recording =
        Recording::create(&path, &scenario, metadata(&scenario), RecordingOptions::default())
            .unwrap();
    assert_eq!(recording.topics().len(), 3 * 4 + 5);
    // Robot 2's seq jumps 0 -> 3: two gaps.
    for (robot, seq) in [(1, 0), (2, 0), (1, 1), (2, 3)] {
        recording.record(Topic::RobotState(robot), &state(robot, seq), seq * MS).unwrap();
    }
    let status = StationStatus {
        header: Header { robot: 0, seq: 0, t: 0.5, sent_ns: 77 },
        ..Default::default()
    };
    recording.record(Topic::Status(Shard::WHOLE), &status, 5 * MS).unwrap();
    let id = AlertId { deployment_start_ns: 1_000, robot: 2, episode: 1, revision: 0, shard: 0 };
    let mut alert = AlertUpdate { id, tier: Tier::Warning, ..AlertUpdate::default() };
    alert.header.robot = 2;
    alert.set_text("robot 2 may be stuck", "Z reached the threshold");
    recording.record(Topic::Alerts(Shard::WHOLE), &alert, 6 * MS).unwrap();
    let operator = OperatorName::new("ana").unwrap();
    let reply = ActionReply {
        operator,
        request: 7,
        action: ActionCode::Claim,
        alert: id,
        accepted: true,
        ..ActionReply::default()
    };
    recording.record(Topic::Reply(Shard::WHOLE), &reply, 7 * MS).unwrap();
    let summary = recording.finish().unwrap();
    assert_eq!((summary.messages, summary.gaps, summary.files.len()), (7, 2, 1));
    assert_eq!(summary.per_topic["station/alerts"].recorded, 1);
    assert_eq!(summary.per_topic["station/reply"].recorded, 1);
    assert_eq!(summary.per_topic["robot/2/state"].gaps, 2);
    assert_eq!(summary.per_topic["robot/3/ack"].recorded, 0);
    assert_eq!(summary.bytes, std::fs::metadata(&path).unwrap().len());

    let (reader, messages) = read_all(&path);
    assert!(!reader.truncated());
    assert_eq!(reader.metadata(), &metadata(&scenario));
    assert_eq!(messages.len(), 7);
    assert_eq!(messages[3].topic, Topic::RobotState(2));
    assert_eq!(messages[3].log_time_ns, 3 * MS);
    // No sent_ns: the publish time is the sample's sim time.
    assert_eq!(messages[3].publish_time_ns, 30 * MS);
    let Payload::RobotState(back) = messages[3].payload else { panic!("not a state") };
    assert_eq!(back.position, [2.0, 3.0]);
    assert!(back.velocity[1].is_nan() && back.human_since.is_nan());
    assert_eq!(messages[4].publish_time_ns, 77);
    assert_eq!(messages[4].payload, Payload::Status(status));
    assert_eq!(messages[5].topic, Topic::Alerts(Shard::WHOLE));
    let Payload::Alert(back) = messages[5].payload else { panic!("not an alert") };
    assert_eq!((back.id, back.tier, back.title_str()), (id, Tier::Warning, "robot 2 may be stuck"));
    assert!(back.until.is_nan() && back.waypoint[0].is_nan());
    assert_eq!(messages[6].topic, Topic::Reply(Shard::WHOLE));
    let Payload::Reply(back) = messages[6].payload else { panic!("not a reply") };
    assert_eq!((back.operator, back.request, back.accepted), (operator, 7, true));
}

#[test]
fn a_file_cut_short_reads_up_to_its_last_flushed_chunk() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    // 250 states over 2.5 s of log time: chunks flushed at 1 s and 2 s.
    let mut recording = record_states(&path, 250, RecordingOptions::default());
    let flushed = std::fs::read(&path).unwrap();
    recording.flush().unwrap();
    let complete = std::fs::read(&path).unwrap();
    drop(recording);
    for (cut, bytes) in
        [("at a flush", &flushed[..]), ("mid-chunk", &complete[..complete.len() - 7])]
    {
        let cut_path = dir.path().join("cut.mcap");
        std::fs::write(&cut_path, bytes).unwrap();
        let (reader, messages) = read_all(&cut_path);
        assert!(reader.truncated(), "{cut}");
        // At least everything up to 1 s before the last message.
        assert!(messages.len() >= 200, "{cut}: {}", messages.len());
        let seqs: Vec<u64> = messages
            .iter()
            .map(|m| match m.payload {
                Payload::RobotState(s) => s.header.seq,
                _ => u64::MAX,
            })
            .collect();
        assert_eq!(seqs, (0..seqs.len() as u64).collect::<Vec<_>>(), "{cut}");
    }
}

#[test]
fn split_files_each_stand_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let options = RecordingOptions { split_size: Some(4096), ..Default::default() };
    let summary = record_states(&path, 1000, options).finish().unwrap();
    assert!(summary.files.len() >= 3, "{:?}", summary.files);
    assert_eq!(summary.files[1], dir.path().join("run-001.mcap"));
    let mut total = 0;
    let mut bytes = 0;
    for file in &summary.files {
        let (reader, messages) = read_all(file);
        assert!(!reader.truncated());
        assert_eq!(reader.metadata().seed, 42);
        total += messages.len();
        bytes += std::fs::metadata(file).unwrap().len();
    }
    assert_eq!(total, 1000);
    assert_eq!(bytes, summary.bytes);
}

#[test]
fn a_topic_filter_records_only_its_topics() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    let topics = TopicFilter::new(vec!["robot/2/*".into()]).unwrap();
    let recording = record_states(&path, 10, RecordingOptions { topics, ..Default::default() });
    assert_eq!(recording.topics().len(), 4);
    let summary = recording.finish().unwrap();
    assert_eq!(summary.messages, 0);
    assert!(!summary.per_topic.contains_key("robot/1/state"));
}

fn open_error(dir: &Path, name: &str, bytes: &[u8]) -> String {
    let path: PathBuf = dir.join(name);
    std::fs::write(&path, bytes).unwrap();
    match RecordingReader::open(&path) {
        Ok(_) => panic!("{name} opened"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_input_is_an_error_with_its_reason() {
    let dir = tempfile::tempdir().unwrap();
    assert!(open_error(dir.path(), "empty.mcap", b"").contains("only 0 bytes"));
    assert!(open_error(dir.path(), "text.mcap", b"hello, not mcap").contains("not an MCAP file"));
    assert!(open_error(dir.path(), "short.mcap", &mcap::MAGIC[..5]).contains("only 5 bytes"));
    // A valid MCAP file of another program.
    let mut other = std::io::Cursor::new(Vec::new());
    {
        let mut writer = mcap::Writer::new(&mut other).unwrap();
        let schema = writer.add_schema("x", "jsonschema", b"{}").unwrap();
        let channel = writer.add_channel(schema, "/x", "json", &Default::default()).unwrap();
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        };
        writer.write_to_known_channel(&header, b"{}").unwrap();
        writer.finish().unwrap();
    }
    let reason = open_error(dir.path(), "other.mcap", other.get_ref());
    assert!(reason.contains("not a swarm recording"), "{reason}");
    // Every prefix of a real recording opens or fails cleanly, never panics.
    let path = dir.path().join("run.mcap");
    record_states(&path, 300, RecordingOptions::default()).finish().unwrap();
    let bytes = std::fs::read(&path).unwrap();
    for n in (0..bytes.len()).step_by(97) {
        let cut = dir.path().join("prefix.mcap");
        std::fs::write(&cut, &bytes[..n]).unwrap();
        if let Ok(reader) = RecordingReader::open(&cut) {
            let _ = reader.messages().count();
        }
    }
    // A flipped byte inside the data: errors, no panic.
    let mut flipped = bytes.clone();
    let middle = flipped.len() / 2;
    flipped[middle] ^= 0x5a;
    let flipped_path = dir.path().join("flipped.mcap");
    std::fs::write(&flipped_path, &flipped).unwrap();
    if let Ok(reader) = RecordingReader::open(&flipped_path) {
        let _ = reader.messages().filter(Result::is_err).count();
    }
}

#[test]
fn inspect_counts_every_channel_with_its_rate() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("run.mcap");
    // 101 states 10 ms apart: 1 s of log time at 100 Hz.
    record_states(&path, 101, RecordingOptions::default()).finish().unwrap();
    let inspection = swarm_recording::inspect::inspect(&path).unwrap();
    assert!(!inspection.truncated);
    assert_eq!(inspection.metadata.seed, 42);
    let state = inspection.topics.iter().find(|t| t.topic == "swarm/paper/robot/1/state").unwrap();
    assert_eq!((state.messages, state.schema.as_str()), (101, "swarm.RobotState.v3"));
    assert!((state.rate_hz - 100.0).abs() < 1e-6, "{}", state.rate_hz);
    assert!((inspection.duration_s - 1.0).abs() < 1e-9, "{}", inspection.duration_s);
    // The views are channels too.
    assert!(inspection.topics.iter().any(|t| t.schema == "foxglove.SceneUpdate"));
    let text = inspection.to_string();
    assert!(text.contains("swarm/paper/robot/1/state") && text.contains("seed 42"), "{text}");
}

#[test]
fn a_live_view_runs_beside_the_file_and_a_taken_port_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let std::net::SocketAddr::V4(taken_addr) = taken.local_addr().unwrap() else {
        panic!("an IPv4 listener")
    };
    let scenario = scenario();
    let options = RecordingOptions { live: Some(taken_addr), ..Default::default() };
    let err =
        Recording::create(&dir.path().join("a.mcap"), &scenario, metadata(&scenario), options)
            .unwrap_err();
    assert!(err.to_string().contains(&taken_addr.to_string()), "{err}");
    drop(taken);
    // The port is free now: the live view starts, and the file is as without it.
    let options = RecordingOptions { live: Some(taken_addr), ..Default::default() };
    let path = dir.path().join("b.mcap");
    let mut recording = Recording::create(&path, &scenario, metadata(&scenario), options).unwrap();
    for seq in 0..10 {
        recording.record(Topic::RobotState(1), &state(1, seq), seq * 10 * MS).unwrap();
    }
    assert_eq!(recording.finish().unwrap().messages, 10);
    assert_eq!(read_all(&path).1.len(), 10);
}
