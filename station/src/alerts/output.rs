//! What the arbiter hands its caller: alert changes to publish, commands to
//! send, replies to actions, and the snapshot a late joiner asks for.
//!
//! Every state change of an alert appears in [`Outputs::changes`] exactly
//! once, with the alert as it stands after the change, so a subscriber needs
//! no history to show it. Every accepted response appears in
//! [`Outputs::dispatch`] as exactly one [`Dispatch::Command`]; a hold or its
//! release as one [`Dispatch::Hold`] per robot. Each dispatched item has its
//! own command id, so the station's re-send-until-acknowledged outbox keys
//! it and the robot applies it once.

use serde::Serialize;
use swarm_runtime::msg::InterventionCommand;

use super::action::ActionReply;
use super::alert::Alert;
use super::time::Seconds;

/// What changed about an alert.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChangeKind {
    /// Raised (open, or claimed when it took over a claimed alert of its episode).
    Raised,
    /// Claimed.
    Claimed,
    /// The holder renewed its lease.
    Renewed,
    /// The holder gave it back: open again.
    Released,
    /// The holder's lease ran out: open again.
    LeaseExpired,
    /// Waited unclaimed past the escalation delay: now error tier.
    Escalated,
    /// Answered.
    Responded,
    /// Taken back.
    Retracted,
    /// The run ended before anyone answered.
    Expired,
}

/// One state change of one alert.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlertChange {
    /// What changed.
    pub kind: ChangeKind,
    /// When.
    pub at: Seconds,
    /// The alert after the change.
    pub alert: Alert,
}

/// Hold or move on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HoldAction {
    /// Stop and hold the current position, whatever the tasks say.
    Hold,
    /// Resume the tasks.
    Release,
}

/// The e-stop, as one command for one robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HoldCommand {
    /// The robot, 1-based.
    pub robot: u32,
    /// Command id (same counter as intervention commands).
    pub command_id: u64,
    /// Hold or release.
    pub action: HoldAction,
    /// The operator who asked.
    pub by: String,
    /// When it was decided.
    pub at: Seconds,
}

/// Something the station sends a robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Dispatch {
    /// The command of an accepted response.
    Command(InterventionCommand),
    /// Hold or release one robot.
    Hold(HoldCommand),
}

/// Outputs accumulated by arbiter calls; the caller publishes and clears them.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Outputs {
    /// Alert state changes, in the order they happened.
    pub changes: Vec<AlertChange>,
    /// Commands to send.
    pub dispatch: Vec<Dispatch>,
    /// Answers to operator actions.
    pub replies: Vec<ActionReply>,
}

impl Outputs {
    /// Empties every list (keeping their capacity).
    pub fn clear(&mut self) {
        self.changes.clear();
        self.dispatch.clear();
        self.replies.clear();
    }
}

/// A hold in force.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HoldStatus {
    /// Who started it.
    pub by: String,
    /// When.
    pub since: Seconds,
}

/// Everything a console joining late needs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Snapshot {
    /// The arbiter's time.
    pub at: Seconds,
    /// Every alert not final yet (open or claimed), oldest first.
    pub alerts: Vec<Alert>,
    /// The hold in force, if any.
    pub hold: Option<HoldStatus>,
}
