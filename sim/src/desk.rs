//! The station's alert desk: the alert arbiter fed by what the station
//! sees, its outputs as wire messages and `events.csv` rows. One
//! [`AlertDesk`] serves the lockstep simulator and the `swarm station`
//! process, so both arbitrate, number commands and write the same record
//! from the same inputs.
//!
//! Inputs, each with the caller's time (sim time in `swarm sim` and replay,
//! the deployment's clock live): a sample's episode requests (a raise opens
//! an alert, a withdraw retracts it) and its human-task status (a task the
//! desk commanded that ends closes what waits on it), the robots'
//! acknowledgements (a refused command is a failed task), robot losses,
//! operator actions and the passing of time. The HDDM decision is not
//! made here: the desk only arbitrates what the station decided.
//!
//! Outputs, drained by the caller after each call: alert updates to
//! publish, commands to send (exactly one per accepted response, one per
//! robot for a hold or its release), replies to actions, and one event row
//! per transition, action and command.

use swarm_runtime::msg::{
    ActionReply, AlertUpdate, CommandAck, CommandAction, Header, HumanTaskStatus,
    InterventionCommand, InterventionRequest, OperatorAction, OperatorName, RequestAction,
    RobotState,
};
use swarm_runtime::scenario::Scenario;
use swarm_station::alerts::wire::{self as alert_wire, Unreadable};
use swarm_station::alerts::{
    AlertRecord, Arbiter, ArbiterConfig, ChangeKind, ConfigError, Dispatch, EpisodeInput,
    HoldAction, Outputs, Reading, Seconds, TaskEnd, TaskFailure,
};

use crate::record::{EventKind, EventRow};

/// Snapshot requests remembered (one per operator start; operators are few).
const MAX_SNAPSHOTS_KEPT: usize = 256;

/// A human task the desk commanded, watched until it ends.
#[derive(Debug, Clone, Copy)]
struct Watch {
    command_id: u64,
    robot: u32,
    episode: u32,
}

/// The alert arbiter of one run with its wire outputs.
#[derive(Debug)]
pub struct AlertDesk {
    arbiter: Arbiter,
    out: Outputs,
    watches: Vec<Watch>,
    /// Snapshot requests answered (operator, request id): a re-send gets
    /// the snapshot again but is recorded once.
    snapshots: Vec<(OperatorName, u64)>,
    /// Alert updates to publish, oldest first.
    pub updates: Vec<AlertUpdate>,
    /// Commands to send, in the order decided.
    pub commands: Vec<InterventionCommand>,
    /// Replies to operator actions.
    pub replies: Vec<ActionReply>,
}

impl AlertDesk {
    /// The desk of a deployment of `scenario` started at `deployment_start_ns`.
    pub fn new(scenario: &Scenario, deployment_start_ns: u64) -> Result<Self, ConfigError> {
        Self::of_shard(scenario, deployment_start_ns, 0)
    }

    /// The desk of station shard number `shard` (0: the unsharded station),
    /// whose alert ids carry it.
    pub fn of_shard(
        scenario: &Scenario,
        deployment_start_ns: u64,
        shard: u16,
    ) -> Result<Self, ConfigError> {
        let config = ArbiterConfig { shard, ..ArbiterConfig::new(deployment_start_ns) };
        Ok(Self {
            arbiter: Arbiter::new(scenario, config)?,
            out: Outputs::default(),
            watches: Vec::new(),
            snapshots: Vec::new(),
            updates: Vec::new(),
            commands: Vec::new(),
            replies: Vec::new(),
        })
    }

    /// Empties the output lists (keeping their capacity).
    pub fn clear(&mut self) {
        self.updates.clear();
        self.commands.clear();
        self.replies.clear();
    }

    /// The arbiter (alerts, hold, snapshot).
    pub fn arbiter(&self) -> &Arbiter {
        &self.arbiter
    }

    /// Alerts not final yet.
    pub fn open_alerts(&self) -> u32 {
        self.arbiter.alerts().iter().filter(|a| !a.state.is_final()).count() as u32
    }

    /// The record of every alert, for `summary.json`.
    pub fn records(&self) -> Vec<AlertRecord> {
        self.arbiter.records()
    }

