//! Alerts the station arbitrates, answered by several operators.
//!
//! Each intervention episode becomes an [`Alert`] with a tier, readings and
//! the answers it allows; operators claim, release and answer alerts, and
//! the station's [`Arbiter`] decides every transition and is the one
//! authority that turns an accepted answer into a robot command. This module
//! is the pure core: no bus, no clock (the caller passes `now` as
//! [`Seconds`]), no process. The station role, `swarm sim`'s lockstep loop,
//! the operator, the console and the bridge wire it up.
//!
//! Guarantees (each stated where it is kept): alert ids are exact and
//! stable across a station restart ([`AlertId`]); a final alert never
//! changes ([`alert`]); every state change is published exactly once and an
//! accepted response yields exactly one command ([`output`]); every action is
//! answered, idempotently per (operator, request id) ([`action`]); a picked
//! waypoint is inside the arena and outside every obstacle's safety distance
//! ([`waypoint`]); the first valid response wins, leases and escalations run
//! on the time passed in ([`arbiter`]).

pub mod action;
pub mod alert;
pub mod arbiter;
pub mod output;
mod text;
pub mod time;
pub mod waypoint;
pub mod wire;

#[cfg(test)]
mod tests;

pub use action::{ActionKind, ActionReply, OperatorAction, Refusal};
pub use alert::{
    Alert, AlertId, AlertParameters, AlertRecord, AlertState, AllowedResponses, Cause, Outcome,
    Response, ResponseKind, RetractReason, TaskFailure, Tier,
};
pub use arbiter::{Arbiter, ArbiterConfig, ConfigError, EpisodeInput, Reading, TaskEnd};
pub use output::{
    AlertChange, ChangeKind, Dispatch, HoldAction, HoldCommand, HoldStatus, Outputs, Snapshot,
};
pub use time::Seconds;
pub use waypoint::{WaypointProblem, WaypointRules};
