//! Event ports: a [`Notifier`] wakes the [`Listener`]s of an event topic;
//! a wake-up carries no data.

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use iceoryx2::port::listener::ListenerWaitError;
use iceoryx2::prelude::*;

use super::config::Ipc;
use super::endpoint::Endpoint;
use super::error::BusError;
use super::signal::{SIGNAL_POLL, TERMINATED, poll_termination};

/// [`Listener::wait`] asks the node about signals at least this often
/// while events keep arriving.
const SIGNAL_RECHECK: Duration = Duration::from_millis(10);

/// The event service a port belongs to.
pub(super) type EventService<S> = iceoryx2::service::port_factory::event::PortFactory<S>;

/// Wakes the listeners of one event topic. Not `Send`.
pub struct Notifier<S: Service = Ipc>(
    pub(super) Endpoint<iceoryx2::port::notifier::Notifier<S>, EventService<S>>,
);

impl<S: Service> fmt::Debug for Notifier<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.debug_struct(f, "Notifier").finish_non_exhaustive()
    }
}

impl<S: Service> Notifier<S> {
    /// Wakes every listener of the topic (a listener that is not waiting
    /// finds the event at its next wait).
    pub fn notify(&self) -> Result<(), BusError> {
        self.0.port.notify().map(|_| ()).map_err(|e| self.0.id.error("notify", e))
    }

    /// Wakes every listener with event id `id` (at most the topic's
    /// `max_event_id`), so a listener learns who woke it (see
    /// [`Listener::wait_ids`]).
    pub fn notify_id(&self, id: usize) -> Result<(), BusError> {
        self.0
            .port
            .notify_with_custom_event_id(EventId::new(id))
            .map(|_| ())
            .map_err(|e| self.0.id.error("notify", e))
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        self.0.topic()
    }
}

/// Sets this thread's timer slack to 1 ns, so a timed sleep
/// ([`Listener::wait_ids_precise`], `std::thread::sleep`) ends within
/// microseconds of its deadline instead of up to 50 µs after it (the
/// default slack). A thread that spins at a predicted instant sets it; an
/// ordinary waiter should not (the slack lets the kernel batch wake-ups).
pub fn tighten_timer_slack() -> std::io::Result<()> {
    nix::sys::prctl::set_timerslack(1).map_err(std::io::Error::from)
}

/// Sleeps until one event topic is notified. Not `Send`.
pub struct Listener<S: Service = Ipc> {
    endpoint: Endpoint<iceoryx2::port::listener::Listener<S>, EventService<S>>,
    node: Arc<Node<S>>,
    /// When [`Listener::wait`] last asked the node about signals.
    last_signal_poll: std::cell::Cell<Instant>,
}

impl<S: Service> fmt::Debug for Listener<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.endpoint.debug_struct(f, "Listener").finish_non_exhaustive()
    }
}

impl<S: Service> Listener<S> {
    pub(super) fn new(
        endpoint: Endpoint<iceoryx2::port::listener::Listener<S>, EventService<S>>,
        node: Arc<Node<S>>,
    ) -> Self {
        let last_signal_poll = std::cell::Cell::new(Instant::now());
        Self { endpoint, node, last_signal_poll }
    }

    /// Blocks until a notification arrives (`Ok(true)`) or `timeout`
    /// passes (`Ok(false)`), then drains every pending notification.
    /// Returns [`BusError::Terminated`] within ~100 ms of SIGINT/SIGTERM.
    ///
    /// iceoryx2 blocks forever for a timeout under 1 µs and rounds to the
    /// kernel tick (4 ms here); this wait never blocks for a zero or tiny
    /// timeout, and blocks in slices of at most 100 ms to notice signals.
    pub fn wait(&self, timeout: Duration) -> Result<bool, BusError> {
        self.wait_ids(timeout, |_| {})
    }

    /// [`Listener::wait`], handing every event id that was notified (once
    /// each, however often) to `woken`.
    pub fn wait_ids(
        &self,
        timeout: Duration,
        mut woken: impl FnMut(usize),
    ) -> Result<bool, BusError> {
        self.wait_loop(timeout, Duration::from_micros(1), &mut woken, |slice, woken| {
            // Whole microseconds, rounded up: the socket timeout has µs
            // resolution and 0 would mean "forever".
            let slice = Duration::from_micros(slice.as_nanos().div_ceil(1000) as u64);
            match self.endpoint.port.timed_wait(|a| woken(a.id.as_value()), slice) {
                Ok(n) => Ok(n > 0),
                // EINTR (perhaps the signal): the loop asks the node.
                Err(ListenerWaitError::InterruptSignal) => Ok(false),
                Err(e) => Err(self.endpoint.id.error("wait for event", e)),
            }
        })
    }

