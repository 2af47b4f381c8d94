//! The committed v1 recording (`fixtures/paper-3s-v1.mcap`, 3 s of the
//! paper scenario from `swarm sim --seed 1` with `horizon = 3.0`) stays
//! readable: after a wire version bump this test holds the old decoders to
//! it, so recordings of older builds remain a data set.

use std::collections::BTreeMap;
use std::path::Path;

use swarm_recording::RecordingReader;
use swarm_runtime::envelope::Payload;

#[test]
fn the_v1_fixture_reads_with_every_message() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/paper-3s-v1.mcap");
    let reader = RecordingReader::open(&path).unwrap();
    let meta = reader.metadata();
    assert!(!reader.truncated());
    assert_eq!((meta.scenario_name.as_str(), meta.seed, meta.mode.as_str()), ("paper", 1, "sim"));
    assert_eq!(meta.wire_versions["RobotState"], "swarm.RobotState.v1");
    assert!(meta.scenario_toml.contains("horizon = 3.0"));
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut last_t = [f64::NEG_INFINITY; 3];
    for message in reader.messages() {
        let message = message.unwrap();
        *counts.entry(message.topic.to_string()).or_default() += 1;
        if let Payload::RobotState(state) = message.payload {
            let robot = state.header.robot as usize - 1;
            assert!(state.header.t > last_t[robot], "samples in order");
            last_t[robot] = state.header.t;
            // Sim time is the log time in `swarm sim`.
            assert_eq!(message.log_time_ns, (state.header.t * 1e9).round() as u64);
        }
    }
    for robot in 1..=3 {
        assert_eq!(counts[&format!("robot/{robot}/state")], 300, "{counts:?}");
        assert_eq!(counts[&format!("robot/{robot}/decision")], 300, "{counts:?}");
    }
    assert_eq!(counts.values().sum::<u64>(), 1800, "{counts:?}");
}
