//! `swarm bench latency`: one-way latency between two processes on this
//! host, runtime bus against raw iceoryx2, as a ratio.
//!
//! What it guarantees:
//!
//! * **Same run, interleaved.** Both processes open the runtime link and
//!   the raw link of a cell at once; the initiator measures them in
//!   [`ROUNDS`] rounds alternating runtime, raw, runtime, ... (the echoer
//!   switches on a `SWITCH` message), so VM drift hits both equally.
//! * **Counts as promised.** Every cell has at least the requested samples
//!   for each variant, after a warm-up ([`WARMUP`] round trips per variant
//!   in ping-pong) and a short re-warm-up at the start of every round.
//! * **One-way times.** Ping-pong: round trip / 2, from one monotonic clock.
//!   Paced: the echoer's receive time minus the initiator's send stamp,
//!   both from the wall clock of this host.
//! * **Bounded.** A lost message is an error after [`RECV_TIMEOUT`]; the
//!   echoer exits after `--idle-timeout-ms` without a message and with the
//!   benchmark (the supervisor's parent-death signal); the supervisor kills
//!   it on any failure.
//! * **One place per path.** [`open_links`] maps a [`Path`] to one function
//!   that opens its links ([`Link`]): runtime first, then its raw
//!   baselines; a new transport adds a variant and a function. `bridged`
//!   has two raw links (iceoryx2 event and zenoh), measured in the same
//!   interleaved rounds, and its raw figure is their sum over the legs.

use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use serde::Serialize;
use swarm_launcher::supervisor::Supervised;
use swarm_runtime::bus::Bus;
use swarm_runtime::clock::now_ns;
use swarm_runtime::latency::LatencyHistogram;

use crate::bridged::BenchBridge;
use crate::child;
use crate::choice::Choice;
use crate::error::BenchError;
use crate::link::{Link, Side};
pub use crate::local::Endpoints;
use crate::local::runtime_link;
use crate::machine::{Machine, pin_to};
use crate::payload::{
    BenchHeader, BenchPayload, FLAG_HELLO, FLAG_PING, FLAG_STOP, FLAG_SWITCH, PAYLOAD_SIZES,
    WakeMark, human_size, with_payload,
};
use crate::raw::RawLink;
use crate::stats::{Stats, ratio, ratio_cell, round2};
use crate::wake::predictive;
use crate::zenoh_link::{RawZenohLink, ZenohLink, free_port};

/// A transport path under test: one variant plus one function in
/// [`open_links`] that opens its runtime and raw links.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Path {
    /// Runtime bus; the receiver busy-polls.
    LocalSpin,
    /// Runtime bus; the receiver sleeps on the runtime's listener.
    LocalEvent,
    /// zenoh between two processes on 127.0.0.1.
    Zenoh,
    /// iceoryx2 -> bench bridge -> zenoh -> bench bridge -> iceoryx2.
    Bridged,
    /// Runtime bus; the receiver predicts the next message and spins for it
    /// (paced only), beside the event path, raw event and raw spin.
    LocalPredictive,
}

impl Choice for Path {
    const ALL: &'static [Self] =
        &[Path::LocalSpin, Path::LocalEvent, Path::Zenoh, Path::Bridged, Path::LocalPredictive];

    fn name(self) -> &'static str {
        match self {
            Path::LocalSpin => "local-spin",
            Path::LocalEvent => "local-event",
            Path::Zenoh => "zenoh",
            Path::Bridged => "bridged",
            Path::LocalPredictive => "local-predictive",
        }
    }

    fn about(self) -> &'static str {
        match self {
            Path::LocalSpin => "Runtime bus; the receiver busy-polls `try_recv`",
            Path::LocalEvent => {
                "Runtime bus; the receiver sleeps on the runtime's `Listener`, the sender notifies"
            }
            Path::Zenoh => {
                "zenoh between two processes on 127.0.0.1: the project's session config and \
                 envelope framing against raw zenoh"
            }
            Path::Bridged => {
                "iceoryx2 -> bench bridge -> zenoh -> bench bridge -> iceoryx2, against the sum \
                 of its raw legs"
            }
            Path::LocalPredictive => {
                "Runtime bus; the receiver sleeps until shortly before the next expected message, \
                 then spins (paced only; what --wake predictive adds)"
            }
        }
    }
}

