//! The arbiter without a bus: every rule of the module docs, driven through
//! the public calls with explicit times.

use std::path::Path;

use swarm_runtime::msg::{CommandAction, InterventionCommand};
use swarm_runtime::scenario::Scenario;

use super::*;

const START: u64 = 1_766_000_000_000_000_000;
/// The paper's suggested waypoint for robot 2.
const SUGGESTED: [f64; 2] = [14.0, 9.0];

fn paper() -> Scenario {
    Scenario::load(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml"))
        .unwrap()
}

fn arbiter() -> Arbiter {
    Arbiter::new(&paper(), ArbiterConfig::new(START)).unwrap()
}

fn reading() -> Reading {
    Reading { decision_info: 3.01, threshold: 3.0, position: [12.4, 9.6] }
}

fn s(t: f64) -> Seconds {
    Seconds(t)
}

/// Feeds episode `episode` of `robot` opening at `t`; the new alert's id.
fn open(arb: &mut Arbiter, out: &mut Outputs, t: f64, robot: u32, episode: u32) -> AlertId {
    arb.episode(s(t), EpisodeInput::Opened { robot, episode, reading: reading() }, out);
    raised(out)
}

/// The id of the latest raised alert in `out`.
fn raised(out: &Outputs) -> AlertId {
    out.changes.iter().rev().find(|c| c.kind == ChangeKind::Raised).unwrap().alert.id
}

fn act(
    arb: &mut Arbiter,
    out: &mut Outputs,
    t: f64,
    operator: &str,
    request: u64,
    kind: ActionKind,
) -> Result<(), Refusal> {
    arb.act(s(t), OperatorAction { operator: operator.into(), request, kind }, out)
}

fn respond(alert: AlertId, response: Response) -> ActionKind {
    ActionKind::Respond { alert, response }
}

fn changes(out: &Outputs) -> Vec<(AlertId, ChangeKind)> {
    out.changes.iter().map(|c| (c.alert.id, c.kind)).collect()
}

fn commands(out: &Outputs) -> Vec<InterventionCommand> {
    out.dispatch
        .iter()
        .filter_map(|d| match d {
            Dispatch::Command(c) => Some(*c),
            Dispatch::Hold(_) => None,
        })
        .collect()
}

fn state(arb: &Arbiter, id: AlertId) -> AlertState {
    arb.alert(id).unwrap().state.clone()
}

#[test]
fn two_operators_claim_the_same_alert_and_exactly_one_wins() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 6.23, 2, 1);
    out.clear();
    let ann = act(&mut arb, &mut out, 6.24, "ann", 1, ActionKind::Claim(id));
    let bob = act(&mut arb, &mut out, 6.24, "bob", 1, ActionKind::Claim(id));
    assert_eq!(ann, Ok(()));
    assert_eq!(
        bob,
        Err(Refusal::ClaimedByOther { alert: id, by: "ann".into(), until: s(6.24 + 30.0) })
    );
    assert_eq!(changes(&out), [(id, ChangeKind::Claimed)]);
    assert_eq!(state(&arb, id).holder(), Some("ann"));
    assert_eq!(out.replies.len(), 2, "every action is answered");
}

#[test]
fn a_response_from_the_non_claimer_is_refused_and_the_claimer_commands_once() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 6.23, 2, 1);
    act(&mut arb, &mut out, 6.23, "ann", 1, ActionKind::Claim(id)).unwrap();
    let bob = act(&mut arb, &mut out, 6.23, "bob", 1, respond(id, Response::Supervise));
    assert!(matches!(bob, Err(Refusal::ClaimedByOther { ref by, .. }) if by == "ann"), "{bob:?}");
    assert!(commands(&out).is_empty());
    act(&mut arb, &mut out, 6.23, "ann", 2, respond(id, Response::InterveneSuggested)).unwrap();
    let cmds = commands(&out);
    assert_eq!(cmds.len(), 1);
    let c = cmds[0];
    assert_eq!((c.header.robot, c.episode, c.action), (2, 1, CommandAction::Intervene));
    assert_eq!((c.waypoint, c.gain, c.eps, c.command_id), (SUGGESTED, 1.0, 0.075, 1));
    // The other operator is told who answered.
    let late = act(&mut arb, &mut out, 6.3, "bob", 2, respond(id, Response::Supervise));
    assert_eq!(
        late,
        Err(Refusal::AlreadyResponded {
            alert: id,
            by: "ann".into(),
            response: Response::InterveneSuggested
        })
    );
    assert_eq!(commands(&out).len(), 1);
}

#[test]
fn a_response_on_an_open_alert_claims_and_answers_at_once_and_the_first_wins() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    out.clear();
    act(&mut arb, &mut out, 2.0, "bob", 7, respond(id, Response::InterveneAt([20.0, 9.0])))
        .unwrap();
    let second = act(&mut arb, &mut out, 2.0, "ann", 1, respond(id, Response::Supervise));
    assert!(matches!(second, Err(Refusal::AlreadyResponded { ref by, .. }) if by == "bob"));
    assert_eq!(changes(&out), [(id, ChangeKind::Responded)], "one transition, not two");
    assert_eq!(commands(&out).len(), 1);
    assert_eq!(commands(&out)[0].waypoint, [20.0, 9.0]);
    let record = arb.alert(id).unwrap().record();
    assert_eq!((record.time_to_claim, record.time_to_respond), (Some(s(1.0)), Some(s(1.0))));
}

