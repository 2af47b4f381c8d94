//! `swarm bench`: the benchmarks' command line. Each subcommand's clap
//! arguments become the plain options of its [`swarm_bench`] module, whose
//! `run` does the work; the hidden per-process subcommands (`peer`,
//! `bridge`, `leg`) are the children the benchmarks start, with the flags
//! they pass.

use std::path::PathBuf;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Args, Subcommand};
use swarm_bench::bridged::{self, BridgeOptions};
use swarm_bench::choice::Choice;
use swarm_bench::deployment::{self, DeploymentOptions};
use swarm_bench::hosts::{self, HostsOptions, Leg, LegOptions, Role};
use swarm_bench::latency::{self, LatencyOptions, Path, PeerOptions};
use swarm_bench::link::Side;
use swarm_bench::scale::{self, ScaleOptions};
use swarm_launcher::roles::station::WakeMode;

use crate::cli::args::parse_wake;
use crate::failure::Failure;

/// The `swarm bench` subcommands.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// On-host message latency: the runtime's bus against raw iceoryx2, as a ratio.
    #[command(long_about = LATENCY_HELP)]
    Latency(LatencyArgs),
    /// Latency and CPU cost of a real 3-robot deployment (`swarm up` of the paper scenario).
    #[command(long_about = DEPLOYMENT_HELP)]
    Deployment(DeploymentArgs),
    /// Scale: N robots at 100 Hz (--rate) with a station (ingest, latency, deadlines, CPU, RSS).
    #[command(long_about = "Run `swarm up` of a generated scenario (N robots in lanes, no \
        obstacles, --rate Hz, real time) for each N of --sizes and report from each run folder: \
        the station's ingest rate, the sample-to-decision latency it measured from the send \
        stamps, missed control deadlines, whether every sample is accounted for (received + \
        gaps = sent), CPU (% of one core) and peak RSS per role. Robots tick at staggered \
        phases with --stagger; with --robots-per-process K they run as fleets of up to K robots \
        per agent process. Takes about --seconds plus setup per size.\n\nAcross hosts: with \
        --deployment FILE (repeatable) and --enter HOST=PID for each host, every size runs as \
        `swarm up --deployment --host` in each simulated host of deploy/multihost-demo.sh at once, \
        the manifest grown to the size (each of its robots stands for a block), and the report \
        gives per shard its ingest, latency p50/p99, CPU and RSS, per host its agents' and \
        bridge's CPU, RSS and drops, and sent = received + gaps for every robot. Run it through \
        the demo script, which makes the hosts: sudo deploy/multihost-demo.sh --bench-scale --out \
        DIR -- --deployment deploy/hosts/demo-shards.toml --sizes 256 --rate 100 \
        --robots-per-process 32\n\nExamples: swarm bench scale --sizes 1,8,32,64 --json \
        scale.json\n  swarm bench scale --sizes 256 --rate 10 --robots-per-process 64")]
    Scale(ScaleArgs),
    /// The second process of `swarm bench latency` (started by it).
    #[command(hide = true)]
    Peer(PeerArgs),
    /// A bench bridge of the `bridged` path (started by `swarm bench latency`).
    #[command(hide = true)]
    Bridge(BridgeArgs),
    /// Cross-host latency through both `swarm bridge`s against the sum of its raw legs (needs deploy/multihost-demo.sh --bench).
    #[command(long_about = HOSTS_HELP)]
    Hosts(HostsArgs),
    /// One sender or receiver of `swarm bench hosts` (started by it).
    #[command(hide = true)]
    Leg(LegArgs),
}

/// Runs one benchmark (or one of its child processes).
pub fn run(cmd: BenchCommand) -> Result<(), Failure> {
    match cmd {
        BenchCommand::Latency(a) => latency::run(&a.options())?,
        BenchCommand::Deployment(a) => deployment::run(&a.options())?,
        BenchCommand::Scale(a) => scale::run(&a.options())?,
        BenchCommand::Peer(a) => latency::peer(&a.options())?,
        BenchCommand::Bridge(a) => bridged::bridge(&a.options())?,
        BenchCommand::Hosts(a) => hosts::run(&a.options())?,
        BenchCommand::Leg(a) => hosts::leg(&a.options())?,
    }
    Ok(())
}

