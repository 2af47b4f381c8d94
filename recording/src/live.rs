//! The live view: channels served over the Foxglove WebSocket protocol
//! (subprotocol `foxglove.sdk.v1`) by the Foxglove SDK's server, so the
//! Foxglove app connects to `ws://<addr>` and shows a run as it happens.
//!
//! [`LiveServer`] guarantees:
//! - it listens only on the address it is given, and only on an address
//!   the project's network rule allows
//!   ([`swarm_runtime::deployment::check_unicast`]: an explicit unicast
//!   IPv4 address and port, never a wildcard, broadcast or multicast
//!   address, never port 0);
//! - it is read-only: it advertises no capability, in particular not
//!   `clientPublish`, so the server refuses every channel a client
//!   advertises and nothing reaches a robot through the viewer;
//! - it has its own SDK [`Context`], so nothing else logged through the
//!   SDK in this process reaches its clients;
//! - it runs on its own tokio runtime (one worker thread, `live-<port>`), not on the SDK's
//!   process-wide one, so it ends completely with it;
//! - dropping it stops the server: it asks every client to close, waits up
//!   to [`STOP_GRACE`] for the connections to end, then shuts its runtime
//!   down, which ends every task left (the listener's, a client's that
//!   never finished its handshake) and joins the worker. When the drop
//!   returns the port is closed and every thread of it has ended.
//!
//! A client that falls behind loses the oldest messages beyond the SDK's
//! per-client backlog; the run never waits for a viewer. The server is
//! driven from synchronous code: starting and dropping it block on its
//! runtime, so neither may happen inside an async task.

use std::net::SocketAddrV4;
use std::sync::Arc;
use std::time::Duration;

use foxglove::{
    ChannelBuilder, Context, FoxgloveError, PartialMetadata, RawChannel, Schema, WebSocketServer,
    WebSocketServerHandle,
};
use swarm_runtime::deployment::check_unicast;

use crate::channel::{ChannelId, ChannelSpec, Sink, Stamp};

/// The server's name, shown by the Foxglove app.
const SERVER_NAME: &str = "swarm-hddm";

/// How long stopping waits for the clients' connections to close.
pub const STOP_GRACE: Duration = Duration::from_secs(2);

/// Why the live view failed.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The live view's runtime could not start (no thread for it).
    #[error("cannot start the live view's runtime: {0}")]
    Runtime(std::io::Error),
    /// The address breaks the network rule.
    #[error("live view address {addr}: {reason}")]
    Address {
        /// The address asked for.
        addr: SocketAddrV4,
        /// Which part of the rule it breaks.
        reason: &'static str,
    },
    /// The server could not start (e.g. the port is taken).
    #[error("cannot start the live view on {addr}: {source}")]
    Start {
        /// The address asked for.
        addr: SocketAddrV4,
        /// What the SDK reported.
        source: FoxgloveError,
    },
    /// A channel could not be created.
    #[error("live view channel {topic}: {source}")]
    Channel {
        /// The channel's topic.
        topic: String,
        /// What the SDK reported.
        source: FoxgloveError,
    },
    /// More channels than a [`ChannelId`] counts.
    #[error("live view: more than {} channels", u16::MAX as usize + 1)]
    TooManyChannels,
    /// A write named a channel this server never declared.
    #[error("live view: no channel {0:?}")]
    UnknownChannel(ChannelId),
}

/// A running live view. Declare channels and write messages through its
/// [`Sink`] implementation; messages reach the clients subscribed to
/// their channel, stamped with their log time.
#[derive(Debug)]
pub struct LiveServer {
    addr: SocketAddrV4,
    server: Option<WebSocketServerHandle>,
    /// Runs the server's tasks; `None` once shut down (see `Drop`).
    runtime: Option<tokio::runtime::Runtime>,
    /// Dropped after the server has stopped (see `Drop`).
    context: Arc<Context>,
    channels: Vec<Arc<RawChannel>>,
}

impl LiveServer {
    /// Starts serving on `addr`, which must pass the network rule.
    pub fn start(addr: SocketAddrV4) -> Result<Self, LiveError> {
        check_unicast(addr).map_err(|reason| LiveError::Address { addr, reason })?;
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(1)
            .thread_name(format!("live-{}", addr.port()))
            .enable_all()
            .build()
            .map_err(LiveError::Runtime)?;
        let context = Context::new();
        let server = WebSocketServer::new()
            .name(SERVER_NAME)
            .bind(addr.ip().to_string(), addr.port())
            .capabilities([])
            .context(&context)
            .tokio_runtime(runtime.handle())
            .start_blocking()
            .map_err(|source| LiveError::Start { addr, source })?;
        tracing::info!(%addr, "live view listening (Foxglove WebSocket, ws://{addr})");
        let runtime = Some(runtime);
        Ok(Self { addr, server: Some(server), runtime, context, channels: Vec::new() })
    }

    /// The address the server listens on.
    pub fn addr(&self) -> SocketAddrV4 {
        self.addr
    }
}

impl Sink for LiveServer {
    type Error = LiveError;

