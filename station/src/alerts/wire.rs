//! The arbiter's values in their wire forms, and back.
//!
//! [`update_of`] writes an alert as an [`AlertUpdate`] (every field a
//! console shows, the texts truncated to their capacity on a char
//! boundary); [`action_of`] reads an [`wire::OperatorAction`] off the bus
//! into the arbiter's [`OperatorAction`], refusing one whose bytes make no
//! action ([`RefusalCode::Malformed`]) or that names another operator than
//! its key ([`RefusalCode::WrongKey`]); [`reply_of`] writes an answer as an
//! [`wire::ActionReply`] that repeats the action. The station's header
//! stamps (`seq`, `sent_ns`) are left to the publisher.

use swarm_runtime::msg::{
    self as wire, ActionCode, AlertCause, AlertStateCode, AlertUpdate, ChangeCode, Header,
    OperatorName, RefusalCode, ResponseCode, RetractCode,
};

use super::action::{ActionKind, ActionReply, OperatorAction, Refusal};
use super::alert::{Alert, AlertState, Cause, Response, ResponseKind, RetractReason, TaskFailure};
use super::output::ChangeKind;
use super::time::Seconds;

/// The wire code of a change.
pub fn change_code(kind: ChangeKind) -> ChangeCode {
    match kind {
        ChangeKind::Raised => ChangeCode::Raised,
        ChangeKind::Claimed => ChangeCode::Claimed,
        ChangeKind::Renewed => ChangeCode::Renewed,
        ChangeKind::Released => ChangeCode::Released,
        ChangeKind::LeaseExpired => ChangeCode::LeaseExpired,
        ChangeKind::Escalated => ChangeCode::Escalated,
        ChangeKind::Responded => ChangeCode::Responded,
        ChangeKind::Retracted => ChangeCode::Retracted,
        ChangeKind::Expired => ChangeCode::Expired,
    }
}

fn response_code(kind: ResponseKind) -> ResponseCode {
    match kind {
        ResponseKind::InterveneSuggested => ResponseCode::InterveneSuggested,
        ResponseKind::InterveneAt => ResponseCode::InterveneAt,
        ResponseKind::Supervise => ResponseCode::Supervise,
        ResponseKind::Cancel => ResponseCode::Cancel,
    }
}

/// The wire form of `response`: its code and its waypoint (NaN if none).
pub fn response_wire(response: &Response) -> (ResponseCode, [f64; 2]) {
    let waypoint = match response {
        Response::InterveneAt(p) => *p,
        _ => [f64::NAN; 2],
    };
    (response_code(response.kind()), waypoint)
}

/// A name the arbiter accepted is a valid wire name; anything else (never
/// expected) is shown as the empty name rather than failing a publish.
fn name(text: &str) -> OperatorName {
    OperatorName::new(text).unwrap_or_default()
}

/// `alert` after a change of `change` at `at`, for publishing.
pub fn update_of(change: ChangeCode, at: Seconds, alert: &Alert) -> AlertUpdate {
    let p = &alert.parameters;
    let mut u = AlertUpdate {
        header: Header { robot: alert.id.robot, seq: 0, t: at.0, sent_ns: 0 },
        change,
        id: alert.id,
        tier: alert.tier,
        cause: match alert.cause {
            Cause::Crossing => AlertCause::Crossing,
            Cause::Lost => AlertCause::Lost,
            Cause::TaskFailed(TaskFailure::TimedOut) => AlertCause::TaskTimedOut,
            Cause::TaskFailed(TaskFailure::Rejected) => AlertCause::TaskRejected,
            Cause::Forecast => AlertCause::Forecast,
        },
        escalated: alert.escalated,
        decision_info: p.decision_info,
        threshold: p.threshold,
        position: p.position,
        suggested_waypoint: p.suggested_waypoint.unwrap_or([f64::NAN; 2]),
        allowed: alert.allowed.iter().fold(0, |bits, k| bits | response_code(k).bit()),
        raised_at: alert.raised_at.0,
        ..AlertUpdate::default()
    };
    match &alert.state {
        AlertState::Open => u.state = AlertStateCode::Open,
        AlertState::Claimed { by, until } => {
            (u.state, u.by, u.until) = (AlertStateCode::Claimed, name(by), until.0);
        }
        AlertState::Responded { by, response, at, command_id } => {
            (u.state, u.by, u.settled_at) = (AlertStateCode::Responded, name(by), at.0);
            (u.response, u.waypoint) = response_wire(response);
            u.command_id = *command_id;
        }
        AlertState::Retracted { reason, at } => {
            (u.state, u.settled_at) = (AlertStateCode::Retracted, at.0);
            u.retract = match reason {
                RetractReason::Recovered => RetractCode::Recovered,
                RetractReason::Superseded { by } => {
                    u.superseded_by = *by;
                    RetractCode::Superseded
                }
                RetractReason::TaskEnded => RetractCode::TaskEnded,
                RetractReason::HandedBack => RetractCode::HandedBack,
            };
        }
        AlertState::Expired { at } => (u.state, u.settled_at) = (AlertStateCode::Expired, at.0),
    }
    u.set_text(&alert.title, &alert.message);
    u
}

