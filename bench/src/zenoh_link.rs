//! The `zenoh` path of `swarm bench latency`, and the zenoh leg of
//! `bridged`: ping-pong between two processes over zenoh on 127.0.0.1.
//!
//! Two variants, each with its own session and its own port, so the raw
//! one shares no project code:
//!
//! * **runtime** ([`ZenohLink`]): what `swarm bridge` does on the wire —
//!   a session from [`swarm_runtime::remote::open`] (the network rule:
//!   explicit endpoints, multicast scouting and gossip off), an express
//!   publisher, the project's envelope framing (version byte
//!   [`WIRE_VERSION`], postcard origin host, then the payload bytes as they
//!   are: a 1 MiB array is not run through postcard), a subscriber callback
//!   that copies the bytes into a channel, and a receiver that checks
//!   version and origin before it reads the header.
//! * **raw** ([`RawZenohLink`]): a minimal program straight against zenoh
//!   with the same settings (written out here, not taken from the bridge),
//!   the bare payload bytes, zenoh's default FIFO subscriber handler.
//!
//! The runtime has no zenoh layer of its own besides the bridge, so without
//! the framing both variants would be the same code; the ratio therefore
//! measures the envelope, the callback-to-channel hop and the session
//! config. Both variants build the message the same way (header, then the
//! filler zeroed into a reused buffer) and `put` a copy of it.
//!
//! Network rule: the initiator listens on `tcp/127.0.0.1:<port>` (a port
//! the kernel just handed out, see [`free_port`]), the echoer connects to
//! it; nothing else is listened on or connected to.

use std::cell::RefCell;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use swarm_runtime::deployment::{ZenohEndpoints, ZenohMode, check_endpoint};
use swarm_runtime::envelope::WIRE_VERSION;
use swarm_runtime::remote::{DROP_AFTER_US, QUEUE_BATCHES};
use zenoh::Wait;
use zenoh::sample::Sample;

use crate::error::BenchError;
use crate::link::{Link, Side};
use crate::payload::{BenchHeader, BenchPayload, HEADER_BYTES};

/// zenoh transport lease of both variants.
pub const LEASE: Duration = Duration::from_secs(10);
/// How long the echoer retries opening its session.
const OPEN_PATIENCE: Duration = Duration::from_secs(20);

pub(crate) fn zerr(what: &str, e: impl std::fmt::Display) -> BenchError {
    BenchError::Zenoh(format!("{what}: {e}"))
}

/// A TCP port on 127.0.0.1 that was free a moment ago (the kernel picks it;
/// zenoh then listens there). The manifest rule forbids port 0 in
/// endpoints, so the port is chosen before zenoh sees it.
pub fn free_port() -> Result<u16, BenchError> {
    let l = std::net::TcpListener::bind("127.0.0.1:0")?;
    Ok(l.local_addr()?.port())
}

/// `tcp/127.0.0.1:<port>`.
pub fn endpoint(port: u16) -> String {
    format!("tcp/127.0.0.1:{port}")
}

/// The endpoints of one side: the initiator listens, the echoer connects.
pub fn endpoints(side: Side, port: u16) -> ZenohEndpoints {
    let (listen, connect) = side.route(vec![endpoint(port)], vec![]);
    ZenohEndpoints { mode: ZenohMode::Peer, listen, connect }
}

/// The project's session for one side (`swarm_runtime::remote::open`).
pub fn runtime_session(side: Side, port: u16) -> Result<zenoh::Session, BenchError> {
    swarm_runtime::remote::open(&endpoints(side, port), LEASE, OPEN_PATIENCE, &|| false)
        .map_err(|e| zerr("open session", e))
}

/// (tx key, rx key) of `side` under `prefix`.
fn keys(prefix: &str, size: u32, side: Side) -> (String, String) {
    side.route(format!("{prefix}/{size}/ping"), format!("{prefix}/{size}/pong"))
}