    fn add_channel(&mut self, spec: &ChannelSpec) -> Result<ChannelId, LiveError> {
        let id = u16::try_from(self.channels.len()).map_err(|_| LiveError::TooManyChannels)?;
        let schema =
            Schema::new(spec.schema.name.clone(), spec.schema.encoding, spec.schema.data.clone());
        let channel = ChannelBuilder::new(spec.topic.clone())
            .context(&self.context)
            .message_encoding(spec.message_encoding)
            .schema(schema)
            .build_raw()
            .map_err(|source| LiveError::Channel { topic: spec.topic.clone(), source })?;
        self.channels.push(channel);
        Ok(ChannelId(id))
    }

    fn write(&mut self, channel: ChannelId, stamp: Stamp, data: &[u8]) -> Result<(), LiveError> {
        let raw =
            self.channels.get(channel.0 as usize).ok_or(LiveError::UnknownChannel(channel))?;
        raw.log_with_meta(data, PartialMetadata::with_log_time(stamp.log_time_ns));
        Ok(())
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        let (Some(server), Some(runtime)) = (self.server.take(), self.runtime.take()) else {
            return;
        };
        let shutdown = server.stop();
        // The SDK's own wait has no bound: a client that never finishes its
        // handshake would hold it for ever.
        let closed = runtime
            .block_on(async { tokio::time::timeout(STOP_GRACE, shutdown.wait()).await.is_ok() });
        // Ends every task left, the listener's among them, and joins the worker.
        runtime.shutdown_timeout(STOP_GRACE);
        tracing::info!(addr = %self.addr, closed, "live view stopped");
    }
}

#[cfg(test)]
mod tests {
    use std::net::{Ipv4Addr, TcpListener, TcpStream};
    use std::time::Instant;

    use super::*;

    /// A port on 127.0.0.1 that was free a moment ago.
    fn free_port() -> u16 {
        let probe = TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
        probe.local_addr().unwrap().port()
    }

    /// The names of this process's threads.
    fn threads() -> Vec<String> {
        let tasks = std::fs::read_dir("/proc/self/task").unwrap();
        let comm = |t: std::fs::DirEntry| std::fs::read_to_string(t.path().join("comm")).ok();
        tasks.flatten().filter_map(comm).map(|c| c.trim().to_owned()).collect()
    }

    /// Whether a thread named `name` is listed within a second of asking.
    /// Both ways need the wait: a new thread names itself only once it
    /// runs, and the kernel wakes a joiner before it removes the joined
    /// thread's `/proc` entry.
    fn thread_listed_becomes(name: &str, listed: bool) -> bool {
        let until = Instant::now() + Duration::from_secs(1);
        while threads().iter().any(|t| t == name) != listed && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
        threads().iter().any(|t| t == name) == listed
    }

    #[test]
    fn the_network_rule_refuses_wildcards_and_port_zero() {
        for addr in [
            SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, 8765),
            SocketAddrV4::new(Ipv4Addr::BROADCAST, 8765),
            SocketAddrV4::new(Ipv4Addr::new(239, 0, 0, 1), 8765),
            SocketAddrV4::new(Ipv4Addr::LOCALHOST, 0),
        ] {
            let e = LiveServer::start(addr).unwrap_err();
            assert!(matches!(e, LiveError::Address { .. }), "{addr}: {e}");
        }
    }

    #[test]
    fn it_listens_on_its_address_and_stops_when_dropped() {
        let addr = SocketAddrV4::new(Ipv4Addr::LOCALHOST, free_port());
        let mut live = LiveServer::start(addr).unwrap();
        assert_eq!(live.addr(), addr);
        let spec =
            ChannelSpec::bus::<swarm_runtime::msg::RobotState>("swarm/t/robot/1/state".into());
        let id = live.add_channel(&spec).unwrap();
        live.write(id, Stamp::default(), b"{}").unwrap();
        let unknown = live.write(ChannelId(7), Stamp::default(), b"{}").unwrap_err();
        assert!(matches!(unknown, LiveError::UnknownChannel(ChannelId(7))), "{unknown}");
        // A second server on the same address fails to bind, naming it.
        let taken = LiveServer::start(addr).unwrap_err();
        assert!(matches!(taken, LiveError::Start { .. }), "{taken}");
        assert!(taken.to_string().contains(&addr.to_string()), "{taken}");
        // A client that connects and never shakes hands cannot hold the stop.
        let silent = TcpStream::connect(addr).unwrap();
        let worker = format!("live-{}", addr.port());
        assert!(thread_listed_becomes(&worker, true), "no {worker}: {:?}", threads());
        std::thread::sleep(Duration::from_millis(100));
        let stopping = Instant::now();
        drop(live);
        let took = stopping.elapsed();
        assert!(took < STOP_GRACE + Duration::from_secs(1), "{took:?}");
        drop(silent);
        assert!(TcpStream::connect(addr).is_err(), "still listening after drop");
        assert!(thread_listed_becomes(&worker, false), "{worker} left: {:?}", threads());
        // The address is free again.
        drop(LiveServer::start(addr).unwrap());
    }
}