/// Options of `swarm bench latency`.
#[derive(Debug, Clone)]
pub struct LatencyOptions {
    /// Fewer samples (5,000 per cell ping-pong, 200 paced): a smoke run.
    pub quick: bool,
    /// Also write the results as JSON to this file.
    pub json: Option<PathBuf>,
    /// Message sizes in bytes (whole message, header included).
    pub payloads: Vec<u32>,
    /// Paths to measure.
    pub paths: Vec<Path>,
    /// Paced mode: one message every this many ms instead of ping-pong.
    pub paced: Option<u64>,
    /// Samples per cell (default: 100,000 ping-pong, 1,000 paced; quick 5,000 / 200).
    pub samples: Option<u64>,
    /// Pin this process to CPU 0 and the peer to CPU 1.
    pub pin: bool,
}

/// Options of the hidden `swarm bench peer` (the echoing process).
#[derive(Debug, Clone)]
pub struct PeerOptions {
    /// Bus domain of the benchmark.
    pub domain: String,
    /// Path under test.
    pub path: Path,
    /// Message size in bytes.
    pub payload: u32,
    /// Pin to this CPU.
    pub cpu: Option<usize>,
    /// Give up after this long without a message (ms).
    pub idle_timeout_ms: u64,
    /// Domain of the raw iceoryx2 link, if not `domain` (`bridged`).
    pub raw_domain: Option<String>,
    /// zenoh ports on 127.0.0.1 to connect to, runtime first (`zenoh`: runtime,raw; `bridged`: raw).
    pub zenoh_ports: Vec<u16>,
}

/// Measured rounds per cell, alternating runtime and raw (even).
pub const ROUNDS: usize = 40;
/// Unrecorded round trips per variant before the first round (ping-pong).
pub const WARMUP: usize = 1000;
/// How long one message may take before the cell fails.
pub const RECV_TIMEOUT: Duration = Duration::from_secs(2);
/// How long the peer may take to start and connect.
const SETUP_TIMEOUT: Duration = Duration::from_secs(20);
/// Pause between two connection probes.
const HELLO_EVERY: Duration = Duration::from_millis(50);

/// The variants of a path: `[runtime, raw]`, or for `bridged`
/// `[bridged, raw iceoryx2 event, raw zenoh]`.
pub type Links = Vec<Box<dyn Link>>;

/// Name of variant `v` of `path` (in errors).
fn variant(path: Path, v: usize) -> &'static str {
    match (path, v) {
        (Path::Bridged, 0) => "bridged",
        (Path::Bridged, 1) => "raw iceoryx2 event",
        (Path::Bridged, _) => "raw zenoh",
        (Path::LocalPredictive, v) => crate::wake::VARIANTS[v.min(3)],
        (_, 0) => "runtime",
        _ => "raw",
    }
}

/// The iceoryx2 domain B of the `bridged` path (the peer's side).
pub fn domain_b(domain: &str) -> String {
    format!("{domain}b")
}

/// Opens the runtime and raw links of `path` for a message of `payload`
/// bytes; `ports` are the zenoh ports on 127.0.0.1 the path needs
/// (`zenoh`: runtime, raw; `bridged`: raw), listened on by the initiator.
pub fn open_links(
    path: Path,
    payload: u32,
    side: Side,
    ends: &Endpoints,
    ports: &[u16],
) -> Result<Links, BenchError> {
    let want = match path {
        Path::LocalSpin | Path::LocalEvent | Path::LocalPredictive => 0,
        Path::Zenoh => 2,
        Path::Bridged => 1,
    };
    if ports.len() != want {
        return Err(BenchError::BadInput(format!(
            "path {} needs {want} zenoh ports, got {}",
            path.name(),
            ports.len()
        )));
    }
    match path {
        Path::LocalSpin => with_payload!(payload, local(ends, side, false)),
        Path::LocalEvent => with_payload!(payload, local(ends, side, true)),
        Path::Zenoh => with_payload!(payload, zenoh(side, ports)),
        Path::Bridged => with_payload!(payload, bridged(ends, side, ports[0])),
        Path::LocalPredictive => with_payload!(payload, predictive(ends, side)),
    }
}

/// `local-spin` (`event == false`) and `local-event`: the runtime bus on
/// this host, and raw iceoryx2 with the same settings.
fn local<P: BenchPayload>(ends: &Endpoints, side: Side, event: bool) -> Result<Links, BenchError> {
    let runtime = runtime_link::<P>(ends, side, event)?;
    let raw = RawLink::<P>::open(&ends.raw, side, event)?;
    Ok(vec![Box::new(runtime), Box::new(raw)])
}

