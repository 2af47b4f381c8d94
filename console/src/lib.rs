//! The web console: a page for the people who supervise the swarm, served
//! by the `swarm console` process, which is an operator like any other (it
//! speaks the station's alert protocol under its own name).
//!
//! - [`view`]: what the page shows (map, robots, Z against threshold,
//!   alerts, event log) as JSON documents, bounded in memory;
//! - [`request`]: the page's JSON actions, checked and turned into
//!   operator actions;
//! - [`hub`]: where the bus loop and the server meet (the view, the latest
//!   frame, the queue of actions and their answers);
//! - [`server`]: the HTTP server (page, server-sent events, actions,
//!   token).
//!
//! The bus side (ports, alert board, outbox) is the operator role's, in
//! `swarm-launcher`.

pub mod hub;
pub mod request;
pub mod server;
pub mod view;

pub use hub::{Hub, Outcome, Pending, Requests};
pub use server::{ConsoleServer, ServeError};
pub use view::{ConsoleView, Frame, Level};
