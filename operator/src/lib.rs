//! The operator: answers the station's alerts, as the scenario's scripted
//! person ([`ScriptedPolicy`]) or as a person at a console ([`console`]).
//! It never commands a robot itself: it sends actions (claim, release,
//! respond, hold-all, release-all) on its own key, each numbered by
//! [`RequestIds`], and the station, the one authority, turns an accepted
//! response into the robot's command. [`AlertBoard`] is what an operator
//! knows of the alerts: every update applied, so every operator shows the
//! same state.

pub mod board;
pub mod console;
pub mod ids;
pub mod policy;

pub use board::AlertBoard;
pub use ids::RequestIds;
pub use policy::ScriptedPolicy;