/// Why a wire action cannot reach the arbiter.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Unreadable(pub RefusalCode);

/// The arbiter's action of `msg`, which came on the key of `key`.
/// `Ok(None)`: a snapshot request, answered by the caller.
pub fn action_of(
    msg: &wire::OperatorAction,
    key: OperatorName,
) -> Result<Option<OperatorAction>, Unreadable> {
    if msg.operator != key {
        return Err(Unreadable(RefusalCode::WrongKey));
    }
    if !msg.operator.is_well_formed() {
        return Err(Unreadable(RefusalCode::BadOperatorName));
    }
    let response = match msg.response {
        ResponseCode::None => None,
        ResponseCode::InterveneSuggested => Some(Response::InterveneSuggested),
        ResponseCode::InterveneAt => Some(Response::InterveneAt(msg.waypoint)),
        ResponseCode::Supervise => Some(Response::Supervise),
        ResponseCode::Cancel => Some(Response::Cancel),
    };
    let kind = match (msg.action, response) {
        (ActionCode::Claim, None) => ActionKind::Claim(msg.alert),
        (ActionCode::Release, None) => ActionKind::Release(msg.alert),
        (ActionCode::Respond, Some(response)) => ActionKind::Respond { alert: msg.alert, response },
        (ActionCode::HoldAll, None) => ActionKind::HoldAll,
        (ActionCode::ReleaseAll, None) => ActionKind::ReleaseAll,
        (ActionCode::Snapshot, None) => return Ok(None),
        _ => return Err(Unreadable(RefusalCode::Malformed)),
    };
    let operator = msg.operator.as_str().to_owned();
    Ok(Some(OperatorAction { operator, request: msg.request, kind }))
}

/// The wire code and the operator it names, of `refusal`.
fn refusal_wire(refusal: &Refusal) -> (RefusalCode, OperatorName) {
    let none = OperatorName::default();
    match refusal {
        Refusal::BadOperatorName { .. } => (RefusalCode::BadOperatorName, none),
        Refusal::RequestIdReused { .. } => (RefusalCode::RequestIdReused, none),
        Refusal::UnknownAlert(_) => (RefusalCode::UnknownAlert, none),
        Refusal::ClaimedByOther { by, .. } => (RefusalCode::ClaimedByOther, name(by)),
        Refusal::AlreadyResponded { by, .. } => (RefusalCode::AlreadyResponded, name(by)),
        Refusal::Retracted { .. } => (RefusalCode::Retracted, none),
        Refusal::Expired { .. } => (RefusalCode::Expired, none),
        Refusal::NotClaimedByYou { holder, .. } => {
            (RefusalCode::NotClaimedByYou, holder.as_deref().map_or(none, name))
        }
        Refusal::NotAllowed { .. } => (RefusalCode::NotAllowed, none),
        Refusal::Waypoint { .. } => (RefusalCode::Waypoint, none),
        Refusal::AlreadyHolding { by } => (RefusalCode::AlreadyHolding, name(by)),
        Refusal::NotHolding => (RefusalCode::NotHolding, none),
    }
}

/// The wire reply to the action `msg`, answered by `reply`.
pub fn reply_of(msg: &wire::OperatorAction, reply: &ActionReply) -> wire::ActionReply {
    let mut out = echo(msg, reply.at);
    match &reply.result {
        Ok(()) => {
            out.accepted = true;
            out.set_text("accepted");
        }
        Err(refusal) => {
            (out.refusal, out.by) = refusal_wire(refusal);
            out.set_text(&refusal.to_string());
        }
    }
    out
}