#[test]
fn lease_expiry_returns_the_alert_to_open() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 2.0, "ann", 1, ActionKind::Claim(id)).unwrap();
    out.clear();
    arb.tick(s(31.99), &mut out);
    assert!(out.changes.is_empty(), "the lease runs until 32 s");
    arb.tick(s(32.0), &mut out);
    assert_eq!(state(&arb, id), AlertState::Open);
    // Expiry first, then the escalation it makes due (raised at 1 s, delay 15 s).
    assert_eq!(changes(&out), [(id, ChangeKind::LeaseExpired), (id, ChangeKind::Escalated)]);
    act(&mut arb, &mut out, 32.5, "bob", 1, ActionKind::Claim(id)).unwrap();
    assert_eq!(state(&arb, id).holder(), Some("bob"));
}

#[test]
fn an_action_sees_an_expired_lease_even_without_a_tick() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 2.0, "ann", 1, ActionKind::Claim(id)).unwrap();
    act(&mut arb, &mut out, 40.0, "bob", 1, respond(id, Response::Supervise)).unwrap();
    assert!(matches!(state(&arb, id), AlertState::Responded { ref by, .. } if by == "bob"));
}

#[test]
fn the_holder_renews_its_lease_by_claiming_again() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 2.0, "ann", 1, ActionKind::Claim(id)).unwrap();
    act(&mut arb, &mut out, 20.0, "ann", 2, ActionKind::Claim(id)).unwrap();
    arb.tick(s(40.0), &mut out);
    assert_eq!(state(&arb, id), AlertState::Claimed { by: "ann".into(), until: s(50.0) });
    let kinds: Vec<_> = changes(&out).into_iter().map(|(_, k)| k).collect();
    assert_eq!(kinds, [ChangeKind::Raised, ChangeKind::Claimed, ChangeKind::Renewed]);
    assert_eq!(arb.alert(id).unwrap().record().time_to_claim, Some(s(1.0)), "the first claim");
}

#[test]
fn an_unclaimed_alert_escalates_once() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    arb.tick(s(15.99), &mut out);
    assert_eq!(arb.alert(id).unwrap().tier, Tier::Warning);
    out.clear();
    arb.tick(s(16.0), &mut out);
    let alert = arb.alert(id).unwrap();
    assert_eq!((alert.tier, alert.escalated), (Tier::Error, true));
    assert!(alert.message.contains("escalated"), "{}", alert.message);
    arb.tick(s(100.0), &mut out);
    assert_eq!(changes(&out), [(id, ChangeKind::Escalated)]);
}

#[test]
fn a_claimed_alert_does_not_escalate_until_released() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 2.0, "ann", 1, ActionKind::Claim(id)).unwrap();
    arb.tick(s(20.0), &mut out);
    assert_eq!(arb.alert(id).unwrap().tier, Tier::Warning);
    out.clear();
    act(&mut arb, &mut out, 21.0, "ann", 2, ActionKind::Release(id)).unwrap();
    assert_eq!(changes(&out), [(id, ChangeKind::Released), (id, ChangeKind::Escalated)]);
}

#[test]
fn recovery_retracts_the_alert() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 1.5, "ann", 1, ActionKind::Claim(id)).unwrap();
    arb.episode(s(2.0), EpisodeInput::Withdrawn { robot: 2, episode: 1 }, &mut out);
    assert_eq!(
        state(&arb, id),
        AlertState::Retracted { reason: RetractReason::Recovered, at: s(2.0) }
    );
    let r = act(&mut arb, &mut out, 2.1, "ann", 2, respond(id, Response::Supervise));
    assert_eq!(r, Err(Refusal::Retracted { alert: id, reason: RetractReason::Recovered }));
    assert!(commands(&out).is_empty());
    assert_eq!(arb.alert(id).unwrap().record().outcome, Outcome::Recovered);
    // A withdraw of another episode retracts nothing.
    let id2 = open(&mut arb, &mut out, 3.0, 2, 2);
    arb.episode(s(3.5), EpisodeInput::Withdrawn { robot: 2, episode: 1 }, &mut out);
    assert_eq!(state(&arb, id2), AlertState::Open);
}