/// Host names in the envelope's origin field.
fn origin(side: Side) -> &'static str {
    side.of("bench-a", "bench-b")
}

/// An express publisher on `key` (sends at once instead of batching, as
/// the bridge does).
pub fn express_publisher(
    session: &zenoh::Session,
    key: String,
) -> Result<zenoh::pubsub::Publisher<'static>, BenchError> {
    session.declare_publisher(key).express(true).wait().map_err(|e| zerr("declare publisher", e))
}

/// Appends the envelope head: version byte, then postcard of the origin.
pub fn frame_head(origin: &str, buf: &mut Vec<u8>) {
    buf.push(WIRE_VERSION);
    // A &str into a Vec cannot fail.
    *buf = postcard::to_extend(origin, std::mem::take(buf)).expect("postcard into a Vec");
}

/// Splits an envelope into (origin, payload bytes); an error for another
/// version or a malformed head.
pub fn unframe(bytes: &[u8]) -> Result<(&str, &[u8]), BenchError> {
    let (&version, body) =
        bytes.split_first().ok_or_else(|| BenchError::Protocol("empty envelope".into()))?;
    if version != WIRE_VERSION {
        return Err(BenchError::Protocol(format!(
            "wire version {version}, expected {WIRE_VERSION}"
        )));
    }
    postcard::take_from_bytes::<&str>(body)
        .map_err(|e| BenchError::Protocol(format!("malformed envelope: {e}")))
}

/// Writes the message of `header` (the whole `size` bytes) into `buf` after
/// what is there: the header, then zeroed filler.
pub fn fill(buf: &mut Vec<u8>, header: &BenchHeader, size: u32) {
    let start = buf.len();
    buf.extend_from_slice(&header.to_bytes());
    buf.resize(start + size as usize, 0);
}

/// The sending half of both variants: an express publisher and the reused
/// buffer every message is built in before zenoh gets a copy.
struct Sender {
    publisher: zenoh::pubsub::Publisher<'static>,
    buf: RefCell<Vec<u8>>,
}

impl Sender {
    fn open(session: &zenoh::Session, key: String, capacity: usize) -> Result<Self, BenchError> {
        let publisher = express_publisher(session, key)?;
        Ok(Self { publisher, buf: RefCell::new(Vec::with_capacity(capacity)) })
    }

    /// Builds `head` (the envelope head, or nothing), then the `size`-byte
    /// message of `header`, and puts it.
    #[inline]
    fn put(
        &self,
        head: impl FnOnce(&mut Vec<u8>),
        header: &BenchHeader,
        size: u32,
    ) -> Result<(), BenchError> {
        let mut buf = self.buf.borrow_mut();
        buf.clear();
        head(&mut buf);
        fill(&mut buf, header, size);
        self.publisher.put(buf.as_slice()).wait().map_err(|e| zerr("put", e))
    }
}

/// The runtime variant: the bridge's session, framing and receive path.
pub struct ZenohLink<P: BenchPayload> {
    tx: Sender,
    _subscriber: zenoh::pubsub::Subscriber<()>,
    rx: mpsc::Receiver<Vec<u8>>,
    origin: &'static str,
    _session: zenoh::Session,
    _p: std::marker::PhantomData<P>,
}

impl<P: BenchPayload> ZenohLink<P> {
    /// Opens the runtime variant of `side`; the initiator listens on `port`.
    pub fn open(side: Side, port: u16) -> Result<Self, BenchError> {
        let session = runtime_session(side, port)?;
        let (tx_key, rx_key) = keys("swarm/bench/bench", P::SIZE, side);
        let sender = Sender::open(&session, tx_key, P::SIZE as usize + 64)?;
        let (tx, rx) = mpsc::channel();
        // As the bridge: copy the bytes out of the callback into a channel.
        let subscriber = session
            .declare_subscriber(rx_key)
            .callback(move |s: Sample| {
                let _ = tx.send(s.payload().to_bytes().into_owned());
            })
            .wait()
            .map_err(|e| zerr("declare subscriber", e))?;
        Ok(Self {
            tx: sender,
            _subscriber: subscriber,
            rx,
            origin: origin(side),
            _session: session,
            _p: std::marker::PhantomData,
        })
    }
}

