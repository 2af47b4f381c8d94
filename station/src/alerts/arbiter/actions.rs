//! Operator actions on the arbiter: claim, release, respond, hold-all and
//! release-all, each checked against the alert's state before it changes
//! anything, so a refused action leaves every alert and counter as it was
//! (no command id is spent on a refusal).

use swarm_runtime::msg::{CommandAction, Header, InterventionCommand};
use swarm_runtime::scenario::Point;

use super::{Arbiter, HumanTask, REMEMBERED_REQUESTS, RunningTask, publish};
use crate::alerts::action::{
    ActionKind, ActionReply, OperatorAction, Refusal, valid_operator_name,
};
use crate::alerts::alert::{Alert, AlertId, AlertState, Response};
use crate::alerts::output::{ChangeKind, Dispatch, HoldAction, HoldCommand, HoldStatus, Outputs};
use crate::alerts::time::Seconds;

/// Why `alert` takes no action any more, if it is final.
fn final_refusal(alert: &Alert) -> Option<Refusal> {
    let id = alert.id;
    match &alert.state {
        AlertState::Responded { by, response, .. } => {
            Some(Refusal::AlreadyResponded { alert: id, by: by.clone(), response: *response })
        }
        AlertState::Retracted { reason, .. } => {
            Some(Refusal::Retracted { alert: id, reason: *reason })
        }
        AlertState::Expired { .. } => Some(Refusal::Expired { alert: id }),
        AlertState::Open | AlertState::Claimed { .. } => None,
    }
}

/// Why `operator` may not act on `alert`, if another operator holds it.
fn held_by_other(alert: &Alert, operator: &str) -> Option<Refusal> {
    match &alert.state {
        AlertState::Claimed { by, until } if by != operator => {
            Some(Refusal::ClaimedByOther { alert: alert.id, by: by.clone(), until: *until })
        }
        _ => None,
    }
}

impl Arbiter {
    /// Applies an operator's action at `now` and answers it (also in
    /// `out.replies`). A repeat of an answered (operator, request) changes
    /// nothing and gets the first answer again.
    pub fn act(
        &mut self,
        now: Seconds,
        action: OperatorAction,
        out: &mut Outputs,
    ) -> Result<(), Refusal> {
        self.advance(now, out);
        let OperatorAction { operator, request, kind } = action;
        let key = (operator, request);
        if let Some(first) = self.answered.get(&key) {
            let reply = if first.kind == kind {
                first.clone()
            } else {
                let result = Err(Refusal::RequestIdReused { request });
                ActionReply { operator: key.0, request, kind, at: self.now, result }
            };
            let result = reply.result.clone();
            out.replies.push(reply);
            return result;
        }
        let valid = valid_operator_name(&key.0);
        let result = if valid {
            self.apply(&key.0, &kind, out)
        } else {
            Err(Refusal::BadOperatorName { name: key.0.clone() })
        };
        // A release applied now may leave an alert open past its deadline.
        self.advance(now, out);
        let reply = ActionReply { operator: key.0.clone(), request, kind, at: self.now, result };
        if valid {
            self.remember(key, reply.clone());
        }
        let result = reply.result.clone();
        out.replies.push(reply);
        result
    }

    fn remember(&mut self, key: (String, u64), reply: ActionReply) {
        if self.answered_order.len() == REMEMBERED_REQUESTS
            && let Some(oldest) = self.answered_order.pop_front()
        {
            self.answered.remove(&oldest);
        }
        self.answered_order.push_back(key.clone());
        self.answered.insert(key, reply);
    }

    fn apply(
        &mut self,
        operator: &str,
        kind: &ActionKind,
        out: &mut Outputs,
    ) -> Result<(), Refusal> {
        match kind {
            ActionKind::Claim(id) => self.claim(operator, *id, out),
            ActionKind::Release(id) => self.release(operator, *id, out),
            ActionKind::Respond { alert, response } => {
                self.respond(operator, *alert, *response, out)
            }
            ActionKind::HoldAll => self.hold_all(operator, out),
            ActionKind::ReleaseAll => self.release_all(operator, out),
        }
    }

    fn index_of(&self, id: AlertId) -> Result<usize, Refusal> {
        self.alerts.iter().rposition(|a| a.id == id).ok_or(Refusal::UnknownAlert(id))
    }

    fn claim(&mut self, operator: &str, id: AlertId, out: &mut Outputs) -> Result<(), Refusal> {
        let i = self.index_of(id)?;
        let (now, until) = (self.now, self.now + self.config.lease);
        let a = &mut self.alerts[i];
        if let Some(refusal) = final_refusal(a).or_else(|| held_by_other(a, operator)) {
            return Err(refusal);
        }
        let kind = if a.state == AlertState::Open {
            a.first_claimed_at.get_or_insert(now);
            ChangeKind::Claimed
        } else {
            ChangeKind::Renewed
        };
        a.state = AlertState::Claimed { by: operator.to_string(), until };
        publish(out, kind, now, a);
        Ok(())
    }