/// `zenoh`: the project's session and envelope, and raw zenoh.
fn zenoh<P: BenchPayload>(side: Side, ports: &[u16]) -> Result<Links, BenchError> {
    Ok(vec![
        Box::new(ZenohLink::<P>::open(side, ports[0])?),
        Box::new(RawZenohLink::<P>::open(side, ports[1])?),
    ])
}

/// `bridged`: the runtime's event link on this side's domain (the bench
/// bridges carry it across), and the raw legs: iceoryx2 event between the
/// two processes directly, and raw zenoh.
fn bridged<P: BenchPayload>(
    ends: &Endpoints,
    side: Side,
    raw_zenoh_port: u16,
) -> Result<Links, BenchError> {
    Ok(vec![
        Box::new(runtime_link::<P>(ends, side, true)?),
        Box::new(RawLink::<P>::open(&ends.raw, side, true)?),
        Box::new(RawZenohLink::<P>::open(side, raw_zenoh_port)?),
    ])
}

/// How messages are timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Back to back; one-way = round trip / 2.
    PingPong,
    /// One message every this many ms to an idle receiver.
    Paced(u64),
}

impl Mode {
    fn name(self) -> &'static str {
        match self {
            Mode::PingPong => "pingpong",
            Mode::Paced(_) => "paced",
        }
    }
}

/// One row of the results (both variants of one cell).
#[derive(Debug, Clone, Serialize)]
pub struct Row {
    /// Path name.
    pub path: &'static str,
    /// `pingpong` or `paced`.
    pub mode: &'static str,
    /// Message size (bytes).
    pub payload: u32,
    /// The runtime variant's figures (the raw one has as many samples).
    #[serde(flatten)]
    pub runtime: Stats,
    /// Raw p50 (µs).
    pub raw_p50_us: f64,
    /// Raw p99 (µs).
    pub raw_p99_us: f64,
    /// `p50_us / raw_p50_us`, 3 decimals.
    pub ratio_p50: Option<f64>,
    /// `p99_us / raw_p99_us`, 3 decimals.
    pub ratio_p99: Option<f64>,
    /// `bridged` only: the raw legs whose sum is `raw_p50_us` / `raw_p99_us`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub raw_legs: Option<RawLegs>,
    /// `local-predictive` only: its hit rate and window, and the other
    /// variants of the same rounds (the raw event is `raw_p50_us`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub wake: Option<WakeRow>,
}

/// The predictive receiver's figures and the paths measured beside it.
#[derive(Debug, Clone, Serialize)]
pub struct WakeRow {
    /// Measured pings taken while spinning in their window.
    pub hits: u64,
    /// `hits / samples`, 3 decimals.
    pub hit_rate: f64,
    /// Measured pings a window was predicted for (hit or not).
    pub windowed: u64,
    /// The mean width of their windows (µs).
    pub window_us: f64,
    /// The runtime's event path p50 (µs), same rounds.
    pub event_p50_us: f64,
    /// The runtime's event path p99 (µs).
    pub event_p99_us: f64,
    /// Raw iceoryx2 spin p50 (µs), same rounds.
    pub raw_spin_p50_us: f64,
    /// Raw iceoryx2 spin p99 (µs).
    pub raw_spin_p99_us: f64,
}

/// The echoes' [`WakeMark`]s of the measured pings of one variant.
#[derive(Debug, Clone, Copy, Default)]
pub struct WakeTally {
    /// Pings counted.
    pub samples: u64,
    /// Of them, hits.
    pub hits: u64,
    /// Of them, expected in a window.
    pub windowed: u64,
    /// Their windows' widths, summed (µs).
    pub window_us: u64,
}

impl WakeTally {
    /// Counts one measured ping's mark.
    pub fn add(&mut self, mark: WakeMark) {
        self.samples += 1;
        self.hits += u64::from(mark.hit);
        if let Some(w) = mark.window_us {
            self.windowed += 1;
            self.window_us += u64::from(w);
        }
    }
}

/// The raw legs of a `bridged` row, measured in the same run:
/// `raw_p50_us = 2 * iceoryx2_event_p50_us + zenoh_p50_us` (p99 likewise).
#[derive(Debug, Clone, Serialize)]
pub struct RawLegs {
    /// Raw iceoryx2 event one-way p50 (µs).
    pub iceoryx2_event_p50_us: f64,
    /// Raw iceoryx2 event one-way p99 (µs).
    pub iceoryx2_event_p99_us: f64,
    /// Raw zenoh one-way p50 (µs).
    pub zenoh_p50_us: f64,
    /// Raw zenoh one-way p99 (µs).
    pub zenoh_p99_us: f64,
}

