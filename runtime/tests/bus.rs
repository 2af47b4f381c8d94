//! Bus tests against real iceoryx2 shared memory.
//!
//! Every test uses its own domain (`t<pid>_<n>`), so tests running in
//! parallel (and other runs) never meet, and removes what it made with
//! `Bus::clean`, checking that no file of its domain remains in /dev/shm or
//! /tmp/iceoryx2. Process-level tests re-run this test binary with
//! `SWARM_BUS_TEST_CHILD=<role>:<domain>`, which makes `child_role` play the
//! role; the parent kills the child by pid if anything fails.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use iceoryx2::prelude::ZeroCopySend;
use swarm_runtime::bus::{
    Bus, BusConfig, BusError, Message, Publisher, STARTING_GRACE, Subscriber, ThreadSafeBus,
    file_prefix, raise_fd_limit,
};
use swarm_runtime::msg::{
    AckOutcome, CommandAck, Header, HumanTaskStatus, InterventionCommand, RobotState, StationStatus,
};
use swarm_runtime::shard::Shard;
use swarm_runtime::topic::Topic;

const CHILD_ENV: &str = "SWARM_BUS_TEST_CHILD";
const SWARM: &str = "test";

static NEXT: AtomicUsize = AtomicUsize::new(0);

/// A fresh domain; cleans it up (and checks it is clean) when dropped.
struct Domain(String);

impl Domain {
    fn new() -> Self {
        Domain(Self::fresh_name())
    }

    fn fresh_name() -> String {
        format!("t{}_{}", std::process::id(), NEXT.fetch_add(1, Ordering::Relaxed))
    }

    /// A domain of the longest allowed length (32): the listener's unix
    /// socket path `/tmp/iceoryx2/<prefix><port id>.event` must still fit
    /// the 108 bytes of `sun_path`.
    fn longest() -> Self {
        let mut name = Self::fresh_name();
        name.push('_');
        while name.len() < 32 {
            name.push('x');
        }
        Domain(name)
    }

    fn config(&self, robots: usize) -> BusConfig {
        BusConfig::new(&self.0, SWARM, robots)
    }

    /// The bus of this domain for `robots` robots, as node `node`.
    fn bus(&self, robots: usize, node: &str) -> Bus {
        Bus::open(&self.config(robots), node).unwrap()
    }
}

impl Drop for Domain {
    fn drop(&mut self) {
        let report = Bus::clean(&self.0);
        if !std::thread::panicking() {
            report.expect("clean");
            let left = files_of(&self.0);
            assert!(left.is_empty(), "files left behind: {left:?}");
        }
    }
}

/// Every file under /dev/shm and /tmp/iceoryx2 carrying the domain's prefix.
fn files_of(domain: &str) -> Vec<PathBuf> {
    fn walk(dir: &Path, prefix: &str, out: &mut Vec<PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if entry.file_name().to_string_lossy().contains(prefix) {
                out.push(path.clone());
            }
            if entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                walk(&path, prefix, out);
            }
        }
    }
    let prefix = file_prefix(domain).unwrap();
    let mut out = Vec::new();
    walk(Path::new("/dev/shm"), &prefix, &mut out);
    walk(Path::new("/tmp/iceoryx2"), &prefix, &mut out);
    out
}

/// A publisher and a subscriber of `T` on `topic`.
fn ports<T: Message>(bus: &Bus, topic: &Topic) -> (Publisher<T>, Subscriber<T>) {
    (bus.publisher(topic).unwrap(), bus.subscriber(topic).unwrap())
}

