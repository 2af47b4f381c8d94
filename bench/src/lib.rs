//! `swarm bench`: transport benchmarks, each beside a raw baseline measured
//! in the same run (DESIGN §4, §9).
//!
//! What this module guarantees:
//!
//! * **A fair comparison.** `swarm bench latency` measures the runtime's
//!   bus ([`swarm_runtime::bus`]) and a minimal program written straight
//!   against iceoryx2 ([`raw`]) with the same service settings, the same
//!   payload types and the same work per message, interleaved round by round
//!   in one invocation, so drift of a noisy VM hits both; it reports their
//!   ratio.
//! * **Zero copy on both sides.** Payloads are fixed-size `#[repr(C)]`
//!   structs ([`BenchHeader`] + bytes) built in the loaned shared-memory
//!   slot and read there; a 1 MiB payload never passes through the stack.
//! * **Bounded and clean.** Every wait has a timeout with a clear error, the
//!   peer process is killed by pid on any failure (and dies with the
//!   benchmark, via `PR_SET_PDEATHSIG`), and the benchmark's private bus
//!   domain (`bench<pid>`) is removed at the end.
//! * **Extensible.** A transport path is one [`Path`] variant plus one
//!   function that opens its runtime and raw links ([`latency`]).

pub mod bridged;
pub mod deployment;
pub mod hosts;
pub mod latency;
pub mod raw;
pub mod scale;
pub mod zenoh_link;

use std::path::PathBuf;

use clap::{Args, Subcommand, ValueEnum};
use iceoryx2::prelude::{PlacementDefault, ZeroCopySend};
use serde::Serialize;
use swarm_runtime::bus::{BusError, Message};

/// `swarm bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// On-host message latency: the runtime's bus against raw iceoryx2, as a ratio.
    #[command(long_about = LATENCY_HELP)]
    Latency(LatencyArgs),
    /// Latency and CPU cost of a real 3-robot deployment (`swarm up` of the paper scenario).
    #[command(long_about = DEPLOYMENT_HELP)]
    Deployment(DeploymentArgs),
    /// Scale: N agent processes at 100 Hz with a station (ingest, latency, deadlines, CPU, RSS).
    #[command(long_about = "Run `swarm up` of a generated scenario (N robots in lanes, no \
        obstacles, 100 Hz, real time) for each N of --sizes and report from each run folder: \
        the station's ingest rate, the sample-to-decision latency it measured from the send \
        stamps, missed control deadlines, whether every sample is accounted for (received + \
        gaps = sent), CPU (% of one core) and peak RSS per role. Robots tick at staggered \
        phases with --stagger. Takes about --seconds plus setup per size.\n\nExample: swarm bench scale \
        --sizes 1,8,32,64 --json scale.json")]
    Scale(ScaleArgs),
    /// The second process of `swarm bench latency` (started by it).
    #[command(hide = true)]
    Peer(PeerArgs),
    /// A bench bridge of the `bridged` path (started by `swarm bench latency`).
    #[command(hide = true)]
    Bridge(bridged::BridgeArgs),
    /// Cross-host latency through both `swarm bridge`s against the sum of its raw legs (needs deploy/multihost-demo.sh --bench).
    #[command(long_about = HOSTS_HELP)]
    Hosts(hosts::HostsArgs),
    /// One sender or receiver of `swarm bench hosts` (started by it).
    #[command(hide = true)]
    Leg(hosts::LegArgs),
}