/// The JSON document of `--json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    /// Where it ran.
    pub machine: Machine,
    /// One row per cell.
    pub results: Vec<Row>,
}

impl Row {
    /// The row of `runtime` and `raw` histograms (one-way ns).
    pub fn new(
        path: Path,
        mode: Mode,
        payload: u32,
        runtime: &LatencyHistogram,
        raw: &LatencyHistogram,
    ) -> Self {
        let runtime = Stats::of(runtime);
        let (raw_p50, raw_p99) = (raw.quantile_us(0.5), raw.quantile_us(0.99));
        Self {
            path: path.name(),
            mode: mode.name(),
            payload,
            // From the two measured (reported) cells, as the table shows them.
            ratio_p50: ratio(runtime.p50_us, raw_p50),
            ratio_p99: ratio(runtime.p99_us, raw_p99),
            runtime,
            raw_p50_us: raw_p50,
            raw_p99_us: raw_p99,
            raw_legs: None,
            wake: None,
        }
    }

    /// The row of a path measured against several raw legs: `hist[0]` is
    /// the path, `hist[1..]` the raw legs; `bridged` counts the iceoryx2
    /// leg twice (one on each host) and the zenoh leg once.
    /// `local-predictive`: `hist` is predictive, event, raw event, raw spin,
    /// and `tally` the predictive variant's marks.
    pub fn from_variants(
        path: Path,
        mode: Mode,
        payload: u32,
        hist: &[LatencyHistogram],
        tally: &WakeTally,
    ) -> Self {
        match (path, hist) {
            (Path::LocalPredictive, [predictive, event, raw_event, raw_spin]) => {
                let mut row = Row::new(path, mode, payload, predictive, raw_event);
                let rate =
                    if tally.samples > 0 { tally.hits as f64 / tally.samples as f64 } else { 0.0 };
                row.wake = Some(WakeRow {
                    hits: tally.hits,
                    hit_rate: (rate * 1000.0).round() / 1000.0,
                    windowed: tally.windowed,
                    window_us: round2(tally.window_us as f64 / tally.windowed.max(1) as f64),
                    event_p50_us: event.quantile_us(0.5),
                    event_p99_us: event.quantile_us(0.99),
                    raw_spin_p50_us: raw_spin.quantile_us(0.5),
                    raw_spin_p99_us: raw_spin.quantile_us(0.99),
                });
                row
            }
            (Path::Bridged, [b, ice, zen]) => {
                let mut row = Row::new(path, mode, payload, b, ice);
                let legs = RawLegs {
                    iceoryx2_event_p50_us: ice.quantile_us(0.5),
                    iceoryx2_event_p99_us: ice.quantile_us(0.99),
                    zenoh_p50_us: zen.quantile_us(0.5),
                    zenoh_p99_us: zen.quantile_us(0.99),
                };
                row.raw_p50_us = round2(2.0 * legs.iceoryx2_event_p50_us + legs.zenoh_p50_us);
                row.raw_p99_us = round2(2.0 * legs.iceoryx2_event_p99_us + legs.zenoh_p99_us);
                row.ratio_p50 = ratio(row.runtime.p50_us, row.raw_p50_us);
                row.ratio_p99 = ratio(row.runtime.p99_us, row.raw_p99_us);
                row.raw_legs = Some(legs);
                row
            }
            (_, [rt, raw, ..]) => Row::new(path, mode, payload, rt, raw),
            _ => unreachable!("every path has a runtime and a raw variant"),
        }
    }
}

/// The markdown table of `report`.
pub fn table(report: &Report) -> String {
    let m = &report.machine;
    let mut s = format!(
        "Machine: {} CPUs, {}, kernel {}, pinned: {}\n\n",
        m.cpus, m.cpu_model, m.kernel, m.pinned
    );
    s.push_str(
        "| path | mode | payload | samples | p50 µs | p90 µs | p99 µs | p99.9 µs | max µs | raw p50 µs | raw p99 µs | ratio p50 | ratio p99 |\n",
    );
    s.push_str("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n");
    for r in &report.results {
        let st = &r.runtime;
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {} | {} |\n",
            r.path,
            r.mode,
            human_size(r.payload),
            st.samples,
            st.p50_us,
            st.p90_us,
            st.p99_us,
            st.p999_us,
            st.max_us,
            r.raw_p50_us,
            r.raw_p99_us,
            ratio_cell(r.ratio_p50),
            ratio_cell(r.ratio_p99)
        ));
    }
    s.push_str(&wake_table(report));
    s
}

