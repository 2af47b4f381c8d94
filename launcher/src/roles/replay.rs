//! `swarm replay FILE.mcap`: a recorded run published again onto the bus of
//! a domain with its recorded timing, so `swarm station`, `swarm topic echo`
//! or a console attach to it as to a live deployment (no agent runs).
//!
//! What the replay guarantees:
//!
//! * **Recorded timing.** The message logged at `log_time` is published at
//!   wall instant `start + (log_time - recorded start) / speed`, where the
//!   recorded start is the run's start instant of the metadata (0 for
//!   `swarm sim`, whose log time is sim time). A station given the same
//!   `--start-at` and a `--speed` of the replay's speed times the recorded
//!   pace ([`recorded_pace`]: 1 for `swarm sim`, S for `swarm up --speed S`)
//!   therefore sees each sample when its agent would have published it: its
//!   liveness and its end of run line up.
//! * **Inputs only by default.** [`Selection::Inputs`] publishes the robot
//!   states only, never what the recorded station or operator sent, so a
//!   live station decides afresh; [`Selection::All`] publishes every
//!   recorded bus topic. After each state the station's wake event is
//!   notified, as agents do; after each request, alert change or reply the
//!   operator's, as the bridge does. Operator actions are never replayed
//!   (a recording of ours holds none: the replies repeat them).
//! * **Decodable wire versions or nothing.** Every replayed message kind
//!   must be recorded under this build's versioned type name or an older
//!   one this build still decodes ([`swarm_recording::decode::reads`]):
//!   an old message is read into this build's type (what its version
//!   lacked at its default) and published as that. A recording with any
//!   other version (a newer build's, say) is refused before anything is
//!   published, naming both versions.
//! * **Headers stay recorded** except `sent_ns`, stamped with the publish
//!   instant so latencies read sane; `seq` and `t` are the recorded ones.
//! * **Bounded.** It ends at the recording's end (or loops with `looping`,
//!   each pass starting anew from the wall clock) and stops on SIGINT or
//!   SIGTERM ([`RoleError::Terminated`]).

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

use serde::Serialize;
use swarm_recording::{ReadError, RecordedMessage, RecordingReader};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, Message, Notifier, Publisher};
use swarm_runtime::clock::now_ns;
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{
    ActionReply, AlertUpdate, CommandAck, DecisionState, InterventionCommand, InterventionRequest,
    ProcessEvent, RobotState, StationStatus,
};
use swarm_runtime::shard::Shard;
use swarm_runtime::topic::{Topic, TopicKind};

use super::{RoleError, per_robot};

/// Which recorded topics a replay publishes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    /// Robot states only (what a station needs to decide afresh).
    Inputs,
    /// Every recorded bus topic, the recorded station's outputs too.
    All,
}

impl std::str::FromStr for Selection {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "inputs" => Ok(Self::Inputs),
            "all" => Ok(Self::All),
            _ => Err(format!("`{s}`: use `inputs` or `all`")),
        }
    }
}

/// How to replay.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Bus domain to publish on.
    pub domain: String,
    /// Wall instant (ns since the epoch) the recorded start maps to.
    pub start_ns: u64,
    /// Replay this many times faster than recorded.
    pub speed: f64,
    /// Start again at the end, until stopped.
    pub looping: bool,
    /// What to publish.
    pub selection: Selection,
}

/// What a replay published.
#[derive(Debug, Clone, Default, Serialize)]
pub struct ReplayStats {
    /// Passes over the recording.
    pub passes: u64,
    /// Messages published.
    pub published: u64,
    /// Messages not selected (station or operator outputs under `inputs`;
    /// operator actions, never replayed).
    pub skipped: u64,
    /// Messages for a robot the scenario does not have, or that did not decode.
    pub dropped: u64,
    /// The file ended without its footer.
    pub truncated: bool,
}