const HOSTS_HELP: &str = "Measure the one-way latency of a robot state from robot 1's \
host to the station's host through both real `swarm bridge` processes, beside the same \
legs measured raw in the same run, on the simulated hosts of deploy/multihost-demo.sh \
(network namespaces with private /dev/shm, /tmp/iceoryx2 and /tmp/swarm-hddm, joined \
by a Linux bridge). It does not make the namespaces itself: run it through the script, \
as root:\n\n  \
sudo deploy/multihost-demo.sh --bench --out DIR [--quick]\n\n\
which starts one anchor process per host and calls `swarm bench hosts --enter \
hostA=PID --enter hostC=PID --out DIR`; every process of the benchmark is started \
inside a host with `nsenter --target PID --net --mount`. Without --enter, or not as \
root, it exits with 2.\n\n\
Legs (every one paced, one message every --period-us, one-way = receive time - send \
stamp on CLOCK_REALTIME, which all namespaces of one machine share):\n  \
bridged  robot 1's RobotState on hostA (runtime bus + station wake event) -> hostA's \
bridge -> zenoh -> hostC's bridge -> a receiver on hostC sleeping on the station wake \
event, as the station does\n  \
iox-a    raw iceoryx2 (event-notified) between two processes on hostA, a message of \
the size of a RobotState\n  \
zenoh    raw zenoh hostA -> hostC (router on hostC's address, port --raw-zenoh-port; \
the bridges' session settings; express; callback subscriber), a payload of the size \
of an encoded RobotState envelope\n  \
iox-c    raw iceoryx2 on hostC, as iox-a\n\n\
Schedule: the bridges start once and stay up; measuring starts when a first bridged \
message arrived; then --rounds rounds (default 10, --quick 3), each running every leg \
in turn with --samples messages (default 1,000, --quick 200) of which the first \
--warmup (50) are not recorded.\n\n\
Output: a markdown table on stdout and DIR/bench.json: per leg samples, lost, \
p50/p90/p99/p99.9/max µs; the sum row: iox-a + zenoh + iox-c, p50 by p50 and p99 by \
p99 (a sum of percentiles, the comparison the issue asks for, not a percentile of \
sums); ratio_p50 = bridged p50 / sum p50 and ratio_p99 likewise (target: at most \
1.2); the machine, the command, and each bridge's counters. DIR/legs/ has every \
round's samples, DIR/logs/ every process's stderr.\n\n\
Example: sudo deploy/multihost-demo.sh --bench --out /tmp/hostbench";

const LATENCY_HELP: &str = "Measure one-way message latency between two processes \
on this host, through the runtime's iceoryx2 bus and, interleaved with it in the same \
run, through a minimal program written straight against iceoryx2 with the same service \
settings (the raw baseline).\n\n\
Paths:\n  \
local-spin   the receiver busy-polls its subscriber (the floor; burns a core)\n  \
local-event  the receiver sleeps on an iceoryx2 event, the sender notifies it \
(what a deployment uses)\n  \
zenoh        two processes over zenoh on 127.0.0.1 (peer mode, express, explicit \
endpoints, no scouting): the project's session config and envelope framing against \
a minimal program straight against zenoh with the same config\n  \
bridged      iceoryx2 (domain A) -> bench bridge A -> zenoh -> bench bridge B -> \
iceoryx2 (domain B) and back; its raw baseline is the sum of the raw legs measured in \
the same run: 2 x raw iceoryx2 event + raw zenoh\n\n\
Modes:\n  \
ping-pong (default)  back to back; one-way = round trip / 2; 1,000 warm-up round \
trips, then at least 100,000 samples per cell (--quick: 5,000), split into 10 rounds \
alternating runtime and raw\n  \
--paced MS           one message every MS ms to an idle receiver; one-way = receive \
time - send stamp on the same clock; 1,000 samples per cell (--quick: 200)\n\n\
Output: a markdown table on stdout (and JSON with --json): p50/p90/p99/p99.9/max in \
µs for the runtime path, p50/p99 of the raw baseline, and ratio = runtime / raw. \
A ratio of 1.00 means the runtime adds nothing over raw iceoryx2; 1.10 means 10% more \
latency. Absolute numbers depend on the machine (a microVM pays ~40 µs to wake a \
halted core); compare ratios. Every message is default-initialised in place in \
shared memory, on both paths, so large payloads include one in-place write.\n\n\
Examples:\n  \
swarm bench latency --json bench.json\n  \
swarm bench latency --quick --payloads 64,1024 --pin\n  \
swarm bench latency --paced 5 --quick";

const DEPLOYMENT_HELP: &str = "Run the paper scenario (3 robots at 100 Hz, station, \
operator) as a real multi-process deployment at speed 1 (`swarm up`, 30 s; --quick: a \
10 s variant) and report from its run folder: the agent-to-station one-way latency \
(the runtime's event path, measured by the station from the send stamps) and the CPU \
time of each process as % of one core over the run's wall time, with the total \
(target: below 5% of one core).\n\n\
Example: swarm bench deployment --quick --json deployment.json";

