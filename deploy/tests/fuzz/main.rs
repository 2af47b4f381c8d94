//! Fuzz targets for everything that reaches a process from outside it: the
//! cross-host envelope (what the bridge decodes off the network), a sample's
//! bytes in shared memory (what a process of the same user may forge),
//! scenario files, deployment manifests, the terminal console's lines and
//! the web console's JSON actions. None may panic; a decoded envelope
//! survives a typed round trip; a sample that passes the byte check and
//! reaches the station or a robot leaves their state finite; an accepted web
//! action is one the station can take.
//!
//! Each target first replays its corpus: the hand-made inputs of
//! `tests/fuzz/corpus/<target>/` (one file per input, committed; the
//! attacks of issue-style reports and every input that ever failed) and the
//! seeds built here, then searches new inputs (arbtest over `arbitrary`, on
//! stable Rust) for the time budget: 1 s per target under `cargo test`,
//! `ARBTEST_BUDGET_MS` to change it. A failing input is written to
//! `target/fuzz-failures/<target>/` (copy it into the corpus with the fix)
//! and the seed arbtest prints reproduces it (`ARBTEST_SEED=0x...`).
//!
//! A longer run, ten minutes per target:
//!
//! ```sh
//! ARBTEST_BUDGET_MS=600000 cargo test --release -p swarm-deploy --test fuzz -- --nocapture --test-threads 1
//! ```

use std::fs;
use std::io::Write;
use std::panic::{AssertUnwindSafe, catch_unwind, resume_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use arbitrary::Unstructured;
use swarm_agents::Robot;
use swarm_console::request::ActionRequest;
use swarm_operator::console::parse_console_line;
use swarm_operator::{AlertBoard, RequestIds};
use swarm_runtime::Scenario;
use swarm_runtime::deployment::Deployment;
use swarm_runtime::envelope::{Payload, decode, encode};
use swarm_runtime::msg::{
    ActionCode, ActionReply, AlertId, AlertStateCode, AlertUpdate, ByteChecked, ChangeCode,
    CommandAck, CommandAction, DecisionState, Header, HumanTaskStatus, InterventionCommand,
    InterventionRequest, OperatorAction, OperatorName, Raw, ResponseCode, RobotState,
    StationStatus,
};
use swarm_runtime::shard::Shard;
use swarm_runtime::topic::Topic;
use swarm_station::{Station, TriggerKind};

/// Search time per target when `ARBTEST_BUDGET_MS` is not set.
const DEFAULT_BUDGET: Duration = Duration::from_secs(1);

fn repo_file(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

fn read(path: &str) -> String {
    fs::read_to_string(repo_file(path)).unwrap_or_else(|e| panic!("read {path}: {e}"))
}

/// Runs `target` on `input`; if it panics, keeps the input for the corpus.
fn guarded(name: &str, target: &mut dyn FnMut(&[u8]), input: &[u8]) {
    if let Err(panic) = catch_unwind(AssertUnwindSafe(|| target(input))) {
        let dir = repo_file("target/fuzz-failures").join(name);
        let file = dir.join(format!("{:016x}", fnv(input)));
        if fs::create_dir_all(&dir).and_then(|()| fs::write(&file, input)).is_ok() {
            eprintln!("fuzz {name}: the failing input is in {}", file.display());
        }
        resume_unwind(panic);
    }
}

/// FNV-1a, to name a kept input by its content.
fn fnv(bytes: &[u8]) -> u64 {
    bytes
        .iter()
        .fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(*b)).wrapping_mul(0x100_0000_01b3))
}