#[test]
fn an_unanswered_alert_of_a_lost_robot_turns_into_an_error_alert() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let old = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 1.5, "ann", 1, ActionKind::Claim(old)).unwrap();
    out.clear();
    arb.robot_lost(s(2.0), 2, &mut out);
    let new = raised(&out);
    assert_eq!(new, AlertId { revision: 1, ..old });
    assert_eq!(new.to_string(), "r2-e1.1");
    assert_eq!(changes(&out), [(new, ChangeKind::Raised), (old, ChangeKind::Retracted)]);
    assert_eq!(
        state(&arb, old),
        AlertState::Retracted { reason: RetractReason::Superseded { by: new }, at: s(2.0) }
    );
    let alert = arb.alert(new).unwrap();
    assert_eq!((alert.tier, alert.cause), (Tier::Error, Cause::Lost));
    assert!(alert.title.contains("lost") && alert.message.contains("r2-e1"), "{alert:?}");
    assert_eq!(alert.parameters.position, reading().position);
    // Ann keeps the same decision she had claimed.
    assert_eq!(alert.state.holder(), Some("ann"));
    // Lost again: nothing new.
    out.clear();
    arb.robot_lost(s(3.0), 2, &mut out);
    assert!(out.changes.is_empty());
    act(&mut arb, &mut out, 3.0, "ann", 2, respond(new, Response::InterveneSuggested)).unwrap();
    assert_eq!(commands(&out).len(), 1);
}

#[test]
fn a_robot_whose_agent_is_given_up_gets_one_error_alert() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    // No episode ever: about episode 1, with no readings.
    arb.robot_given_up(s(1.0), 3, "agent (robot 3, pid 9): signal 9", &mut out);
    let gone = raised(&out);
    assert_eq!((gone.robot, gone.episode, gone.revision), (3, 1, 0));
    let alert = arb.alert(gone).unwrap();
    assert_eq!((alert.tier, alert.cause), (Tier::Error, Cause::Lost));
    assert!(alert.title.contains("gone") && alert.message.contains("signal 9"), "{alert:?}");
    assert!(alert.parameters.position[0].is_nan());
    // Once per robot.
    out.clear();
    arb.robot_given_up(s(2.0), 3, "again", &mut out);
    assert!(out.changes.is_empty());
    // An alert still waiting for robot 2 is superseded, its readings kept.
    let waiting = open(&mut arb, &mut out, 3.0, 2, 1);
    arb.robot_given_up(s(4.0), 2, "agent (robot 2, pid 8): signal 9", &mut out);
    let gone = raised(&out);
    assert_eq!(gone, AlertId { revision: 1, ..waiting });
    assert_eq!(arb.alert(gone).unwrap().parameters.position, reading().position);
    assert_eq!(arb.alert(gone).unwrap().tier, Tier::Error);
}

#[test]
fn a_robot_handed_back_keeps_no_alert_here_and_may_be_named_unsupervised_again() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let waiting = open(&mut arb, &mut out, 1.0, 2, 1);
    arb.robot_unsupervised(s(2.0), 3, "west", &mut out);
    let unsupervised = raised(&out);
    out.clear();
    arb.robot_handed_back(s(3.0), 2, &mut out);
    arb.robot_handed_back(s(3.0), 3, &mut out);
    let retracted: Vec<AlertId> = out
        .changes
        .iter()
        .filter(|c| c.kind == ChangeKind::Retracted)
        .map(|c| c.alert.id)
        .collect();
    assert_eq!(retracted, [waiting, unsupervised]);
    for id in retracted {
        let alert = arb.alert(id).unwrap();
        let reason = RetractReason::HandedBack;
        assert_eq!(alert.state, AlertState::Retracted { reason, at: s(3.0) });
        assert_eq!(alert.record().outcome, Outcome::HandedBack);
    }
    // Handed back twice: nothing more to retract.
    out.clear();
    arb.robot_handed_back(s(3.5), 2, &mut out);
    assert!(!out.changes.iter().any(|c| c.kind == ChangeKind::Retracted));
    // Its shard lost a second time: named unsupervised again.
    arb.robot_unsupervised(s(4.0), 3, "west", &mut out);
    assert_eq!(arb.alert(raised(&out)).unwrap().tier, Tier::Error);
}

#[test]
fn a_lost_robot_without_a_pending_decision_raises_nothing() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    arb.robot_lost(s(1.0), 1, &mut out);
    let id = open(&mut arb, &mut out, 2.0, 3, 1);
    act(&mut arb, &mut out, 2.0, "ann", 1, respond(id, Response::Supervise)).unwrap();
    out.clear();
    arb.robot_lost(s(3.0), 3, &mut out);
    assert!(out.changes.is_empty(), "supervised: nothing runs, nothing to decide");
}

#[test]
fn a_robot_lost_during_its_task_gets_an_alert_to_cancel_it() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 1.0, "ann", 1, respond(id, Response::InterveneSuggested)).unwrap();
    arb.robot_lost(s(2.0), 2, &mut out);
    let lost = raised(&out);
    let alert = arb.alert(lost).unwrap();
    assert_eq!((lost.revision, alert.tier), (1, Tier::Error));
    let allowed: Vec<_> = alert.allowed.iter().collect();
    assert_eq!(allowed, [ResponseKind::Supervise, ResponseKind::Cancel]);
    let r = act(&mut arb, &mut out, 2.0, "bob", 1, respond(lost, Response::InterveneSuggested));
    assert!(matches!(r, Err(Refusal::NotAllowed { .. })), "{r:?}");
    out.clear();
    let ended = EpisodeInput::TaskEnded {
        robot: 2,
        episode: 1,
        end: TaskEnd::Completed,
        reading: reading(),
    };
    arb.episode(s(5.0), ended, &mut out);
    assert_eq!(changes(&out), [(lost, ChangeKind::Retracted)]);
    assert_eq!(arb.alert(lost).unwrap().record().outcome, Outcome::TaskEnded);
}