/// Options of `swarm bench latency`.
#[derive(Debug, Clone, Args)]
pub struct LatencyArgs {
    /// Fewer samples (5,000 per cell ping-pong, 200 paced): a smoke run.
    #[arg(long)]
    pub quick: bool,
    /// Also write the results as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Message sizes in bytes (whole message, header included).
    #[arg(long, value_delimiter = ',', default_value = "64,1024,65536,1048576")]
    pub payloads: Vec<u32>,
    /// Paths to measure.
    #[arg(long, value_delimiter = ',', default_value = "local-spin,local-event,zenoh,bridged")]
    pub paths: Vec<Path>,
    /// Paced mode: one message every MS milliseconds instead of ping-pong.
    #[arg(long, value_name = "MS")]
    pub paced: Option<u64>,
    /// Samples per cell (default: 100,000 ping-pong, 1,000 paced; --quick 5,000 / 200).
    #[arg(long, value_name = "N")]
    pub samples: Option<u64>,
    /// Pin this process to CPU 0 and the peer to CPU 1 (sched_setaffinity).
    #[arg(long)]
    pub pin: bool,
}

/// Options of `swarm bench deployment`.
#[derive(Debug, Clone, Args)]
pub struct DeploymentArgs {
    /// A 10 s variant of the scenario instead of its 30 s.
    #[arg(long)]
    pub quick: bool,
    /// Also write the results as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Scenario to deploy (default: the built-in paper scenario).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Keep the run folder here instead of a temporary one.
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
}

/// Options of `swarm bench scale`.
#[derive(Debug, Clone, Args)]
pub struct ScaleArgs {
    /// Swarm sizes to run, e.g. 1,8,32,64.
    #[arg(long, value_delimiter = ',', default_value = "1,8,32,64")]
    pub sizes: Vec<usize>,
    /// Sim (= wall) seconds per size.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Also write the results as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    pub json: Option<PathBuf>,
    /// Keep the run folders under DIR instead of temporary ones.
    #[arg(long, value_name = "DIR")]
    pub keep: Option<PathBuf>,
    /// Robots tick at staggered phases of the period (lower latency, more station wake-ups).
    #[arg(long)]
    pub stagger: bool,
}

/// Options of the hidden `swarm bench peer` (the echoing process).
#[derive(Debug, Clone, Args)]
pub struct PeerArgs {
    /// Bus domain of the benchmark.
    #[arg(long)]
    pub domain: String,
    /// Path under test.
    #[arg(long)]
    pub path: Path,
    /// Message size in bytes.
    #[arg(long)]
    pub payload: u32,
    /// Pin to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Give up after this long without a message (ms).
    #[arg(long, default_value_t = 20_000)]
    pub idle_timeout_ms: u64,
    /// Domain of the raw iceoryx2 link, if not `--domain` (`bridged`).
    #[arg(long)]
    pub raw_domain: Option<String>,
    /// zenoh ports on 127.0.0.1 to connect to, runtime first (`zenoh`: runtime,raw; `bridged`: raw).
    #[arg(long, value_delimiter = ',')]
    pub zenoh_ports: Vec<u16>,
}

/// A transport path under test: one variant plus one function in
/// [`latency`] that opens its runtime and raw links.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Path {
    /// Runtime bus; the receiver busy-polls `try_recv`.
    LocalSpin,
    /// Runtime bus; the receiver sleeps on the runtime's `Listener`, the
    /// sender notifies.
    LocalEvent,
    /// zenoh between two processes on 127.0.0.1: the project's session
    /// config and envelope framing against raw zenoh.
    Zenoh,
    /// iceoryx2 -> bench bridge -> zenoh -> bench bridge -> iceoryx2, against
    /// the sum of its raw legs.
    Bridged,
}

impl Path {
    /// The name in tables and JSON (`local-spin`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Path::LocalSpin => "local-spin",
            Path::LocalEvent => "local-event",
            Path::Zenoh => "zenoh",
            Path::Bridged => "bridged",
        }
    }
}

/// Why a benchmark failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A bad argument.
    #[error("{0}")]
    BadInput(String),
    /// The runtime bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The raw iceoryx2 baseline failed.
    #[error("raw iceoryx2 baseline: {0}")]
    Raw(String),
    /// zenoh failed (either variant).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A message did not arrive in time, or the peer misbehaved.
    #[error("{0}")]
    Protocol(String),
    /// The deployment run failed.
    #[error(transparent)]
    Up(#[from] swarm_launcher::up::UpError),
    /// I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// JSON.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

impl BenchError {
    /// Whether the error is the user's input (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, BenchError::BadInput(_))
    }
}