/// Replays the corpus and `seeds` through `target`, then feeds it what
/// `generate` makes of random bytes for the budget; says how many of each.
fn fuzz(
    name: &str,
    seeds: &[Vec<u8>],
    mut generate: impl FnMut(&mut Unstructured) -> arbitrary::Result<Vec<u8>>,
    mut target: impl FnMut(&[u8]),
) {
    let dir = repo_file("deploy/tests/fuzz/corpus").join(name);
    let mut files: Vec<PathBuf> = fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("the corpus {} of target {name}: {e}", dir.display()))
        .map(|entry| entry.expect("a corpus entry").path())
        .collect();
    files.sort();
    for file in &files {
        let input = fs::read(file).expect("read a corpus file");
        guarded(name, &mut target, &input);
    }
    for seed in seeds {
        guarded(name, &mut target, seed);
    }
    let (began, mut searched) = (Instant::now(), 0u64);
    let search = arbtest::arbtest(|u| {
        let input = generate(u)?;
        searched += 1;
        guarded(name, &mut target, &input);
        Ok(())
    });
    if std::env::var_os("ARBTEST_BUDGET_MS").is_none() {
        search.budget(DEFAULT_BUDGET).run();
    } else {
        search.run();
    }
    eprintln!(
        "fuzz {name}: {} corpus files, {} seeds, {searched} new inputs in {:.1} s",
        files.len(),
        seeds.len(),
        began.elapsed().as_secs_f64()
    );
}

/// `base` with up to eight edits: a number replaced by an extreme one, a
/// line dropped or repeated, arbitrary text put in.
fn mutate_text(u: &mut Unstructured, base: &[u8]) -> arbitrary::Result<Vec<u8>> {
    const EXTREMES: [&str; 12] = [
        "nan",
        "inf",
        "-inf",
        "1e308",
        "-1e308",
        "1e999",
        "0",
        "-1",
        "5e-324",
        "18446744073709551616",
        "[1.0, 2.0, 3.0]",
        "\"x\"",
    ];
    let mut lines: Vec<String> = String::from_utf8_lossy(base).lines().map(str::to_owned).collect();
    for _ in 0..u.int_in_range(1..=8)? {
        let at = u.choose_index(lines.len())?;
        match u.int_in_range(0..=4)? {
            0 => {
                let line = &lines[at];
                let digits: Vec<usize> =
                    line.match_indices(|c: char| c.is_ascii_digit()).map(|(i, _)| i).collect();
                let Some(&i) = digits.get(u.choose_index(digits.len().max(1))?) else { continue };
                let end = line[i..]
                    .find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-'))
                    .map_or(line.len(), |n| i + n);
                let extreme = *u.choose(&EXTREMES)?;
                lines[at].replace_range(i..end, extreme);
            }
            1 => drop(lines.remove(at)),
            2 => lines.insert(at, lines[at].clone()),
            3 => lines[at] = format!("{} = {}", u.arbitrary::<&str>()?, u.choose(&EXTREMES)?),
            _ => lines.insert(at, u.arbitrary::<String>()?),
        }
        if lines.is_empty() {
            lines.push(String::new());
        }
    }
    Ok(lines.join("\n").into_bytes())
}

/// The topics an envelope may arrive on: one of each kind, robot 2.
fn topics() -> Vec<Topic> {
    vec![
        Topic::RobotState(2),
        Topic::Command(2),
        Topic::CommandAck(2),
        Topic::Decision(2),
        Topic::Request(Shard::WHOLE),
        Topic::Status(Shard::WHOLE),
        Topic::Alerts(Shard::WHOLE),
        Topic::Reply(Shard::WHOLE),
        Topic::OperatorAction(ana()),
    ]
}

/// The first byte picks the topic (index into [`topics`]), the rest arrived.
fn on_topic(topic: usize, payload: &Payload) -> Vec<u8> {
    let mut wire = Vec::new();
    encode("hostA", payload, &mut wire);
    wire.insert(0, u8::try_from(topic).expect("a topic index"));
    wire
}

/// Robot 2's state at rest at `position`, with `header`.
fn robot_2_state(header: Header, position: [f64; 2]) -> RobotState {
    RobotState {
        header,
        position,
        velocity: [0.0; 2],
        human: HumanTaskStatus::Idle,
        goal_reached: false,
        holding: false,
        command_id: 0,
        human_since: f64::NAN,
    }
}