#[test]
fn a_cancel_answer_sends_a_cancel_command() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 1.0, "ann", 1, respond(id, Response::InterveneSuggested)).unwrap();
    arb.robot_lost(s(2.0), 2, &mut out);
    let lost = raised(&out);
    out.clear();
    act(&mut arb, &mut out, 2.5, "ann", 2, respond(lost, Response::Cancel)).unwrap();
    let c = commands(&out);
    assert_eq!(
        (c.len(), c[0].action, c[0].episode, c[0].command_id),
        (1, CommandAction::Cancel, 1, 2)
    );
}

#[test]
fn a_failed_task_raises_an_error_alert_and_the_next_episode_keeps_its_tier() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let first = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 1.0, "ann", 1, respond(first, Response::InterveneSuggested)).unwrap();
    let failed = EpisodeInput::TaskEnded {
        robot: 2,
        episode: 1,
        end: TaskEnd::Failed(TaskFailure::TimedOut),
        reading: reading(),
    };
    out.clear();
    arb.episode(s(4.0), failed, &mut out);
    let error = raised(&out);
    assert_eq!(error.revision, 1);
    let alert = arb.alert(error).unwrap();
    assert_eq!((alert.tier, alert.cause), (Tier::Error, Cause::TaskFailed(TaskFailure::TimedOut)));
    assert!(alert.title.contains("timed out"), "{}", alert.title);
    // The same failure reported again raises nothing.
    arb.episode(s(4.0), failed, &mut out);
    assert_eq!(changes(&out), [(error, ChangeKind::Raised)]);
    // The tracker re-opens at once: the new episode supersedes it, still error tier.
    let next = open(&mut arb, &mut out, 4.0, 2, 2);
    assert_eq!(arb.alert(next).unwrap().tier, Tier::Error);
    assert!(arb.alert(next).unwrap().message.contains("Supersedes alert r2-e1.1"));
    assert!(matches!(
        state(&arb, error),
        AlertState::Retracted { reason: RetractReason::Superseded { by }, .. } if by == next
    ));
    // A late report of the old failure does not resurrect episode 1.
    out.clear();
    arb.episode(s(5.0), failed, &mut out);
    assert!(out.changes.is_empty());
}

#[test]
fn a_rejected_command_raises_an_error_alert_of_the_same_episode() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 1.0, "ann", 1, respond(id, Response::Supervise)).unwrap();
    let rejected = EpisodeInput::TaskEnded {
        robot: 2,
        episode: 1,
        end: TaskEnd::Failed(TaskFailure::Rejected),
        reading: reading(),
    };
    arb.episode(s(1.1), rejected, &mut out);
    let again = raised(&out);
    assert_eq!((again.episode, again.revision), (1, 1));
    assert!(arb.alert(again).unwrap().title.contains("rejected"));
}

#[test]
fn every_transition_is_published_once() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let a = open(&mut arb, &mut out, 1.0, 2, 1);
    let b = open(&mut arb, &mut out, 1.0, 3, 1);
    act(&mut arb, &mut out, 1.5, "ann", 1, ActionKind::Claim(a)).unwrap();
    act(&mut arb, &mut out, 1.5, "ann", 1, ActionKind::Claim(a)).unwrap(); // a re-send
    let _ = act(&mut arb, &mut out, 1.6, "bob", 1, ActionKind::Claim(a)); // refused
    act(&mut arb, &mut out, 2.0, "ann", 2, ActionKind::Release(a)).unwrap();
    act(&mut arb, &mut out, 2.5, "bob", 2, ActionKind::Claim(a)).unwrap();
    for t in [3.0, 3.0, 10.0, 16.0, 17.0] {
        arb.tick(s(t), &mut out);
    }
    act(&mut arb, &mut out, 20.0, "bob", 3, respond(a, Response::InterveneSuggested)).unwrap();
    arb.episode(s(21.0), EpisodeInput::Withdrawn { robot: 3, episode: 1 }, &mut out);
    arb.episode(s(21.0), EpisodeInput::Withdrawn { robot: 3, episode: 1 }, &mut out);
    let c = open(&mut arb, &mut out, 22.0, 1, 1);
    arb.finish(s(30.0), &mut out);
    arb.finish(s(31.0), &mut out);
    use ChangeKind::*;
    assert_eq!(
        changes(&out),
        [
            (a, Raised),
            (b, Raised),
            (a, Claimed),
            (a, Released),
            (a, Claimed),
            (b, Escalated),
            (a, Responded),
            (b, Retracted),
            (c, Raised),
            (c, Expired),
        ]
    );
    // Each change carries the alert as it stands after it.
    assert!(matches!(out.changes[6].alert.state, AlertState::Responded { .. }));
    assert_eq!(out.changes[5].alert.tier, Tier::Error);
}