impl<P: BenchPayload> Link for ZenohLink<P> {
    fn send(&self, header: BenchHeader) -> Result<(), BenchError> {
        self.tx.put(|buf| frame_head(self.origin, buf), &header, P::SIZE)
    }

    fn recv(&self, deadline: Instant) -> Result<Option<BenchHeader>, BenchError> {
        loop {
            let now = Instant::now();
            if now >= deadline {
                return Ok(None);
            }
            let bytes = match self.rx.recv_timeout(deadline - now) {
                Ok(b) => b,
                Err(mpsc::RecvTimeoutError::Timeout) => return Ok(None),
                Err(mpsc::RecvTimeoutError::Disconnected) => {
                    return Err(BenchError::Zenoh("the subscriber is gone".into()));
                }
            };
            let (from, payload) = unframe(&bytes)?;
            // Never take back what we sent (the bridge's loop rule).
            if from == self.origin {
                continue;
            }
            if payload.len() != P::SIZE as usize {
                return Err(BenchError::Protocol(format!(
                    "{} bytes, expected {}",
                    payload.len(),
                    P::SIZE
                )));
            }
            return BenchHeader::from_bytes(payload)
                .map(Some)
                .ok_or_else(|| BenchError::Protocol("short header".into()));
        }
    }
}

/// The raw zenoh config of one side of `swarm bench latency`: peer mode,
/// one explicit 127.0.0.1 endpoint ([`raw_session_config`]).
pub fn raw_config(side: Side, port: u16) -> Result<zenoh::Config, BenchError> {
    raw_session_config(&endpoints(side, port), LEASE)
}

/// A raw zenoh config with the settings of
/// `swarm_runtime::remote::session_config`, written out straight as one
/// JSON5 document (a test checks that the two agree): the endpoints' mode,
/// only their explicit endpoints, each checked against the network rule,
/// multicast scouting and gossip off, connect retried, transport lease
/// `lease`, the bridge's send queue.
pub fn raw_session_config(
    endpoints: &ZenohEndpoints,
    lease: Duration,
) -> Result<zenoh::Config, BenchError> {
    let list = |es: &[String]| -> Result<String, BenchError> {
        for e in es {
            check_endpoint(e).map_err(|m| zerr("endpoint", m))?;
        }
        serde_json::to_string(es).map_err(|e| zerr("endpoints", e))
    };
    let mode = match endpoints.mode {
        ZenohMode::Router => "router",
        ZenohMode::Peer => "peer",
        ZenohMode::Client => "client",
    };
    let (listen, connect) = (list(&endpoints.listen)?, list(&endpoints.connect)?);
    let lease_ms = lease.as_millis().max(100);
    let text = format!(
        r#"{{
            mode: "{mode}",
            listen: {{ endpoints: {listen} }},
            connect: {{
                endpoints: {connect},
                exit_on_failure: false,
                timeout_ms: 0,
                retry: {{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 1.5 }},
            }},
            scouting: {{ multicast: {{ enabled: false }}, gossip: {{ enabled: false }} }},
            transport: {{ link: {{ tx: {{
                lease: {lease_ms},
                keep_alive: 4,
                queue: {{
                    size: {{ data: {QUEUE_BATCHES} }},
                    congestion_control: {{ drop: {{ wait_before_drop: {DROP_AFTER_US} }} }},
                }},
            }} }} }},
        }}"#
    );
    zenoh::Config::from_json5(&text).map_err(|e| zerr("raw config", e))
}