/// Envelopes that decode, among them the attacks a forged sender tries.
fn envelope_seeds() -> Vec<Vec<u8>> {
    let header = |seq, t| Header { robot: 2, seq, t, ..Header::default() };
    let state = robot_2_state;
    let command = |gain| InterventionCommand {
        header: header(1, 6.0),
        command_id: 1,
        gain,
        ..InterventionCommand::default()
    };
    vec![
        on_topic(0, &Payload::RobotState(state(header(7, 1.25), [8.78, 10.24]))),
        on_topic(0, &Payload::RobotState(state(header(8, 1.26), [1e300, -1e300]))),
        on_topic(0, &Payload::RobotState(state(header(1 << 63, 1e6), [10.0, 10.0]))),
        on_topic(0, &Payload::RobotState(state(header(9, f64::NAN), [f64::INFINITY, 0.0]))),
        on_topic(1, &Payload::Command(command(1e300))),
        on_topic(1, &Payload::Command(command(f64::NAN))),
    ]
}

#[test]
fn envelope() {
    let (topics, seeds) = (topics(), envelope_seeds());
    // Raw bytes, or a valid envelope with a few bytes overwritten.
    let generate = |u: &mut Unstructured| {
        if u.ratio(1, 4)? {
            return u.arbitrary::<Vec<u8>>();
        }
        let mut bytes = u.choose(&seeds)?.clone();
        for _ in 0..u.int_in_range(1..=4)? {
            let at = u.choose_index(bytes.len())?;
            bytes[at] = u.arbitrary()?;
        }
        Ok(bytes)
    };
    fuzz("envelope", &seeds, generate, |bytes| {
        let Some((&pick, wire)) = bytes.split_first() else { return };
        let topic = &topics[usize::from(pick) % topics.len()];
        let Ok(got) = decode(wire, topic) else { return };
        let mut again = Vec::new();
        encode(got.origin, &got.payload, &mut again);
        let back = decode(&again, topic).expect("a decoded envelope encodes to a decodable one");
        assert_eq!(back.origin, got.origin);
        // Debug, not ==: a NaN field is the same NaN after the round trip.
        assert_eq!(format!("{:?}", back.payload), format!("{:?}", got.payload));
    });
}

/// Whether `bytes` pass the byte check of a `T` (never a panic).
fn passes<T: ByteChecked>(bytes: &[u8]) -> bool {
    Raw::<T>::from_bytes(bytes).is_some_and(|raw| raw.read().is_ok())
}

/// A sample's bytes as a forging process writes them: zeros, then fields
/// put at their offsets (built from bytes, not from a `T`: a `T`'s padding
/// is no bytes to read).
struct SampleBytes(Vec<u8>);

impl SampleBytes {
    fn of<T>() -> Self {
        Self(vec![0; size_of::<T>()])
    }

    fn put(mut self, offset: usize, bytes: &[u8]) -> Self {
        self.0[offset..offset + bytes.len()].copy_from_slice(bytes);
        self
    }

    fn f64s(self, offset: usize, values: &[f64]) -> Self {
        values.iter().enumerate().fold(self, |b, (i, v)| b.put(offset + 8 * i, &v.to_ne_bytes()))
    }

    /// The header at `at`: robot 2, `seq`, sim time `t`.
    fn header(self, at: usize, seq: u64, t: f64) -> Self {
        use std::mem::offset_of;
        self.put(at + offset_of!(Header, robot), &2u32.to_ne_bytes())
            .put(at + offset_of!(Header, seq), &seq.to_ne_bytes())
            .f64s(at + offset_of!(Header, t), &[t])
    }
}

/// Robot 2's state at `seq`, `t`, `position`; `goal_reached` as the byte given.
fn state_bytes(seq: u64, t: f64, position: [f64; 2], goal_reached: u8) -> Vec<u8> {
    use std::mem::offset_of;
    SampleBytes::of::<RobotState>()
        .header(offset_of!(RobotState, header), seq, t)
        .f64s(offset_of!(RobotState, position), &position)
        .put(offset_of!(RobotState, goal_reached), &[goal_reached])
        .f64s(offset_of!(RobotState, human_since), &[f64::NAN])
        .0
}

