//! `swarm bench hosts`: the cross-host latency of a robot on one simulated
//! host to the station on another, through both real `swarm bridge`
//! processes, beside the sum of the same legs measured raw in the same run.
//! `swarm bench leg` is its hidden per-process sender/receiver.
//!
//! What it guarantees:
//!
//! * **The real path.** `bridged` publishes a `RobotState` of robot 1 on
//!   the robot's host (robot 1's host of the manifest) with the runtime's
//!   bus and notifies the station's wake event, exactly as an agent does;
//!   the two `swarm bridge` processes of the manifest carry it over zenoh;
//!   the receiver on the station's host sleeps on the station's wake event
//!   and drains robot 1's state subscriber, as the station does.
//! * **Raw legs of the same path.** `iox-a` and `iox-c` are raw iceoryx2
//!   (the [`crate::raw`] baseline: event-notified, a message of the size of
//!   a `RobotState`, the service settings of the deployment's robot-state
//!   and station-wake services) between two processes on the robot's and on the
//!   station's host; `zenoh` is raw zenoh from the robot's host to the
//!   station's (router on the station host's manifest address, client on
//!   the robot's, the bridges' session settings, express publisher, a
//!   callback subscriber that records in the callback, a payload of the
//!   size of an encoded `RobotState` envelope).
//! * **Exact one-way times.** Every leg is paced (one message every
//!   `--period-us` to an idle receiver) and one-way: latency = receive time
//!   minus the send stamp, both `CLOCK_REALTIME`, which every network
//!   namespace of one machine shares. A message stamped before its
//!   receiver started (iceoryx2 history of an earlier round) is not counted.
//! * **Same run, interleaved.** Each of the rounds runs every leg in turn
//!   (receiver first, then sender), so drift of a noisy VM hits all legs;
//!   the first `--warmup` messages of every leg and round are not recorded.
//!   The bridges stay up for the whole run; measuring starts once a first
//!   bridged message arrived.
//! * **Bounded and clean.** Every wait has a timeout and a clear error;
//!   every child is supervised (killed on failure) and dies with this
//!   process (`PR_SET_PDEATHSIG`, set before `nsenter` and again by the leg
//!   itself); legs remove their iceoryx2 resources (`Bus::clean`, which
//!   never disturbs a live process); the bridges are stopped by SIGTERM.
//! * **Network rule.** Only the manifest's explicit endpoints and one more
//!   port on the station host's manifest address; no scouting.
//! * **TLS beside TCP.** Given `--tls-deployment` (an `mtls` manifest of the
//!   same hosts on other ports), a second pair of bridges runs over mutual
//!   TLS with access control on a domain of its own, and each round also
//!   runs `bridged-tls` through them: the cost of TLS is the ratio of the
//!   two bridged legs of one run.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, BusError, ServiceSettings};
use swarm_runtime::clock::now_ns;
use swarm_runtime::deployment::{
    Deployment, SecurityMode, ZenohEndpoints, ZenohMode, check_endpoint,
};
use swarm_runtime::envelope::{Payload, encode};
use swarm_runtime::json::write_json;
use swarm_runtime::latency::LatencyHistogram;
use swarm_runtime::msg::{Header, HumanTaskStatus, RobotState};
use swarm_runtime::topic::Topic;
use zenoh::Wait;
use zenoh::sample::Sample;

use crate::child;
use crate::choice::Choice;
use crate::error::BenchError;
use crate::link::{Link, Side};
use crate::machine::Machine;
use crate::netns::{Hosts, Proc};
use crate::payload::{BenchHeader, BenchState, FLAG_PING};
use crate::raw::{self, RawLink};
use crate::report::publish;
use crate::stats::{Stats, ratio, ratio_cell, round2};
use crate::zenoh_link::{express_publisher, fill, open_raw_session, raw_session_config, zerr};

const _: () = assert!(std::mem::size_of::<RobotState>() == std::mem::size_of::<BenchState>());

/// The iceoryx2 domain of the bridges and the `bridged` leg on every host
/// (the default `--domain` of `swarm bench leg`).
pub const DOMAIN: &str = "hostbench";
/// The iceoryx2 domain of the TLS bridges and the `bridged-tls` leg.
const TLS_DOMAIN: &str = "hostbench-tls";
/// The iceoryx2 domain of the raw `iox-*` legs.
const RAW_DOMAIN: &str = "hostbench-iox";
/// zenoh key of the raw zenoh leg.
const RAW_KEY: &str = "raw/bench/hosts";
/// How long a child may take to say it is ready, and the bridged path to
/// carry its first message.
const SETUP_TIMEOUT: Duration = Duration::from_secs(30);
/// How long a receiver sleeps between checks (signals, idle time).
const POLL: Duration = Duration::from_millis(100);
/// Transport lease of the raw zenoh leg: `swarm bridge`'s default.
const LEASE: Duration = Duration::from_millis(1000);

/// The legs, in the order every round runs them (`bridged-tls` only with
/// `--tls-deployment`).
const LEGS: [Leg; 5] = [Leg::Bridged, Leg::BridgedTls, Leg::IoxA, Leg::Zenoh, Leg::IoxC];
/// What mutual TLS may add to the bridged p50 and p99 (at most 10 %).
const TLS_TARGET_RATIO: f64 = 1.1;
/// The raw legs whose sum the bridged leg is compared with.
const RAW_LEGS: [Leg; 3] = [Leg::IoxA, Leg::Zenoh, Leg::IoxC];

/// One measured leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Leg {
    /// Through both bridges.
    Bridged,
    /// Through both TLS bridges (mutual TLS, access control).
    BridgedTls,
    /// Raw iceoryx2 on the robot's host.
    IoxA,
    /// Raw zenoh across.
    Zenoh,
    /// Raw iceoryx2 on the station's host.
    IoxC,
}