/// The wire reply refusing `msg` for `code` at `at` (an action that never
/// reached the arbiter).
pub fn refusal_of(msg: &wire::OperatorAction, at: Seconds, code: RefusalCode) -> wire::ActionReply {
    let mut out = echo(msg, at);
    out.refusal = code;
    out.set_text(match code {
        RefusalCode::WrongKey => "the action names another operator than its key",
        RefusalCode::BadOperatorName => "the operator name is not 1..=32 of [A-Za-z0-9_-]",
        _ => "the action's fields make no action (kind and answer do not fit)",
    });
    out
}

/// An accepted reply to a snapshot request of `msg` at `at` that sent
/// `alerts` entries.
pub fn snapshot_reply(msg: &wire::OperatorAction, at: Seconds, alerts: usize) -> wire::ActionReply {
    let mut out = echo(msg, at);
    out.accepted = true;
    out.set_text(&format!("snapshot: {alerts} alert(s) not final"));
    out
}

fn echo(msg: &wire::OperatorAction, at: Seconds) -> wire::ActionReply {
    wire::ActionReply {
        header: Header { robot: msg.alert.robot, seq: 0, t: at.0, sent_ns: 0 },
        operator: msg.operator,
        request: msg.request,
        action: msg.action,
        alert: msg.alert,
        response: msg.response,
        waypoint: msg.waypoint,
        action_sent_ns: msg.header.sent_ns,
        ..wire::ActionReply::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::msg::AlertId;

    fn ana() -> OperatorName {
        OperatorName::new("ana").unwrap()
    }

    fn action(kind: ActionCode, response: ResponseCode) -> wire::OperatorAction {
        wire::OperatorAction {
            operator: ana(),
            request: 7,
            action: kind,
            alert: AlertId { deployment_start_ns: 1, robot: 2, episode: 1, revision: 0, shard: 0 },
            response,
            waypoint: [14.0, 9.5],
            ..wire::OperatorAction::default()
        }
    }

    #[test]
    fn wire_actions_read_into_arbiter_actions_or_are_refused() {
        let a = action_of(&action(ActionCode::Respond, ResponseCode::InterveneAt), ana())
            .unwrap()
            .unwrap();
        assert_eq!((a.operator.as_str(), a.request), ("ana", 7));
        assert!(matches!(
            a.kind,
            ActionKind::Respond { response: Response::InterveneAt([14.0, 9.5]), .. }
        ));
        let claim = action_of(&action(ActionCode::Claim, ResponseCode::None), ana());
        assert!(matches!(claim.unwrap().unwrap().kind, ActionKind::Claim(_)));
        assert_eq!(action_of(&action(ActionCode::Snapshot, ResponseCode::None), ana()), Ok(None));
        let bo = OperatorName::new("bo").unwrap();
        let wrong = action_of(&action(ActionCode::Claim, ResponseCode::None), bo);
        assert_eq!(wrong, Err(Unreadable(RefusalCode::WrongKey)));
        for (kind, response) in [
            (ActionCode::Respond, ResponseCode::None),
            (ActionCode::Claim, ResponseCode::Cancel),
            (ActionCode::HoldAll, ResponseCode::Supervise),
        ] {
            let got = action_of(&action(kind, response), ana());
            assert_eq!(got, Err(Unreadable(RefusalCode::Malformed)), "{kind:?} {response:?}");
        }
    }

    #[test]
    fn a_refusal_names_the_other_operator_and_says_why() {
        let msg = action(ActionCode::Claim, ResponseCode::None);
        let refusal =
            Refusal::ClaimedByOther { alert: msg.alert, by: "bo".into(), until: Seconds(36.0) };
        let reply = ActionReply {
            operator: "ana".into(),
            request: 7,
            kind: ActionKind::Claim(msg.alert),
            at: Seconds(6.5),
            result: Err(refusal),
        };
        let wire = reply_of(&msg, &reply);
        assert!(!wire.accepted);
        assert_eq!((wire.refusal, wire.by.as_str()), (RefusalCode::ClaimedByOther, "bo"));
        assert_eq!(wire.text_str(), "alert r2-e1 is claimed by bo until 36.00 s");
        assert_eq!((wire.request, wire.header.t, wire.alert), (7, 6.5, msg.alert));
    }
}