/// Command 1 to robot 2 with the action byte given, to (14, 9) at `gain`.
fn command_bytes(action: u8, gain: f64) -> Vec<u8> {
    use std::mem::offset_of;
    SampleBytes::of::<InterventionCommand>()
        .header(offset_of!(InterventionCommand, header), 1, 6.3)
        .put(offset_of!(InterventionCommand, command_id), &1u64.to_ne_bytes())
        .put(offset_of!(InterventionCommand, action), &[action])
        .f64s(offset_of!(InterventionCommand, waypoint), &[14.0, 9.0])
        .f64s(offset_of!(InterventionCommand, gain), &[gain])
        .f64s(offset_of!(InterventionCommand, eps), &[0.075])
        .0
}

/// Sample bytes of the attacks: a huge position, a sequence of 2^63, a NaN
/// time, a bool of 2, gain 1e300, NaN and action byte 7; the first byte
/// picks the type (0 a state, 1 a command).
fn sample_seeds() -> Vec<Vec<u8>> {
    let states = [
        state_bytes(7, 1.25, [8.78, 10.24], 0),
        state_bytes(8, 1.26, [1e300, -1e300], 0),
        state_bytes(1 << 63, 1e6, [10.0, 10.0], 0),
        state_bytes(9, f64::NAN, [f64::INFINITY, 0.0], 0),
        state_bytes(3, 0.03, [9.0, 10.0], 2),
    ];
    let intervene = CommandAction::Intervene as u8;
    let commands = [
        command_bytes(intervene, 1.0),
        command_bytes(intervene, 1e300),
        command_bytes(CommandAction::Hold as u8, f64::NAN),
        command_bytes(7, 1.0),
    ];
    let typed = |pick: u8| move |bytes: Vec<u8>| [vec![pick], bytes].concat();
    states.into_iter().map(typed(0)).chain(commands.into_iter().map(typed(1))).collect()
}

/// A state that passed the byte check reaches robot 2's monitor: the
/// station's state stays finite, and a refused sample blocks nothing.
fn station_takes_a_forged_state(scenario: &Scenario, sample: &[u8]) {
    let Some(state) = Raw::<RobotState>::from_bytes(sample).and_then(|r| r.read().ok()) else {
        return;
    };
    let mut station = Station::new(scenario, TriggerKind::Hddm, 0).expect("the paper's station");
    let forged_taken = station.ingest_from(2, &state).is_ok();
    // A refused sample leaves no trace: robot 2's first real sample is still taken.
    let real = robot_2_state(Header { robot: 2, ..Header::default() }, [8.78, 10.24]);
    let real_taken = station.ingest_from(2, &real).is_ok();
    assert!(forged_taken || real_taken, "{state:?} was refused but blocked the real one");
    let z = station.monitors()[1].decision_info();
    assert!(z.is_finite(), "{state:?} left robot 2's decision information {z}");
}

/// A command that passed the byte check reaches robot 2: its position stays
/// finite for the 20 steps after.
fn robot_takes_a_forged_command(scenario: &std::sync::Arc<Scenario>, sample: &[u8]) {
    let Some(cmd) = Raw::<InterventionCommand>::from_bytes(sample).and_then(|r| r.read().ok())
    else {
        return;
    };
    let mut robot = Robot::new(scenario.clone(), 2, 0).expect("robot 2");
    let _ = robot.handle_command(&cmd);
    for step in 0..20 {
        let _ = robot.step(f64::from(step) * scenario.dt, &[]);
    }
    let p = robot.position();
    assert!(p.x.is_finite() && p.y.is_finite(), "{cmd:?} made robot 2's position {p}");
}

