//! The bench bridge of the `bridged` path: `swarm bench bridge`, one
//! process per simulated host (iceoryx2 domain), started by `swarm bench
//! latency`.
//!
//! It is not `swarm bridge` (which carries only deployment topics, typed by
//! the postcard [`swarm_runtime::envelope::Payload`] enum), but the same
//! design, so the measured path has the same hops: the outbound loop sleeps
//! on an iceoryx2 event, drains the subscriber on every wake-up and puts
//! each message on zenoh with an express publisher; zenoh's subscriber
//! callback decodes, publishes into iceoryx2 through thread-safe ports and
//! notifies, on zenoh's receive thread. The wire format is the
//! project's envelope (version byte, origin host, then the payload bytes as
//! they are, [`crate::zenoh_link::frame_head`]); a message from its own
//! origin is dropped. The session comes from `swarm_runtime::remote::open`
//! (explicit 127.0.0.1 endpoints, no scouting), and the process runs zenoh
//! with the runtimes `swarm up` gives `swarm bridge`
//! ([`swarm_runtime::remote::BRIDGE_ZENOH_RUNTIME`]: one receive worker).
//!
//! Bounded: it exits on SIGTERM (iceoryx2's signal handling, seen by the
//! listener), when its parent dies (`PR_SET_PDEATHSIG`), or after
//! `--idle-timeout-ms` without traffic.

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use nix::sys::signal::Signal;
use swarm_launcher::supervisor::{Stream, Supervised};
use swarm_runtime::bus::{
    BusConfig, BusError, IpcThreadSafe, Listener, Notifier, Publisher, Subscriber, ThreadSafeBus,
};
use swarm_runtime::topic::BenchTopic;
use zenoh::Wait;
use zenoh::sample::Sample;

use crate::child;
use crate::choice::Choice;
use crate::error::BenchError;
use crate::link::Side;
use crate::payload::{BenchHeader, BenchPayload, HEADER_BYTES, with_payload};
use crate::zenoh_link::{express_publisher, frame_head, runtime_session, unframe};

/// Options of the hidden `swarm bench bridge`.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// iceoryx2 domain of this host.
    pub domain: String,
    /// Message size in bytes.
    pub payload: u32,
    /// Which host: that of the initiator (`a`, listens) or of the echoer
    /// (`b`, connects).
    pub side: Side,
    /// zenoh port on 127.0.0.1 (A listens, B connects).
    pub port: u16,
    /// Give up after this long without a message (ms).
    pub idle_timeout_ms: u64,
}

/// `swarm bench bridge`.
pub fn bridge(args: &BridgeOptions) -> Result<(), BenchError> {
    child::die_with_parent()?;
    with_payload!(args.payload, run(args))
}

/// A failure on zenoh's receive thread, for the outbound loop to report.
type Failure = Arc<Mutex<Option<String>>>;

fn run<P: BenchPayload>(args: &BridgeOptions) -> Result<(), BenchError> {
    let n = P::SIZE;
    let side = args.side;
    let origin = side.of("bridge-a", "bridge-b");
    let (out, inb) = side.route(BenchTopic::Ping(n), BenchTopic::Pong(n));
    let (out_wake, inb_wake) = side.route(BenchTopic::PingWake(n), BenchTopic::PongWake(n));
    let config = BusConfig::new(args.domain.clone(), "bench", 1);
    let bus = ThreadSafeBus::open_thread_safe(&config, "bench-bridge")?;
    let session = runtime_session(side, args.port)?;
    let publisher = express_publisher(&session, out.path("bench"))?;

    // Inbound: straight from zenoh's receive thread into iceoryx2. A failure
    // there ends the run (the outbound loop sees the flag).
    let inbound_publisher = bus.publisher::<P>(&inb)?;
    let notifier = bus.notifier(&inb_wake)?;
    let failure = Failure::default();
    let failed = failure.clone();
    let subscriber = session
        .declare_subscriber(inb.path("bench"))
        .callback(move |s: Sample| {
            let bytes = s.payload().to_bytes();
            if let Err(e) = inbound(&bytes, origin, &inbound_publisher, &notifier) {
                failed.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(e);
            }
        })
        .wait()
        .map_err(|e| BenchError::Zenoh(format!("declare subscriber: {e}")))?;

    let outbound = Outbound {
        sub: bus.subscriber::<P>(&out)?,
        wake: bus.listener(&out_wake)?,
        publisher,
        origin,
        failure,
        idle: Duration::from_millis(args.idle_timeout_ms),
    };
    // Tell the spawner we listen: bridge B is started only then, because a
    // peer whose first connect is refused was not seen to retry here.
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "ready")?;
        out.flush()?;
    }
    let result = outbound.run();
    drop(subscriber);
    let _ = session.close().wait();
    result
}

