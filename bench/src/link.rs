//! The link abstraction every transport path of the benchmarks implements:
//! one end of a ping-pong exchange ([`Link`]), which end a process is
//! ([`Side`]), and the one receive loop the iceoryx2 links share.
//!
//! What it guarantees: every path is measured through the same two calls
//! (`send` a header, `recv` until a deadline), and the runtime's and the raw
//! iceoryx2 links wait with the same loop ([`poll_until`]), so their ratio
//! measures the transports, not two ways of waiting.

use std::time::{Duration, Instant};

use crate::choice::Choice;
use crate::error::BenchError;
use crate::payload::BenchHeader;

/// One end of a path: sends on its outgoing topic and waits on its
/// incoming one (by spinning or sleeping, as the path says).
pub trait Link {
    /// Sends one message carrying `header`, built in place.
    fn send(&self, header: BenchHeader) -> Result<(), BenchError>;
    /// The header of the next message, or `None` once `deadline` passed.
    fn recv(&self, deadline: Instant) -> Result<Option<BenchHeader>, BenchError>;
    /// How the last message was waited for, as the echo's flag bits
    /// ([`crate::payload::WakeMark`]); 0 for every link but the
    /// predictive one.
    fn wake_mark(&self) -> u64 {
        0
    }
}

/// Which end a process is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Side {
    /// Sends pings, measures.
    Initiator,
    /// Echoes every ping as a pong.
    Echoer,
}

impl Side {
    /// (outgoing, incoming) of this side: the initiator sends on `ping` and
    /// receives on `pong`, the echoer the other way round.
    pub fn route<T>(self, ping: T, pong: T) -> (T, T) {
        match self {
            Side::Initiator => (ping, pong),
            Side::Echoer => (pong, ping),
        }
    }

    /// The value of this side: `initiator` or `echoer`.
    pub fn of<T>(self, initiator: T, echoer: T) -> T {
        match self {
            Side::Initiator => initiator,
            Side::Echoer => echoer,
        }
    }
}

/// On the command line (`swarm bench bridge --side`) a side is named by its
/// host: `a`, the initiator's, `b`, the echoer's.
impl Choice for Side {
    const ALL: &'static [Self] = &[Side::Initiator, Side::Echoer];

    fn name(self) -> &'static str {
        self.of("a", "b")
    }

    fn about(self) -> &'static str {
        self.of(
            "The initiator's host: forwards pings out, pongs in; listens",
            "The echoer's host: forwards pongs out, pings in; connects",
        )
    }
}

/// Polls `try_recv` until it yields a header or `deadline` passes. Without
/// `wait` it spins (reading the clock only every 1,024 polls: on every spin
/// it would double the cost of one); with `wait` it sleeps on it for at
/// most the time left between polls (a wake-up does not promise a sample,
/// so the loop drains). Inlined: each link's loop compiles to its own code.
#[inline(always)]
pub fn poll_until(
    deadline: Instant,
    mut try_recv: impl FnMut() -> Result<Option<BenchHeader>, BenchError>,
    wait: Option<impl Fn(Duration) -> Result<(), BenchError>>,
) -> Result<Option<BenchHeader>, BenchError> {
    let mut spins = 0u32;
    loop {
        if let Some(h) = try_recv()? {
            return Ok(Some(h));
        }
        match &wait {
            None => {
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(1024) && Instant::now() >= deadline {
                    return Ok(None);
                }
            }
            Some(wait) => {
                let now = Instant::now();
                if now >= deadline {
                    return Ok(None);
                }
                wait(deadline - now)?;
            }
        }
    }
}
