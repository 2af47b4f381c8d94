//! The `local-predictive` path of `swarm bench latency --paced MS --wake
//! predictive`: the runtime bus with a receiver that predicts the next ping
//! ([`swarm_runtime::wake::Predictor`]), sleeps on the event until shortly
//! before it, then spins until it comes or its window passes (then the
//! event again); beside it, in the same interleaved rounds, the runtime's
//! event path, raw iceoryx2 event and raw iceoryx2 spin.
//!
//! What it guarantees:
//!
//! * **One set of services, four ways to wait.** The four variants are
//!   views of two links, the runtime's (with events) and the raw one (with
//!   events): predictive and event share the runtime's ports, raw event and
//!   raw spin the raw ones (raw spin sends without notifying and polls
//!   without sleeping). Only one variant is measured at a time, so no
//!   queue holds another variant's messages.
//! * **The echoer predicts from the send stamps** of the paced pings
//!   (`sent_ns`, the initiator's wall clock, which is this host's), never
//!   from control messages; the initiator's side of the predictive view
//!   waits on the event (its pongs come at once).
//! * **Measured, not assumed.** The window is the predictor's (the spread
//!   of its last errors plus margins, at most 1.5 % of the period); how
//!   early to wake is the measured lateness of this process's precise
//!   sleeps ([`Lateness`]), with the timer slack set to 1 ns in the echoer. Each pong
//!   says whether its ping was a hit and the window it was expected in
//!   ([`WakeMark`]), so the report counts over exactly the measured pings.

use std::cell::{Cell, RefCell};
use std::rc::Rc;
use std::time::{Duration, Instant};

use swarm_runtime::bus::tighten_timer_slack;
use swarm_runtime::clock::now_ns;
use swarm_runtime::wake::{Lateness, Predictor, Window};

use crate::error::BenchError;
use crate::link::{Link, Side};
use crate::local::{Endpoints, RuntimeLink, runtime_link};
use crate::payload::{BenchHeader, BenchPayload, FLAG_PING, WakeMark};
use crate::raw::RawLink;

/// The variants of `local-predictive`, in measuring order.
pub const VARIANTS: [&str; 4] =
    ["runtime predictive", "runtime event", "raw iceoryx2 event", "raw iceoryx2 spin"];

/// Polls between two clock reads while spinning.
const SPIN_CLOCK_EVERY: u32 = 16;

/// The four links of `local-predictive` on `side` (see the module docs).
pub fn predictive<P: BenchPayload>(
    ends: &Endpoints,
    side: Side,
) -> Result<Vec<Box<dyn Link>>, BenchError> {
    let runtime = Rc::new(runtime_link::<P>(ends, side, true)?);
    let raw = Rc::new(RawLink::<P>::open(&ends.raw, side, true)?);
    let waiter = match side {
        Side::Echoer => {
            tighten_timer_slack().map_err(|e| {
                BenchError::Protocol(format!("cannot set the timer slack (prctl): {e}"))
            })?;
            Some(RefCell::new(Waiter::default()))
        }
        Side::Initiator => None,
    };
    Ok(vec![
        Box::new(Predictive { link: Rc::clone(&runtime), waiter, mark: Cell::new(0) }),
        Box::new(Shared(runtime)),
        Box::new(Shared(Rc::clone(&raw))),
        Box::new(RawSpin(raw)),
    ])
}

/// A link used by two views.
struct Shared<L: Link>(Rc<L>);

impl<L: Link> Link for Shared<L> {
    fn send(&self, header: BenchHeader) -> Result<(), BenchError> {
        self.0.send(header)
    }

    fn recv(&self, deadline: Instant) -> Result<Option<BenchHeader>, BenchError> {
        self.0.recv(deadline)
    }
}

/// The raw link as a spinning one: no notification, no sleep.
struct RawSpin<P: BenchPayload>(Rc<RawLink<P>>);

impl<P: BenchPayload> Link for RawSpin<P> {
    fn send(&self, header: BenchHeader) -> Result<(), BenchError> {
        self.0.send_with(header, false)
    }

    fn recv(&self, deadline: Instant) -> Result<Option<BenchHeader>, BenchError> {
        self.0.recv_with(deadline, false)
    }
}