#[test]
fn the_same_request_twice_is_applied_once() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    out.clear();
    let answer = respond(id, Response::InterveneAt([20.0, 9.0]));
    let first = act(&mut arb, &mut out, 2.0, "ann", 5, answer.clone());
    let again = act(&mut arb, &mut out, 2.5, "ann", 5, answer.clone());
    assert_eq!((first.clone(), again), (Ok(()), Ok(())));
    assert_eq!(commands(&out).len(), 1);
    assert_eq!(out.changes.len(), 1);
    assert_eq!(out.replies.len(), 2);
    assert_eq!(out.replies[0], out.replies[1], "the same answer, first time included");
    // A refused request is refused the same way again, even after the state changed.
    let bad = respond(id, Response::InterveneAt([100.0, 9.0]));
    let other = AlertId { robot: 3, ..id };
    let refused = act(&mut arb, &mut out, 3.0, "bob", 1, ActionKind::Claim(other));
    assert_eq!(refused, Err(Refusal::UnknownAlert(other)));
    assert_eq!(act(&mut arb, &mut out, 3.1, "bob", 1, ActionKind::Claim(other)), refused);
    // The same id for another action is refused; another operator's id is its own.
    let reused = act(&mut arb, &mut out, 3.2, "ann", 5, bad);
    assert_eq!(reused, Err(Refusal::RequestIdReused { request: 5 }));
    let a2 = open(&mut arb, &mut out, 4.0, 3, 1);
    assert_eq!(act(&mut arb, &mut out, 4.0, "bob", 5, ActionKind::Claim(a2)), Ok(()));
    // NaN waypoints compare equal to themselves for the repeat test.
    let nan = respond(a2, Response::InterveneAt([f64::NAN, 1.0]));
    let r1 = act(&mut arb, &mut out, 5.0, "bob", 6, nan.clone());
    assert!(matches!(r1, Err(Refusal::Waypoint { .. })));
    // (Compared as text: the refusal holds the NaN, which float equality denies.)
    let r2 = act(&mut arb, &mut out, 5.0, "bob", 6, nan);
    assert_eq!(format!("{r2:?}"), format!("{r1:?}"));
}

#[test]
fn an_operator_restarted_under_its_name_keeps_its_claims() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 1.0, "ann", 1, ActionKind::Claim(id)).unwrap();
    // The restarted process has a new request series.
    let after = act(&mut arb, &mut out, 5.0, "ann", 1_000_001, respond(id, Response::Supervise));
    assert_eq!(after, Ok(()));
}

#[test]
fn picked_waypoints_keep_to_the_arena_and_the_safety_distance() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    let refusal = |arb: &mut Arbiter, out: &mut Outputs, request, p| match act(
        arb,
        out,
        2.0,
        "ann",
        request,
        respond(id, Response::InterveneAt(p)),
    ) {
        Err(Refusal::Waypoint { problem, .. }) => problem,
        other => panic!("{other:?}"),
    };
    assert!(matches!(
        refusal(&mut arb, &mut out, 1, [31.0, 5.0]),
        WaypointProblem::OutsideArena { .. }
    ));
    assert!(matches!(
        refusal(&mut arb, &mut out, 2, [f64::INFINITY, 5.0]),
        WaypointProblem::NotFinite { .. }
    ));
    // (14, 9) is 1.41 m from obstacles[1] at (13, 8): inside D = 1.5 m.
    match refusal(&mut arb, &mut out, 3, SUGGESTED) {
        WaypointProblem::NearObstacle { obstacle, distance, safety_distance, .. } => {
            assert_eq!((obstacle, safety_distance), (1, 1.5));
            assert!((distance - 2f64.sqrt()).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    let text = refusal(&mut arb, &mut out, 4, [13.0, 9.2]).to_string();
    assert!(text.contains("inside the safety distance"), "{text}");
    assert!(commands(&out).is_empty());
    assert_eq!(state(&arb, id), AlertState::Open, "a refused answer changes nothing");
    // The scenario's own suggestion is vetted by its author; the arena border is inside.
    act(&mut arb, &mut out, 2.0, "ann", 5, respond(id, Response::InterveneSuggested)).unwrap();
    let id2 = open(&mut arb, &mut out, 3.0, 3, 1);
    act(&mut arb, &mut out, 3.0, "ann", 6, respond(id2, Response::InterveneAt([30.0, 0.0])))
        .unwrap();
}

#[test]
fn answers_an_alert_does_not_allow_are_refused() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    // Robot 1 has no scenario task: no suggested waypoint.
    let id = open(&mut arb, &mut out, 1.0, 1, 1);
    let alert = arb.alert(id).unwrap();
    assert_eq!(alert.parameters.suggested_waypoint, None);
    let allowed: Vec<_> = alert.allowed.iter().collect();
    assert_eq!(allowed, [ResponseKind::InterveneAt, ResponseKind::Supervise]);
    for (request, response) in [(1, Response::InterveneSuggested), (2, Response::Cancel)] {
        let r = act(&mut arb, &mut out, 2.0, "ann", request, respond(id, response));
        assert_eq!(r, Err(Refusal::NotAllowed { alert: id, response: response.kind() }));
    }
    let robot2 = open(&mut arb, &mut out, 1.0, 2, 1);
    let allowed: Vec<_> = arb.alert(robot2).unwrap().allowed.iter().collect();
    assert_eq!(
        allowed,
        [ResponseKind::InterveneSuggested, ResponseKind::InterveneAt, ResponseKind::Supervise]
    );
}

#[test]
fn unknown_alerts_and_bad_names_are_refused_and_release_needs_the_claim() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    let unknown = AlertId { episode: 9, ..id };
    for (request, kind) in [
        (1, ActionKind::Claim(unknown)),
        (2, ActionKind::Release(unknown)),
        (3, respond(unknown, Response::Supervise)),
    ] {
        assert_eq!(
            act(&mut arb, &mut out, 2.0, "ann", request, kind),
            Err(Refusal::UnknownAlert(unknown))
        );
    }
    let foreign = AlertId { deployment_start_ns: START + 1, ..id };
    assert_eq!(
        act(&mut arb, &mut out, 2.0, "ann", 4, ActionKind::Claim(foreign)),
        Err(Refusal::UnknownAlert(foreign)),
        "an alert of another deployment"
    );
    for name in ["", "a/b", "ann*", &"x".repeat(33)] {
        let r = act(&mut arb, &mut out, 2.0, name, 1, ActionKind::Claim(id));
        assert_eq!(r, Err(Refusal::BadOperatorName { name: name.to_string() }));
    }
    assert_eq!(
        act(&mut arb, &mut out, 2.0, "ann", 5, ActionKind::Release(id)),
        Err(Refusal::NotClaimedByYou { alert: id, holder: None })
    );
    act(&mut arb, &mut out, 2.0, "bob", 1, ActionKind::Claim(id)).unwrap();
    assert_eq!(
        act(&mut arb, &mut out, 2.0, "ann", 6, ActionKind::Release(id)),
        Err(Refusal::NotClaimedByYou { alert: id, holder: Some("bob".into()) })
    );
    assert_eq!(state(&arb, id).holder(), Some("bob"));
}

