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
