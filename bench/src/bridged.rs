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
//! (explicit 127.0.0.1 endpoints, no scouting).
//!
//! Bounded: it exits on SIGTERM (iceoryx2's signal handling, seen by the
//! listener), when its parent dies (`PR_SET_PDEATHSIG`), or after
//! `--idle-timeout-ms` without traffic.

use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

use clap::{Args, ValueEnum};
use swarm_runtime::bus::{BusConfig, BusError, ThreadSafeBus};
use swarm_runtime::topic::BenchTopic;
use zenoh::Wait;
use zenoh::sample::Sample;

use crate::latency::Side;
use crate::zenoh_link::{frame_head, runtime_session, unframe};
use crate::{BenchError, BenchHeader, BenchPayload, HEADER_BYTES, with_payload};

/// Which host a bench bridge serves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum BridgeSide {
    /// The initiator's host: forwards pings out, pongs in; listens.
    A,
    /// The echoer's host: forwards pongs out, pings in; connects.
    B,
}

/// Options of the hidden `swarm bench bridge`.
#[derive(Debug, Clone, Args)]
pub struct BridgeArgs {
    /// iceoryx2 domain of this host.
    #[arg(long)]
    pub domain: String,
    /// Message size in bytes.
    #[arg(long)]
    pub payload: u32,
    /// Which host.
    #[arg(long)]
    pub side: BridgeSide,
    /// zenoh port on 127.0.0.1 (A listens, B connects).
    #[arg(long)]
    pub port: u16,
    /// Give up after this long without a message (ms).
    #[arg(long, default_value_t = 60_000)]
    pub idle_timeout_ms: u64,
}

/// `swarm bench bridge`.
pub fn bridge(args: &BridgeArgs) -> Result<(), BenchError> {
    nix::sys::prctl::set_pdeathsig(nix::sys::signal::Signal::SIGKILL)
        .map_err(|e| BenchError::Protocol(format!("prctl(PR_SET_PDEATHSIG): {e}")))?;
    with_payload!(args.payload, run(args))
}

fn run<P: BenchPayload>(args: &BridgeArgs) -> Result<(), BenchError> {
    let n = P::SIZE;
    let (side, origin, out, out_wake, inb, inb_wake) = match args.side {
        BridgeSide::A => (
            Side::Initiator,
            "bridge-a",
            BenchTopic::Ping(n),
            BenchTopic::PingWake(n),
            BenchTopic::Pong(n),
            BenchTopic::PongWake(n),
        ),
        BridgeSide::B => (
            Side::Echoer,
            "bridge-b",
            BenchTopic::Pong(n),
            BenchTopic::PongWake(n),
            BenchTopic::Ping(n),
            BenchTopic::PingWake(n),
        ),
    };
    let config = BusConfig::new(args.domain.clone(), "bench", 1);
    let bus = ThreadSafeBus::open_thread_safe(&config, "bench-bridge")?;
    let session = runtime_session(side, args.port)?;
    let publisher = session
        .declare_publisher(out.path("bench"))
        .express(true)
        .wait()
        .map_err(|e| BenchError::Zenoh(format!("declare publisher: {e}")))?;

    // Inbound: straight from zenoh's receive thread into iceoryx2. A failure
    // there ends the run (the outbound loop sees the flag).
    let inbound_publisher = bus.publisher::<P>(&inb)?;
    let notifier = bus.notifier(&inb_wake)?;
    let failure = Arc::new(Mutex::new(None::<String>));
    let failed = failure.clone();
    let subscriber = session
        .declare_subscriber(inb.path("bench"))
        .callback(move |s: Sample| {
            let bytes = s.payload().to_bytes();
            let forwarded = (|| -> Result<(), String> {
                let (from, payload) = unframe(&bytes).map_err(|e| e.to_string())?;
                if from == origin || payload.len() != n as usize {
                    return Ok(());
                }
                let header = BenchHeader::from_bytes(payload).ok_or("short header")?;
                inbound_publisher
                    .publish_in_place(|m| {
                        *m.header_mut() = header;
                        m.data_mut().copy_from_slice(&payload[HEADER_BYTES..]);
                    })
                    .map_err(|e| e.to_string())?;
                notifier.notify().map_err(|e| e.to_string())?;
                // As `swarm bridge` does: let the woken consumer run now.
                std::thread::yield_now();
                Ok(())
            })();
            if let Err(e) = forwarded {
                failed.lock().unwrap_or_else(|p| p.into_inner()).get_or_insert(e);
            }
        })
        .wait()
        .map_err(|e| BenchError::Zenoh(format!("declare subscriber: {e}")))?;

    // Outbound: sleep on the sender's event, drain, put.
    let sub = bus.subscriber::<P>(&out)?;
    let wake = bus.listener(&out_wake)?;
    // Tell the spawner we listen: bridge B is started only then, because a
    // peer whose first connect is refused was not seen to retry here.
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        writeln!(out, "ready")?;
        out.flush()?;
    }
    let idle = Duration::from_millis(args.idle_timeout_ms);
    let mut last = Instant::now();
    let mut buf = Vec::with_capacity(n as usize + 64);
    let result = loop {
        match wake.wait(Duration::from_millis(100)) {
            Err(BusError::Terminated) => break Ok(()),
            Err(e) => break Err(e.into()),
            Ok(_) => {}
        }
        let mut failed = None;
        // A wake-up does not promise a sample, nor only one: drain.
        let got = sub.drain(|m| {
            buf.clear();
            frame_head(origin, &mut buf);
            buf.extend_from_slice(&m.header().to_bytes());
            buf.extend_from_slice(m.data());
            if let Err(e) = publisher.put(buf.as_slice()).wait() {
                failed = Some(e.to_string());
            }
        })?;
        if let Some(e) = failed {
            break Err(BenchError::Zenoh(format!("put: {e}")));
        }
        if let Some(e) = failure.lock().unwrap_or_else(|p| p.into_inner()).take() {
            break Err(BenchError::Protocol(format!("bench bridge inbound: {e}")));
        }
        if got > 0 {
            // As `swarm bridge` does: let zenoh's just-woken send task run.
            std::thread::yield_now();
            last = Instant::now();
        } else if last.elapsed() > idle {
            break Err(BenchError::Protocol(format!("bench bridge: no message within {idle:?}")));
        }
    };
    drop(subscriber);
    let _ = session.close().wait();
    result
}