/// The table of the `local-predictive` rows, if any: the predictive
/// receiver beside the event path, raw event and raw spin of the same rounds.
fn wake_table(report: &Report) -> String {
    let rows: Vec<_> =
        report.results.iter().filter_map(|r| r.wake.as_ref().map(|w| (r, w))).collect();
    if rows.is_empty() {
        return String::new();
    }
    let mut s = String::from(
        "\nPredictive wake (paced; one-way µs; raw = straight iceoryx2):\n\n| payload | samples \
         | predictive p50 | predictive p99 | event p50 | event p99 | raw event p50 | raw event p99 \
         | raw spin p50 | raw spin p99 | hit rate | window µs |\n\
         |---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for (r, w) in rows {
        s.push_str(&format!(
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.1} |\n",
            human_size(r.payload),
            r.runtime.samples,
            r.runtime.p50_us,
            r.runtime.p99_us,
            w.event_p50_us,
            w.event_p99_us,
            r.raw_p50_us,
            r.raw_p99_us,
            w.raw_spin_p50_us,
            w.raw_spin_p99_us,
            w.hit_rate,
            w.window_us
        ));
    }
    s
}

/// The mode and the samples per cell `opts` ask for, checked.
fn schedule(opts: &LatencyOptions) -> Result<(Mode, u64), BenchError> {
    if let Some(p) = opts.payloads.iter().find(|p| !PAYLOAD_SIZES.contains(p)) {
        return Err(BenchError::BadInput(format!(
            "--payloads {p}: supported sizes are 64, 1024, 65536, 1048576"
        )));
    }
    if opts.payloads.is_empty() || opts.paths.is_empty() {
        return Err(BenchError::BadInput("--payloads and --paths need at least one value".into()));
    }
    if opts.paced.is_none() && opts.paths.contains(&Path::LocalPredictive) {
        return Err(BenchError::BadInput(
            "--wake predictive (the local-predictive path) needs --paced MS: it predicts when a \
             paced sender's next message comes"
                .into(),
        ));
    }
    let mode = match opts.paced {
        None => Mode::PingPong,
        Some(0) => return Err(BenchError::BadInput("--paced MS must be at least 1".into())),
        Some(ms) => Mode::Paced(ms),
    };
    let samples = opts.samples.unwrap_or(match (mode, opts.quick) {
        (Mode::PingPong, false) => 100_000,
        (Mode::PingPong, true) => 5_000,
        (Mode::Paced(_), false) => 1_000,
        (Mode::Paced(_), true) => 200,
    });
    if samples == 0 {
        return Err(BenchError::BadInput("--samples must be at least 1".into()));
    }
    Ok((mode, samples))
}

/// `swarm bench latency`.
pub fn run(opts: &LatencyOptions) -> Result<(), BenchError> {
    let (mode, samples) = schedule(opts)?;
    let pin = if opts.pin {
        let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
        // With one CPU both share it.
        Some([0, usize::from(cpus > 1)])
    } else {
        None
    };
    let machine = Machine::probe(pin);
    if let Some([me, _]) = pin {
        pin_to(me)?;
    }
    let domain = format!("bench{}", std::process::id());
    let results = Endpoints::open(&domain, "bench-initiator").and_then(|ends| {
        let bench =
            Bench { ends: &ends, mode, samples, peer_cpu: pin.map(|p| p[1]), domain: &domain };
        bench.measure_all(opts)
    });
    // Every port and node of ours is gone by now, the peers are reaped.
    for d in [domain.clone(), domain_b(&domain)] {
        if let Err(e) = Bus::clean(&d) {
            tracing::warn!(domain = %d, error = %e, "could not clean the benchmark's domain");
        }
    }
    let report = Report { machine, results: results? };
    crate::report::publish(&report, opts.json.as_deref(), &table(&report))
}

/// What every cell of one invocation shares.
struct Bench<'a> {
    ends: &'a Endpoints,
    mode: Mode,
    samples: u64,
    peer_cpu: Option<usize>,
    domain: &'a str,
}