impl Choice for Leg {
    const ALL: &'static [Self] = &LEGS;

    fn name(self) -> &'static str {
        match self {
            Leg::Bridged => "bridged",
            Leg::BridgedTls => "bridged-tls",
            Leg::IoxA => "iox-a",
            Leg::Zenoh => "zenoh",
            Leg::IoxC => "iox-c",
        }
    }

    fn about(self) -> &'static str {
        match self {
            Leg::Bridged => {
                "Robot on the robot's host to station on the station's host, through both bridges"
            }
            Leg::BridgedTls => {
                "As bridged, through the bridges of --tls-deployment (mutual TLS, ACL)"
            }
            Leg::IoxA => "Raw iceoryx2 event between two processes on the robot's host",
            Leg::Zenoh => "Raw zenoh from the robot's host to the station's",
            Leg::IoxC => "Raw iceoryx2 event between two processes on the station's host",
        }
    }
}

/// Which process of a leg.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The sending end.
    Sender,
    /// The recording end.
    Receiver,
}

impl Choice for Role {
    const ALL: &'static [Self] = &[Role::Sender, Role::Receiver];

    fn name(self) -> &'static str {
        match self {
            Role::Sender => "sender",
            Role::Receiver => "receiver",
        }
    }

    fn about(self) -> &'static str {
        match self {
            Role::Sender => "Sends one stamped message every period",
            Role::Receiver => "Records one-way latencies and writes them to `--out`",
        }
    }
}

/// Options of `swarm bench hosts`.
#[derive(Debug, Clone)]
pub struct HostsOptions {
    /// Each simulated host with the pid of a process inside it whose network
    /// and mount namespaces are the host's, as `HOST=PID`.
    pub enter: Vec<String>,
    /// Folder for bench.json, the legs' samples, the bridges' stats and logs.
    pub out: PathBuf,
    /// 3 rounds of 200 messages per leg instead of 10 of 1,000.
    pub quick: bool,
    /// Rounds, each running every leg once (default 10; quick 3).
    pub rounds: Option<u32>,
    /// Messages per leg and round, warm-up included (default 1,000; quick 200).
    pub samples: Option<u64>,
    /// Messages at the start of every leg and round that are not recorded.
    pub warmup: u64,
    /// One message every this many µs.
    pub period_us: u64,
    /// Scenario the bridges carry.
    pub scenario: PathBuf,
    /// Deployment manifest: robot 1's host sends, the station's host receives.
    pub deployment: PathBuf,
    /// Port of the raw zenoh leg on the station host's address (not a bridge's port).
    pub raw_zenoh_port: u16,
    /// An `mtls` manifest of the same hosts on other ports: adds `bridged-tls`.
    pub tls_deployment: Option<PathBuf>,
}

/// Options of the hidden `swarm bench leg`.
#[derive(Debug, Clone)]
pub struct LegOptions {
    /// Which leg.
    pub leg: Leg,
    /// Which end.
    pub role: Role,
    /// Messages of this round, warm-up included (seq 0..N).
    pub samples: u64,
    /// Messages with seq below this are not recorded.
    pub warmup: u64,
    /// Sender: one message every this many µs.
    pub period_us: u64,
    /// iceoryx2 domain (`bridged`, `iox-*`).
    pub domain: String,
    /// Scenario (`bridged`: its bus config; `iox-*`: its service settings).
    pub scenario: Option<PathBuf>,
    /// `zenoh`: the endpoint the receiver (router) listens on and the sender (client) connects to.
    pub zenoh: Option<String>,
    /// `zenoh`: bytes per message.
    pub bytes: u32,
    /// Receiver: write the result (JSON) here.
    pub out: Option<PathBuf>,
    /// Give up after this long without a message (ms).
    pub idle_timeout_ms: u64,
}

/// What a receiver writes for one round.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LegFile {
    /// The leg.
    pub leg: Leg,
    /// Figures of this round.
    #[serde(flatten)]
    pub stats: Stats,
    /// Messages of this round that arrived (warm-up included).
    pub received: u64,
    /// Recordable messages (seq >= warm-up) that never arrived.
    pub lost: u64,
    /// Messages stamped before the receiver started (not counted).
    pub stale: u64,
    /// Every recorded one-way latency (ns), in arrival order.
    pub latencies_ns: Vec<u64>,
}

/// The receiving end's bookkeeping.
struct Recorder {
    since_ns: u64,
    warmup: u64,
    samples: u64,
    latencies: Vec<u64>,
    received: u64,
    stale: u64,
    done: bool,
    last_at: Instant,
}

impl Recorder {
    fn new(args: &LegOptions) -> Self {
        Self {
            since_ns: now_ns(),
            warmup: args.warmup,
            samples: args.samples,
            latencies: Vec::with_capacity(args.samples as usize),
            received: 0,
            stale: 0,
            done: false,
            last_at: Instant::now(),
        }
    }

    /// Records one arrival; true once the round is complete (its last
    /// message, or every recordable one, arrived).
    fn record(&mut self, seq: u64, sent_ns: u64, recv_ns: u64) -> bool {
        if sent_ns < self.since_ns {
            self.stale += 1;
            return self.done;
        }
        self.received += 1;
        self.last_at = Instant::now();
        if seq >= self.warmup {
            self.latencies.push(recv_ns.saturating_sub(sent_ns));
        }
        self.done |=
            seq + 1 >= self.samples || self.latencies.len() as u64 >= self.samples - self.warmup;
        self.done
    }

    /// An error once nothing arrived for `idle`.
    fn check_idle(&self, leg: Leg, idle: Duration) -> Result<(), BenchError> {
        if self.last_at.elapsed() > idle {
            return Err(BenchError::Protocol(format!(
                "bench leg {}: no message within {idle:?} ({} of {} arrived); the sender or a bridge is gone or stuck",
                leg.name(),
                self.received,
                self.samples
            )));
        }
        Ok(())
    }