/// Why the recording cannot go onto this build's bus, if it cannot: a
/// replayed message kind recorded with a versioned type name that is
/// neither this build's nor an older one it decodes.
pub fn wire_mismatch(recorded: &BTreeMap<String, String>, selection: Selection) -> Option<String> {
    let ours = swarm_recording::wire_versions();
    let kinds: Vec<&str> = match selection {
        Selection::Inputs => vec![RobotState::KIND],
        Selection::All => recorded.keys().map(String::as_str).collect(),
    };
    let mismatches: Vec<String> = kinds
        .iter()
        .filter_map(|kind| {
            let theirs = recorded.get(*kind).map_or("none", String::as_str);
            let mine = ours.get(*kind).map_or("none", String::as_str);
            let decodable = theirs == mine || swarm_recording::decode::reads(kind, theirs);
            (!decodable).then(|| format!("{kind}: recorded {theirs}, this build's bus {mine}"))
        })
        .collect();
    (!mismatches.is_empty()).then(|| {
        format!(
            "the recording's wire versions are not this build's nor older ones it reads ({}); \
             a live replay needs versions this build decodes (`swarm replay --decide` still \
             reads the recording)",
            mismatches.join("; ")
        )
    })
}

/// Sim seconds per recorded second (1 for `swarm sim`, S for `swarm up
/// --speed S`), from the robot states of the first 10 sim seconds; None
/// without any. A state is logged after its
/// step's deadline, never before, so each state's sim time over its log
/// time since the recorded start underestimates the pace; the largest
/// ratio (the state logged with the least delay) is the estimate.
pub fn recorded_pace(reader: &RecordingReader) -> Option<f64> {
    let origin = reader.metadata().start_ns;
    let mut pace: Option<f64> = None;
    for m in reader.messages_of(&[TopicKind::RobotState]) {
        let Ok(RecordedMessage { payload: Payload::RobotState(s), log_time_ns, .. }) = m else {
            continue;
        };
        let t = s.header.t;
        if t > 0.0 && log_time_ns > origin {
            let ratio = t / ((log_time_ns - origin) as f64 * 1e-9);
            pace = Some(pace.map_or(ratio, |p| p.max(ratio)));
        }
        if t >= 10.0 {
            break;
        }
    }
    pace
}

/// Opens the recording at `path` for a replay: bad files are bad input.
pub fn open_recording(path: &Path) -> Result<RecordingReader, RoleError> {
    RecordingReader::open(path).map_err(|e| RoleError::BadInput(e.to_string()))
}

/// Replays the recording at `path` onto the bus; see the module docs.
pub fn run_replay(path: &Path, opts: &ReplayOptions) -> Result<ReplayStats, RoleError> {
    let reader = open_recording(path)?;
    let meta = reader.metadata();
    if let Some(why) = wire_mismatch(&meta.wire_versions, opts.selection) {
        return Err(RoleError::BadInput(format!("{}: {why}", path.display())));
    }
    let scenario = Scenario::parse(&meta.scenario_toml, path)
        .map_err(|e| RoleError::BadInput(format!("the recorded scenario: {e}")))?;
    let ports = Ports::open(&scenario, &opts.domain, opts.selection)?;
    let mut replay = Replay {
        ports,
        opts,
        origin_ns: meta.start_ns,
        start_ns: opts.start_ns,
        stats: ReplayStats { truncated: reader.truncated(), ..ReplayStats::default() },
    };
    tracing::info!(start_ns = opts.start_ns, speed = opts.speed, "replay ready");
    loop {
        replay.pass(&reader)?;
        if !opts.looping {
            return Ok(replay.stats);
        }
        replay.start_ns = now_ns();
    }
}

/// The replay's bus ports; per-robot ports robot 1 first.
struct Ports {
    bus: Bus,
    states: Vec<Publisher<RobotState>>,
    wake_station: Notifier,
    outputs: Option<Outputs>,
}

/// The ports of everything but robot states (for [`Selection::All`]).
struct Outputs {
    commands: Vec<Publisher<InterventionCommand>>,
    acks: Vec<Publisher<CommandAck>>,
    decisions: Vec<Publisher<DecisionState>>,
    requests: Publisher<InterventionRequest>,
    status: Publisher<StationStatus>,
    alerts: Publisher<AlertUpdate>,
    replies: Publisher<ActionReply>,
    processes: Publisher<ProcessEvent>,
    wake_operator: Notifier,
}