impl Bench<'_> {
    fn measure_all(&self, opts: &LatencyOptions) -> Result<Vec<Row>, BenchError> {
        let mut rows = Vec::new();
        for &path in &opts.paths {
            for &payload in &opts.payloads {
                let started = Instant::now();
                let row = self.cell(path, payload)?;
                let _ = writeln!(
                    std::io::stderr(),
                    "bench: {} {} {}: p50 {:.2} µs, raw {:.2} µs, ratio {} ({:.1} s)",
                    row.path,
                    row.mode,
                    human_size(payload),
                    row.runtime.p50_us,
                    row.raw_p50_us,
                    ratio_cell(row.ratio_p50),
                    started.elapsed().as_secs_f64()
                );
                rows.push(row);
            }
        }
        Ok(rows)
    }

    fn cell(&self, path: Path, payload: u32) -> Result<Row, BenchError> {
        // Ports the kernel just handed out on 127.0.0.1; we listen, the peer connects.
        let ports: Vec<u16> = match path {
            Path::LocalSpin | Path::LocalEvent | Path::LocalPredictive => vec![],
            Path::Zenoh => vec![free_port()?, free_port()?],
            Path::Bridged => vec![free_port()?],
        };
        // Our ports first: the peer then opens existing services.
        let links = open_links(path, payload, Side::Initiator, self.ends, &ports)?;
        // `bridged`: bridge A on our domain listens, bridge B on the peer's connects.
        let mut bridges = Vec::new();
        let (peer_domain, raw_domain) = if path == Path::Bridged {
            let bridge_port = free_port()?;
            let b = domain_b(self.domain);
            bridges.push(BenchBridge::spawn(self.domain, payload, Side::Initiator, bridge_port)?);
            bridges.push(BenchBridge::spawn(&b, payload, Side::Echoer, bridge_port)?);
            (b, Some(self.domain))
        } else {
            (self.domain.to_string(), None)
        };
        let mut peer = self.spawn_peer(&peer_domain, raw_domain, path, payload, &ports)?;
        let (hist, tally) =
            Driver { links: &links, path, peer: &mut peer, seq: 0, next_tick: Instant::now() }
                .exchange(self.mode, self.samples)?;
        peer.finish(Duration::from_secs(5))?;
        for b in &mut bridges {
            b.stop()?;
        }
        Ok(Row::from_variants(path, self.mode, payload, &hist, &tally))
    }

    /// Starts `swarm bench peer` of one cell.
    fn spawn_peer(
        &self,
        domain: &str,
        raw_domain: Option<&str>,
        path: Path,
        payload: u32,
        ports: &[u16],
    ) -> Result<Supervised, BenchError> {
        let idle = match self.mode {
            Mode::PingPong => SETUP_TIMEOUT,
            Mode::Paced(ms) => SETUP_TIMEOUT.max(Duration::from_millis(ms.saturating_mul(3))),
        };
        let mut args = vec!["bench".to_string(), "peer".into()];
        args.extend(child::flags([
            ("--domain", domain.to_string()),
            ("--path", path.name().into()),
            ("--payload", payload.to_string()),
            ("--idle-timeout-ms", idle.as_millis().to_string()),
        ]));
        if let Some(cpu) = self.peer_cpu {
            args.extend(child::flags([("--cpu", cpu.to_string())]));
        }
        if let Some(d) = raw_domain {
            args.extend(child::flags([("--raw-domain", d.to_string())]));
        }
        if !ports.is_empty() {
            let list: Vec<String> = ports.iter().map(u16::to_string).collect();
            args.extend(child::flags([("--zenoh-ports", list.join(","))]));
        }
        Ok(Supervised::spawn("the peer process", child::swarm(&args)?)?)
    }
}

/// How the peer is doing, for an error message.
fn peer_state(peer: &mut Supervised) -> String {
    match peer.try_wait() {
        Ok(Some(s)) => format!("the peer process exited with {s}"),
        _ => format!("the peer process, pid {}, is still running", peer.pid()),
    }
}

/// The initiator's side of one cell.
struct Driver<'a> {
    links: &'a Links,
    path: Path,
    peer: &'a mut Supervised,
    seq: u64,
    next_tick: Instant,
}