#[test]
fn hold_all_holds_every_robot_until_release_all() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    act(&mut arb, &mut out, 1.0, "sup", 1, ActionKind::HoldAll).unwrap();
    let holds: Vec<_> = out
        .dispatch
        .iter()
        .map(|d| match d {
            Dispatch::Hold(h) => (h.robot, h.command_id, h.action),
            Dispatch::Command(c) => panic!("{c:?}"),
        })
        .collect();
    use HoldAction::*;
    assert_eq!(holds, [(1, 1, Hold), (2, 2, Hold), (3, 3, Hold)]);
    assert_eq!(arb.hold(), Some(&HoldStatus { by: "sup".into(), since: s(1.0) }));
    assert_eq!(
        act(&mut arb, &mut out, 1.5, "ann", 1, ActionKind::HoldAll),
        Err(Refusal::AlreadyHolding { by: "sup".into() })
    );
    assert_eq!(out.dispatch.len(), 3);
    // Any operator may release; the ids go on from the same counter.
    out.clear();
    act(&mut arb, &mut out, 2.0, "ann", 2, ActionKind::ReleaseAll).unwrap();
    assert!(out.dispatch.iter().all(|d| matches!(d, Dispatch::Hold(h) if h.action == Release)));
    assert_eq!(out.dispatch.len(), 3);
    assert_eq!(arb.hold(), None);
    assert_eq!(
        act(&mut arb, &mut out, 2.5, "ann", 3, ActionKind::ReleaseAll),
        Err(Refusal::NotHolding)
    );
    let id = open(&mut arb, &mut out, 3.0, 2, 1);
    act(&mut arb, &mut out, 3.0, "ann", 4, respond(id, Response::Supervise)).unwrap();
    assert_eq!(commands(&out)[0].command_id, 7);
}

#[test]
fn the_snapshot_holds_every_unanswered_alert_and_the_hold() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let a = open(&mut arb, &mut out, 1.0, 1, 1);
    let b = open(&mut arb, &mut out, 1.0, 2, 1);
    let c = open(&mut arb, &mut out, 1.0, 3, 1);
    act(&mut arb, &mut out, 2.0, "ann", 1, ActionKind::Claim(b)).unwrap();
    act(&mut arb, &mut out, 2.0, "ann", 2, respond(c, Response::Supervise)).unwrap();
    act(&mut arb, &mut out, 2.0, "sup", 1, ActionKind::HoldAll).unwrap();
    let snap = arb.snapshot();
    assert_eq!(snap.at, s(2.0));
    assert_eq!(snap.alerts.iter().map(|x| x.id).collect::<Vec<_>>(), [a, b]);
    assert_eq!(snap.alerts[1].state.holder(), Some("ann"));
    assert_eq!(snap.hold.map(|h| h.by), Some("sup".to_string()));
    arb.finish(s(3.0), &mut out);
    assert!(arb.snapshot().alerts.is_empty());
}

