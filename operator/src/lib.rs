//! The operator: answers the station's intervention requests, as the
//! scenario's scripted person ([`ScriptedPolicy`]) or as a person at a
//! console ([`console`]); every command it sends is numbered by
//! [`CommandIds`].

pub mod console;
pub mod ids;
pub mod policy;

pub use ids::CommandIds;
pub use policy::ScriptedPolicy;
