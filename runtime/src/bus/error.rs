//! Failures of the bus, and how a failed attempt to open a service is
//! judged: retried (a peer is creating or removing it) or given up with an
//! error that says what to do about it.

use std::fmt;
use std::time::Duration;

use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::NotifierCreateError;
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::service::builder::event::{EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::{ServiceCreateError, ServiceOpenError};

use super::fd::fd_hint;

/// A termination signal (SIGINT or SIGTERM) arrived; shut down.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("a termination signal (SIGINT or SIGTERM) arrived")]
pub struct Terminated;

/// Failures of the bus. Each message says what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The domain name is not usable as a file prefix.
    #[error(
        "invalid bus domain {domain:?}: use 1-32 characters from A-Z a-z 0-9 _ - (e.g. the deployment name)"
    )]
    InvalidDomain {
        /// The rejected domain.
        domain: String,
    },
    /// A node or topic name iceoryx2 does not accept.
    #[error("invalid {what} {name:?}: {reason}")]
    InvalidName {
        /// "node name" or "topic".
        what: &'static str,
        /// The rejected name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error(
        "cannot start the bus in domain {domain:?}: {detail}; check that /dev/shm and /tmp/iceoryx2 are writable, and run `swarm clean --domain {domain}` if a crashed run left files behind"
    )]
    NodeCreation {
        /// The domain.
        domain: String,
        /// iceoryx2's error.
        detail: String,
    },
    /// The service exists with settings this process cannot accept.
    #[error(
        "service {topic:?} exists with different settings ({detail}): another deployment of an incompatible build, or one with a larger robot count, uses domain {domain:?}; stop it, give every process the same robot count, or run `swarm clean --domain {domain}`"
    )]
    IncompatibleService {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// iceoryx2's reason.
        detail: String,
    },
    /// The service carries another message type (or version).
    #[error(
        "service {topic:?} does not carry {kind} as this build defines it (different type, version or layout): a process of another build uses domain {domain:?}; rebuild and restart every process, or run `swarm clean --domain {domain}`"
    )]
    IncompatibleType {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// Message kind this process asked for.
        kind: &'static str,
    },
    /// The service admits no more processes, publishers or subscribers.
    #[error(
        "{what} limit of service {topic:?} reached: the deployment has more processes than its robot count allows, two processes share one robot id, or a crashed run holds the slots; give every process the same robot count, or stop everything and run `swarm clean --domain {domain}`"
    )]
    LimitReached {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// "process", "publisher", "subscriber", "notifier" or "listener".
        what: &'static str,
    },
    /// The service exists with another publisher limit than this build
    /// gives it: iceoryx2 would accept a looser one, which lets a process
    /// outside the deployment write on it (a second command writer).
    #[error(
        "service {topic:?} of domain {domain:?} admits {found} publishers, not {expected}: another build or a process outside the deployment made it; stop everything and run `swarm clean --domain {domain}`"
    )]
    LooseService {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// The limit this build gives the topic.
        expected: usize,
        /// The limit of the service as it exists.
        found: usize,
    },
    /// The service stayed unavailable while peers were starting.
    #[error(
        "service {topic:?} of domain {domain:?} could not be opened within {waited:?} (last error: {last}); if a crashed run left it half-made, stop everything and run `swarm clean --domain {domain}`"
    )]
    OpenTimeout {
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// How long it was retried.
        waited: Duration,
        /// iceoryx2's last error.
        last: String,
    },
    /// The operating system refused access.
    #[error(
        "no permission to use {topic:?} in domain {domain:?}: another user owns its files in /dev/shm or /tmp/iceoryx2; run as that user or pick another domain"
    )]
    Permission {
        /// Service name (or "node").
        topic: String,
        /// The domain.
        domain: String,
    },
    /// A termination signal arrived while the bus was waiting or opening.
    #[error("interrupted: a termination signal (SIGINT or SIGTERM) arrived; shut down")]
    Terminated,
    /// Any other iceoryx2 failure on a topic.
    #[error(
        "{op} on {topic:?} failed: {detail}; if it persists, stop the deployment and run `swarm clean --domain {domain}`"
    )]
    Transport {
        /// What was attempted ("publish", "receive", "create publisher", ...).
        op: &'static str,
        /// Service name.
        topic: String,
        /// The domain.
        domain: String,
        /// iceoryx2's error.
        detail: String,
    },
}

impl From<Terminated> for BusError {
    fn from(_: Terminated) -> Self {
        BusError::Terminated
    }
}

/// Which service a port belongs to, named in the port's errors.
#[derive(Debug, Clone)]
pub(super) struct PortId {
    /// Service name.
    pub(super) path: String,
    /// The domain.
    pub(super) domain: String,
}

impl PortId {
    /// The error of `op` on this port failing with iceoryx2's `e`.
    pub(super) fn error(&self, op: &'static str, e: impl fmt::Debug) -> BusError {
        BusError::Transport {
            op,
            topic: self.path.clone(),
            domain: self.domain.clone(),
            detail: format!("{e:?}"),
        }
    }
}

/// How one failed attempt to open a service is handled.
pub(super) enum Attempt {
    /// Peers are creating or removing it: try again.
    Retry(String),
    /// Give up with this error.
    Fail(BusError),
}

/// The error of creating one kind of port: which kind it is, and whether
/// it means the service admits no more ports of that kind.
pub(super) trait PortCreateError: fmt::Debug {
    /// The port kind, as [`BusError::LimitReached`] names it.
    const PORT: &'static str;
    /// The operation, as [`BusError::Transport`] names it.
    const CREATE: &'static str;
    /// Whether the service is full.
    fn is_full(&self) -> bool;
}