#[test]
fn the_record_gives_time_to_claim_time_to_respond_and_outcome() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let a = open(&mut arb, &mut out, 1.0, 2, 1);
    let b = open(&mut arb, &mut out, 2.0, 3, 1);
    act(&mut arb, &mut out, 3.5, "ann", 1, ActionKind::Claim(a)).unwrap();
    act(&mut arb, &mut out, 6.0, "ann", 2, respond(a, Response::InterveneSuggested)).unwrap();
    arb.finish(s(9.0), &mut out);
    let records = arb.records();
    assert_eq!(records.len(), 2);
    let (ra, rb) = (&records[0], &records[1]);
    assert_eq!((ra.id, ra.time_to_claim, ra.time_to_respond), (a, Some(s(2.5)), Some(s(5.0))));
    assert_eq!((ra.outcome, ra.responded_by.as_deref()), (Outcome::Responded, Some("ann")));
    assert_eq!((rb.id, rb.time_to_claim, rb.outcome), (b, None, Outcome::Expired));
    let json = serde_json::to_string(&records).unwrap();
    assert!(json.contains("\"time_to_respond\":5.0") && json.contains("\"expired\""), "{json}");
}

#[test]
fn alert_ids_are_a_function_of_the_deployment_robot_and_episode() {
    let feed = |start| {
        let mut arb = Arbiter::new(&paper(), ArbiterConfig::new(start)).unwrap();
        let mut out = Outputs::default();
        let first = open(&mut arb, &mut out, 1.0, 2, 1);
        arb.robot_lost(s(2.0), 2, &mut out);
        (first, raised(&out))
    };
    // A station restarted in the same deployment derives the same ids.
    assert_eq!(feed(START), feed(START));
    let (first, lost) = feed(START);
    assert_eq!(
        first,
        AlertId { deployment_start_ns: START, robot: 2, episode: 1, revision: 0, shard: 0 }
    );
    assert_eq!((first.to_string(), lost.to_string()), ("r2-e1".into(), "r2-e1.1".into()));
    assert_ne!(feed(START + 1).0, first, "another deployment, other ids");
}

#[test]
fn repeated_or_unknown_episode_inputs_change_nothing() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    out.clear();
    arb.episode(
        s(1.0),
        EpisodeInput::Opened { robot: 2, episode: 1, reading: reading() },
        &mut out,
    );
    assert!(out.changes.is_empty());
    arb.episode(
        s(1.0),
        EpisodeInput::Opened { robot: 9, episode: 1, reading: reading() },
        &mut out,
    );
    arb.episode(s(1.0), EpisodeInput::Withdrawn { robot: 0, episode: 1 }, &mut out);
    arb.robot_lost(s(1.0), 4, &mut out);
    assert!(out.changes.is_empty());
    assert_eq!(arb.dropped_inputs(), 3);
    assert_eq!(arb.alerts().len(), 1);
    // A newer episode supersedes the unanswered one; a claim does not carry across episodes.
    act(&mut arb, &mut out, 1.5, "ann", 1, ActionKind::Claim(id)).unwrap();
    let next = open(&mut arb, &mut out, 2.0, 2, 2);
    assert_eq!(state(&arb, next), AlertState::Open);
    assert_eq!(arb.snapshot().alerts.len(), 1);
}

#[test]
fn time_never_runs_back() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 10.0, 2, 1);
    arb.tick(s(5.0), &mut out);
    arb.tick(s(f64::NAN), &mut out);
    assert_eq!(arb.now(), s(10.0));
    act(&mut arb, &mut out, 3.0, "ann", 1, ActionKind::Claim(id)).unwrap();
    assert_eq!(state(&arb, id), AlertState::Claimed { by: "ann".into(), until: s(40.0) });
}

#[test]
fn bad_configurations_are_refused() {
    let base = ArbiterConfig::new(START);
    let bad = [
        (ArbiterConfig { lease: s(0.0), ..base }, ConfigError::Lease(s(0.0))),
        (
            ArbiterConfig { escalation_delay: s(f64::INFINITY), ..base },
            ConfigError::EscalationDelay(s(f64::INFINITY)),
        ),
        (ArbiterConfig { first_command_id: 0, ..base }, ConfigError::CommandIdZero),
    ];
    for (config, error) in bad {
        assert_eq!(Arbiter::new(&paper(), config).unwrap_err(), error);
    }
    // Command ids start where the caller says (a restarted station must not reuse them).
    let mut arb = Arbiter::new(&paper(), ArbiterConfig { first_command_id: 500, ..base }).unwrap();
    let mut out = Outputs::default();
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    act(&mut arb, &mut out, 1.0, "ann", 1, respond(id, Response::Supervise)).unwrap();
    assert_eq!(commands(&out)[0].command_id, 500);
}

#[test]
fn answers_are_remembered_for_the_latest_requests_only() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    let id = open(&mut arb, &mut out, 1.0, 2, 1);
    let unknown = AlertId { robot: 3, ..id };
    act(&mut arb, &mut out, 1.0, "ann", 0, ActionKind::Claim(unknown)).unwrap_err();
    let reused = act(&mut arb, &mut out, 1.0, "ann", 0, ActionKind::Claim(id));
    assert_eq!(reused, Err(Refusal::RequestIdReused { request: 0 }));
    // A flood of requests pushes the oldest answer out: memory stays bounded.
    for request in 1..=4096 {
        let _ = act(&mut arb, &mut out, 1.0, "ann", request, ActionKind::Claim(unknown));
    }
    assert_eq!(act(&mut arb, &mut out, 1.0, "ann", 0, ActionKind::Claim(id)), Ok(()));
}