    /// Takes one state sample at `now`: a human task the desk commanded
    /// that this sample shows ended reaches the arbiter. Call it before
    /// [`AlertDesk::requests`] of the same sample (a failed task is
    /// raised again in the same sample).
    pub fn sample(&mut self, now: f64, state: &RobotState, events: &mut Vec<EventRow>) {
        let end = match state.human {
            HumanTaskStatus::Done => TaskEnd::Completed,
            HumanTaskStatus::Cancelled => TaskEnd::Cancelled,
            HumanTaskStatus::Aborted => TaskEnd::Failed(TaskFailure::TimedOut),
            HumanTaskStatus::Idle | HumanTaskStatus::Running => return,
        };
        let Some(i) = self.watches.iter().position(|w| w.command_id == state.command_id) else {
            return;
        };
        let w = self.watches.swap_remove(i);
        let reading =
            Reading { decision_info: f64::NAN, threshold: f64::NAN, position: state.position };
        let input = EpisodeInput::TaskEnded { robot: w.robot, episode: w.episode, end, reading };
        self.arbiter.episode(Seconds(now), input, &mut self.out);
        self.drain(events);
    }

    /// Takes the requests the station's samples raised or withdrew at `now`.
    pub fn requests(
        &mut self,
        now: f64,
        requests: &[InterventionRequest],
        events: &mut Vec<EventRow>,
    ) {
        for r in requests {
            let (robot, episode) = (r.header.robot, r.episode);
            let reading = Reading {
                decision_info: r.decision_info,
                threshold: r.threshold,
                position: r.position,
            };
            let input = match r.action {
                RequestAction::Raise => EpisodeInput::Opened { robot, episode, reading },
                RequestAction::Withdraw => EpisodeInput::Withdrawn { robot, episode },
                RequestAction::Forecast => {
                    EpisodeInput::Forecast { robot, episode, reading, p_within_5s: r.p_within_5s }
                }
                RequestAction::ForecastCleared => EpisodeInput::ForecastCleared { robot, episode },
            };
            self.arbiter.episode(Seconds(now), input, &mut self.out);
        }
        self.drain(events);
    }

    /// Takes a robot's acknowledgement: a refused command of a human task
    /// is a failed task.
    pub fn ack(&mut self, now: f64, ack: &CommandAck, events: &mut Vec<EventRow>) {
        let Some(i) = self.watches.iter().position(|w| w.command_id == ack.command_id) else {
            return;
        };
        if ack.outcome != swarm_runtime::msg::AckOutcome::Rejected {
            return;
        }
        let w = self.watches.swap_remove(i);
        let reading =
            Reading { decision_info: f64::NAN, threshold: f64::NAN, position: [f64::NAN; 2] };
        let end = TaskEnd::Failed(TaskFailure::Rejected);
        let input = EpisodeInput::TaskEnded { robot: w.robot, episode: w.episode, end, reading };
        self.arbiter.episode(Seconds(now), input, &mut self.out);
        self.drain(events);
    }

    /// `robot` was reported lost at `now`.
    pub fn lost(&mut self, now: f64, robot: u32, events: &mut Vec<EventRow>) {
        self.arbiter.robot_lost(Seconds(now), robot, &mut self.out);
        self.drain(events);
    }

    /// `robot`'s agent was given up at `now` (`how`: the launcher's words):
    /// an error-tier alert.
    pub fn given_up(&mut self, now: f64, robot: u32, how: &str, events: &mut Vec<EventRow>) {
        self.arbiter.robot_given_up(Seconds(now), robot, how, &mut self.out);
        self.drain(events);
    }

    /// `robot` is supervised by no shard any more at `now` (`shard`: the
    /// lost one's name): an error-tier alert.
    pub fn unsupervised(&mut self, now: f64, robot: u32, shard: &str, events: &mut Vec<EventRow>) {
        self.arbiter.robot_unsupervised(Seconds(now), robot, shard, &mut self.out);
        self.drain(events);
    }

    /// `robot` went back to its own shard at `now`: this desk's alerts
    /// about it that are not final yet are retracted.
    pub fn handed_back(&mut self, now: f64, robot: u32, events: &mut Vec<EventRow>) {
        self.arbiter.robot_handed_back(Seconds(now), robot, &mut self.out);
        self.drain(events);
    }

    /// Takes an operator's action that came on the key of `key` at `now`.
    pub fn action(
        &mut self,
        now: f64,
        msg: &OperatorAction,
        key: OperatorName,
        events: &mut Vec<EventRow>,
    ) {
        match alert_wire::action_of(msg, key) {
            Ok(Some(action)) => {
                // The reply is in the outputs; the result is for callers
                // that act on it directly.
                let _ = self.arbiter.act(Seconds(now), action, &mut self.out);
                self.drain_with(events, Some(msg));
            }
            Ok(None) => {
                self.arbiter.tick(Seconds(now), &mut self.out);
                self.drain(events);
                let snapshot = self.arbiter.snapshot();
                let at = snapshot.at;
                for alert in &snapshot.alerts {
                    let update =
                        alert_wire::update_of(swarm_runtime::msg::ChangeCode::Snapshot, at, alert);
                    self.updates.push(update);
                }
                let reply = alert_wire::snapshot_reply(msg, at, snapshot.alerts.len());
                let asked = (msg.operator, msg.request);
                if !self.snapshots.contains(&asked) {
                    if self.snapshots.len() == MAX_SNAPSHOTS_KEPT {
                        self.snapshots.remove(0);
                    }
                    self.snapshots.push(asked);
                    events.push(reply_event(&reply));
                }
                self.replies.push(reply);
            }
            Err(Unreadable(code)) => {
                let reply = alert_wire::refusal_of(msg, Seconds(now), code);
                events.push(reply_event(&reply));
                self.replies.push(reply);
            }
        }
    }