/// `impl ARGS { fn options(self) -> OPTIONS }`, moving every named field
/// across (the two structs have the same fields: one with clap's
/// attributes, one plain in the library).
macro_rules! into_options {
    ($args:ident => $options:ident { $($field:ident),* $(,)? }) => {
        impl $args {
            fn options(self) -> $options {
                $options { $($field: self.$field),* }
            }
        }
    };
}

impl LatencyArgs {
    /// The options; `--wake predictive` adds the `local-predictive` path
    /// to the paths given, or is the only one when none were.
    fn options(self) -> LatencyOptions {
        let mut paths = match (self.paths, self.wake) {
            (Some(paths), _) => paths,
            (None, WakeMode::Event) => {
                vec![Path::LocalSpin, Path::LocalEvent, Path::Zenoh, Path::Bridged]
            }
            (None, WakeMode::Predictive) => Vec::new(),
        };
        if self.wake == WakeMode::Predictive && !paths.contains(&Path::LocalPredictive) {
            paths.push(Path::LocalPredictive);
        }
        let Self { quick, json, payloads, paced, samples, pin, .. } = self;
        LatencyOptions { quick, json, payloads, paths, paced, samples, pin }
    }
}
into_options!(DeploymentArgs => DeploymentOptions { quick, json, scenario, keep, recorder_rounds, supervision_rounds, alert_rounds });
into_options!(ScaleArgs => ScaleOptions {
    sizes, seconds, json, keep, stagger, rate, robots_per_process, no_record, deployment, enter
});
into_options!(PeerArgs => PeerOptions {
    domain, path, payload, cpu, idle_timeout_ms, raw_domain, zenoh_ports
});
into_options!(BridgeArgs => BridgeOptions { domain, payload, side, port, idle_timeout_ms });
into_options!(HostsArgs => HostsOptions {
    enter, out, quick, rounds, samples, warmup, period_us, scenario, deployment, raw_zenoh_port,
    tls_deployment
});
into_options!(LegArgs => LegOptions {
    leg, role, samples, warmup, period_us, domain, scenario, zenoh, bytes, out, idle_timeout_ms
});