#[test]
fn a_task_that_names_its_episode_answers_that_episode_only() {
    let mut scenario = paper();
    let mut second = *scenario.human_task(2, 1).unwrap();
    (second.episode, second.waypoint, second.eps) = (Some(2), [20.0, 9.0], 0.2);
    scenario.operator.tasks.push(second);
    let mut arb = Arbiter::new(&scenario, ArbiterConfig::new(START)).unwrap();
    let mut out = Outputs::default();
    let waypoints: Vec<_> = [1, 2, 3]
        .into_iter()
        .map(|episode| {
            let id = open(&mut arb, &mut out, f64::from(episode), 2, episode);
            let suggested = arb.alert(id).unwrap().parameters.suggested_waypoint;
            let respond = respond(id, Response::InterveneSuggested);
            act(&mut arb, &mut out, f64::from(episode), "ann", u64::from(episode), respond)
                .unwrap();
            let Some(Dispatch::Command(c)) = out.dispatch.last() else { panic!("no command") };
            assert_eq!(suggested, Some(c.waypoint));
            (c.waypoint, c.eps)
        })
        .collect();
    // Episode 2 has its own task; 1 and 3 the one that names no episode.
    assert_eq!(waypoints, [(SUGGESTED, 0.075), ([20.0, 9.0], 0.2), (SUGGESTED, 0.075)]);
}

/// Feeds the forecast of `robot`'s episode `episode` at `t`.
fn foretell(arb: &mut Arbiter, out: &mut Outputs, t: f64, robot: u32, episode: u32) {
    let reading = Reading { decision_info: 2.4, ..reading() };
    arb.episode(s(t), EpisodeInput::Forecast { robot, episode, reading, p_within_5s: 0.85 }, out);
}

#[test]
fn a_pre_alert_is_info_never_escalates_and_the_crossing_supersedes_it_keeping_its_claim() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    foretell(&mut arb, &mut out, 5.0, 2, 1);
    let pre = raised(&out);
    let alert = arb.alert(pre).unwrap();
    assert_eq!((alert.tier, alert.cause, pre.revision), (Tier::Info, Cause::Forecast, 0));
    assert!(alert.message.contains("85 %"), "{}", alert.message);
    // The one answer a pre-alert allows is "seen": no task before the crossing.
    let early = act(&mut arb, &mut out, 5.1, "ann", 1, respond(pre, Response::InterveneSuggested));
    assert!(early.is_err(), "{early:?}");
    act(&mut arb, &mut out, 5.2, "ann", 2, ActionKind::Claim(pre)).unwrap();
    // Far past the escalation delay (and within the lease), still info.
    arb.tick(s(5.0 + 25.0), &mut out);
    assert_eq!(arb.alert(pre).unwrap().tier, Tier::Info);
    // A second forecast of the same episode raises nothing more.
    out.clear();
    foretell(&mut arb, &mut out, 30.1, 2, 1);
    assert!(out.changes.is_empty());
    let crossing = open(&mut arb, &mut out, 30.2, 2, 1);
    assert_eq!((crossing.episode, crossing.revision), (1, 1));
    let alert = arb.alert(crossing).unwrap();
    assert_eq!((alert.tier, alert.cause), (Tier::Warning, Cause::Crossing));
    assert_eq!(alert.state.holder(), Some("ann"), "the same person keeps the decision");
    assert!(matches!(
        state(&arb, pre),
        AlertState::Retracted { reason: RetractReason::Superseded { by }, .. } if by == crossing
    ));
}

#[test]
fn a_cleared_forecast_retracts_its_pre_alert_and_a_pending_decision_outranks_a_forecast() {
    let (mut arb, mut out) = (arbiter(), Outputs::default());
    foretell(&mut arb, &mut out, 5.0, 2, 1);
    let pre = raised(&out);
    // A clear about another episode, or another robot, leaves it alone.
    arb.episode(s(5.5), EpisodeInput::ForecastCleared { robot: 2, episode: 2 }, &mut out);
    arb.episode(s(5.5), EpisodeInput::ForecastCleared { robot: 1, episode: 1 }, &mut out);
    assert_eq!(state(&arb, pre), AlertState::Open);
    arb.episode(s(6.0), EpisodeInput::ForecastCleared { robot: 2, episode: 1 }, &mut out);
    assert!(matches!(
        state(&arb, pre),
        AlertState::Retracted { reason: RetractReason::Recovered, .. }
    ));
    // Robot 3's crossing is pending: its forecast of the next episode waits.
    let waiting = open(&mut arb, &mut out, 7.0, 3, 1);
    out.clear();
    foretell(&mut arb, &mut out, 7.5, 3, 2);
    assert!(out.changes.is_empty(), "{:?}", changes(&out));
    // An episode already opened is not foretold again; an unknown robot is counted.
    foretell(&mut arb, &mut out, 8.0, 3, 1);
    foretell(&mut arb, &mut out, 8.0, 9, 1);
    assert!(out.changes.is_empty());
    assert_eq!(arb.dropped_inputs(), 1);
    assert_eq!(state(&arb, waiting), AlertState::Open);
}
