//! The data-processing station: per-robot HDDM evidence on the samples' sim
//! time, the Bayes-risk-optimal threshold, the baseline rule, intervention
//! episodes, and which robots have gone silent.

pub mod alerts;
pub mod episode;
pub mod forecast;
pub mod hddm;
pub mod liveness;
pub mod pre_alert;
pub mod seen;
pub mod speed;
pub mod station;
pub mod threshold;
pub mod trigger;

pub use station::{DropCounts, Dropped, Ingested, MessageCounts, RobotMonitor, Station};
pub use trigger::TriggerKind;