    fn write(&mut self, leg: Leg, out: &std::path::Path) -> Result<(), BenchError> {
        let mut h = LatencyHistogram::new();
        for &ns in &self.latencies {
            h.record_ns(ns);
        }
        let file = LegFile {
            leg,
            stats: Stats::of(&h),
            received: self.received,
            lost: (self.samples - self.warmup).saturating_sub(self.latencies.len() as u64),
            stale: self.stale,
            latencies_ns: std::mem::take(&mut self.latencies),
        };
        Ok(write_json(out, &file)?)
    }
}

/// Tells the orchestrator that the receiver's ports are open.
fn say_ready() -> Result<(), BenchError> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "ready")?;
    out.flush()?;
    Ok(())
}

/// Whether SIGINT/SIGTERM reached a process that holds only a raw node.
fn raw_terminated(node: &iceoryx2::node::Node<iceoryx2::service::ipc::Service>) -> bool {
    matches!(node.wait(Duration::ZERO), Err(iceoryx2::node::NodeWaitFailure::TerminationRequest))
}

/// The raw legs' service settings: those of the deployment's robot-state
/// and station-wake services (the hops they stand for: buffer 16, history
/// 1), for the scenario's bus.
fn deployment_settings(
    args: &LegOptions,
) -> Result<(ServiceSettings, ServiceSettings), BenchError> {
    let bus = BusConfig::for_scenario(&leg_scenario(args)?, &args.domain);
    Ok((
        ServiceSettings::for_topic(&Topic::RobotState(1), &bus),
        ServiceSettings::for_topic(&Topic::StationWake, &bus),
    ))
}

/// Robot 1's state as the `bridged` sender publishes it.
fn robot_state(seq: u64, sent_ns: u64) -> RobotState {
    RobotState {
        header: Header { robot: 1, seq, t: seq as f64 * 0.01, sent_ns },
        position: [1.0, 2.0],
        velocity: [0.5, 0.0],
        human: HumanTaskStatus::Idle,
        goal_reached: false,
        holding: false,
        command_id: 0,
        human_since: f64::NAN,
    }
}

/// `swarm bench leg`.
pub fn leg(args: &LegOptions) -> Result<(), BenchError> {
    child::die_with_parent()?;
    if args.warmup >= args.samples {
        return Err(BenchError::BadInput(format!(
            "--samples {} must be larger than --warmup {}",
            args.samples, args.warmup
        )));
    }
    if args.period_us == 0 {
        return Err(BenchError::BadInput("--period-us must be at least 1".into()));
    }
    let result = match (args.leg, args.role) {
        (Leg::Bridged | Leg::BridgedTls, Role::Sender) => bridged_sender(args),
        (Leg::Bridged | Leg::BridgedTls, Role::Receiver) => bridged_receiver(args),
        (Leg::IoxA | Leg::IoxC, Role::Sender) => iox_sender(args),
        (Leg::IoxA | Leg::IoxC, Role::Receiver) => iox_receiver(args),
        (Leg::Zenoh, Role::Sender) => zenoh_sender(args),
        (Leg::Zenoh, Role::Receiver) => zenoh_receiver(args),
    };
    if args.leg != Leg::Zenoh
        && let Err(e) = Bus::clean(&args.domain)
    {
        tracing::warn!(domain = %args.domain, error = %e, "could not clean the leg's domain");
    }
    result
}

fn out_file(args: &LegOptions) -> Result<&std::path::Path, BenchError> {
    args.out.as_deref().ok_or_else(|| BenchError::BadInput("a receiver needs --out FILE".into()))
}

fn zenoh_endpoint(args: &LegOptions) -> Result<String, BenchError> {
    args.zenoh
        .clone()
        .ok_or_else(|| BenchError::BadInput("the zenoh leg needs --zenoh tcp/<ipv4>:<port>".into()))
}

fn leg_scenario(args: &LegOptions) -> Result<Scenario, BenchError> {
    let path = args.scenario.as_deref().ok_or_else(|| {
        BenchError::BadInput(format!("the {} leg needs --scenario FILE", args.leg.name()))
    })?;
    Scenario::load(path).map_err(|e| BenchError::BadInput(e.to_string()))
}

/// Sends `args.samples` messages, one every `args.period_us`, never in a
/// burst after a stall; `send(seq)` says whether to stop early (a signal).
fn paced(
    args: &LegOptions,
    mut send: impl FnMut(u64) -> Result<bool, BenchError>,
) -> Result<(), BenchError> {
    let period = Duration::from_micros(args.period_us);
    let mut next = Instant::now();
    for seq in 0..args.samples {
        let now = Instant::now();
        if next > now {
            std::thread::sleep(next - now);
        }
        next = next.max(now) + period;
        if send(seq)? {
            break;
        }
    }
    Ok(())
}

fn bridged_sender(args: &LegOptions) -> Result<(), BenchError> {
    let scenario = leg_scenario(args)?;
    let bus = Bus::open(&BusConfig::for_scenario(&scenario, &args.domain), "bench-leg-tx")?;
    let publisher = bus.publisher::<RobotState>(&Topic::RobotState(1))?;
    // What wakes the host bridge's outbound loop, as an agent does.
    let wake = bus.notifier(&Topic::StationWake)?;
    paced(args, |seq| {
        publisher.publish(&robot_state(seq, now_ns()))?;
        wake.notify()?;
        Ok(bus.terminated())
    })
}