impl Driver<'_> {
    /// The whole schedule of a cell; histograms of one-way ns, one per
    /// variant, and the wake marks of variant 0's measured messages.
    fn exchange(
        &mut self,
        mode: Mode,
        samples: u64,
    ) -> Result<(Vec<LatencyHistogram>, WakeTally), BenchError> {
        let n = self.links.len();
        // The echoer starts on variant 0 and moves to the next on every SWITCH.
        for v in 0..n {
            self.hello(v)?;
            self.control(v, FLAG_SWITCH)?;
        }
        let (warmup, rewarm) = match mode {
            Mode::PingPong => (WARMUP, 20),
            Mode::Paced(_) => (10, 1),
        };
        for v in 0..n {
            for _ in 0..warmup {
                self.sample(v, mode)?;
            }
            self.control(v, FLAG_SWITCH)?;
        }
        let per_round = samples.div_ceil(ROUNDS as u64 / 2);
        let mut hist: Vec<_> = (0..n).map(|_| LatencyHistogram::new()).collect();
        let mut tally = WakeTally::default();
        // ROUNDS / 2 rounds per variant, as with two variants.
        let rounds = ROUNDS / 2 * n;
        for round in 0..rounds {
            let v = round % n;
            for _ in 0..rewarm {
                self.sample(v, mode)?;
            }
            for _ in 0..per_round {
                let (ns, flags) = self.sample(v, mode)?;
                hist[v].record_ns(ns);
                if v == 0 {
                    tally.add(WakeMark::of(flags));
                }
            }
            self.control(v, if round + 1 == rounds { FLAG_STOP } else { FLAG_SWITCH })?;
        }
        Ok((hist, tally))
    }

    /// One message and its answer on variant `v`: (round trip, the answer);
    /// `None` if no answer came within `timeout`.
    fn round_trip(
        &mut self,
        v: usize,
        flags: u64,
        stamp: bool,
        timeout: Duration,
    ) -> Result<Option<(Duration, BenchHeader)>, BenchError> {
        self.seq += 1;
        let seq = self.seq;
        let link = &self.links[v];
        let start = Instant::now();
        let sent_ns = if stamp { now_ns() } else { 0 };
        link.send(BenchHeader { seq, sent_ns, recv_ns: 0, flags })?;
        let deadline = start + timeout;
        loop {
            match link.recv(deadline)? {
                Some(h) if h.seq == seq => return Ok(Some((start.elapsed(), h))),
                // A late answer to an earlier probe.
                Some(_) => {}
                None => return Ok(None),
            }
        }
    }

    fn required(
        &mut self,
        v: usize,
        flags: u64,
        stamp: bool,
    ) -> Result<(Duration, BenchHeader), BenchError> {
        self.round_trip(v, flags, stamp, RECV_TIMEOUT)?.ok_or_else(|| {
            BenchError::Protocol(format!(
                "message {} on the {} path was not answered within {:?} ({})",
                self.seq,
                variant(self.path, v),
                RECV_TIMEOUT,
                peer_state(self.peer)
            ))
        })
    }

    fn control(&mut self, v: usize, flags: u64) -> Result<(), BenchError> {
        self.required(v, flags, false).map(|_| ())
    }

    /// Probes until the peer answers on variant `v` (iceoryx2 connects
    /// lazily: the first messages may go nowhere).
    fn hello(&mut self, v: usize) -> Result<(), BenchError> {
        let start = Instant::now();
        loop {
            if self.round_trip(v, FLAG_HELLO, false, HELLO_EVERY)?.is_some() {
                return Ok(());
            }
            if let Some(status) = self.peer.try_wait()? {
                return Err(BenchError::Protocol(format!(
                    "the peer process exited with {status} before answering"
                )));
            }
            if start.elapsed() > SETUP_TIMEOUT {
                return Err(BenchError::Protocol(format!(
                    "the peer did not answer on the {} path within {SETUP_TIMEOUT:?} ({})",
                    variant(self.path, v),
                    peer_state(self.peer)
                )));
            }
        }
    }

    /// One measured message: its one-way latency (ns) and its echo's flags.
    fn sample(&mut self, v: usize, mode: Mode) -> Result<(u64, u64), BenchError> {
        match mode {
            Mode::PingPong => {
                let (rtt, h) = self.required(v, FLAG_PING, false)?;
                Ok((rtt.as_nanos() as u64 / 2, h.flags))
            }
            Mode::Paced(ms) => {
                let now = Instant::now();
                if self.next_tick > now {
                    std::thread::sleep(self.next_tick - now);
                }
                // Never catch up in a burst after a stall: the receiver must be idle.
                self.next_tick = self.next_tick.max(now) + Duration::from_millis(ms);
                let (_, h) = self.required(v, FLAG_PING, true)?;
                Ok((h.recv_ns.saturating_sub(h.sent_ns), h.flags))
            }
        }
    }
}

