//! What every bus port holds besides its iceoryx2 port: the service it
//! belongs to, kept open for as long as the port lives, and the id its
//! errors name. Shared by the publish-subscribe and the event ports.

use std::fmt;

use super::error::PortId;

/// The iceoryx2 port `P` of the service `F`, and the port's id.
pub(super) struct Endpoint<P, F> {
    /// The iceoryx2 port.
    pub(super) port: P,
    /// The service, held so it outlives the port (and asked who its
    /// publishers are).
    pub(super) service: F,
    /// Which service the port belongs to.
    pub(super) id: PortId,
}

impl<P, F> Endpoint<P, F> {
    pub(super) fn new(port: P, service: F, id: PortId) -> Self {
        Self { port, service, id }
    }

    /// Starts the `Debug` output of the port type `name`: its topic.
    pub(super) fn debug_struct<'a, 'b>(
        &self,
        f: &'a mut fmt::Formatter<'b>,
        name: &str,
    ) -> fmt::DebugStruct<'a, 'b> {
        let mut d = f.debug_struct(name);
        d.field("topic", &self.id.path);
        d
    }

    /// The topic's service name.
    pub(super) fn topic(&self) -> &str {
        &self.id.path
    }
}
