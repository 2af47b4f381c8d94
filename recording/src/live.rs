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
//! - dropping it stops the server: it closes the listener, asks every
//!   client to close and waits up to [`STOP_GRACE`] for the connections to
//!   end, then aborts those left (a client that never finishes its
//!   handshake cannot hold the process). The connection tasks run on the
//!   SDK's tokio runtime, which the SDK starts once per process and keeps
//!   for the process's life; no thread of ours is left behind.
//!
//! A client that falls behind loses the oldest messages beyond the SDK's
//! per-client backlog; the run never waits for a viewer. The server is
//! driven from synchronous code: starting and dropping it block on the
//! SDK's runtime, so neither may happen inside an async task.

use std::net::SocketAddrV4;
use std::pin::pin;
use std::sync::Arc;
use std::task::{Context as TaskContext, Poll, Wake, Waker};
use std::thread::Thread;
use std::time::{Duration, Instant};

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
    /// Dropped after the server has stopped (see `Drop`).
    context: Arc<Context>,
    channels: Vec<Arc<RawChannel>>,
}

impl LiveServer {
    /// Starts serving on `addr`, which must pass the network rule.
    pub fn start(addr: SocketAddrV4) -> Result<Self, LiveError> {
        check_unicast(addr).map_err(|reason| LiveError::Address { addr, reason })?;
        let context = Context::new();
        let server = WebSocketServer::new()
            .name(SERVER_NAME)
            .bind(addr.ip().to_string(), addr.port())
            .capabilities([])
            .context(&context)
            .start_blocking()
            .map_err(|source| LiveError::Start { addr, source })?;
        tracing::info!(%addr, "live view listening (Foxglove WebSocket, ws://{addr})");
        Ok(Self { addr, server: Some(server), context, channels: Vec::new() })
    }

    /// The address the server listens on.
    pub fn addr(&self) -> SocketAddrV4 {
        self.addr
    }

    /// Clients connected right now.
    pub fn client_count(&self) -> usize {
        self.server.as_ref().map_or(0, WebSocketServerHandle::client_count)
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
        if let Some(server) = self.server.take() {
            // The SDK's own wait has no bound; past the grace the shutdown
            // handle is dropped, which aborts the connection tasks left.
            let closed = block_on_for(server.stop().wait(), STOP_GRACE).is_some();
            tracing::info!(addr = %self.addr, closed, "live view stopped");
        }
    }
}

/// Polls `future` on this thread for at most `limit`; `None` if it did not
/// finish in time (the future is then dropped).
fn block_on_for<F: Future>(future: F, limit: Duration) -> Option<F::Output> {
    struct Unpark(Thread);
    impl Wake for Unpark {
        fn wake(self: Arc<Self>) {
            self.0.unpark();
        }
    }
    let waker = Waker::from(Arc::new(Unpark(std::thread::current())));
    let mut cx = TaskContext::from_waker(&waker);
    let mut future = pin!(future);
    let deadline = Instant::now() + limit;
    loop {
        if let Poll::Ready(output) = future.as_mut().poll(&mut cx) {
            return Some(output);
        }
        std::thread::park_timeout(deadline.checked_duration_since(Instant::now())?);
    }
}

#[cfg(test)]
mod tests {
    use std::net::{Ipv4Addr, TcpListener, TcpStream};

    use super::*;

    /// A port on 127.0.0.1 that was free a moment ago.
    fn free_port() -> u16 {
        let probe = TcpListener::bind((Ipv4Addr::LOCALHOST, 0)).unwrap();
        probe.local_addr().unwrap().port()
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
        std::thread::sleep(Duration::from_millis(100));
        let stopping = Instant::now();
        drop(live);
        let took = stopping.elapsed();
        assert!(took < STOP_GRACE + Duration::from_secs(1), "{took:?}");
        drop(silent);
        // The SDK closes its listener on its runtime, right after the stop.
        let closing = Instant::now();
        while TcpStream::connect(addr).is_ok() {
            assert!(closing.elapsed() < Duration::from_secs(1), "still listening after drop");
            std::thread::sleep(Duration::from_millis(10));
        }
        // The address is free again.
        drop(LiveServer::start(addr).unwrap());
    }
}