#[test]
fn shared_memory_sample() {
    let scenario = std::sync::Arc::new(paper());
    let seeds = sample_seeds();
    // A seed with a few bytes overwritten, or bytes of any type's size.
    let sizes = [
        size_of::<RobotState>(),
        size_of::<InterventionCommand>(),
        size_of::<CommandAck>(),
        size_of::<DecisionState>(),
        size_of::<InterventionRequest>(),
        size_of::<StationStatus>(),
        size_of::<AlertUpdate>(),
        size_of::<OperatorAction>(),
        size_of::<ActionReply>(),
    ];
    let generate = |u: &mut Unstructured| {
        if u.ratio(1, 4)? {
            let pick = u.choose_index(sizes.len())?;
            let mut bytes = vec![u8::try_from(pick).expect("a type index")];
            bytes.extend(
                (0..sizes[pick]).map(|_| u.arbitrary::<u8>()).collect::<Result<Vec<_>, _>>()?,
            );
            return Ok(bytes);
        }
        let mut bytes = u.choose(&seeds)?.clone();
        for _ in 0..u.int_in_range(1..=4)? {
            let at = 1 + u.choose_index(bytes.len() - 1)?;
            bytes[at] = u.arbitrary()?;
        }
        Ok(bytes)
    };
    fuzz("shared_memory_sample", &seeds, generate, |bytes| {
        let Some((&pick, sample)) = bytes.split_first() else { return };
        match pick {
            0 => station_takes_a_forged_state(&scenario, sample),
            1 => robot_takes_a_forged_command(&scenario, sample),
            2 => drop(passes::<CommandAck>(sample)),
            3 => drop(passes::<DecisionState>(sample)),
            4 => drop(passes::<InterventionRequest>(sample)),
            5 => drop(passes::<StationStatus>(sample)),
            6 => drop(passes::<AlertUpdate>(sample)),
            7 => drop(passes::<OperatorAction>(sample)),
            _ => drop(passes::<ActionReply>(sample)),
        }
    });
}

fn text_seeds(paths: &[&str]) -> Vec<Vec<u8>> {
    paths.iter().map(|p| read(p).into_bytes()).collect()
}

#[test]
fn scenario_file() {
    let seeds = text_seeds(&["deploy/scenarios/paper.toml", "deploy/scenarios/uav.toml"]);
    let generate = |u: &mut Unstructured| {
        let base = &seeds[u.choose_index(seeds.len())?];
        mutate_text(u, base)
    };
    fuzz("scenario_file", &seeds, generate, |bytes| {
        let _ = Scenario::parse(&String::from_utf8_lossy(bytes), Path::new("fuzz.toml"));
    });
}

#[test]
fn deployment_manifest() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let path = dir.path().join("hosts.toml");
    let seeds = text_seeds(&["deploy/hosts/demo.toml", "deploy/hosts/local.toml"]);
    let generate = |u: &mut Unstructured| {
        let base = &seeds[u.choose_index(seeds.len())?];
        mutate_text(u, base)
    };
    fuzz("deployment_manifest", &seeds, generate, |bytes| {
        let mut f = fs::File::create(&path).expect("create the manifest");
        f.write_all(bytes).expect("write the manifest");
        drop(f);
        let _ = Deployment::load(&path, 3);
        let _ = Deployment::load_hosts(&path);
    });
}

fn ana() -> OperatorName {
    OperatorName::new("ana").expect("a valid name")
}

fn paper() -> Scenario {
    Scenario::parse(&read("deploy/scenarios/paper.toml"), Path::new("paper.toml"))
        .expect("paper.toml parses")
}

/// Robot 2's open alert `r2-e1`, allowing every answer.
fn board() -> AlertBoard {
    let mut board = AlertBoard::default();
    let every = [
        ResponseCode::InterveneSuggested,
        ResponseCode::InterveneAt,
        ResponseCode::Supervise,
        ResponseCode::Cancel,
    ];
    board.apply(&AlertUpdate {
        header: Header { robot: 2, t: 6.23, ..Header::default() },
        change: ChangeCode::Raised,
        id: AlertId { deployment_start_ns: 1, robot: 2, episode: 1, revision: 0, shard: 0 },
        state: AlertStateCode::Open,
        allowed: every.iter().fold(0, |bits, r| bits | r.bit()),
        waypoint: [14.0, 9.0],
        raised_at: 6.23,
        ..AlertUpdate::default()
    });
    board
}