/// What the echoer's predictive view knows between pings.
#[derive(Default)]
struct Waiter {
    predictor: Predictor,
    /// Lateness of the precise sleeps.
    late: Lateness,
}

impl Waiter {
    /// How early to wake for a window (ns): the measured lateness.
    fn lead_ns(&self) -> u64 {
        self.late.lead_ns(&self.predictor)
    }
}

/// The runtime link, received predictively on the echoer's side.
struct Predictive<P: BenchPayload> {
    link: Rc<RuntimeLink<P>>,
    /// `None` on the initiator's side: it waits on the event.
    waiter: Option<RefCell<Waiter>>,
    /// The [`WakeMark`] bits of the last message received.
    mark: Cell<u64>,
}

/// How one wait of the predictive view ended.
enum Waited {
    /// A message (taken while spinning in `window` when `hit`).
    Got(BenchHeader, bool),
    /// Nothing yet: look again.
    Again,
    /// The deadline passed.
    Timeout,
}

impl<P: BenchPayload> Link for Predictive<P> {
    fn send(&self, header: BenchHeader) -> Result<(), BenchError> {
        self.link.send(header)
    }

    fn recv(&self, deadline: Instant) -> Result<Option<BenchHeader>, BenchError> {
        let Some(waiter) = &self.waiter else { return self.link.recv(deadline) };
        let mut waiter = waiter.borrow_mut();
        loop {
            let window = waiter.predictor.next_window(now_ns());
            match self.wait_once(&mut waiter, window, deadline)? {
                Waited::Got(h, hit) => {
                    if h.flags == FLAG_PING && h.sent_ns != 0 {
                        waiter.predictor.observe(h.sent_ns);
                    }
                    let window_us = window.map(|w| w.width_ns().div_ceil(1000) as u32);
                    self.mark.set(WakeMark { hit, window_us }.bits());
                    return Ok(Some(h));
                }
                Waited::Again => {}
                Waited::Timeout => return Ok(None),
            }
        }
    }

    fn wake_mark(&self) -> u64 {
        self.mark.get()
    }
}

impl<P: BenchPayload> Predictive<P> {
    /// One step: take a queued message; else sleep on the event until the
    /// window opens (less the lead), spin in it, or, without a window,
    /// sleep on the event until `deadline`.
    fn wait_once(
        &self,
        waiter: &mut Waiter,
        window: Option<Window>,
        deadline: Instant,
    ) -> Result<Waited, BenchError> {
        if let Some(h) = self.try_recv()? {
            return Ok(Waited::Got(h, false));
        }
        let now = Instant::now();
        if now >= deadline {
            return Ok(Waited::Timeout);
        }
        let left = deadline - now;
        let Some((_, listener)) = &self.link.wake else {
            return Err(BenchError::Protocol("the predictive link has no event".into()));
        };
        let Some(w) = window else {
            listener.wait(left)?;
            return Ok(Waited::Again);
        };
        let (wall, wake_at) = (now_ns(), w.open_ns.saturating_sub(waiter.lead_ns()));
        if wall < wake_at {
            let nap = Duration::from_nanos(wake_at - wall);
            let woken = listener.wait_ids_precise(nap.min(left), |_| {})?;
            if !woken && nap <= left {
                waiter.late.woke(wake_at, now_ns());
            }
            return Ok(Waited::Again);
        }
        Ok(match self.spin_until(w.close_ns, deadline)? {
            Some(h) => Waited::Got(h, true),
            None => Waited::Again,
        })
    }

    /// Polls until a message comes, wall `close_ns` or `deadline` passes.
    fn spin_until(
        &self,
        close_ns: u64,
        deadline: Instant,
    ) -> Result<Option<BenchHeader>, BenchError> {
        let mut polls = 0u32;
        loop {
            if let Some(h) = self.try_recv()? {
                return Ok(Some(h));
            }
            std::hint::spin_loop();
            polls = polls.wrapping_add(1);
            if polls.is_multiple_of(SPIN_CLOCK_EVERY)
                && (now_ns() >= close_ns || Instant::now() >= deadline)
            {
                return Ok(None);
            }
        }
    }

    fn try_recv(&self) -> Result<Option<BenchHeader>, BenchError> {
        Ok(self.link.rx.try_recv_with(|m| *m.header())?)
    }
}
