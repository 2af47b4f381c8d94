//! The host bridge: carries a deployment's remote topics between a host's
//! iceoryx2 bus and zenoh, so robots, station and operator can run on
//! different hosts. The zenoh transport itself (sessions under the network
//! rule, the versioned envelope, typed publishers and subscribers) is
//! `swarm_runtime::remote` and `swarm_runtime::envelope`; this crate is the
//! process that joins the two buses. Only the bridge opens zenoh sessions:
//! agents, station and operator stay on iceoryx2, free of an async runtime
//! and a network stack, and a multi-host run is the same processes plus one
//! bridge per host.

pub mod acl_audit;
pub mod bridge;

pub use bridge::{BridgeError, BridgeOptions, BridgeStats, run_bridge};