fn bridged_receiver(args: &LegOptions) -> Result<(), BenchError> {
    let scenario = leg_scenario(args)?;
    let out = out_file(args)?;
    let bus = Bus::open(&BusConfig::for_scenario(&scenario, &args.domain), "bench-leg-rx")?;
    let states = bus.subscriber::<RobotState>(&Topic::RobotState(1))?;
    // The host bridge notifies it after injecting a robot state, as for the station.
    let wake = bus.listener(&Topic::StationWake)?;
    let idle = Duration::from_millis(args.idle_timeout_ms);
    let mut rec = Recorder::new(args);
    say_ready()?;
    while !rec.done {
        match wake.wait(POLL) {
            Err(BusError::Terminated) => {
                return Err(BenchError::Protocol("bench leg bridged: terminated".into()));
            }
            r => r?,
        };
        states.drain(|m| {
            let now = now_ns();
            rec.record(m.header.seq, m.header.sent_ns, now);
        })?;
        rec.check_idle(args.leg, idle)?;
    }
    rec.write(args.leg, out)
}

fn iox_sender(args: &LegOptions) -> Result<(), BenchError> {
    let node = raw::node(&args.domain)?;
    let link =
        RawLink::<BenchState>::open_with(&node, Side::Initiator, true, deployment_settings(args)?)?;
    paced(args, |seq| {
        link.send(BenchHeader { seq, sent_ns: now_ns(), recv_ns: 0, flags: FLAG_PING })?;
        Ok(raw_terminated(&node))
    })
}

fn iox_receiver(args: &LegOptions) -> Result<(), BenchError> {
    let out = out_file(args)?;
    let node = raw::node(&args.domain)?;
    let link =
        RawLink::<BenchState>::open_with(&node, Side::Echoer, true, deployment_settings(args)?)?;
    let idle = Duration::from_millis(args.idle_timeout_ms);
    let mut rec = Recorder::new(args);
    say_ready()?;
    while !rec.done {
        match link.recv(Instant::now() + POLL)? {
            Some(h) => {
                let now = now_ns();
                rec.record(h.seq, h.sent_ns, now);
            }
            None if raw_terminated(&node) => {
                return Err(BenchError::Protocol(format!(
                    "bench leg {}: terminated",
                    args.leg.name()
                )));
            }
            None => rec.check_idle(args.leg, idle)?,
        }
    }
    rec.write(args.leg, out)
}