impl Ports {
    fn open(scenario: &Scenario, domain: &str, selection: Selection) -> Result<Self, RoleError> {
        let n = scenario.robot_count();
        let bus = Bus::open(&BusConfig::for_scenario(scenario, domain), "replay")?;
        let outputs = match selection {
            Selection::Inputs => None,
            Selection::All => Some(Outputs {
                commands: per_robot(n, |id| bus.publisher(&Topic::Command(id)))?,
                acks: per_robot(n, |id| bus.publisher(&Topic::CommandAck(id)))?,
                decisions: per_robot(n, |id| bus.publisher(&Topic::Decision(id)))?,
                requests: bus.publisher(&Topic::Request(Shard::WHOLE))?,
                status: bus.publisher(&Topic::Status(Shard::WHOLE))?,
                alerts: bus.publisher(&Topic::Alerts(Shard::WHOLE))?,
                replies: bus.publisher(&Topic::Reply(Shard::WHOLE))?,
                processes: bus.publisher(&Topic::Supervision)?,
                wake_operator: bus.notifier(&Topic::OperatorWake)?,
            }),
        };
        Ok(Self {
            states: per_robot(n, |id| bus.publisher(&Topic::RobotState(id)))?,
            wake_station: bus.notifier(&Topic::StationWake)?,
            outputs,
            bus,
        })
    }
}

/// The per-robot port of robot `id` (1-based), if the scenario has it.
fn of_robot<T: Message>(ports: &[Publisher<T>], id: u32) -> Option<&Publisher<T>> {
    (id as usize).checked_sub(1).and_then(|i| ports.get(i))
}

/// A replay between messages.
struct Replay<'a> {
    ports: Ports,
    opts: &'a ReplayOptions,
    /// The recorded start, in log-time ns.
    origin_ns: u64,
    /// The wall instant this pass's recorded start maps to.
    start_ns: u64,
    stats: ReplayStats,
}

impl Replay<'_> {
    /// One pass over the recording.
    fn pass(&mut self, reader: &RecordingReader) -> Result<(), RoleError> {
        self.stats.passes += 1;
        for message in reader.messages() {
            match message {
                Ok(m) => {
                    self.wait_until(self.due_ns(&m))?;
                    self.publish(&m)?;
                }
                Err(ReadError::Decode { .. }) => self.stats.dropped += 1,
                Err(e) => {
                    // The file broke after it opened: what was before is replayed.
                    tracing::warn!("recording ends early: {e}");
                    break;
                }
            }
        }
        Ok(())
    }

    /// Wall instant `m` is due at.
    fn due_ns(&self, m: &RecordedMessage) -> u64 {
        let since = m.log_time_ns.saturating_sub(self.origin_ns);
        self.start_ns + (since as f64 / self.opts.speed).round() as u64
    }

    /// Sleeps until `due_ns`; a request to terminate ends the replay.
    fn wait_until(&self, due_ns: u64) -> Result<(), RoleError> {
        let now = now_ns();
        if now < due_ns && self.ports.bus.wait(Duration::from_nanos(due_ns - now)).is_err() {
            return Err(RoleError::Terminated);
        }
        if self.ports.bus.terminated() {
            return Err(RoleError::Terminated);
        }
        Ok(())
    }

    /// Publishes `m` if selected, stamped with now.
    fn publish(&mut self, m: &RecordedMessage) -> Result<(), RoleError> {
        let now = now_ns();
        let robot = m.topic.robot().unwrap_or(0);
        let published = match (&m.payload, &self.ports.outputs) {
            (Payload::RobotState(s), _) => {
                let sent = stamp(of_robot(&self.ports.states, robot), s, |s| &mut s.header, now)?;
                if sent {
                    self.ports.wake_station.notify_id(robot as usize)?;
                }
                sent
            }
            (Payload::Action(_), _) | (_, None) => {
                self.stats.skipped += 1;
                return Ok(());
            }
            (Payload::Command(c), Some(o)) => {
                stamp(of_robot(&o.commands, robot), c, |c| &mut c.header, now)?
            }
            (Payload::CommandAck(a), Some(o)) => {
                stamp(of_robot(&o.acks, robot), a, |a| &mut a.header, now)?
            }
            (Payload::Decision(d), Some(o)) => {
                stamp(of_robot(&o.decisions, robot), d, |d| &mut d.header, now)?
            }
            (Payload::Status(s), Some(o)) => stamp(Some(&o.status), s, |s| &mut s.header, now)?,
            (Payload::Request(r), Some(o)) => {
                stamp(Some(&o.requests), r, |r| &mut r.header, now)?;
                o.wake_operator.notify()?;
                true
            }
            (Payload::Alert(a), Some(o)) => {
                stamp(Some(&o.alerts), a, |a| &mut a.header, now)?;
                o.wake_operator.notify()?;
                true
            }
            (Payload::Reply(r), Some(o)) => {
                stamp(Some(&o.replies), r, |r| &mut r.header, now)?;
                o.wake_operator.notify()?;
                true
            }
            (Payload::Process(e), Some(o)) => stamp(Some(&o.processes), e, |e| &mut e.header, now)?,
        };
        if published {
            self.stats.published += 1;
        } else {
            self.stats.dropped += 1;
        }
        Ok(())
    }
}