/// The parser of a [`Choice`]: its names as the possible values, each with
/// its help.
fn choice<T: Choice>() -> impl TypedValueParser<Value = T> {
    PossibleValuesParser::new(T::ALL.iter().map(|v| PossibleValue::new(v.name()).help(v.about())))
        .map(|name| *T::ALL.iter().find(|v| v.name() == name).expect("one of the possible values"))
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
p99 (a sum of percentiles, not a percentile of sums); ratio_p50 = bridged p50 / sum p50 \
and ratio_p99 likewise (target: at most \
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
the same run: 2 x raw iceoryx2 event + raw zenoh\n  \
local-predictive  (--paced only; what --wake predictive measures) the runtime bus, the \
receiver predicting each message from the send stamps of the earlier ones: it sleeps on \
the event until shortly before the message is due (the lead: its own measured sleep \
lateness, timer slack 1 ns), spins until it comes or its window (the spread of its last \
prediction errors plus 5 µs each side) passes, then sleeps on the event again. Four \
variants in the same interleaved rounds: predictive, the runtime's event path, raw \
iceoryx2 event and raw iceoryx2 spin; its raw baseline is raw iceoryx2 event\n\n\
Modes:\n  \
ping-pong (default)  back to back; one-way = round trip / 2; 1,000 warm-up round \
trips, then at least 100,000 samples per cell (--quick: 5,000), split into 10 rounds \
alternating runtime and raw\n  \
--paced MS           one message every MS ms to an idle receiver; one-way = receive \
time - send stamp on the same clock; 1,000 samples per cell (--quick: 200)\n\n\
Output: a markdown table on stdout (and JSON with --json): p50/p90/p99/p99.9/max in \
µs for the runtime path, p50/p99 of the raw baseline, and ratio = runtime / raw. \
A ratio of 1.00 means the runtime adds nothing over raw iceoryx2; 1.10 means 10% more \
latency. With local-predictive a second table follows, per payload: samples, predictive, \
event, raw event and raw spin p50/p99 (µs), the hit rate (measured messages the receiver \
took while spinning in their window; the rest came by the event) and the mean window \
(µs) the messages were expected in; the spin costs about window x rate of a core. Absolute numbers depend on the machine (a microVM pays ~40 µs to wake a \
halted core); compare ratios. Every message is default-initialised in place in \
shared memory, on both paths, so large payloads include one in-place write.\n\n\
Examples:\n  \
swarm bench latency --json bench.json\n  \
swarm bench latency --quick --payloads 64,1024 --pin\n  \
swarm bench latency --paced 5 --quick\n  \
swarm bench latency --paced 5 --wake predictive";

const DEPLOYMENT_HELP: &str = "Run the paper scenario (3 robots at 100 Hz, station, \
operator) as a real multi-process deployment at speed 1 (`swarm up`, 30 s; --quick: a \
10 s variant) and report from its run folder: the agent-to-station one-way latency \
(the runtime's event path, measured by the station from the send stamps) and the CPU \
time of each process as % of one core over the run's wall time, with the total \
(target: below 5% of one core). The recorder (`run.mcap`) is one of the processes.\n\n\
--recorder-rounds N then runs N rounds of one deployment with the recorder and one \
without, in alternating order, and reports every round's agent-to-station p50 and the \
medians' ratio (target: at most 1.05). --supervision-rounds N does the same for supervision: \
every role under `--restart on-failure` with the agents' checkpoints, against no restart \
policy and no checkpoints (nothing dies in either run), with the CPU medians beside \
(rounds spread by tens of µs here: 20 rounds resolve 5 %, 6 do not).\n\n\
The alert path: each run's station measures, for the answered alert, the time from the \
operator's action send stamp to the station's command publish (the arbitration's own cost, \
apart from the robot's wait for its next control step). --alert-rounds N adds N runs at \
--speed 10 for more samples; the report lists every sample and the median (target: below \
200 µs).\n\n\
Example: swarm bench deployment --quick --json deployment.json\n\
Example: swarm bench deployment --quick --recorder-rounds 10\n\
Example: swarm bench deployment --quick --supervision-rounds 20\n\
Example: swarm bench deployment --quick --alert-rounds 20";

/// Options of `swarm bench latency`.
#[derive(Debug, Clone, Args)]
pub struct LatencyArgs {
    /// Fewer samples (5,000 per cell ping-pong, 200 paced): a smoke run.
    #[arg(long)]
    quick: bool,
    /// Also write the results as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Message sizes in bytes (whole message, header included).
    #[arg(long, value_delimiter = ',', default_value = "64,1024,65536,1048576")]
    payloads: Vec<u32>,
    /// Paths to measure [default: local-spin,local-event,zenoh,bridged; with --wake predictive:
    /// local-predictive].
    #[arg(long, value_delimiter = ',', value_parser = choice::<Path>())]
    paths: Option<Vec<Path>>,
    /// `predictive` adds the local-predictive path (needs --paced): the receiver learns the
    /// sender's period and phase and spins shortly before each message, beside the event path,
    /// raw iceoryx2 event and raw iceoryx2 spin of the same rounds; `event`, the default, adds
    /// nothing.
    #[arg(long, value_name = "MODE", default_value = "event", value_parser = parse_wake)]
    wake: WakeMode,
    /// Paced mode: one message every MS milliseconds instead of ping-pong.
    #[arg(long, value_name = "MS")]
    paced: Option<u64>,
    /// Samples per cell (default: 100,000 ping-pong, 1,000 paced; --quick 5,000 / 200).
    #[arg(long, value_name = "N")]
    samples: Option<u64>,
    /// Pin this process to CPU 0 and the peer to CPU 1 (sched_setaffinity).
    #[arg(long)]
    pin: bool,
}

/// Options of `swarm bench deployment`.
#[derive(Debug, Clone, Args)]
pub struct DeploymentArgs {
    /// A 10 s variant of the scenario instead of its 30 s.
    #[arg(long)]
    quick: bool,
    /// Also write the results as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Scenario to deploy (default: the built-in paper scenario).
    #[arg(long, value_name = "FILE")]
    scenario: Option<PathBuf>,
    /// Keep the run folder here instead of a temporary one.
    #[arg(long, value_name = "DIR")]
    keep: Option<PathBuf>,
    /// Then N rounds of one run with the recorder and one without (alternating order): median agent -> station p50 of each, ratio (target <= 1.05).
    #[arg(long, value_name = "N", default_value_t = 0)]
    recorder_rounds: u32,
    /// Then N rounds of one run under supervision (every role `--restart on-failure`, agents keeping their checkpoints) and one without (no restarts, no checkpoints), alternating: latency and CPU medians of each (target ratio <= 1.05).
    #[arg(long, value_name = "N", default_value_t = 0)]
    supervision_rounds: u32,
    /// Then N more runs at speed 10 (no recorder), each adding one answered alert's action -> command sample (target: median < 200 µs).
    #[arg(long, value_name = "N", default_value_t = 0)]
    alert_rounds: u32,
}

/// Options of `swarm bench scale`.
#[derive(Debug, Clone, Args)]
pub struct ScaleArgs {
    /// Swarm sizes to run, e.g. 1,8,32,64.
    #[arg(long, value_delimiter = ',', default_value = "1,8,32,64")]
    sizes: Vec<usize>,
    /// Sim (= wall) seconds per size.
    #[arg(long, default_value_t = 10.0)]
    seconds: f64,
    /// Also write the results as JSON to FILE.
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
    /// Keep the run folders under DIR instead of temporary ones.
    #[arg(long, value_name = "DIR")]
    keep: Option<PathBuf>,
    /// Robots tick at staggered phases of the period (lower latency, more station wake-ups).
    #[arg(long)]
    stagger: bool,
    /// Every robot's control and publish rate (Hz), 2 to 1000.
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    rate: f64,
    /// Run the robots as fleets of up to K per agent process (`swarm up --robots-per-process`);
    /// 1, the default, is one process per robot.
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..).map(|k| k as usize))]
    robots_per_process: usize,
    /// Run without the recorder (`swarm up --no-record`): what the swarm costs without its recording.
    #[arg(long)]
    no_record: bool,
    /// Run across the simulated hosts of this manifest instead of on this host (repeat to compare
    /// manifests, e.g. one station against two shards): each robot of the manifest stands for a
    /// block of the swarm, so every host and shard keeps its share at every size. Needs --enter.
    #[arg(long, value_name = "FILE")]
    deployment: Vec<PathBuf>,
    /// A simulated host's anchor process (with --deployment), as `HOST=PID`: one per host of the
    /// manifest. `sudo deploy/multihost-demo.sh --bench-scale --out DIR -- ARGS` makes the hosts
    /// and passes these.
    #[arg(long, value_name = "HOST=PID")]
    enter: Vec<String>,
}