/// Polls `f` until it returns `Some` or `timeout` passes.
fn poll<R>(timeout: Duration, mut f: impl FnMut() -> Option<R>) -> Option<R> {
    let start = Instant::now();
    loop {
        if let Some(r) = f() {
            return Some(r);
        }
        if start.elapsed() > timeout {
            return None;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn state(robot: u32, seq: u64) -> RobotState {
    RobotState {
        header: Header {
            robot,
            seq,
            t: seq as f64 * 0.01,
            sent_ns: 1_700_000_000_123_456_789 + seq,
        },
        position: [1.25, -3.5],
        velocity: [0.5, 0.75],
        human: HumanTaskStatus::Running,
        goal_reached: true,
        holding: false,
        command_id: 42,
        human_since: 6.22,
    }
}

#[test]
fn publish_subscribe_round_trips_all_fields() {
    let domain = Domain::new();
    let bus = domain.bus(3, "rt");
    let (publisher, sub) = ports::<RobotState>(&bus, &Topic::RobotState(2));
    let sent = state(2, 7);
    publisher.publish(&sent).unwrap();
    let got = poll(Duration::from_secs(5), || sub.try_recv().unwrap()).expect("no sample");
    assert_eq!(got, sent);

    // publish_with builds in place; drain hands out every queued sample.
    let (acks, ack_sub) = ports::<CommandAck>(&bus, &Topic::CommandAck(2));
    for id in 1..=3 {
        acks.publish_with(|a| {
            a.command_id = id;
            a.outcome = AckOutcome::Rejected;
            a.set_reason("busy");
        })
        .unwrap();
    }
    let mut ids = Vec::new();
    poll(Duration::from_secs(5), || {
        ack_sub.drain(|a| ids.push((a.command_id, a.reason_str().to_owned()))).unwrap();
        (ids.len() >= 3).then_some(())
    })
    .expect("acks");
    assert_eq!(ids, [(1, "busy".into()), (2, "busy".into()), (3, "busy".into())]);
}

#[test]
fn a_wake_up_names_the_robots_that_notified_once_each() {
    let domain = Domain::new();
    let bus = domain.bus(4, "ids");
    let listener = bus.listener(&Topic::StationWake).unwrap();
    let notifier = bus.notifier(&Topic::StationWake).unwrap();
    for id in [3, 1, 3, 4] {
        notifier.notify_id(id).unwrap();
    }
    let mut woken = Vec::new();
    assert!(listener.wait_ids(Duration::from_secs(5), |id| woken.push(id)).unwrap());
    woken.sort_unstable();
    assert_eq!(woken, [1, 3, 4], "each robot once, however often it notified");
    // The swarm's size bounds the ids: a fifth robot's id is refused.
    assert!(notifier.notify_id(5).is_err());
    notifier.notify().unwrap();
    let mut plain = Vec::new();
    assert!(listener.wait_ids(Duration::from_secs(5), |id| plain.push(id)).unwrap());
    assert_eq!(plain, [0], "a plain notify names no robot");
}

#[test]
fn thread_safe_ports_move_to_other_threads_and_meet_plain_ports() {
    let domain = Domain::new();
    let plain = domain.bus(2, "plain");
    let sub = plain.subscriber::<RobotState>(&Topic::RobotState(1)).unwrap();
    let listener = plain.listener(&Topic::StationWake).unwrap();
    let shared = ThreadSafeBus::open_thread_safe(&domain.config(2), "shared").unwrap();
    let publisher =
        std::sync::Arc::new(shared.publisher::<RobotState>(&Topic::RobotState(1)).unwrap());
    let notifier = shared.notifier(&Topic::StationWake).unwrap();
    // Two threads publish through one shared port, as zenoh callbacks do.
    std::thread::scope(|s| {
        for half in 0..2u64 {
            let publisher = publisher.clone();
            s.spawn(move || {
                for seq in (1..=5).map(|k| half * 5 + k) {
                    publisher.publish(&state(1, seq)).unwrap();
                }
            });
        }
    });
    std::thread::spawn(move || notifier.notify().unwrap()).join().unwrap();
    assert!(listener.wait(Duration::from_secs(5)).unwrap(), "no wake-up from the other thread");
    let mut seqs = Vec::new();
    poll(Duration::from_secs(5), || {
        sub.drain(|m| seqs.push(m.header.seq)).unwrap();
        (seqs.len() >= 10).then_some(())
    })
    .expect("samples from the thread-safe publisher");
    seqs.sort_unstable();
    assert_eq!(seqs, (1..=10).collect::<Vec<_>>());
    drop(publisher);
    drop(shared);
}

#[test]
fn late_subscriber_gets_history() {
    let domain = Domain::new();
    let bus = domain.bus(2, "hist");
    let publisher = bus.publisher::<RobotState>(&Topic::RobotState(1)).unwrap();
    for seq in 1..=3 {
        publisher.publish(&state(1, seq)).unwrap();
    }
    let sub = bus.subscriber::<RobotState>(&Topic::RobotState(1)).unwrap();
    // History reaches a new subscriber when the publisher next updates its connections.
    publisher.update_connections().unwrap();
    let got = poll(Duration::from_secs(5), || sub.try_recv().unwrap()).expect("no history");
    assert_eq!(got.header.seq, 3, "state history is the latest sample only");
    assert_eq!(sub.try_recv().unwrap(), None);

    // Commands keep a longer history: nothing sent before the robot connected is lost.
    let cmd = bus.publisher::<InterventionCommand>(&Topic::Command(1)).unwrap();
    for id in 1..=5 {
        cmd.publish(&InterventionCommand { command_id: id, ..Default::default() }).unwrap();
    }
    let cmd_sub = bus.subscriber::<InterventionCommand>(&Topic::Command(1)).unwrap();
    cmd.update_connections().unwrap();
    let mut ids = Vec::new();
    poll(Duration::from_secs(5), || {
        cmd_sub.drain(|c| ids.push(c.command_id)).unwrap();
        (ids.len() >= 5).then_some(())
    })
    .expect("command history");
    assert_eq!(ids, [1, 2, 3, 4, 5]);
}

#[test]
fn domains_do_not_see_each_other() {
    let (da, db) = (Domain::new(), Domain::new());
    let a = da.bus(2, "a");
    let b = db.bus(2, "b");
    let pub_a = a.publisher::<RobotState>(&Topic::RobotState(1)).unwrap();
    let sub_b = b.subscriber::<RobotState>(&Topic::RobotState(1)).unwrap();
    let sub_a = a.subscriber::<RobotState>(&Topic::RobotState(1)).unwrap();
    for seq in 0..20 {
        pub_a.publish(&state(1, seq)).unwrap();
        std::thread::sleep(Duration::from_millis(5));
    }
    assert!(sub_a.try_recv().unwrap().is_some(), "same domain must receive");
    assert_eq!(sub_b.try_recv().unwrap(), None, "other domain must not");

    let path = Topic::RobotState(1).path(SWARM);
    assert!(Bus::list_topics(&da.config(2)).unwrap().contains(&path));
    // b has its own service of the same name, but no publisher of a's reached it.
    drop((sub_b, b));
    assert!(Bus::list_topics(&db.config(2)).unwrap().is_empty());
}

#[test]
fn topic_path_parse_round_trip() {
    for id in [1, 7, 64, 256, u32::MAX] {
        for topic in [Topic::RobotState(id), Topic::Command(id), Topic::CommandAck(id)] {
            assert_eq!(Topic::parse("paper", &topic.path("paper")), Some(topic));
            assert_eq!(Topic::parse("other", &topic.path("paper")), None);
            assert!(!topic.is_event());
        }
    }
    for topic in [
        Topic::Request(Shard::WHOLE),
        Topic::Status(Shard::WHOLE),
        Topic::StationWake,
        Topic::OperatorWake,
    ] {
        assert_eq!(Topic::parse("paper", &topic.path("paper")), Some(topic));
        assert_eq!(Topic::parse("uav-2", &topic.path("uav-2")), Some(topic));
    }
}

#[test]
fn the_precise_wait_names_its_robots_and_times_out_on_its_deadline() {
    let domain = Domain::new();
    let bus = domain.bus(3, "precise");
    let listener = bus.listener(&Topic::StationWake).unwrap();
    let notifier = bus.notifier(&Topic::StationWake).unwrap();
    let (pubr, sub) = ports::<RobotState>(&bus, &Topic::RobotState(2));
    let start = Instant::now();
    assert!(!listener.wait_ids_precise(Duration::from_millis(30), |_| {}).unwrap());
    assert!(start.elapsed() >= Duration::from_millis(30), "{:?}", start.elapsed());
    assert!(!listener.wait_ids_precise(Duration::ZERO, |_| {}).unwrap());
    assert!(!sub.has_samples().unwrap());
    for id in [2, 3, 2] {
        notifier.notify_id(id).unwrap();
    }
    let mut woken = Vec::new();
    assert!(listener.wait_ids_precise(Duration::from_secs(5), |id| woken.push(id)).unwrap());
    woken.sort_unstable();
    assert_eq!(woken, [2, 3]);
    assert!(!listener.try_wait().unwrap(), "the wake-up drained every notification");
    // A published sample is seen without being taken.
    poll(Duration::from_secs(5), || {
        pubr.publish(&state(2, 0)).unwrap();
        sub.has_samples().unwrap().then_some(())
    })
    .expect("a sample");
    assert!(sub.has_samples().unwrap());
    assert!(sub.try_recv().unwrap().is_some());
}

#[test]
fn listener_wakes_on_notify_and_times_out_otherwise() {
    let domain = Domain::longest();
    assert_eq!(domain.0.len(), 32);
    let bus = domain.bus(2, "ev");
    let listener = bus.listener(&Topic::StationWake).unwrap();
    let notifier = bus.notifier(&Topic::StationWake).unwrap();

    let start = Instant::now();
    assert!(!listener.wait(Duration::from_millis(50)).unwrap());
    assert!(start.elapsed() >= Duration::from_millis(40), "{:?}", start.elapsed());
    // Zero and sub-microsecond timeouts must not block (iceoryx2 would block forever).
    let start = Instant::now();
    assert!(!listener.wait(Duration::ZERO).unwrap());
    assert!(!listener.wait(Duration::from_nanos(500)).unwrap());
    assert!(!listener.wait(Duration::from_micros(3)).unwrap());
    assert!(start.elapsed() < Duration::from_secs(2), "{:?}", start.elapsed());

    notifier.notify().unwrap();
    notifier.notify().unwrap();
    assert!(listener.wait(Duration::from_secs(5)).unwrap(), "notify must wake");
    // Both notifications were drained by the wake-up.
    assert!(!listener.try_wait().unwrap());
    notifier.notify().unwrap();
    assert!(poll(Duration::from_secs(5), || listener.try_wait().unwrap().then_some(())).is_some());

    // Wrong kind of topic is refused with a clear message.
    let err = bus.listener(&Topic::Status(Shard::WHOLE)).unwrap_err();
    assert!(err.to_string().contains("publisher/subscriber"), "{err}");
}

#[test]
fn mismatched_types_and_settings_fail_loudly() {
    let domain = Domain::new();
    let bus = domain.bus(2, "types");
    let _p = bus.publisher::<RobotState>(&Topic::RobotState(1)).unwrap();
    let err = bus.subscriber::<StationStatus>(&Topic::RobotState(1)).unwrap_err();
    assert!(matches!(err, BusError::IncompatibleType { .. }), "{err}");
    assert!(err.to_string().contains("swarm clean --domain"), "{err}");

    // A process that believes the swarm is larger and its robots read each
    // other cannot use the smaller service...
    let big_config = BusConfig { robots_read_peers: true, ..domain.config(20) };
    let big = Bus::open(&big_config, "big").unwrap();
    let err = big.subscriber::<RobotState>(&Topic::RobotState(1)).unwrap_err();
    assert!(matches!(err, BusError::IncompatibleService { .. }), "{err}");
    // ...nor the smaller event service.
    let _l = bus.listener(&Topic::StationWake).unwrap();
    let err = big.listener(&Topic::StationWake).unwrap_err();
    assert!(matches!(err, BusError::IncompatibleService { .. }), "{err}");
    // ...one that asks for less can.
    let small = domain.bus(1, "small");
    small.subscriber::<RobotState>(&Topic::RobotState(1)).unwrap();

    assert!(matches!(
        Bus::open(&BusConfig::new("bad.domain", SWARM, 1), "x"),
        Err(BusError::InvalidDomain { .. })
    ));
}

#[test]
fn clean_removes_every_file_of_the_domain() {
    let domain = Domain::new();
    {
        let bus = domain.bus(2, "files");
        let (p, s) = ports::<RobotState>(&bus, &Topic::RobotState(1));
        let _l = bus.listener(&Topic::OperatorWake).unwrap();
        let _n = bus.notifier(&Topic::OperatorWake).unwrap();
        p.publish(&state(1, 0)).unwrap();
        poll(Duration::from_secs(5), || s.try_recv().unwrap()).expect("sample");
        let files = files_of(&domain.0);
        assert!(!files.is_empty(), "the prefix scan must find the live files");
        eprintln!("files of a live domain: {files:#?}");
    }
    // A clean shutdown removes everything but iceoryx2's persistent
    // per-domain management segment (a node counter in /dev/shm).
    let after_drop = files_of(&domain.0);
    eprintln!("files after a clean shutdown: {after_drop:#?}");
    assert!(
        after_drop.iter().all(|f| f.to_string_lossy().ends_with(".global_mgmt")),
        "{after_drop:?}"
    );
    let report = Bus::clean(&domain.0).unwrap();
    assert_eq!(report.alive_nodes, 0);
    assert_eq!(files_of(&domain.0), Vec::<PathBuf>::new());
}

#[test]
fn clean_sweeps_nothing_while_a_node_is_being_created() {
    let domain = Domain::new();
    let prefix = file_prefix(&domain.0).unwrap();
    // What a process creating its node has written so far: the node's
    // details, not yet the monitor token that lists it (iceoryx2's default
    // root). And a leftover of a crashed run.
    let half_made = Path::new("/tmp/iceoryx2/nodes").join(format!("9{}", std::process::id()));
    std::fs::create_dir_all(&half_made).unwrap();
    std::fs::write(half_made.join(format!("{prefix}node.details")), b"").unwrap();
    let leftover = Path::new("/dev/shm").join(format!("{prefix}leftover"));
    std::fs::write(&leftover, b"").unwrap();
    let report = Bus::clean(&domain.0).unwrap();
    assert_eq!((report.starting_nodes, report.files_removed), (1, 0), "{report:?}");
    assert!(leftover.exists());
    // A node half made for longer than the grace is what a crash left: swept.
    let long_ago = std::time::SystemTime::now() - STARTING_GRACE * 2;
    std::fs::File::open(&half_made).unwrap().set_modified(long_ago).unwrap();
    let report = Bus::clean(&domain.0).unwrap();
    assert_eq!((report.starting_nodes, report.files_removed), (0, 2), "{report:?}");
    assert!(!half_made.exists() && !leftover.exists());
}

#[test]
fn raise_fd_limit_does_not_lower_it() {
    let limit = raise_fd_limit().unwrap();
    assert!(limit >= 256, "{limit}");
}

// ----- process-level tests ---------------------------------------------------

/// Kills the child (by pid) unless it was reaped.
struct ChildGuard(Option<Child>);

impl ChildGuard {
    fn spawn(role: &str, domain: &str) -> (ChildGuard, mpsc::Receiver<String>) {
        let mut child = Command::new(std::env::current_exe().unwrap())
            .args(["--exact", "child_role", "--nocapture", "--test-threads=1"])
            .env(CHILD_ENV, format!("{role}:{domain}"))
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        (ChildGuard(Some(child)), rx)
    }

    fn pid(&self) -> u32 {
        self.0.as_ref().unwrap().id()
    }

    /// Waits for the child to exit; `None` on timeout.
    fn wait(&mut self, timeout: Duration) -> Option<std::process::ExitStatus> {
        let child = self.0.as_mut().unwrap();
        let status = poll(timeout, || child.try_wait().unwrap())?;
        self.0 = None;
        Some(status)
    }

    fn kill(&mut self) {
        if let Some(mut child) = self.0.take() {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.kill();
    }
}

fn wait_for_line(rx: &mpsc::Receiver<String>, want: &str, timeout: Duration) {
    let deadline = Instant::now() + timeout;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            // libtest may print "test child_role ... " on the same line first.
            Ok(line) if line.trim_end().ends_with(want) => return,
            Ok(_) => {}
            Err(e) => panic!("child never printed {want:?}: {e}"),
        }
    }
}

/// Signals the parent through stdout (read line by line by the parent).
fn say(line: &str) {
    let mut out = std::io::stdout();
    writeln!(out, "{line}").unwrap();
    out.flush().unwrap();
}

/// Not a test on its own: plays a child role when `SWARM_BUS_TEST_CHILD` is set.
#[test]
fn child_role() {
    let Ok(spec) = std::env::var(CHILD_ENV) else {
        return;
    };
    let (role, domain) = spec.split_once(':').unwrap();
    if role == "churn" {
        // Nodes made and dropped back to back, and no other: between two,
        // the domain has no live node, and a peer's sweep may run.
        for n in 0..CHURN_NODES {
            drop(Bus::open(&BusConfig::new(domain, SWARM, 2), &format!("churn-{n}")).unwrap());
        }
        return;
    }
    let bus = Bus::open(&BusConfig::new(domain, SWARM, 2), &format!("child-{role}")).unwrap();
    match role {
        "publish100" => {
            let publisher = bus.publisher::<RobotState>(&Topic::RobotState(1)).unwrap();
            for seq in 0..100 {
                publisher.publish(&state(1, seq)).unwrap();
                // Paced so a briefly stalled reader (queue of 16) loses nothing.
                bus.wait(Duration::from_millis(3)).unwrap();
            }
            // Let the reader drain before this publisher disappears.
            let _ = bus.wait(Duration::from_millis(500));
        }
        "crash" => {
            let publisher = bus.publisher::<RobotState>(&Topic::RobotState(2)).unwrap();
            let _listener = bus.listener(&Topic::StationWake).unwrap();
            publisher.publish(&state(2, 0)).unwrap();
            say("ready");
            // The parent SIGKILLs us here.
            let _ = bus.wait(Duration::from_secs(60));
        }
        "listen" => {
            let listener = bus.listener(&Topic::OperatorWake).unwrap();
            say("ready");
            loop {
                match listener.wait(Duration::from_secs(60)) {
                    Ok(_) => {}
                    Err(BusError::Terminated) => break,
                    Err(e) => panic!("{e}"),
                }
            }
            assert!(bus.terminated(), "termination is latched");
            say("terminated");
        }
        "sleep" => {
            say("ready");
            while bus.wait(Duration::from_secs(60)).is_ok() {}
            assert!(bus.terminated());
            say("terminated");
        }
        other => panic!("unknown child role {other}"),
    }
}

#[test]
fn child_process_publishes_100_samples() {
    let domain = Domain::new();
    let bus = domain.bus(2, "parent");
    // Subscribe first: the child's first send connects to us.
    let sub = bus.subscriber::<RobotState>(&Topic::RobotState(1)).unwrap();
    let (mut child, _lines) = ChildGuard::spawn("publish100", &domain.0);
    let mut seqs = Vec::new();
    let start = Instant::now();
    while seqs.len() < 100 && start.elapsed() < Duration::from_secs(30) {
        sub.drain(|s| seqs.push(s.header.seq)).unwrap();
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(seqs, (0..100).collect::<Vec<u64>>());
    let status = child.wait(Duration::from_secs(20)).expect("child did not exit");
    assert!(status.success(), "child failed: {status}");
}

/// Nodes each `churn` child creates.
const CHURN_NODES: usize = 100;

/// What `swarm up` beside a starting `swarm console` does: one process
/// sweeps the domain (`Bus::clean`) while others create their nodes.
#[test]
fn nodes_created_while_a_peer_sweeps_the_domain_all_come_up() {
    let domain = Domain::new();
    // The line receivers stay alive: a child writing to a closed pipe dies.
    let mut children: Vec<_> = (0..2).map(|_| ChildGuard::spawn("churn", &domain.0)).collect();
    let mut sweeps = 0;
    let mut ended: Vec<Option<std::process::ExitStatus>> = vec![None; children.len()];
    let deadline = Instant::now() + Duration::from_secs(60);
    while ended.contains(&None) && Instant::now() < deadline {
        sweeps += Bus::clean(&domain.0).unwrap().files_removed.min(1);
        for ((child, _), status) in children.iter_mut().zip(&mut ended) {
            if status.is_none() {
                *status = child.wait(Duration::ZERO);
            }
        }
    }
    assert!(sweeps > 0, "no sweep removed anything: the test raced nothing");
    for status in ended {
        let status = status.expect("a churning child did not exit in 60 s");
        assert!(status.success(), "a child could not create its node: {status}");
    }
}

#[test]
fn clean_after_a_killed_process() {
    let domain = Domain::new();
    let (mut child, lines) = ChildGuard::spawn("crash", &domain.0);
    wait_for_line(&lines, "ready", Duration::from_secs(30));
    assert!(!files_of(&domain.0).is_empty());
    // SIGKILL: the child cannot clean up anything.
    child.kill();
    let report = Bus::clean(&domain.0).unwrap();
    assert_eq!(report.alive_nodes, 0, "{report:?}");
    assert!(report.dead_nodes >= 1, "{report:?}");
    assert_eq!(files_of(&domain.0), Vec::<PathBuf>::new(), "{report:?}");
}

fn terminate_child(role: &str, signal: nix::sys::signal::Signal) {
    let domain = Domain::new();
    let (mut child, lines) = ChildGuard::spawn(role, &domain.0);
    wait_for_line(&lines, "ready", Duration::from_secs(30));
    // Give the child time to enter its wait.
    std::thread::sleep(Duration::from_millis(100));
    let pid = nix::unistd::Pid::from_raw(child.pid() as i32);
    nix::sys::signal::kill(pid, signal).unwrap();
    wait_for_line(&lines, "terminated", Duration::from_secs(10));
    let status = child.wait(Duration::from_secs(10)).expect("child did not exit");
    assert!(status.success(), "child failed: {status}");
}

#[test]
fn listener_wait_returns_on_sigterm() {
    terminate_child("listen", nix::sys::signal::Signal::SIGTERM);
}

#[test]
fn bus_wait_returns_on_sigint() {
    terminate_child("sleep", nix::sys::signal::Signal::SIGINT);
}

/// An [`InterventionCommand`] as a forger lays it out: the same fields and
/// iceoryx2 type name, but the action a plain byte, so it can be any byte.
#[repr(C)]
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[type_name("swarm.InterventionCommand.v4")]
struct ForgedCommand {
    header: Header,
    command_id: u64,
    incarnation: u64,
    episode: u32,
    action: u8,
    waypoint: [f64; 2],
    gain: f64,
    eps: f64,
    timeout: f64,
}

// SAFETY: every field is an integer or a float: every byte pattern is a value.
#[allow(unsafe_code)]
unsafe impl swarm_runtime::msg::ByteChecked for ForgedCommand {
    const BYTE_FIELDS: &'static [swarm_runtime::msg::ByteField] = &[];
}

impl Message for ForgedCommand {
    const KIND: &'static str = "InterventionCommand";
    const TYPE_NAME: &'static str = "swarm.InterventionCommand.v4";
}

#[test]
fn a_sample_with_a_byte_no_value_has_is_refused_and_counted() {
    assert_eq!(std::mem::size_of::<ForgedCommand>(), std::mem::size_of::<InterventionCommand>());
    let d = Domain::new();
    let bus = d.bus(2, "forger");
    let forger = bus.publisher::<ForgedCommand>(&Topic::Command(1)).unwrap();
    let robot_sub = bus.subscriber::<InterventionCommand>(&Topic::Command(1)).unwrap();
    let forged = |command_id, action| ForgedCommand {
        header: Header { robot: 1, seq: command_id, t: 1.0, sent_ns: 0 },
        command_id,
        incarnation: 0,
        episode: 1,
        action,
        waypoint: [1.0, 2.0],
        gain: 1.0,
        eps: 0.1,
        timeout: 0.0,
    };
    // Action byte 7 (no variant), then a real hold (3).
    forger.publish(&forged(1, 7)).unwrap();
    forger.publish(&forged(2, 255)).unwrap();
    forger.publish(&forged(3, 3)).unwrap();
    let mut got = Vec::new();
    poll(Duration::from_secs(5), || {
        robot_sub.drain(|c| got.push(*c)).unwrap();
        (!got.is_empty()).then_some(())
    })
    .expect("the valid command arrives");
    assert_eq!(got.len(), 1, "{got:?}");
    assert_eq!((got[0].command_id, got[0].action), (3, swarm_runtime::msg::CommandAction::Hold));
    let invalid = robot_sub.take_invalid();
    assert_eq!(invalid.count, 2);
    let last = invalid.last.expect("the fault is kept");
    assert_eq!((last.field, last.value), ("action", 255));
    assert_eq!(robot_sub.take_invalid().count, 0, "taking resets the count");
}

#[test]
fn a_robot_has_at_most_two_command_writers_per_host() {
    // The station (or the shard that supervises the robot) and the host
    // bridge (for a standby shard on another host); a third is refused.
    let d = Domain::new();
    let bus = d.bus(2, "station");
    let writer = bus.publisher::<InterventionCommand>(&Topic::Command(1)).unwrap();
    let bridge = Bus::open(&d.config(2), "bridge").unwrap();
    let second = bridge.publisher::<InterventionCommand>(&Topic::Command(1)).unwrap();
    let other = Bus::open(&d.config(2), "outsider").unwrap();
    let third = other.publisher::<InterventionCommand>(&Topic::Command(1)).unwrap_err();
    assert!(matches!(third, BusError::LimitReached { what: "publisher", .. }), "{third}");
    // Once a writer is gone, its successor may write.
    drop(writer);
    drop(other.publisher::<InterventionCommand>(&Topic::Command(1)).unwrap());
    drop(second);
}

#[test]
fn a_command_service_made_with_a_looser_limit_is_refused() {
    use iceoryx2::prelude::{FileName, NodeBuilder, SemanticString, ServiceName, ipc};
    use swarm_runtime::bus::BusTopic;

    let d = Domain::new();
    let mut config = iceoryx2::config::Config::default();
    config.global.prefix = FileName::new(file_prefix(&d.0).unwrap().as_bytes()).unwrap();
    let node = NodeBuilder::new().config(&config).create::<ipc::Service>().unwrap();
    let service = Topic::Command(2).service(&d.config(2));
    let name = ServiceName::new(&service.path).unwrap();
    let s = service.settings;
    let loose = node
        .service_builder(&name)
        .publish_subscribe::<swarm_runtime::msg::Raw<InterventionCommand>>()
        .max_publishers(4)
        .max_subscribers(s.max_receivers)
        .max_nodes(s.max_nodes)
        .subscriber_max_buffer_size(s.buffer)
        .history_size(s.history)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(true)
        .create()
        .unwrap();
    let bus = d.bus(2, "station");
    let e = bus.subscriber::<InterventionCommand>(&Topic::Command(2)).unwrap_err();
    assert!(matches!(e, BusError::LooseService { expected: 2, found: 4, .. }), "{e}");
    assert!(e.to_string().contains("swarm clean --domain"), "{e}");
    drop(loose);
    drop(node);
}