/// Runs a `swarm bench` command.
pub fn run(cmd: BenchCommand) -> Result<(), BenchError> {
    match cmd {
        BenchCommand::Latency(args) => latency::run(&args),
        BenchCommand::Deployment(args) => deployment::run(&args),
        BenchCommand::Scale(args) => scale::run(&args),
        BenchCommand::Peer(args) => latency::peer(&args),
        BenchCommand::Bridge(args) => bridged::bridge(&args),
        BenchCommand::Hosts(args) => hosts::run(&args),
        BenchCommand::Leg(args) => hosts::leg(&args),
    }
}

/// Writes a report as pretty JSON to `path` (the `--json` of every bench).
pub fn write_report(path: &std::path::Path, report: &impl Serialize) -> Result<(), BenchError> {
    use std::io::Write as _;
    let mut f = std::fs::File::create(path)
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", path.display())))?;
    serde_json::to_writer_pretty(&mut f, report)?;
    writeln!(f)?;
    Ok(())
}

/// Rounds to two decimals for reports.
pub fn round2(x: f64) -> f64 {
    (x * 100.0).round() / 100.0
}

/// Every benchmark message starts with this.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend, PlacementDefault)]
#[type_name("swarm.BenchHeader.v1")]
pub struct BenchHeader {
    /// Sequence number; a pong echoes its ping's.
    pub seq: u64,
    /// Wall-clock send time of the ping (ns since the epoch; paced mode).
    pub sent_ns: u64,
    /// Wall-clock time the echoer received the ping (ns; paced mode).
    pub recv_ns: u64,
    /// [`FLAG_PING`], [`FLAG_HELLO`], [`FLAG_SWITCH`] or [`FLAG_STOP`].
    pub flags: u64,
}

/// An ordinary ping: echo it.
pub const FLAG_PING: u64 = 0;
/// A connection probe: echo it.
pub const FLAG_HELLO: u64 = 1;
/// Echo it, then continue on the other variant (runtime <-> raw).
pub const FLAG_SWITCH: u64 = 2;
/// Echo it, then exit.
pub const FLAG_STOP: u64 = 3;

/// A benchmark message type: [`BenchHeader`] plus bytes, `SIZE` bytes in all.
pub trait BenchPayload: Message + PlacementDefault {
    /// Size of the whole message in bytes.
    const SIZE: u32;
    /// The header.
    fn header(&self) -> &BenchHeader;
    /// The header, to write.
    fn header_mut(&mut self) -> &mut BenchHeader;
    /// The bytes after the header.
    fn data(&self) -> &[u8];
    /// The bytes after the header, to write.
    fn data_mut(&mut self) -> &mut [u8];
}

macro_rules! bench_payloads {
    ($($name:ident = $size:literal, $type_name:literal;)*) => {$(
        #[doc = concat!("A benchmark message of ", stringify!($size), " bytes in all.")]
        #[repr(C)]
        #[derive(Debug, Clone, Copy, ZeroCopySend, PlacementDefault)]
        #[type_name($type_name)]
        pub struct $name {
            /// The header.
            pub header: BenchHeader,
            /// Filler up to the message size (zeroed in place).
            pub data: [u8; $size - std::mem::size_of::<BenchHeader>()],
        }

        impl Message for $name {
            const KIND: &'static str = $type_name;
        }

        impl BenchPayload for $name {
            const SIZE: u32 = $size;
            fn header(&self) -> &BenchHeader {
                &self.header
            }
            fn header_mut(&mut self) -> &mut BenchHeader {
                &mut self.header
            }
            fn data(&self) -> &[u8] {
                &self.data
            }
            fn data_mut(&mut self) -> &mut [u8] {
                &mut self.data
            }
        }

        const _: () = assert!(std::mem::size_of::<$name>() == $size);
    )*};
}

bench_payloads! {
    Bench64 = 64, "swarm.Bench64.v1";
    Bench1K = 1024, "swarm.Bench1K.v1";
    Bench64K = 65536, "swarm.Bench64K.v1";
    Bench1M = 1048576, "swarm.Bench1M.v1";
    BenchState = 88, "swarm.BenchState.v1";
}

/// Size of [`BenchHeader`] on the wire.
pub const HEADER_BYTES: usize = 32;