/// Options of the hidden `swarm bench peer` (the echoing process).
#[derive(Debug, Clone, Args)]
pub struct PeerArgs {
    /// Bus domain of the benchmark.
    #[arg(long)]
    domain: String,
    /// Path under test.
    #[arg(long, value_parser = choice::<Path>())]
    path: Path,
    /// Message size in bytes.
    #[arg(long)]
    payload: u32,
    /// Pin to this CPU.
    #[arg(long)]
    cpu: Option<usize>,
    /// Give up after this long without a message (ms).
    #[arg(long, default_value_t = 20_000)]
    idle_timeout_ms: u64,
    /// Domain of the raw iceoryx2 link, if not `--domain` (`bridged`).
    #[arg(long)]
    raw_domain: Option<String>,
    /// zenoh ports on 127.0.0.1 to connect to, runtime first (`zenoh`: runtime,raw; `bridged`: raw).
    #[arg(long, value_delimiter = ',')]
    zenoh_ports: Vec<u16>,
}

/// Options of the hidden `swarm bench bridge`.
#[derive(Debug, Clone, Args)]
pub struct BridgeArgs {
    /// iceoryx2 domain of this host.
    #[arg(long)]
    domain: String,
    /// Message size in bytes.
    #[arg(long)]
    payload: u32,
    /// Which host.
    #[arg(long, value_parser = choice::<Side>())]
    side: Side,
    /// zenoh port on 127.0.0.1 (A listens, B connects).
    #[arg(long)]
    port: u16,
    /// Give up after this long without a message (ms).
    #[arg(long, default_value_t = 60_000)]
    idle_timeout_ms: u64,
}