    /// Applies what is due by `now` (lease expiries, escalations).
    pub fn tick(&mut self, now: f64, events: &mut Vec<EventRow>) {
        self.arbiter.tick(Seconds(now), &mut self.out);
        self.drain(events);
    }

    /// The run ended at `now`: every unanswered alert expires.
    pub fn finish(&mut self, now: f64, events: &mut Vec<EventRow>) {
        self.arbiter.finish(Seconds(now), &mut self.out);
        self.drain(events);
    }

    fn drain(&mut self, events: &mut Vec<EventRow>) {
        self.drain_with(events, None);
    }

    /// Moves the arbiter's outputs into the wire lists and `events`;
    /// `action` is the wire action the replies answer, if any.
    fn drain_with(&mut self, events: &mut Vec<EventRow>, action: Option<&OperatorAction>) {
        for change in self.out.changes.drain(..) {
            let code = alert_wire::change_code(change.kind);
            let update = alert_wire::update_of(code, change.at, &change.alert);
            events.push(change_event(change.kind, &update));
            self.updates.push(update);
        }
        for reply in self.out.replies.drain(..) {
            if let Some(msg) = action {
                let wire = alert_wire::reply_of(msg, &reply);
                events.push(reply_event(&wire));
                self.replies.push(wire);
            }
        }
        for dispatch in self.out.dispatch.drain(..) {
            let cmd = match dispatch {
                Dispatch::Command(cmd) => {
                    if cmd.action == CommandAction::Intervene {
                        self.watches.push(Watch {
                            command_id: cmd.command_id,
                            robot: cmd.header.robot,
                            episode: cmd.episode,
                        });
                    }
                    cmd
                }
                Dispatch::Hold(hold) => InterventionCommand {
                    header: Header { robot: hold.robot, seq: 0, t: hold.at.0, sent_ns: 0 },
                    command_id: hold.command_id,
                    action: match hold.action {
                        HoldAction::Hold => CommandAction::Hold,
                        HoldAction::Release => CommandAction::Release,
                    },
                    ..InterventionCommand::default()
                },
            };
            events.push(EventRow {
                t: cmd.header.t,
                robot: cmd.header.robot,
                kind: EventKind::CommandSent,
                detail: cmd.to_string(),
            });
            self.commands.push(cmd);
        }
    }
}

/// The event row of one alert change.
fn change_event(kind: ChangeKind, u: &AlertUpdate) -> EventRow {
    let event = match kind {
        ChangeKind::Raised => EventKind::AlertRaised,
        ChangeKind::Claimed => EventKind::AlertClaimed,
        ChangeKind::Renewed => EventKind::AlertRenewed,
        ChangeKind::Released => EventKind::AlertReleased,
        ChangeKind::LeaseExpired => EventKind::AlertLeaseExpired,
        ChangeKind::Escalated => EventKind::AlertEscalated,
        ChangeKind::Responded => EventKind::AlertResponded,
        ChangeKind::Retracted => EventKind::AlertRetracted,
        ChangeKind::Expired => EventKind::AlertExpired,
    };
    let mut detail = format!("{} {} {} {}", u.id, words(u.tier), words(u.cause), words(u.state));
    if !u.by.is_empty() {
        detail.push_str(&format!(" by {}", u.by));
    }
    match u.state {
        swarm_runtime::msg::AlertStateCode::Responded => {
            detail.push_str(&format!(" {} command {}", words(u.response), u.command_id));
        }
        swarm_runtime::msg::AlertStateCode::Retracted => {
            detail.push_str(&format!(" {}", words(u.retract)));
        }
        _ => {}
    }
    EventRow { t: u.header.t, robot: u.id.robot, kind: event, detail }
}

/// A wire enum in the words of its JSON (`intervene_suggested`).
fn words(code: impl std::fmt::Debug) -> String {
    swarm_operator::console::snake_case(&format!("{code:?}"))
}