/// Keeps zenoh's start-up warnings (gossip off, first connect refused) out
/// of a child's stderr unless the user chose a log filter.
pub fn quiet_zenoh(cmd: &mut Command) {
    if std::env::var_os("RUST_LOG").is_none() {
        cmd.env("RUST_LOG", "warn,zenoh=error");
    }
}

/// A running bench bridge; stopped by SIGTERM (by pid), killed on drop.
pub struct BridgeProcess {
    child: Child,
    done: bool,
}

impl BridgeProcess {
    /// Starts the bridge of `domain` for `side` (the initiator's listens on
    /// `port`, the echoer's connects to it) and waits (bounded) until it
    /// says it is ready.
    pub fn spawn(domain: &str, payload: u32, side: Side, port: u16) -> Result<Self, BenchError> {
        let side = match side {
            Side::Initiator => "a",
            Side::Echoer => "b",
        };
        let mut cmd = Command::new(std::env::current_exe()?);
        cmd.args(["bench", "bridge", "--domain", domain, "--side", side])
            .arg("--payload")
            .arg(payload.to_string())
            .arg("--port")
            .arg(port.to_string())
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit());
        quiet_zenoh(&mut cmd);
        let mut child = cmd.spawn()?;
        let stdout = child.stdout.take().expect("piped");
        let mut me = Self { child, done: false };
        let (tx, rx) = mpsc::channel();
        // A reader thread, so the wait is bounded; it ends at the child's EOF.
        std::thread::spawn(move || {
            use std::io::BufRead;
            let mut lines = std::io::BufReader::new(stdout).lines();
            let _ = tx.send(lines.next().and_then(Result::ok));
            for _ in lines {}
        });
        match rx.recv_timeout(Duration::from_secs(20)) {
            Ok(Some(l)) if l == "ready" => Ok(me),
            _ => {
                let status = me.child.try_wait()?;
                Err(BenchError::Protocol(format!(
                    "a bench bridge did not get ready within 20 s (exit: {status:?})"
                )))
            }
        }
    }

    /// SIGTERM, then waits (bounded) for a clean exit, so its iceoryx2
    /// nodes are removed by the bridge itself.
    pub fn stop(&mut self) -> Result<(), BenchError> {
        let pid = nix::unistd::Pid::from_raw(self.child.id() as i32);
        let _ = nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM);
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(5) {
            if let Some(status) = self.child.try_wait()? {
                self.done = true;
                return if status.success() {
                    Ok(())
                } else {
                    Err(BenchError::Protocol(format!("a bench bridge exited with {status}")))
                };
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        Err(BenchError::Protocol("a bench bridge did not exit within 5 s of SIGTERM".into()))
    }
}

impl Drop for BridgeProcess {
    fn drop(&mut self) {
        if !self.done && self.child.try_wait().ok().flatten().is_none() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}
