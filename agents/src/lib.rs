//! The robot: the NSBC task stack (obstacle and inter-robot avoidance,
//! move-to-target, the human intervention task, and above them all the
//! position hold of a hold-all), the tracking controller, the first-order
//! plant with seeded wind, and the range-limited obstacle sensor, composed
//! into one [`Robot`] that steps without allocating.

pub mod controller;
pub mod nsbc;
pub mod plant;
pub mod robot;
pub mod sensor;
pub mod tasks;

pub use robot::{CommandOutcome, RECENT_COMMANDS, Robot, UnknownRobot};
