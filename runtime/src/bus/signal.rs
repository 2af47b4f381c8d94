//! Termination signals: SIGINT/SIGTERM, caught by the iceoryx2 node and
//! latched for the whole process.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::prelude::*;

/// Longest single block inside [`Bus::wait`](super::Bus::wait) and
/// [`Listener::wait`](super::Listener::wait), so a termination signal is
/// noticed within this time even when the kernel delivers it to another
/// thread (whose wake-up does not end our sleep).
pub(super) const SIGNAL_POLL: Duration = Duration::from_millis(100);

/// Set once any bus of this process has seen SIGINT/SIGTERM. Signals are
/// per process, and iceoryx2 resets its flag when read, so keep our own.
pub(super) static TERMINATED: AtomicBool = AtomicBool::new(false);

/// Checks for (and latches) a termination signal via the node.
pub(super) fn poll_termination<S: Service>(node: &Node<S>) -> bool {
    if TERMINATED.load(Ordering::Relaxed) {
        return true;
    }
    // A zero sleep only runs iceoryx2's signal check (which also installs
    // its handlers on first use).
    if let Err(NodeWaitFailure::TerminationRequest) = node.wait(Duration::ZERO) {
        TERMINATED.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

extern "C" fn latch(_: nix::libc::c_int) {
    // Async-signal-safe: one atomic store.
    TERMINATED.store(true, Ordering::Relaxed);
}

/// Latches SIGINT and SIGTERM into this process's termination flag from
/// now on, until a bus node takes the signals over (iceoryx2 installs its
/// handler when [`Bus::open`](super::Bus::open) looks at them first). Call
/// it first thing in a process that must not die by a signal's default
/// action while it starts: midway through creating its node (which leaves
/// a half-made node behind) or while it starts children. A signal latched
/// here is seen by [`termination_requested`], [`Bus::wait`](super::Bus::wait)
/// and [`Bus::terminated`](super::Bus::terminated) exactly as a later one.
pub fn latch_termination_signals() -> std::io::Result<()> {
    use nix::sys::signal::{SaFlags, SigAction, SigHandler, SigSet, Signal, sigaction};
    let action = SigAction::new(SigHandler::Handler(latch), SaFlags::SA_RESTART, SigSet::empty());
    for signal in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores to an atomic, which is
        // async-signal-safe; it replaces the default action, which must
        // not run here, or iceoryx2's handler, which sets the same latch
        // through `poll_termination`.
        #[allow(unsafe_code)]
        unsafe { sigaction(signal, &action) }.map_err(std::io::Error::from)?;
    }
    Ok(())
}

/// Whether SIGINT or SIGTERM arrived, as far as this process has seen
/// (latched by [`latch_termination_signals`] or a bus); needs no bus.
pub fn termination_requested() -> bool {
    TERMINATED.load(Ordering::Relaxed)
}