/// Opens a raw session, retrying for a while (the other side's listener
/// may not be up yet).
pub fn open_raw_session(config: zenoh::Config) -> Result<zenoh::Session, BenchError> {
    let until = Instant::now() + OPEN_PATIENCE;
    loop {
        match zenoh::open(config.clone()).wait() {
            Ok(s) => return Ok(s),
            Err(_) if Instant::now() < until => std::thread::sleep(Duration::from_millis(100)),
            Err(e) => return Err(zerr("open raw session", e)),
        }
    }
}

/// The raw variant: zenoh alone.
pub struct RawZenohLink<P: BenchPayload> {
    tx: Sender,
    subscriber: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<Sample>>,
    _session: zenoh::Session,
    _p: std::marker::PhantomData<P>,
}

impl<P: BenchPayload> RawZenohLink<P> {
    /// Opens the raw variant of `side`; the initiator listens on `port`.
    pub fn open(side: Side, port: u16) -> Result<Self, BenchError> {
        let session = open_raw_session(raw_config(side, port)?)?;
        let (tx_key, rx_key) = keys("raw/bench", P::SIZE, side);
        let tx = Sender::open(&session, tx_key, P::SIZE as usize)?;
        let subscriber =
            session.declare_subscriber(rx_key).wait().map_err(|e| zerr("declare subscriber", e))?;
        Ok(Self { tx, subscriber, _session: session, _p: std::marker::PhantomData })
    }
}

impl<P: BenchPayload> Link for RawZenohLink<P> {
    fn send(&self, header: BenchHeader) -> Result<(), BenchError> {
        self.tx.put(|_| {}, &header, P::SIZE)
    }

    fn recv(&self, deadline: Instant) -> Result<Option<BenchHeader>, BenchError> {
        match self.subscriber.recv_deadline(deadline) {
            Ok(Some(s)) => {
                let bytes = s.payload().to_bytes();
                if bytes.len() < HEADER_BYTES {
                    return Err(BenchError::Protocol("short header".into()));
                }
                Ok(BenchHeader::from_bytes(&bytes))
            }
            Ok(None) => Ok(None),
            Err(e) => Err(zerr("receive", e)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn framing_round_trips_and_refuses_other_versions() {
        let mut buf = Vec::new();
        frame_head("bench-a", &mut buf);
        fill(&mut buf, &BenchHeader { seq: 9, ..BenchHeader::default() }, 64);
        let (from, payload) = unframe(&buf).unwrap();
        assert_eq!(from, "bench-a");
        assert_eq!(payload.len(), 64);
        assert_eq!(BenchHeader::from_bytes(payload).unwrap().seq, 9);
        buf[0] = WIRE_VERSION.wrapping_add(1);
        assert!(unframe(&buf).is_err());
        assert!(unframe(&[]).is_err());
    }

    #[test]
    fn the_raw_config_has_the_runtime_settings() {
        for mode in [ZenohMode::Router, ZenohMode::Peer, ZenohMode::Client] {
            let e = ZenohEndpoints {
                mode,
                listen: vec![endpoint(17001)],
                connect: vec![endpoint(17002)],
            };
            let raw = raw_session_config(&e, LEASE).unwrap();
            let runtime = swarm_runtime::remote::session_config(&e, LEASE).unwrap();
            for key in [
                "mode",
                "listen/endpoints",
                "connect/endpoints",
                "connect/exit_on_failure",
                "connect/timeout_ms",
                "connect/retry",
                "scouting",
                "transport",
            ] {
                assert_eq!(raw.get_json(key).unwrap(), runtime.get_json(key).unwrap(), "{key}");
            }
        }
    }

    #[test]
    fn configs_obey_the_network_rule() {
        let c = raw_config(Side::Initiator, 17000).unwrap();
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json("listen/endpoints").unwrap(), r#"["tcp/127.0.0.1:17000"]"#);
        let c = raw_config(Side::Echoer, 17000).unwrap();
        assert_eq!(c.get_json("listen/endpoints").unwrap(), "[]");
        assert_eq!(c.get_json("connect/endpoints").unwrap(), r#"["tcp/127.0.0.1:17000"]"#);
    }
}