fn zenoh_sender(args: &LegOptions) -> Result<(), BenchError> {
    let endpoints = ZenohEndpoints {
        mode: ZenohMode::Client,
        listen: vec![],
        connect: vec![zenoh_endpoint(args)?],
    };
    let session = open_raw_session(raw_session_config(&endpoints, LEASE)?)?;
    let publisher = express_publisher(&session, RAW_KEY.to_string())?;
    // Start once the receiver's subscriber is known here: nothing recordable goes nowhere.
    let start = Instant::now();
    while !publisher.matching_status().wait().map_err(|e| zerr("matching status", e))?.matching() {
        if start.elapsed() > Duration::from_millis(args.idle_timeout_ms) {
            return Err(BenchError::Zenoh(format!(
                "the receiver's subscriber on {} was not seen within {} ms",
                endpoints.connect[0], args.idle_timeout_ms
            )));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    let mut buf = Vec::with_capacity(args.bytes as usize);
    let result = paced(args, |seq| {
        buf.clear();
        let header = BenchHeader { seq, sent_ns: now_ns(), recv_ns: 0, flags: FLAG_PING };
        fill(&mut buf, &header, args.bytes);
        publisher.put(buf.as_slice()).wait().map_err(|e| zerr("put", e))?;
        Ok(false)
    });
    let _ = session.close().wait();
    result
}

fn zenoh_receiver(args: &LegOptions) -> Result<(), BenchError> {
    let out = out_file(args)?;
    let endpoints = ZenohEndpoints {
        mode: ZenohMode::Router,
        listen: vec![zenoh_endpoint(args)?],
        connect: vec![],
    };
    let session = open_raw_session(raw_session_config(&endpoints, LEASE)?)?;
    let rec = Arc::new(Mutex::new(Recorder::new(args)));
    let (done_tx, done_rx) = mpsc::channel::<()>();
    let in_callback = rec.clone();
    let subscriber = session
        .declare_subscriber(RAW_KEY)
        .callback(move |s: Sample| {
            let now = now_ns();
            let bytes = s.payload().to_bytes();
            if let (Some(h), Ok(mut r)) = (BenchHeader::from_bytes(&bytes), in_callback.lock())
                && r.record(h.seq, h.sent_ns, now)
            {
                let _ = done_tx.send(());
            }
        })
        .wait()
        .map_err(|e| zerr("declare subscriber", e))?;
    say_ready()?;
    let idle = Duration::from_millis(args.idle_timeout_ms);
    let waited = loop {
        match done_rx.recv_timeout(POLL) {
            Ok(()) => break Ok(()),
            Err(mpsc::RecvTimeoutError::Timeout) => {
                let r = rec
                    .lock()
                    .map_err(|_| BenchError::Protocol("the zenoh callback panicked".into()))?;
                if let Err(e) = r.check_idle(args.leg, idle) {
                    break Err(e);
                }
            }
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                break Err(BenchError::Zenoh("the subscriber is gone".into()));
            }
        }
    };
    let _ = subscriber.undeclare().wait();
    let _ = session.close().wait();
    waited?;
    let mut r =
        rec.lock().map_err(|_| BenchError::Protocol("the zenoh callback panicked".into()))?;
    r.write(args.leg, out)
}

// ---------------------------------------------------------------------------
// The orchestrator.

const NEEDS_NAMESPACES: &str = "swarm bench hosts runs inside the simulated hosts that \
deploy/multihost-demo.sh makes (network namespaces with private /dev/shm, as root): run \
`sudo deploy/multihost-demo.sh --bench --out DIR [--quick]`, which starts it with \
--enter HOST=PID for every host";

/// One row of the report.
#[derive(Debug, Clone, Serialize)]
pub struct LegRow {
    /// Where the sender ran.
    pub from: String,
    /// Where the receiver ran.
    pub to: String,
    /// What the leg is.
    pub what: String,
    /// Figures over every round.
    #[serde(flatten)]
    pub stats: Stats,
    /// Recordable messages that never arrived, over every round.
    pub lost: u64,
}

/// The sum of the raw legs' percentiles.
#[derive(Debug, Clone, Serialize)]
pub struct SumRow {
    /// The legs summed.
    pub of: Vec<&'static str>,
    /// Sum of their p50 (µs).
    pub p50_us: f64,
    /// Sum of their p99 (µs).
    pub p99_us: f64,
    /// The fewest samples of the summed legs.
    pub samples: u64,
}

/// `bench.json`.
#[derive(Debug, Clone, Serialize)]
pub struct HostsReport {
    /// Where it ran.
    pub machine: Machine,
    /// This invocation.
    pub command: String,
    /// Scenario and manifest.
    pub scenario: String,
    /// The deployment manifest.
    pub deployment: String,
    /// Rounds.
    pub rounds: u32,
    /// Messages per leg and round, warm-up included.
    pub samples_per_round: u64,
    /// Unrecorded messages per leg and round.
    pub warmup: u64,
    /// Pacing (µs).
    pub period_us: u64,
    /// Size of a `RobotState` (the iceoryx2 legs' message).
    pub state_bytes: usize,
    /// Size of an encoded `RobotState` envelope (the raw zenoh message).
    pub envelope_bytes: usize,
    /// Per leg.
    pub legs: BTreeMap<&'static str, LegRow>,
    /// iox-a + zenoh + iox-c, percentile by percentile.
    pub sum: SumRow,
    /// bridged p50 / sum p50, from the reported figures.
    pub ratio_p50: Option<f64>,
    /// bridged p99 / sum p99.
    pub ratio_p99: Option<f64>,
    /// The target for the ratios (at most this much over the raw legs' sum).
    pub target_ratio: f64,
    /// bridged-tls p50 / bridged p50 (with `--tls-deployment`).
    pub tls_ratio_p50: Option<f64>,
    /// bridged-tls p99 / bridged p99.
    pub tls_ratio_p99: Option<f64>,
    /// The target for the TLS ratios.
    pub tls_target_ratio: f64,
    /// Each bridge's counters (`swarm bridge --stats`), with `bridge` its
    /// name (`bridge-HOST`, `bridge-tls-HOST`).
    pub bridges: Vec<serde_json::Value>,
}

/// What every spawn needs.
struct Run {
    hosts: Hosts,
    out: PathBuf,
    scenario: PathBuf,
    deployment: PathBuf,
    /// The `mtls` manifest of the TLS bridges, if any.
    tls_deployment: Option<PathBuf>,
    /// The legs every round runs.
    legs: Vec<Leg>,
    /// Robot 1's host (senders of `bridged`, `zenoh`; `iox-a`).
    robot_host: String,
    /// The station's host (receivers of `bridged`, `zenoh`; `iox-c`).
    station_host: String,
    raw_endpoint: String,
    envelope_bytes: usize,
    period_us: u64,
}

impl Run {
    /// Starts `swarm ARGS` inside `host`, its stderr appended to `logs/NAME.log`.
    fn spawn(&self, host: &str, name: &str, args: &[String]) -> Result<Proc, BenchError> {
        self.hosts.spawn(host, name, args, self.out.join("logs").join(format!("{name}.log")))
    }

    /// The name (log, stats file) of `leg`'s bridge on `host`.
    fn bridge_name(&self, leg: Leg, host: &str) -> String {
        match leg {
            Leg::BridgedTls => format!("bridge-tls-{host}"),
            _ => format!("bridge-{host}"),
        }
    }

    /// `host`'s bridge of `leg` (`bridged` or `bridged-tls`) under `manifest`.
    fn bridge(&self, leg: Leg, manifest: &std::path::Path, host: &str) -> Result<Proc, BenchError> {
        let name = self.bridge_name(leg, host);
        let args = [
            "bridge".to_string(),
            self.scenario.display().to_string(),
            "--deployment".into(),
            manifest.display().to_string(),
            "--host".into(),
            host.into(),
            "--domain".into(),
            bridge_domain(leg).into(),
            "--stats".into(),
            self.out.join(format!("{name}.json")).display().to_string(),
        ];
        self.spawn(host, &name, &args)
    }

    fn hosts_of(&self, leg: Leg) -> (&str, &str) {
        match leg {
            Leg::Bridged | Leg::BridgedTls | Leg::Zenoh => (&self.robot_host, &self.station_host),
            Leg::IoxA => (&self.robot_host, &self.robot_host),
            Leg::IoxC => (&self.station_host, &self.station_host),
        }
    }

    fn what(&self, leg: Leg) -> String {
        match leg {
            Leg::Bridged => format!(
                "robot 1 state on {} -> bridge -> zenoh -> bridge -> station wake on {}",
                self.robot_host, self.station_host
            ),
            Leg::BridgedTls => format!(
                "as bridged, over mutual TLS with access control, {} -> {}",
                self.robot_host, self.station_host
            ),
            Leg::IoxA => format!("raw iceoryx2 event on {}", self.robot_host),
            Leg::Zenoh => format!("raw zenoh {} -> {}", self.robot_host, self.station_host),
            Leg::IoxC => format!("raw iceoryx2 event on {}", self.station_host),
        }
    }

    /// The arguments both ends of `leg` share: `bench leg --leg ...` and the
    /// leg's own (its scenario, domain or zenoh endpoint).
    fn leg_args(&self, leg: Leg, warmup: u64, idle: Duration) -> Vec<String> {
        let mut args = vec!["bench".to_string(), "leg".into()];
        args.extend(child::flags([
            ("--leg", leg.name().into()),
            ("--period-us", self.period_us.to_string()),
            ("--warmup", warmup.to_string()),
            ("--idle-timeout-ms", idle.as_millis().to_string()),
        ]));
        let scenario = ("--scenario", self.scenario.display().to_string());
        args.extend(child::flags(match leg {
            Leg::Bridged => vec![scenario],
            Leg::BridgedTls => vec![scenario, ("--domain", TLS_DOMAIN.into())],
            Leg::IoxA | Leg::IoxC => vec![scenario, ("--domain", RAW_DOMAIN.into())],
            Leg::Zenoh => vec![
                ("--zenoh", self.raw_endpoint.clone()),
                ("--bytes", self.envelope_bytes.to_string()),
            ],
        }));
        args
    }

    /// Runs one round of `leg`: receiver, then sender, both to the end.
    /// `settle`: stop at the first arrival (bounded by [`SETUP_TIMEOUT`]).
    fn round(
        &self,
        leg: Leg,
        tag: &str,
        samples: u64,
        warmup: u64,
        settle: bool,
    ) -> Result<LegFile, BenchError> {
        let file = self.out.join("legs").join(format!("{}-{tag}.json", leg.name()));
        let period = Duration::from_micros(self.period_us);
        let (idle, tx_samples) = if settle {
            (SETUP_TIMEOUT, (SETUP_TIMEOUT.as_micros() as u64 / self.period_us).max(2))
        } else {
            (Duration::from_secs(5).max(period * 100), samples)
        };
        let common = self.leg_args(leg, warmup, idle);
        let (from, to) = self.hosts_of(leg);
        let mut rx_args = common.clone();
        rx_args.extend(child::flags([
            ("--role", "receiver".into()),
            ("--samples", samples.to_string()),
            ("--out", file.display().to_string()),
        ]));
        let mut rx = self.spawn(to, &format!("{}-receiver", leg.name()), &rx_args)?;
        rx.ready(SETUP_TIMEOUT)?;
        let mut tx_args = common;
        tx_args.extend(child::flags([
            ("--role", "sender".into()),
            ("--samples", tx_samples.to_string()),
        ]));
        let mut tx = self.spawn(from, &format!("{}-sender", leg.name()), &tx_args)?;
        let sending = period * u32::try_from(tx_samples).unwrap_or(u32::MAX);
        rx.finish(sending + idle + SETUP_TIMEOUT)?;
        if settle {
            tx.stop(Duration::from_secs(5))?;
        } else {
            tx.finish(Duration::from_secs(10))?;
        }
        let text = std::fs::read_to_string(&file)
            .map_err(|e| rx.failed(format_args!("{}: {e}", file.display())))?;
        Ok(serde_json::from_str(&text)?)
    }
}

/// The iceoryx2 domain of `leg`'s bridges.
fn bridge_domain(leg: Leg) -> &'static str {
    if leg == Leg::BridgedTls { TLS_DOMAIN } else { DOMAIN }
}

