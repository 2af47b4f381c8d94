//! The host bridge: carries a deployment's remote topics between a host's
//! iceoryx2 bus and zenoh, so robots, station and operator can run on
//! different hosts. Only this process links zenoh: on-host roles stay free
//! of an async runtime and a network stack (a deliberate split from DESIGN
//! §1, which put zenoh in `runtime`).
//!
//! - [`envelope`]: the versioned postcard wire format, decoding that never panics;
//! - [`remote`]: zenoh sessions that obey the network rule;
//! - [`bridge`]: the forwarding loop, loop-free by topic ownership.

pub mod bridge;
pub mod envelope;
pub mod remote;

pub use bridge::{BridgeError, BridgeOptions, BridgeStats, run_bridge};