/// One message from zenoh into iceoryx2: unframe, drop our own and foreign
/// sizes, publish in place, notify.
fn inbound<P: BenchPayload>(
    bytes: &[u8],
    origin: &str,
    publisher: &Publisher<P, IpcThreadSafe>,
    notifier: &Notifier<IpcThreadSafe>,
) -> Result<(), String> {
    let (from, payload) = unframe(bytes).map_err(|e| e.to_string())?;
    if from == origin || payload.len() != P::SIZE as usize {
        return Ok(());
    }
    let header = BenchHeader::from_bytes(payload).ok_or("short header")?;
    publisher
        .publish_in_place(|m| {
            *m.header_mut() = header;
            m.data_mut().copy_from_slice(&payload[HEADER_BYTES..]);
        })
        .map_err(|e| e.to_string())?;
    notifier.notify().map_err(|e| e.to_string())?;
    // As `swarm bridge` does: let the woken consumer run now.
    std::thread::yield_now();
    Ok(())
}

/// The outbound half: sleeps on the sender's event, drains, puts.
struct Outbound<P: BenchPayload> {
    sub: Subscriber<P, IpcThreadSafe>,
    wake: Listener<IpcThreadSafe>,
    publisher: zenoh::pubsub::Publisher<'static>,
    origin: &'static str,
    failure: Failure,
    idle: Duration,
}

impl<P: BenchPayload> Outbound<P> {
    /// Until SIGTERM (`Ok`), a failure on either half, or `idle` without traffic.
    fn run(&self) -> Result<(), BenchError> {
        let mut last = Instant::now();
        let mut buf = Vec::with_capacity(P::SIZE as usize + 64);
        loop {
            match self.wake.wait(Duration::from_millis(100)) {
                Err(BusError::Terminated) => return Ok(()),
                Err(e) => return Err(e.into()),
                Ok(_) => {}
            }
            let mut failed = None;
            // A wake-up does not promise a sample, nor only one: drain.
            let got = self.sub.drain(|m| {
                buf.clear();
                frame_head(self.origin, &mut buf);
                buf.extend_from_slice(&m.header().to_bytes());
                buf.extend_from_slice(m.data());
                if let Err(e) = self.publisher.put(buf.as_slice()).wait() {
                    failed = Some(e.to_string());
                }
            })?;
            if let Some(e) = failed {
                return Err(BenchError::Zenoh(format!("put: {e}")));
            }
            if let Some(e) = self.failure.lock().unwrap_or_else(|p| p.into_inner()).take() {
                return Err(BenchError::Protocol(format!("bench bridge inbound: {e}")));
            }
            if got > 0 {
                // As `swarm bridge` does: let zenoh's just-woken send task run.
                std::thread::yield_now();
                last = Instant::now();
            } else if last.elapsed() > self.idle {
                return Err(BenchError::Protocol(format!(
                    "bench bridge: no message within {:?}",
                    self.idle
                )));
            }
        }
    }
}

/// How long a bench bridge waits without traffic before it gives up. Its
/// cell's raw rounds carry nothing through it: at 1 MiB on a loaded 2-core
/// host they took over a minute (the default), and the bridges were gone
/// when the next bridged round began. It dies with the benchmark anyway.
pub const IDLE_TIMEOUT: Duration = Duration::from_secs(600);

/// A running bench bridge, supervised: stopped by SIGTERM, killed on drop.
pub struct BenchBridge(Supervised);

impl BenchBridge {
    /// Starts the bridge of `domain` for `side` (the initiator's listens on
    /// `port`, the echoer's connects to it) and waits (bounded) until it
    /// says it is ready.
    pub fn spawn(domain: &str, payload: u32, side: Side, port: u16) -> Result<Self, BenchError> {
        let mut args = vec!["bench".to_string(), "bridge".into()];
        args.extend(child::flags([
            ("--domain", domain.to_string()),
            ("--side", side.name().into()),
            ("--payload", payload.to_string()),
            ("--port", port.to_string()),
            ("--idle-timeout-ms", IDLE_TIMEOUT.as_millis().to_string()),
        ]));
        let mut cmd = child::swarm(&args)?;
        // The runtimes `swarm up` gives `swarm bridge`.
        cmd.envs(swarm_runtime::deployment::bridge_runtime_env());
        cmd.stdout(std::process::Stdio::piped());
        let mut bridge = Supervised::spawn(format!("bench bridge {}", side.name()), cmd)?
            .with_stop_signal(Signal::SIGTERM);
        bridge.wait_for_line(Stream::Stdout, Duration::from_secs(20), |l| l == "ready")?;
        Ok(Self(bridge))
    }

    /// SIGTERM, then waits (bounded) for a clean exit, so its iceoryx2
    /// nodes are removed by the bridge itself.
    pub fn stop(&mut self) -> Result<(), BenchError> {
        let status = self.0.stop(Duration::from_secs(5))?;
        if status.success() {
            Ok(())
        } else {
            Err(BenchError::Protocol(format!("a bench bridge exited with {status}")))
        }
    }
}