/// The `--tls-deployment` manifest at `path`, checked against the TCP one:
/// mode `mtls`, robot 1 and the station on the same hosts, and no endpoint
/// of the TCP bridges or the raw zenoh leg (both pairs run at once).
fn check_tls_deployment(
    path: &std::path::Path,
    scenario: &Scenario,
    tcp: &Deployment,
    raw_endpoint: &str,
) -> Result<PathBuf, BenchError> {
    let path = canonical(path, "--tls-deployment")?;
    let tls = Deployment::load(&path, scenario.robot_count()).map_err(|e| bad(e.to_string()))?;
    let name = |d: &Deployment| {
        (d.host_of_robot(1).map(|h| h.name.clone()), d.station_host().name.clone())
    };
    let problem = if tls.security.mode != SecurityMode::Mtls {
        Some("its security mode is not mtls".to_string())
    } else if name(&tls) != name(tcp) {
        Some("robot 1 or the station is on another host than in --deployment".to_string())
    } else {
        let taken: Vec<&String> = tcp.hosts.iter().flat_map(|h| h.zenoh.listen.iter()).collect();
        tls.hosts.iter().flat_map(|h| h.zenoh.listen.iter()).find_map(|e| {
            let port = |e: &str| e.rsplit(':').next().map(str::to_owned);
            let clash = taken.iter().any(|t| port(t) == port(e)) || port(raw_endpoint) == port(e);
            clash.then(|| {
                format!("it listens on {e}, a port the TCP bridges or the raw zenoh leg use")
            })
        })
    };
    match problem {
        Some(p) => Err(bad(format!("--tls-deployment {}: {p}", path.display()))),
        None => Ok(path),
    }
}

fn bad(msg: impl Into<String>) -> BenchError {
    BenchError::BadInput(msg.into())
}

fn canonical(path: &std::path::Path, what: &str) -> Result<PathBuf, BenchError> {
    std::fs::canonicalize(path).map_err(|e| bad(format!("{what} {}: {e}", path.display())))
}

/// `swarm bench hosts`.
pub fn run(args: &HostsOptions) -> Result<(), BenchError> {
    let hosts = Hosts::entered(&args.enter, NEEDS_NAMESPACES)?;
    let (rounds, samples) = counts(args)?;
    let run = Run::plan(args, hosts, samples)?;
    let machine = Machine::probe(None);
    let (merged, bridges) = run.measure(rounds, samples, args.warmup)?;
    let report = run.report(machine, &merged, bridges, rounds, samples, args.warmup);
    publish(&report, Some(&run.out.join("bench.json")), &table(&report))
}

