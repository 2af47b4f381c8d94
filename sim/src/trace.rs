//! The per-step record of a run: one [`TraceRow`] per robot per step, as
//! written to `trajectory.csv` and drawn in the plots, and the intervention
//! episodes the station tracked.

/// One robot at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    /// Sim time (s).
    pub t: f64,
    /// Robot id, 1-based.
    pub robot: u32,
    /// Position x (m).
    pub x: f64,
    /// Position y (m).
    pub y: f64,
    /// Actual velocity x (m/s).
    pub vx: f64,
    /// Actual velocity y (m/s).
    pub vy: f64,
    /// HDDM decision information Z (m).
    pub decision_info: f64,
    /// HDDM threshold (m).
    pub threshold: f64,
    /// Whether a human task produced this step's velocity.
    pub human: bool,
}

/// One intervention episode of one robot, times in sim seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeSpan {
    /// Robot id, 1-based.
    pub robot: u32,
    /// When the request was raised.
    pub on: f64,
    /// When the robot started the human task, if it did.
    pub applied_at: Option<f64>,
    /// When the episode closed, if it did.
    pub off: Option<f64>,
}
