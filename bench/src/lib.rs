//! The benchmarks of `swarm bench`: transport latency, each figure beside a
//! raw baseline measured in the same run, and the cost and scale of real
//! deployments. A library: the `swarm` binary parses the command line into
//! the option structs of each module and calls its `run`.
//!
//! What this crate guarantees:
//!
//! * **A fair comparison.** `swarm bench latency` measures the runtime's
//!   bus ([`swarm_runtime::bus`]) and a minimal program written straight
//!   against iceoryx2 ([`raw`]) with the same service settings, the same
//!   payload types and the same work per message, interleaved round by round
//!   in one invocation, so drift of a noisy VM hits both; it reports their
//!   ratio. A baseline never calls the code it measures.
//! * **Zero copy on both sides.** Payloads are fixed-size `#[repr(C)]`
//!   structs ([`payload::BenchHeader`] + bytes) built in the loaned shared-memory
//!   slot and read there; a 1 MiB payload never passes through the stack.
//! * **Bounded and clean.** Every wait has a timeout with a clear error,
//!   every child process is supervised (stopped, or killed by pid on any
//!   failure, and dies with the benchmark via the parent-death signal), and
//!   the benchmark's private bus domain (`bench<pid>`) is removed at the end.
//! * **Extensible.** A transport path is one [`latency::Path`] variant plus
//!   one function that opens its links ([`link::Link`]).
//!
//! Layout, without cycles: the shared pieces ([`error`], [`payload`],
//! [`machine`], [`choice`], [`report`], [`stats`], [`link`], [`netns`]) depend on
//! nothing else here; the transports ([`raw`], [`local`], [`zenoh_link`],
//! [`bridged`]) on those, the predictive receiver ([`wake`]) on [`raw`] and
//! [`local`]; the benchmarks ([`latency`], [`hosts`], [`scale`],
//! [`deployment`]) on the transports. This root only declares modules.

pub mod bridged;
pub mod child;
pub mod choice;
pub mod deployment;
pub mod error;
pub mod hosts;
pub mod latency;
pub mod link;
pub mod local;
pub mod machine;
pub mod netns;
pub mod payload;
pub mod raw;
pub mod report;
pub mod scale;
pub mod stats;
pub mod wake;
pub mod zenoh_link;