/// (rounds, messages per leg and round) of `args`, checked.
fn counts(args: &HostsOptions) -> Result<(u32, u64), BenchError> {
    let rounds = args.rounds.unwrap_or(if args.quick { 3 } else { 10 });
    let samples = args.samples.unwrap_or(if args.quick { 200 } else { 1000 });
    if rounds == 0 {
        return Err(bad("--rounds must be at least 1"));
    }
    if samples <= args.warmup {
        return Err(bad(format!(
            "--samples {samples} must be larger than --warmup {}",
            args.warmup
        )));
    }
    if !(1..=1_000_000).contains(&args.period_us) {
        return Err(bad(format!("--period-us {}: use 1 to 1000000", args.period_us)));
    }
    Ok((rounds, samples))
}

/// Every leg's merged latencies (ns) and lost messages.
type Merged = BTreeMap<Leg, (LatencyHistogram, u64)>;

impl Run {
    /// Checks the scenario, the manifest and the raw zenoh endpoint against
    /// each other, makes the output folders, and says what every spawn needs.
    fn plan(args: &HostsOptions, hosts: Hosts, samples: u64) -> Result<Self, BenchError> {
        let scenario_path = canonical(&args.scenario, "--scenario")?;
        let deployment_path = canonical(&args.deployment, "--deployment")?;
        let scenario = Scenario::load(&scenario_path).map_err(|e| bad(e.to_string()))?;
        let deployment = Deployment::load(&deployment_path, scenario.robot_count())
            .map_err(|e| bad(e.to_string()))?;
        let robot_host = deployment
            .host_of_robot(1)
            .ok_or_else(|| bad(format!("{}: no host runs robot 1", deployment_path.display())))?;
        let station_host = deployment.station_host();
        if robot_host.name == station_host.name {
            return Err(bad(format!(
                "{}: robot 1 and the station are both on {}; nothing would cross hosts",
                deployment_path.display(),
                robot_host.name
            )));
        }
        for h in [robot_host, station_host] {
            hosts.require(&h.name)?;
        }
        let raw_endpoint = format!("tcp/{}:{}", station_host.address, args.raw_zenoh_port);
        check_endpoint(&raw_endpoint).map_err(|e| bad(format!("--raw-zenoh-port: {e}")))?;
        if deployment.hosts.iter().any(|h| h.zenoh.listen.contains(&raw_endpoint)) {
            return Err(bad(format!(
                "--raw-zenoh-port {}: a bridge listens there; pick another",
                args.raw_zenoh_port
            )));
        }
        let tls_deployment = args
            .tls_deployment
            .as_deref()
            .map(|path| check_tls_deployment(path, &scenario, &deployment, &raw_endpoint))
            .transpose()?;
        let legs = LEGS
            .into_iter()
            .filter(|&l| l != Leg::BridgedTls || tls_deployment.is_some())
            .collect();
        let mut envelope = Vec::new();
        let state = Payload::RobotState(robot_state(samples / 2, now_ns()));
        encode(&robot_host.name, &state, &mut envelope);
        for d in ["legs", "logs"] {
            std::fs::create_dir_all(args.out.join(d)).map_err(|e| {
                std::io::Error::new(e.kind(), format!("{}: {e}", args.out.join(d).display()))
            })?;
        }
        Ok(Run {
            hosts,
            out: canonical(&args.out, "--out")?,
            scenario: scenario_path,
            deployment: deployment_path,
            tls_deployment,
            legs,
            robot_host: robot_host.name.clone(),
            station_host: station_host.name.clone(),
            raw_endpoint,
            envelope_bytes: envelope.len(),
            period_us: args.period_us,
        })
    }

    /// Starts both bridges, waits for a first bridged message, runs every
    /// round of every leg, stops the bridges: the merged legs and each
    /// bridge's counters.
    fn measure(
        &self,
        rounds: u32,
        samples: u64,
        warmup: u64,
    ) -> Result<(Merged, Vec<serde_json::Value>), BenchError> {
        let started = Instant::now();
        // The router's bridge first, then the client's.
        let mut bridges = Vec::new();
        let pairs = [
            (Leg::Bridged, Some(&self.deployment)),
            (Leg::BridgedTls, self.tls_deployment.as_ref()),
        ];
        for (leg, manifest) in pairs {
            let Some(manifest) = manifest else { continue };
            for host in [&self.station_host, &self.robot_host] {
                bridges.push((self.bridge_name(leg, host), self.bridge(leg, manifest, host)?));
            }
            self.round(leg, "settle", 1, 0, true)?;
        }
        let _ = writeln!(
            std::io::stderr(),
            "bench hosts: bridges up, first message through ({:.1} s)",
            started.elapsed().as_secs_f64()
        );
        let mut merged: Merged =
            self.legs.iter().map(|&l| (l, (LatencyHistogram::new(), 0))).collect();
        for r in 0..rounds {
            for &leg in &self.legs {
                let f = self.round(leg, &format!("r{r}"), samples, warmup, false)?;
                let (h, lost) = merged.get_mut(&leg).expect("every leg");
                for &ns in &f.latencies_ns {
                    h.record_ns(ns);
                }
                *lost += f.lost;
            }
            let _ = writeln!(
                std::io::stderr(),
                "bench hosts: round {}/{rounds} ({:.1} s)",
                r + 1,
                started.elapsed().as_secs_f64()
            );
        }
        let mut stats = Vec::new();
        for (name, mut b) in bridges {
            b.stop(Duration::from_secs(10))?;
            let path = self.out.join(format!("{name}.json"));
            let text = std::fs::read_to_string(&path)
                .map_err(|e| b.failed(format_args!("{}: {e}", path.display())))?;
            let mut counters: serde_json::Value = serde_json::from_str(&text)?;
            counters["bridge"] = name.into();
            stats.push(counters);
        }
        Ok((merged, stats))
    }