/// `PortCreateError` for iceoryx2's error `$error` of creating a `$port`,
/// whose variant `$full` means the service is full.
macro_rules! port_create_error {
    ($($error:ty => $port:literal, $full:ident;)*) => {$(
        impl PortCreateError for $error {
            const PORT: &'static str = $port;
            const CREATE: &'static str = concat!("create ", $port);
            fn is_full(&self) -> bool {
                matches!(self, Self::$full)
            }
        }
    )*};
}

port_create_error! {
    PublisherCreateError => "publisher", ExceedsMaxSupportedPublishers;
    SubscriberCreateError => "subscriber", ExceedsMaxSupportedSubscribers;
    NotifierCreateError => "notifier", ExceedsMaxSupportedNotifiers;
    ListenerCreateError => "listener", ExceedsMaxSupportedListeners;
}

/// What a failed attempt to open or create a service means, for either kind
/// of service (iceoryx2 has an error type per kind).
enum OpenFailure {
    /// A peer is creating or removing the service: try again.
    InFlux,
    /// A termination signal arrived.
    Interrupted,
    /// The service carries another message type; this process asked for `kind`.
    WrongType(&'static str),
    /// The service admits no more processes.
    NodesFull,
    /// The operating system refused access.
    Denied,
    /// The service's settings are not the ones asked for.
    Incompatible,
    /// Anything else.
    Other,
}

impl OpenFailure {
    /// What a failed open means, judged on iceoryx2's service-level error
    /// (public, if undocumented), which both kinds of service convert theirs
    /// into; so the judgement is written once for both. That conversion
    /// keeps every distinction made here except one: a setting only one
    /// kind has (buffer size, deadline, listener count, ...) that the
    /// service does not support becomes `InternalFailure`. So the caller
    /// sorts out a genuine `InternalFailure` first, and the converted one
    /// means the settings do not match.
    fn of_open(e: ServiceOpenError) -> Self {
        use ServiceOpenError as O;
        match e {
            O::DoesNotExist
            | O::HangsInCreation
            | O::IsMarkedForDestruction
            | O::ServiceInCorruptedState => Self::InFlux,
            O::Interrupt => Self::Interrupted,
            O::ExceedsMaxNumberOfNodes => Self::NodesFull,
            O::InsufficientPermissions => Self::Denied,
            O::IncompatibleMessagingPattern | O::VersionMismatch | O::InternalFailure => {
                Self::Incompatible
            }
            _ => Self::Other,
        }
    }

    /// What a failed create means, judged on iceoryx2's service-level
    /// error, which both kinds of service convert theirs into.
    fn of_create(e: ServiceCreateError) -> Self {
        use ServiceCreateError as C;
        match e {
            C::AlreadyExists | C::IsBeingCreatedByAnotherInstance | C::ServiceInCorruptedState => {
                Self::InFlux
            }
            C::Interrupt => Self::Interrupted,
            C::InsufficientPermissions => Self::Denied,
            _ => Self::Other,
        }
    }

    /// The attempt's fate; `detail` is iceoryx2's error.
    fn attempt(self, detail: String, id: &PortId) -> Attempt {
        let (topic, domain) = (id.path.clone(), id.domain.clone());
        Attempt::Fail(match self {
            Self::InFlux => return Attempt::Retry(detail),
            Self::Interrupted => BusError::Terminated,
            Self::WrongType(kind) => BusError::IncompatibleType { topic, domain, kind },
            Self::NodesFull => BusError::LimitReached { topic, domain, what: "process" },
            Self::Denied => BusError::Permission { topic, domain },
            Self::Incompatible => BusError::IncompatibleService { topic, domain, detail },
            Self::Other => BusError::Transport {
                op: "open service",
                topic,
                domain,
                detail: detail + &fd_hint(),
            },
        })
    }
}

/// How a failed open-or-create of a publish-subscribe service of `kind` is handled.
pub(super) fn classify_pubsub(
    e: PublishSubscribeOpenOrCreateError,
    id: &PortId,
    kind: &'static str,
) -> Attempt {
    use PublishSubscribeCreateError as C;
    use PublishSubscribeOpenError as O;
    use PublishSubscribeOpenOrCreateError as E;
    let failure = match e {
        E::SystemInFlux => OpenFailure::InFlux,
        E::PublishSubscribeOpenError(O::IncompatibleTypes) => OpenFailure::WrongType(kind),
        // A genuine one (see `OpenFailure::of_open`).
        E::PublishSubscribeOpenError(O::InternalFailure) => OpenFailure::Other,
        E::PublishSubscribeOpenError(open) => OpenFailure::of_open(open.into()),
        // Only publish-subscribe creation can hang, and the service-level
        // error folds it into `InternalFailure`: sorted out here.
        E::PublishSubscribeCreateError(C::HangsInCreation) => OpenFailure::InFlux,
        // Given up on, not waited for as an event service is.
        E::PublishSubscribeCreateError(C::ServiceInCorruptedState) => OpenFailure::Other,
        E::PublishSubscribeCreateError(create) => OpenFailure::of_create(create.into()),
    };
    failure.attempt(format!("{e:?}"), id)
}

/// How a failed open-or-create of an event service is handled.
pub(super) fn classify_event(e: EventOpenOrCreateError, id: &PortId) -> Attempt {
    use EventOpenError as O;
    use EventOpenOrCreateError as E;
    let failure = match e {
        E::SystemInFlux => OpenFailure::InFlux,
        // A genuine one (see `OpenFailure::of_open`).
        E::EventOpenError(O::InternalFailure) => OpenFailure::Other,
        E::EventOpenError(open) => OpenFailure::of_open(open.into()),
        E::EventCreateError(create) => OpenFailure::of_create(create.into()),
    };
    failure.attempt(format!("{e:?}"), id)
}