/// Words people type, and numbers that are not what they seem.
const WORDS: [&str; 24] = [
    "accept",
    "intervene",
    "supervise",
    "cancel",
    "claim",
    "release",
    "hold",
    "go",
    "list",
    "help",
    "?",
    "r2-e1",
    "r2-e99",
    "r0-e0",
    "2",
    "0",
    "-1",
    "4294967297",
    "NaN",
    "inf",
    "1e308",
    "14",
    "9",
    "\u{0}",
];

#[test]
fn terminal_line() {
    let board = board();
    let generate = |u: &mut Unstructured| {
        let mut words = Vec::new();
        for _ in 0..u.int_in_range(0..=5)? {
            words.push(if u.ratio(1, 5)? {
                u.arbitrary::<String>()?
            } else {
                u.choose(&WORDS)?.to_string()
            });
        }
        Ok(words.join(" ").into_bytes())
    };
    let seeds: Vec<Vec<u8>> = ["accept", "2 intervene 14 9", "r2-e1 intervene NaN 1e308"]
        .iter()
        .map(|l| l.as_bytes().to_vec())
        .collect();
    fuzz("terminal_line", &seeds, generate, |bytes| {
        let line = String::from_utf8_lossy(bytes);
        let _ = parse_console_line(&line, &board, ana(), &mut RequestIds::new(0));
    });
}

/// A JSON value that is sometimes one an action takes and sometimes not.
fn json_value(u: &mut Unstructured, depth: u32) -> arbitrary::Result<String> {
    const ATOMS: [&str; 20] = [
        "\"claim\"",
        "\"release\"",
        "\"respond\"",
        "\"hold_all\"",
        "\"release_all\"",
        "\"r2-e1\"",
        "\"r7-e1\"",
        "\"intervene_suggested\"",
        "\"intervene_at\"",
        "\"supervise\"",
        "\"cancel\"",
        "[14.24, 9.24]",
        "[1e308, 9]",
        "[1e999, 0]",
        "[-1e308, -1e308]",
        "[14]",
        "null",
        "true",
        "-0.0",
        "\"\"",
    ];
    Ok(match u.int_in_range(0..=3)? {
        0 if depth < 3 => {
            let items: arbitrary::Result<Vec<String>> =
                (0..u.int_in_range(0..=3)?).map(|_| json_value(u, depth + 1)).collect();
            format!("[{}]", items?.join(","))
        }
        1 => format!("{}", u.arbitrary::<f64>()?),
        2 => serde_json::to_string(&u.arbitrary::<String>()?).expect("a string serialises"),
        _ => u.choose(&ATOMS)?.to_string(),
    })
}

#[test]
fn web_action() {
    let (board, scenario) = (board(), paper());
    let generate = |u: &mut Unstructured| {
        const KEYS: [&str; 5] = ["action", "alert", "response", "waypoint", "extra"];
        if u.ratio(1, 8)? {
            return u.arbitrary::<Vec<u8>>();
        }
        let mut fields = Vec::new();
        for _ in 0..u.int_in_range(0..=5)? {
            fields.push(format!("\"{}\": {}", u.choose(&KEYS)?, json_value(u, 0)?));
        }
        Ok(format!("{{{}}}", fields.join(", ")).into_bytes())
    };
    let seeds: Vec<Vec<u8>> = [
        r#"{"action": "respond", "alert": "r2-e1", "response": "intervene_at", "waypoint": [14.24, 9.24]}"#,
        r#"{"action": "respond", "alert": "r2-e1", "response": "intervene_at", "waypoint": [1e308, 9]}"#,
        r#"{"action": "claim", "alert": "r2-e1"}"#,
    ]
    .iter()
    .map(|l| l.as_bytes().to_vec())
    .collect();
    fuzz("web_action", &seeds, generate, |bytes| {
        let Ok(request) = ActionRequest::parse(bytes) else { return };
        let mut ids = RequestIds::new(0);
        let Ok(action) = request.to_action(&board, &scenario, ana(), &mut ids) else { return };
        if action.action == ActionCode::Respond && action.response == ResponseCode::InterveneAt {
            let [x, y] = action.waypoint;
            assert!(x.is_finite() && y.is_finite(), "{action:?}");
            assert!(scenario.arena.contains([x, y]), "{action:?} lies outside the arena");
        }
    });
}
