//! The scripted operator of a scenario.
//!
//! [`ScriptedPolicy`] is the scripted person of a scenario: it answers an
//! alert raised on a threshold crossing for robot `j` with the scenario's
//! human task for `j` (the suggested waypoint) after the scenario's reaction
//! delay, or with `Supervise` when the scenario suggests none. The station
//! turns the answer into the command (with the task's gain, tolerance and
//! timeout). An alert that becomes final or that another operator claims
//! before the delay has passed is dropped unanswered. Time is the alerts'
//! time (sim time in lockstep), so answers are reproducible. It speaks the
//! same protocol as a person at the console: one respond action per alert.

use swarm_runtime::msg::{
    ActionCode, AlertCause, AlertId, AlertStateCode, AlertUpdate, ChangeCode, Header,
    OperatorAction, OperatorName, ResponseCode,
};
use swarm_runtime::scenario::Scenario;

use crate::ids::RequestIds;

/// The scripted operator.
#[derive(Debug, Clone)]
pub struct ScriptedPolicy {
    name: OperatorName,
    delay: f64,
    /// (due time, alert, answer), in raise order.
    pending: Vec<(f64, AlertId, ResponseCode)>,
    ids: RequestIds,
    seq: u64,
}

impl ScriptedPolicy {
    /// The policy of `scenario`, acting as `name`, numbering its requests
    /// from `ids`.
    pub fn new(scenario: &Scenario, name: OperatorName, ids: RequestIds) -> Self {
        Self { name, delay: scenario.operator.reaction_delay, pending: Vec::new(), ids, seq: 0 }
    }

    /// Takes one alert update.
    pub fn on_update(&mut self, u: &AlertUpdate) {
        let taken = u.state == AlertStateCode::Claimed && u.by != self.name;
        if u.is_final() || taken {
            self.pending.retain(|(_, id, _)| *id != u.id);
            return;
        }
        let fresh = matches!(u.change, ChangeCode::Raised | ChangeCode::Snapshot);
        let known = self.pending.iter().any(|(_, id, _)| *id == u.id);
        if !fresh || known || u.cause != AlertCause::Crossing || u.state != AlertStateCode::Open {
            return;
        }
        let answer = if u.allows(ResponseCode::InterveneSuggested) {
            ResponseCode::InterveneSuggested
        } else {
            ResponseCode::Supervise
        };
        self.pending.push((u.raised_at + self.delay, u.id, answer));
    }

    /// Moves the answers due by time `t` into `out` as respond actions.
    pub fn poll(&mut self, t: f64, out: &mut Vec<OperatorAction>) {
        let mut i = 0;
        while i < self.pending.len() {
            if self.pending[i].0 > t + 1e-9 {
                i += 1;
                continue;
            }
            let (_, alert, response) = self.pending.remove(i);
            out.push(OperatorAction {
                header: Header { robot: alert.robot, seq: self.seq, t, sent_ns: 0 },
                operator: self.name,
                request: self.ids.next_id(),
                action: ActionCode::Respond,
                alert,
                response,
                waypoint: [f64::NAN; 2],
            });
            self.seq += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn scenario(delay: f64) -> Scenario {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml"),
        )
        .unwrap()
        .replace("reaction_delay = 0.0", &format!("reaction_delay = {delay}"));
        Scenario::parse(&text, Path::new("paper.toml")).unwrap()
    }

    fn policy(delay: f64) -> ScriptedPolicy {
        let name = OperatorName::new("script").unwrap();
        ScriptedPolicy::new(&scenario(delay), name, RequestIds::new(0))
    }

    fn raised(robot: u32, t: f64, suggests: bool) -> AlertUpdate {
        let allowed = ResponseCode::Supervise.bit()
            | ResponseCode::InterveneAt.bit()
            | if suggests { ResponseCode::InterveneSuggested.bit() } else { 0 };
        AlertUpdate {
            header: Header { robot, t, ..Header::default() },
            id: AlertId { deployment_start_ns: 0, robot, episode: 1, revision: 0, shard: 0 },
            raised_at: t,
            allowed,
            ..AlertUpdate::default()
        }
    }

    #[test]
    fn answers_with_the_suggested_task_after_the_delay() {
        let mut p = policy(0.5);
        p.on_update(&raised(2, 6.0, true));
        let mut out = Vec::new();
        p.poll(6.4, &mut out);
        assert!(out.is_empty());
        p.poll(6.5, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(
            (out[0].action, out[0].response),
            (ActionCode::Respond, ResponseCode::InterveneSuggested)
        );
        assert_eq!(
            (out[0].alert.robot, out[0].request, out[0].operator.as_str()),
            (2, 1, "script")
        );
    }

    #[test]
    fn no_suggestion_is_supervised_and_taken_or_final_alerts_are_dropped() {
        let mut p = policy(1.0);
        p.on_update(&raised(1, 2.0, false));
        p.on_update(&raised(3, 2.0, true));
        let mut retracted = raised(3, 2.5, true);
        (retracted.change, retracted.state) = (ChangeCode::Retracted, AlertStateCode::Retracted);
        p.on_update(&retracted);
        let mut claimed = raised(1, 2.0, false);
        claimed.id.episode = 2;
        p.on_update(&claimed);
        (claimed.change, claimed.state) = (ChangeCode::Claimed, AlertStateCode::Claimed);
        claimed.by = OperatorName::new("ana").unwrap();
        p.on_update(&claimed);
        let mut out = Vec::new();
        p.poll(10.0, &mut out);
        assert_eq!(out.len(), 1, "{out:?}");
        assert_eq!((out[0].alert.robot, out[0].response), (1, ResponseCode::Supervise));
    }
}