/// Publishes a copy of `msg` on `port` with its header's `sent_ns` set to
/// `now`; false if there is no port (a robot the scenario does not have).
fn stamp<T: Message + Copy>(
    port: Option<&Publisher<T>>,
    msg: &T,
    header: impl FnOnce(&mut T) -> &mut swarm_runtime::msg::Header,
    now: u64,
) -> Result<bool, RoleError> {
    let Some(port) = port else { return Ok(false) };
    let mut copy = *msg;
    header(&mut copy).sent_ns = now;
    port.publish(&copy)?;
    Ok(true)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn another_wire_version_of_a_replayed_kind_is_named_with_ours() {
        let mut recorded = swarm_recording::wire_versions();
        assert_eq!(wire_mismatch(&recorded, Selection::All), None);
        recorded.insert("StationStatus".into(), "swarm.StationStatus.v9".into());
        // Inputs replay robot states only: another status version does not matter.
        assert_eq!(wire_mismatch(&recorded, Selection::Inputs), None);
        let why = wire_mismatch(&recorded, Selection::All).expect("refused");
        assert!(why.contains("swarm.StationStatus.v9") && why.contains("swarm.StationStatus.v4"));
        recorded.insert("RobotState".into(), "swarm.RobotState.v9".into());
        let why = wire_mismatch(&recorded, Selection::Inputs).expect("refused");
        assert!(why.contains("RobotState: recorded swarm.RobotState.v9"), "{why}");
        // Another kind's name under a kind is no version of it.
        recorded.insert("RobotState".into(), "swarm.StationStatus.v1".into());
        assert!(wire_mismatch(&recorded, Selection::Inputs).is_some());
        recorded.remove("RobotState");
        let why = wire_mismatch(&recorded, Selection::Inputs).expect("refused");
        assert!(why.contains("RobotState: recorded none"), "{why}");
    }

    #[test]
    fn a_recording_of_older_versions_this_build_decodes_replays() {
        // What a build before the alert protocol recorded (the v1 fixture's
        // wire versions): no alerts or replies, v1 states, commands, status.
        let recorded: BTreeMap<String, String> = [
            ("CommandAck", "swarm.CommandAck.v1"),
            ("DecisionState", "swarm.DecisionState.v1"),
            ("InterventionCommand", "swarm.InterventionCommand.v1"),
            ("InterventionRequest", "swarm.InterventionRequest.v1"),
            ("RobotState", "swarm.RobotState.v1"),
            ("StationStatus", "swarm.StationStatus.v1"),
        ]
        .into_iter()
        .map(|(kind, name)| (kind.to_owned(), name.to_owned()))
        .collect();
        assert_eq!(wire_mismatch(&recorded, Selection::Inputs), None);
        assert_eq!(wire_mismatch(&recorded, Selection::All), None);
        let mut newer = recorded.clone();
        newer.insert("InterventionCommand".into(), "swarm.InterventionCommand.v9".into());
        assert_eq!(wire_mismatch(&newer, Selection::Inputs), None);
        let why = wire_mismatch(&newer, Selection::All).expect("refused");
        assert!(
            why.contains("InterventionCommand: recorded swarm.InterventionCommand.v9"),
            "{why}"
        );
        assert!(!why.contains("RobotState"), "{why}");
    }

    #[test]
    fn the_v1_fixture_passes_the_version_check() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../recording/tests/fixtures/paper-3s-v1.mcap");
        let reader = open_recording(&path).expect("the fixture opens");
        let recorded = &reader.metadata().wire_versions;
        assert_eq!(recorded["RobotState"], "swarm.RobotState.v1");
        assert_eq!(wire_mismatch(recorded, Selection::Inputs), None);
        assert_eq!(wire_mismatch(recorded, Selection::All), None);
    }

    #[test]
    fn selections_parse_by_name() {
        assert_eq!("inputs".parse(), Ok(Selection::Inputs));
        assert_eq!("all".parse(), Ok(Selection::All));
        assert!("some".parse::<Selection>().is_err());
    }
}