/// Options of `swarm bench hosts`.
#[derive(Debug, Clone, Args)]
pub struct HostsArgs {
    /// A simulated host and the pid of a process inside it whose network and
    /// mount namespaces are the host's, e.g. hostA=1234 (repeat per host).
    #[arg(long, value_name = "HOST=PID")]
    enter: Vec<String>,
    /// Folder for bench.json, the legs' samples, the bridges' stats and logs.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// 3 rounds of 200 messages per leg instead of 10 of 1,000.
    #[arg(long)]
    quick: bool,
    /// Rounds, each running every leg once (default 10; --quick 3).
    #[arg(long, value_name = "N")]
    rounds: Option<u32>,
    /// Messages per leg and round, warm-up included (default 1,000; --quick 200).
    #[arg(long, value_name = "N")]
    samples: Option<u64>,
    /// Messages at the start of every leg and round that are not recorded.
    #[arg(long, value_name = "N", default_value_t = 50)]
    warmup: u64,
    /// One message every this many µs.
    #[arg(long, value_name = "US", default_value_t = 1000)]
    period_us: u64,
    /// Scenario the bridges carry.
    #[arg(long, value_name = "FILE", default_value = "deploy/scenarios/paper.toml")]
    scenario: PathBuf,
    /// Deployment manifest: robot 1's host sends, the station's host receives.
    #[arg(long, value_name = "FILE", default_value = "deploy/hosts/demo.toml")]
    deployment: PathBuf,
    /// Port of the raw zenoh leg on the station host's address (not a bridge's port).
    #[arg(long, value_name = "PORT", default_value_t = 7448)]
    raw_zenoh_port: u16,
    /// Also measure the bridged leg over mutual TLS with access control
    /// (`bridged-tls`, interleaved with the others): an `mtls` manifest of the
    /// same hosts whose bridges listen on other ports, its certificates made
    /// by `swarm certs`. deploy/multihost-demo.sh --bench passes one.
    #[arg(long, value_name = "FILE")]
    tls_deployment: Option<PathBuf>,
}

/// Options of the hidden `swarm bench leg`.
#[derive(Debug, Clone, Args)]
pub struct LegArgs {
    /// Which leg.
    #[arg(long, value_parser = choice::<Leg>())]
    leg: Leg,
    /// Which end.
    #[arg(long, value_parser = choice::<Role>())]
    role: Role,
    /// Messages of this round, warm-up included (seq 0..N).
    #[arg(long)]
    samples: u64,
    /// Messages with seq below this are not recorded.
    #[arg(long, default_value_t = 0)]
    warmup: u64,
    /// Sender: one message every this many µs.
    #[arg(long, default_value_t = 1000)]
    period_us: u64,
    /// iceoryx2 domain (`bridged`, `iox-*`).
    #[arg(long, default_value = hosts::DOMAIN)]
    domain: String,
    /// Scenario (`bridged`: its bus config; `iox-*`: its service settings).
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// `zenoh`: the endpoint the receiver (router) listens on and the sender (client) connects to.
    #[arg(long)]
    zenoh: Option<String>,
    /// `zenoh`: bytes per message.
    #[arg(long, default_value_t = 88)]
    bytes: u32,
    /// Receiver: write the result (JSON) here.
    #[arg(long)]
    out: Option<PathBuf>,
    /// Give up after this long without a message (ms).
    #[arg(long, default_value_t = 10_000)]
    idle_timeout_ms: u64,
}