/// `swarm bench peer`: echoes every ping until STOP.
pub fn peer(args: &PeerOptions) -> Result<(), BenchError> {
    // Die with the benchmark, whatever happens to it.
    child::die_with_parent()?;
    if let Some(cpu) = args.cpu {
        pin_to(cpu)?;
    }
    let raw_domain = args.raw_domain.as_deref().unwrap_or(&args.domain);
    let ends = Endpoints::open_split(&args.domain, raw_domain, "bench-peer")?;
    let links = open_links(args.path, args.payload, Side::Echoer, &ends, &args.zenoh_ports)?;
    let idle = Duration::from_millis(args.idle_timeout_ms);
    let mut v = 0;
    loop {
        let Some(h) = links[v].recv(Instant::now() + idle)? else {
            return Err(BenchError::Protocol(format!(
                "bench peer: no message within {idle:?} on the {} path; the benchmark is gone or stuck",
                variant(args.path, v)
            )));
        };
        // Only paced pings carry a send stamp; ping-pong skips the clock.
        let recv_ns = if h.sent_ns != 0 { now_ns() } else { 0 };
        let flags = h.flags | links[v].wake_mark();
        links[v].send(BenchHeader { recv_ns, flags, ..h })?;
        match h.flags {
            FLAG_SWITCH => v = (v + 1) % links.len(),
            FLAG_STOP => return Ok(()),
            FLAG_PING | FLAG_HELLO => {}
            other => {
                return Err(BenchError::Protocol(format!("bench peer: unknown flags {other}")));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn row_ratios_come_from_the_reported_cells() {
        let mut a = LatencyHistogram::new();
        let mut b = a.clone();
        for v in 1000..2000 {
            a.record_ns(v);
            b.record_ns(v * 2);
        }
        let row = Row::new(Path::LocalSpin, Mode::PingPong, 64, &b, &a);
        let st = &row.runtime;
        assert_eq!(st.samples, 1000);
        assert!(st.p50_us <= st.p90_us && st.p90_us <= st.p99_us && st.p99_us <= st.p999_us);
        assert!(st.p999_us <= st.max_us);
        assert_eq!(row.ratio_p50, ratio(st.p50_us, row.raw_p50_us));
        assert!((row.ratio_p50.unwrap() - 2.0).abs() < 0.01);
        assert_eq!(ratio(1.0, 0.0), None);
    }

    #[test]
    fn a_predictive_row_reports_its_hits_window_and_the_paths_beside_it() {
        let hist: Vec<LatencyHistogram> = (1..=4)
            .map(|k| {
                let mut h = LatencyHistogram::new();
                for v in 0..100 {
                    h.record_ns(k * 1000 + v);
                }
                h
            })
            .collect();
        let mut tally = WakeTally::default();
        for k in 0..4 {
            tally.add(WakeMark { hit: k != 0, window_us: (k != 3).then_some(30) });
        }
        let row = Row::from_variants(Path::LocalPredictive, Mode::Paced(5), 64, &hist, &tally);
        let w = row.wake.as_ref().expect("a wake row");
        assert_eq!((w.hits, w.hit_rate, w.windowed, w.window_us), (3, 0.75, 3, 30.0));
        assert!((row.runtime.p50_us - 1.05).abs() < 0.02, "{}", row.runtime.p50_us);
        assert!((w.event_p50_us - 2.05).abs() < 0.03, "{}", w.event_p50_us);
        assert!((row.raw_p50_us - 3.05).abs() < 0.03, "raw event: {}", row.raw_p50_us);
        assert!((w.raw_spin_p50_us - 4.05).abs() < 0.03, "{}", w.raw_spin_p50_us);
        let report = Report { machine: Machine::probe(None), results: vec![row] };
        let text = table(&report);
        assert!(text.contains("Predictive wake") && text.contains("| 0.750 | 30.0 |"), "{text}");
        let plain = Row::new(Path::LocalEvent, Mode::Paced(5), 64, &hist[1], &hist[2]);
        let report = Report { machine: Machine::probe(None), results: vec![plain] };
        assert!(!table(&report).contains("Predictive wake"));
    }

    #[test]
    fn the_predictive_path_needs_the_paced_mode() {
        let opts = LatencyOptions {
            quick: true,
            json: None,
            payloads: vec![64],
            paths: vec![Path::LocalPredictive],
            paced: None,
            samples: None,
            pin: false,
        };
        let err = schedule(&opts).unwrap_err().to_string();
        assert!(err.contains("--paced"), "{err}");
        let paced = LatencyOptions { paced: Some(5), ..opts };
        assert_eq!(schedule(&paced).unwrap(), (Mode::Paced(5), 200));
    }
}