    /// The loop of the waits: `block` sleeps for at most a slice (up to
    /// [`SIGNAL_POLL`]) and says whether an event came; under `shortest`
    /// left it only drains. A wait that ended without an event asks the
    /// node about signals at once.
    fn wait_loop<F: FnMut(usize)>(
        &self,
        timeout: Duration,
        shortest: Duration,
        woken: &mut F,
        mut block: impl FnMut(Duration, &mut F) -> Result<bool, BusError>,
    ) -> Result<bool, BusError> {
        // One clock read per pass: on a fast event loop each costs ~40 ns.
        let mut now = Instant::now();
        let deadline = now + timeout;
        let mut woken_without_event = false;
        loop {
            if self.terminated(woken_without_event, now) {
                return Err(BusError::Terminated);
            }
            let remaining = deadline.saturating_duration_since(now);
            if remaining < shortest {
                return self.try_wait_ids(&mut *woken);
            }
            if block(remaining.min(SIGNAL_POLL), woken)? {
                return Ok(true);
            }
            woken_without_event = true;
            now = Instant::now();
        }
    }

    /// Whether a termination signal arrived. Asking the node costs a
    /// syscall (iceoryx2 checks its flag around a `nanosleep(0)`), ~0.3 µs
    /// on every wake-up of a fast event loop; so ask it only after a wait
    /// ended without an event, or when [`SIGNAL_RECHECK`] has passed since
    /// the last time (a stream of events must not hide a signal). The
    /// latched flag is read every time.
    fn terminated(&self, force: bool, now: Instant) -> bool {
        if TERMINATED.load(Ordering::Relaxed) {
            return true;
        }
        if !force && now.saturating_duration_since(self.last_signal_poll.get()) < SIGNAL_RECHECK {
            return false;
        }
        self.last_signal_poll.set(now);
        poll_termination(&self.node)
    }

    /// Drains pending notifications without blocking; `true` if any.
    pub fn try_wait(&self) -> Result<bool, BusError> {
        self.try_wait_ids(|_| {})
    }

    /// [`Listener::try_wait`], handing every event id notified to `woken`.
    pub fn try_wait_ids(&self, mut woken: impl FnMut(usize)) -> Result<bool, BusError> {
        match self.endpoint.port.try_wait(|a| woken(a.id.as_value())) {
            Ok(n) => Ok(n > 0),
            Err(ListenerWaitError::InterruptSignal) => Ok(false),
            Err(e) => Err(self.endpoint.id.error("wait for event", e)),
        }
    }

    /// The topic's service name.
    pub fn topic(&self) -> &str {
        self.endpoint.topic()
    }
}

/// The precise wait needs the socket of the inter-process event.
impl Listener<Ipc> {
    /// [`Listener::wait_ids`] to the microsecond: blocks in `ppoll(2)` on
    /// the listener's socket, whose timeout is a high-resolution timer
    /// (within the thread's timer slack, see [`tighten_timer_slack`]),
    /// where iceoryx2's own timed wait rounds up to the kernel tick (4 ms
    /// here). Returns `Ok(true)` with the ids handed to `woken`, or
    /// `Ok(false)` when `timeout` passed; notices SIGINT/SIGTERM as
    /// [`Listener::wait_ids`] does.
    pub fn wait_ids_precise(
        &self,
        timeout: Duration,
        mut woken: impl FnMut(usize),
    ) -> Result<bool, BusError> {
        self.wait_loop(timeout, Duration::from_nanos(1), &mut woken, |slice, woken| {
            Ok(self.poll_readable(slice) && self.try_wait_ids(woken)?)
        })
    }

    /// Whether the listener's socket became readable within `timeout`
    /// (`false` on a timeout or an interrupted wait).
    fn poll_readable(&self, timeout: Duration) -> bool {
        use nix::libc;
        // SAFETY: the descriptor is the listener's own socket, open for as
        // long as `self`; `native_handle` only reads it.
        #[allow(unsafe_code)]
        let fd = unsafe { self.endpoint.port.file_descriptor().native_handle() };
        let mut pfd = libc::pollfd { fd, events: libc::POLLIN, revents: 0 };
        let ts = libc::timespec {
            tv_sec: timeout.as_secs() as libc::time_t,
            tv_nsec: libc::c_long::from(timeout.subsec_nanos() as i32),
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        #[allow(unsafe_code)]
        let ready = unsafe { libc::ppoll(&mut pfd, 1, &ts, std::ptr::null()) };
        ready > 0 && pfd.revents & libc::POLLIN != 0
    }
}