    /// `bench.json` of a finished run.
    fn report(
        &self,
        machine: Machine,
        merged: &Merged,
        bridges: Vec<serde_json::Value>,
        rounds: u32,
        samples: u64,
        warmup: u64,
    ) -> HostsReport {
        let legs: BTreeMap<&'static str, LegRow> = merged
            .iter()
            .map(|(&leg, (h, lost))| {
                let (from, to) = self.hosts_of(leg);
                let row = LegRow {
                    from: from.into(),
                    to: to.into(),
                    what: self.what(leg),
                    stats: Stats::of(h),
                    lost: *lost,
                };
                (leg.name(), row)
            })
            .collect();
        let raw: Vec<&LegRow> = RAW_LEGS.iter().map(|l| &legs[l.name()]).collect();
        let sum = SumRow {
            of: RAW_LEGS.iter().map(|l| l.name()).collect(),
            p50_us: round2(raw.iter().map(|r| r.stats.p50_us).sum()),
            p99_us: round2(raw.iter().map(|r| r.stats.p99_us).sum()),
            samples: raw.iter().map(|r| r.stats.samples).min().unwrap_or(0),
        };
        let bridged = &legs[Leg::Bridged.name()].stats;
        let (ratio_p50, ratio_p99) =
            (ratio(bridged.p50_us, sum.p50_us), ratio(bridged.p99_us, sum.p99_us));
        let tls = legs.get(Leg::BridgedTls.name()).map(|row| &row.stats);
        let tls_ratio_p50 = tls.and_then(|t| ratio(t.p50_us, bridged.p50_us));
        let tls_ratio_p99 = tls.and_then(|t| ratio(t.p99_us, bridged.p99_us));
        HostsReport {
            machine,
            command: std::env::args().collect::<Vec<_>>().join(" "),
            scenario: self.scenario.display().to_string(),
            deployment: self.deployment.display().to_string(),
            rounds,
            samples_per_round: samples,
            warmup,
            period_us: self.period_us,
            state_bytes: std::mem::size_of::<RobotState>(),
            envelope_bytes: self.envelope_bytes,
            ratio_p50,
            ratio_p99,
            legs,
            sum,
            target_ratio: 1.2,
            tls_ratio_p50,
            tls_ratio_p99,
            tls_target_ratio: TLS_TARGET_RATIO,
            bridges,
        }
    }
}

/// The markdown table of `report`.
pub fn table(r: &HostsReport) -> String {
    let m = &r.machine;
    let mut s = format!(
        "Machine: {} CPUs, {}, kernel {}\nCommand: {}\n{} rounds x {} messages per leg ({} warm-up), one every {} µs; \
         state {} B, envelope {} B\n\n",
        m.cpus,
        m.cpu_model,
        m.kernel,
        r.command,
        r.rounds,
        r.samples_per_round,
        r.warmup,
        r.period_us,
        r.state_bytes,
        r.envelope_bytes
    );
    s.push_str("| leg | path | samples | lost | p50 µs | p90 µs | p99 µs | p99.9 µs | max µs |\n");
    s.push_str("|---|---|---:|---:|---:|---:|---:|---:|---:|\n");
    for leg in LEGS {
        let Some(row) = r.legs.get(leg.name()) else { continue };
        let st = &row.stats;
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} |\n",
            leg.name(),
            row.what,
            st.samples,
            row.lost,
            st.p50_us,
            st.p90_us,
            st.p99_us,
            st.p999_us,
            st.max_us
        ));
    }
    s.push_str(&format!(
        "| sum | {} (sum of percentiles) | {} | - | {:.2} | - | {:.2} | - | - |\n\n",
        r.sum.of.join(" + "),
        r.sum.samples,
        r.sum.p50_us,
        r.sum.p99_us
    ));
    s.push_str(&format!(
        "bridged / sum: p50 {}, p99 {} (target: at most {:.1})\n",
        ratio_cell(r.ratio_p50),
        ratio_cell(r.ratio_p99),
        r.target_ratio
    ));
    if r.legs.contains_key(Leg::BridgedTls.name()) {
        s.push_str(&format!(
            "bridged-tls / bridged: p50 {}, p99 {} (target: at most {:.1})\n",
            ratio_cell(r.tls_ratio_p50),
            ratio_cell(r.tls_ratio_p99),
            r.tls_target_ratio
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(samples: u64, warmup: u64) -> LegOptions {
        LegOptions {
            leg: Leg::IoxA,
            role: Role::Receiver,
            samples,
            warmup,
            period_us: 1000,
            domain: RAW_DOMAIN.into(),
            scenario: None,
            zenoh: None,
            bytes: 88,
            out: None,
            idle_timeout_ms: 1000,
        }
    }

    #[test]
    fn the_recorder_skips_warm_up_and_stale_messages_and_ends_on_the_last() {
        let mut r = Recorder::new(&args(5, 2));
        let t = r.since_ns;
        assert!(!r.record(0, t.saturating_sub(1), t + 10), "stale: before the receiver started");
        assert!(!r.record(0, t, t + 10));
        assert!(!r.record(2, t + 1, t + 11));
        // Message 3 is lost; 4 is the last.
        assert!(r.record(4, t + 2, t + 12));
        assert_eq!(r.latencies, vec![10, 10]);
        assert_eq!((r.received, r.stale), (3, 1));
        let mut all = Recorder::new(&args(1, 0));
        assert!(
            all.record(7, all.since_ns, all.since_ns + 5),
            "one recordable message completes a settle round"
        );
    }

    #[test]
    fn the_bench_state_has_the_size_of_a_robot_state() {
        assert_eq!(std::mem::size_of::<BenchState>(), std::mem::size_of::<RobotState>());
        let mut buf = Vec::new();
        encode("hostA", &Payload::RobotState(robot_state(500, now_ns())), &mut buf);
        assert!(buf.len() > crate::payload::HEADER_BYTES, "{}", buf.len());
    }
}
