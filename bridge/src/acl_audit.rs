//! What zenoh's access control denies, counted and logged.
//!
//! zenoh (1.10) reports a denied message only as a `TRACE` event of its
//! access-control interceptor, and counts it only with its `stats` feature
//! (a second metrics stack this project does not build). [`layer`] is a
//! `tracing` layer that listens to a handful of the interceptor's events
//! and to no other: the denials, and what it needs to tell a denied message
//! from a denial zenoh merely computes. When a peer declares a key, zenoh
//! fills a permission cache for it by deciding all nine kinds of message
//! in a row on one thread ("caching permissions for ..." then one decision
//! each, the last for "Declare Liveliness Subscriber"); those decisions
//! are not messages and are not counted. A message on a cached key is
//! decided by its cached result, one on an undeclared key by a fresh
//! decision outside a fill: those denials are the count.
//!
//! A message the ACL allows through its cache costs nothing more (the
//! callsites of those events stay disabled; the interest is decided once
//! per callsite). Each denial adds one to [`denied`]; the first [`LOGGED`]
//! are logged at `WARN` in full (who, what, which key), then every power of
//! two as a count, so a flood cannot fill the log.
//!
//! The events are found by their lines in the pinned zenoh version; the
//! multi-host test checks that an outsider's denied command is counted and
//! that the deployment's own bridges count nothing, so a zenoh upgrade that
//! moves them fails that test instead of silently counting nothing.
//!
//! ```
//! use tracing_subscriber::layer::SubscriberExt;
//!
//! let subscriber = tracing_subscriber::registry().with(swarm_bridge::acl_audit::layer());
//! tracing::subscriber::with_default(subscriber, || {
//!     tracing::info!("not a denial");
//! });
//! assert_eq!(swarm_bridge::acl_audit::denied(), 0);
//! ```

use std::cell::Cell;
use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Metadata, Subscriber};
use tracing_subscriber::Layer;
use tracing_subscriber::filter::filter_fn;
use tracing_subscriber::layer::Context;

/// The module of zenoh's access-control interceptor (its events' target).
pub const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// The interceptor's events the layer listens to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum AclEvent {
    /// A permission cache is filled for a key (ingress or egress).
    CacheFill,
    /// A fresh decision allowed.
    Allowed,
    /// A fresh decision denied (or failed, which denies).
    Denied,
    /// A message denied by its key's cached result.
    CachedDenial,
}

/// Which of [`AclEvent`] an event of `target` at `level` from `line` is
/// (lines of zenoh 1.10.2's `access_control.rs`).
fn acl_event(target: &str, level: Level, line: Option<u32>) -> Option<AclEvent> {
    if target != ACL_TARGET || level != Level::TRACE {
        return None;
    }
    match line? {
        877 | 926 => Some(AclEvent::CacheFill),
        986 => Some(AclEvent::Allowed),
        997 | 1009 => Some(AclEvent::Denied),
        84 | 393 | 423 => Some(AclEvent::CachedDenial),
        _ => None,
    }
}

/// The kind of message a cache fill decides last.
const LAST_OF_A_FILL: &str = "Declare Liveliness Subscriber";

/// How many denials are logged in full.
pub const LOGGED: u64 = 10;

static DENIED: AtomicU64 = AtomicU64::new(0);

thread_local! {
    /// Whether this thread is filling a permission cache.
    static IN_FILL: Cell<bool> = const { Cell::new(false) };
}

/// Messages zenoh's access control denied in this process so far.
pub fn denied() -> u64 {
    DENIED.load(Ordering::Relaxed)
}

/// The layer that counts and logs denials; add it to the process's subscriber.
pub fn layer<S>() -> impl Layer<S>
where
    S: Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>,
{
    AclDenials.with_filter(filter_fn(|m: &Metadata<'_>| {
        acl_event(m.target(), *m.level(), m.line()).is_some()
    }))
}

struct AclDenials;

impl<S: Subscriber> Layer<S> for AclDenials {
    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let m = event.metadata();
        let Some(kind) = acl_event(m.target(), *m.level(), m.line()) else { return };
        let denial = match kind {
            AclEvent::CacheFill => {
                IN_FILL.set(true);
                return;
            }
            AclEvent::Allowed | AclEvent::Denied if IN_FILL.get() => {
                if message(event).contains(LAST_OF_A_FILL) {
                    IN_FILL.set(false);
                }
                return;
            }
            AclEvent::Allowed => return,
            AclEvent::Denied => event,
            AclEvent::CachedDenial => {
                IN_FILL.set(false);
                event
            }
        };
        let n = DENIED.fetch_add(1, Ordering::Relaxed) + 1;
        if n <= LOGGED {
            tracing::warn!(
                denied = n,
                "zenoh access control denied a message: {}",
                message(denial)
            );
        } else if n.is_power_of_two() {
            tracing::warn!(denied = n, "zenoh access control has denied {n} messages");
        }
    }
}

/// An event's message, as text.
fn message(event: &Event<'_>) -> String {
    let mut text = Message(String::new());
    event.record(&mut text);
    text.0
}

/// Collects the `message` field.
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_interceptors_lines_are_its_events() {
        assert_eq!(acl_event(ACL_TARGET, Level::TRACE, Some(997)), Some(AclEvent::Denied));
        assert_eq!(acl_event(ACL_TARGET, Level::TRACE, Some(393)), Some(AclEvent::CachedDenial));
        assert_eq!(acl_event(ACL_TARGET, Level::TRACE, Some(877)), Some(AclEvent::CacheFill));
        assert_eq!(acl_event(ACL_TARGET, Level::TRACE, Some(990)), None);
        assert_eq!(acl_event(ACL_TARGET, Level::TRACE, None), None);
        assert_eq!(acl_event(ACL_TARGET, Level::DEBUG, Some(997)), None);
        assert_eq!(acl_event("zenoh::net::routing", Level::TRACE, Some(997)), None);
    }
}