    fn release(&mut self, operator: &str, id: AlertId, out: &mut Outputs) -> Result<(), Refusal> {
        let i = self.index_of(id)?;
        let now = self.now;
        let a = &mut self.alerts[i];
        if let Some(refusal) = final_refusal(a) {
            return Err(refusal);
        }
        if a.state.holder() != Some(operator) {
            let holder = a.state.holder().map(str::to_string);
            return Err(Refusal::NotClaimedByYou { alert: id, holder });
        }
        a.state = AlertState::Open;
        publish(out, ChangeKind::Released, now, a);
        Ok(())
    }

    fn respond(
        &mut self,
        operator: &str,
        id: AlertId,
        response: Response,
        out: &mut Outputs,
    ) -> Result<(), Refusal> {
        let i = self.index_of(id)?;
        let a = &self.alerts[i];
        if let Some(refusal) = final_refusal(a).or_else(|| held_by_other(a, operator)) {
            return Err(refusal);
        }
        let not_allowed = Refusal::NotAllowed { alert: id, response: response.kind() };
        if !a.allowed.contains(response.kind()) {
            return Err(not_allowed);
        }
        let waypoint = match response {
            Response::InterveneSuggested => {
                Some(a.parameters.suggested_waypoint.ok_or(not_allowed)?)
            }
            Response::InterveneAt(p) => {
                self.rules.check(p).map_err(|problem| Refusal::Waypoint { alert: id, problem })?;
                Some(p)
            }
            Response::Supervise | Response::Cancel => None,
        };
        let parameters = a.parameters;
        let Some(task) = self.book(id.robot).map(|b| b.tasks.of_episode(id.episode)) else {
            return Err(Refusal::UnknownAlert(id));
        };
        let command = self.command(id, task, response, waypoint);
        let now = self.now;
        let a = &mut self.alerts[i];
        a.first_claimed_at.get_or_insert(now);
        a.state = AlertState::Responded {
            by: operator.to_string(),
            response,
            at: now,
            command_id: command.command_id,
        };
        publish(out, ChangeKind::Responded, now, a);
        if waypoint.is_some()
            && let Some(book) = self.book_mut(id.robot)
        {
            book.running = Some(RunningTask { episode: id.episode, parameters });
        }
        out.dispatch.push(Dispatch::Command(command));
        Ok(())
    }

    /// The command answering alert `id` with `response` (to `waypoint`, if
    /// it intervenes), with the next command id; `header.t` is the
    /// arbiter's `now` and `header.seq` counts the commands it made.
    fn command(
        &mut self,
        id: AlertId,
        task: HumanTask,
        response: Response,
        waypoint: Option<Point>,
    ) -> InterventionCommand {
        let header = Header { robot: id.robot, seq: self.commands_sent, t: self.now.0, sent_ns: 0 };
        self.commands_sent += 1;
        let mut command = InterventionCommand {
            header,
            command_id: self.next_id(),
            episode: id.episode,
            ..InterventionCommand::default()
        };
        match (waypoint, response) {
            (Some(waypoint), _) => {
                command.action = CommandAction::Intervene;
                command.waypoint = waypoint;
                command.gain = task.gain;
                command.eps = task.eps;
                command.timeout = task.timeout;
            }
            (None, Response::Cancel) => command.action = CommandAction::Cancel,
            (None, _) => command.action = CommandAction::Supervise,
        }
        command
    }

    fn next_id(&mut self) -> u64 {
        let id = self.next_command_id;
        self.next_command_id += 1;
        id
    }

    fn hold_all(&mut self, operator: &str, out: &mut Outputs) -> Result<(), Refusal> {
        if let Some(hold) = &self.hold {
            return Err(Refusal::AlreadyHolding { by: hold.by.clone() });
        }
        self.hold = Some(HoldStatus { by: operator.to_string(), since: self.now });
        self.dispatch_holds(HoldAction::Hold, operator, out);
        Ok(())
    }

    /// Any operator may end a hold: whoever sees that it is safe to go on.
    fn release_all(&mut self, operator: &str, out: &mut Outputs) -> Result<(), Refusal> {
        if self.hold.take().is_none() {
            return Err(Refusal::NotHolding);
        }
        self.dispatch_holds(HoldAction::Release, operator, out);
        Ok(())
    }

    fn dispatch_holds(&mut self, action: HoldAction, operator: &str, out: &mut Outputs) {
        for robot in 1..=self.robots.len() as u32 {
            let command_id = self.next_id();
            out.dispatch.push(Dispatch::Hold(HoldCommand {
                robot,
                command_id,
                action,
                by: operator.to_string(),
                at: self.now,
            }));
        }
    }
}