impl BenchHeader {
    /// The header as it travels over zenoh: four little-endian `u64`s.
    pub fn to_bytes(&self) -> [u8; HEADER_BYTES] {
        let mut b = [0u8; HEADER_BYTES];
        for (i, v) in [self.seq, self.sent_ns, self.recv_ns, self.flags].into_iter().enumerate() {
            b[i * 8..i * 8 + 8].copy_from_slice(&v.to_le_bytes());
        }
        b
    }

    /// The inverse of [`BenchHeader::to_bytes`], from the start of `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> Option<Self> {
        let word =
            |i: usize| Some(u64::from_le_bytes(bytes.get(i * 8..i * 8 + 8)?.try_into().ok()?));
        Some(Self { seq: word(0)?, sent_ns: word(1)?, recv_ns: word(2)?, flags: word(3)? })
    }
}

/// The payload sizes `--payloads` accepts.
pub const PAYLOAD_SIZES: [u32; 4] = [64, 1024, 65536, 1048576];

/// Calls `$f::<P>($args)` with the payload type of size `$size`.
macro_rules! with_payload {
    ($size:expr, $f:ident($($args:expr),*)) => {
        match $size {
            64 => $f::<$crate::Bench64>($($args),*),
            1024 => $f::<$crate::Bench1K>($($args),*),
            65536 => $f::<$crate::Bench64K>($($args),*),
            1048576 => $f::<$crate::Bench1M>($($args),*),
            other => Err($crate::BenchError::BadInput(format!(
                "payload size {other}: supported sizes are 64, 1024, 65536, 1048576"
            ))),
        }
    };
}
pub(crate) use with_payload;

/// What the results were measured on.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// CPUs available to the process.
    pub cpus: usize,
    /// Kernel release (`uname -r`).
    pub kernel: String,
    /// CPU model name from `/proc/cpuinfo`.
    pub cpu_model: String,
    /// Whether the two processes were pinned to CPUs.
    pub pinned: bool,
    /// CPUs of (this process, the peer) when pinned.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pin_cpus: Option<[usize; 2]>,
    /// The iceoryx2 version both paths use.
    pub iceoryx2: &'static str,
}

impl Machine {
    /// Facts about this host; call before pinning (CPU count is per affinity).
    pub fn probe(pin_cpus: Option<[usize; 2]>) -> Self {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let cpu_model = cpuinfo
            .lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map_or_else(|| "unknown".to_string(), |(_, v)| v.trim().to_string());
        Self {
            cpus: std::thread::available_parallelism().map_or(1, |n| n.get()),
            kernel: std::fs::read_to_string("/proc/sys/kernel/osrelease")
                .map_or_else(|_| "unknown".to_string(), |s| s.trim().to_string()),
            cpu_model,
            pinned: pin_cpus.is_some(),
            pin_cpus,
            iceoryx2: "0.10.0",
        }
    }
}

/// Pins the calling process (all its future threads) to `cpu`.
pub fn pin_to(cpu: usize) -> Result<(), BenchError> {
    use nix::sched::{CpuSet, sched_setaffinity};
    let mut set = CpuSet::new();
    set.set(cpu).map_err(|e| BenchError::BadInput(format!("cannot pin to CPU {cpu}: {e}")))?;
    sched_setaffinity(nix::unistd::Pid::from_raw(0), &set)
        .map_err(|e| BenchError::BadInput(format!("cannot pin to CPU {cpu}: {e}")))
}

/// `1048576` -> `1 MiB`, `64` -> `64 B`.
pub fn human_size(bytes: u32) -> String {
    match bytes {
        b if b >= 1 << 20 && b % (1 << 20) == 0 => format!("{} MiB", b >> 20),
        b if b >= 1 << 10 && b % (1 << 10) == 0 => format!("{} KiB", b >> 10),
        b => format!("{b} B"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_sizes_are_exact() {
        assert_eq!(std::mem::size_of::<BenchHeader>(), 32);
        assert_eq!(std::mem::size_of::<Bench64>() as u32, Bench64::SIZE);
        assert_eq!(std::mem::size_of::<Bench1M>() as u32, Bench1M::SIZE);
        assert_eq!(human_size(1048576), "1 MiB");
        assert_eq!(human_size(65536), "64 KiB");
        assert_eq!(human_size(64), "64 B");
        let h = BenchHeader { seq: 1, sent_ns: 2, recv_ns: 3, flags: u64::MAX };
        assert_eq!(BenchHeader::from_bytes(&h.to_bytes()), Some(h));
        assert_eq!(BenchHeader::from_bytes(&[0; 31]), None);
    }
}