/// The event row of one reply (who, what, accepted or why not).
fn reply_event(r: &ActionReply) -> EventRow {
    let what = words(r.action);
    let mut detail = format!("{} request {} {what}", r.operator, r.request);
    if r.alert.robot != 0 {
        detail.push_str(&format!(" {}", r.alert));
    }
    if r.response != swarm_runtime::msg::ResponseCode::None {
        detail.push_str(&format!(" {}", words(r.response)));
    }
    let kind = if r.accepted {
        EventKind::ActionAccepted
    } else {
        detail.push_str(&format!(": {}", r.text_str()));
        EventKind::ActionRefused
    };
    EventRow { t: r.header.t, robot: r.alert.robot, kind, detail }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;
    use swarm_runtime::msg::{ActionCode, AlertId, ChangeCode, RefusalCode, ResponseCode};

    fn desk() -> AlertDesk {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml");
        AlertDesk::new(&Scenario::load(&path).unwrap(), 1).unwrap()
    }

    fn raise(robot: u32) -> InterventionRequest {
        InterventionRequest {
            header: Header { robot, t: 6.23, ..Header::default() },
            episode: 1,
            decision_info: 3.01,
            threshold: 3.0023,
            position: [12.0, 9.0],
            ..InterventionRequest::default()
        }
    }

    fn act(who: &str, request: u64, action: ActionCode, response: ResponseCode) -> OperatorAction {
        OperatorAction {
            operator: OperatorName::new(who).unwrap(),
            request,
            action,
            alert: AlertId { deployment_start_ns: 1, robot: 2, episode: 1, revision: 0, shard: 0 },
            response,
            ..OperatorAction::default()
        }
    }

    #[test]
    fn two_operators_one_command_and_every_step_on_record() {
        let (mut d, mut events) = (desk(), Vec::new());
        d.requests(6.23, &[raise(2)], &mut events);
        assert_eq!(d.updates.len(), 1);
        assert_eq!(
            (d.updates[0].change, d.updates[0].title_str()),
            (ChangeCode::Raised, "Robot 2 needs a decision")
        );
        let claim = act("ana", 1, ActionCode::Claim, ResponseCode::None);
        d.action(6.3, &claim, claim.operator, &mut events);
        let late = act("bo", 1, ActionCode::Respond, ResponseCode::Supervise);
        d.action(6.4, &late, late.operator, &mut events);
        let answer = act("ana", 2, ActionCode::Respond, ResponseCode::InterveneSuggested);
        d.action(6.5, &answer, answer.operator, &mut events);
        d.action(6.6, &answer, answer.operator, &mut events);
        assert_eq!(d.commands.len(), 1, "one command for the accepted answer, none for the repeat");
        assert_eq!((d.commands[0].command_id, d.commands[0].waypoint), (1, [14.0, 9.0]));
        let refused: Vec<_> = d.replies.iter().filter(|r| !r.accepted).collect();
        assert_eq!(refused.len(), 1);
        assert_eq!(
            (refused[0].refusal, refused[0].by.as_str()),
            (RefusalCode::ClaimedByOther, "ana")
        );
        let kinds: Vec<&str> = events.iter().map(|e| e.kind.as_str()).collect();
        for kind in
            ["alert_raised", "alert_claimed", "action_refused", "alert_responded", "command_sent"]
        {
            assert!(kinds.contains(&kind), "{kind} missing: {kinds:?}");
        }
        assert_eq!(d.records()[0].responded_by.as_deref(), Some("ana"));
    }

    #[test]
    fn a_snapshot_sends_every_open_alert_and_a_wrong_key_is_refused() {
        let (mut d, mut events) = (desk(), Vec::new());
        d.requests(6.23, &[raise(2), raise(3)], &mut events);
        d.clear();
        let ask = act("late", 9, ActionCode::Snapshot, ResponseCode::None);
        d.action(7.0, &ask, ask.operator, &mut events);
        d.action(7.1, &ask, ask.operator, &mut events);
        assert_eq!(d.updates.iter().filter(|u| u.change == ChangeCode::Snapshot).count(), 4);
        let snapshot_events = events.iter().filter(|e| e.detail.contains("snapshot")).count();
        assert_eq!(snapshot_events, 1, "a re-sent snapshot request is recorded once");
        d.clear();
        let forged = act("ana", 3, ActionCode::Claim, ResponseCode::None);
        d.action(7.2, &forged, OperatorName::new("bo").unwrap(), &mut events);
        assert_eq!(d.replies[0].refusal, RefusalCode::WrongKey);
        assert!(d.updates.is_empty() && d.commands.is_empty());
    }
}
