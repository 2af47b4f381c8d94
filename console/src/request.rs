//! The page's requests: a JSON action (claim, release, respond, hold-all,
//! release-all) read, checked and turned into an [`OperatorAction`].
//!
//! Two steps, so that the HTTP side refuses what it can without the alert
//! board: [`ActionRequest::parse`] reads the body (malformed JSON, an
//! unknown field, action or response: 400), [`ActionRequest::to_action`]
//! checks it against the board and the arena (an alert not open: 404; an
//! answer the alert does not allow, a waypoint outside the arena or within
//! an obstacle's safety distance, by the station's own
//! [`WaypointRules`]: 400). The station checks everything
//! again: the console never decides, it only refuses early with a reason.
//!
//! ```
//! use swarm_console::request::ActionRequest;
//!
//! let r = ActionRequest::parse(br#"{"action": "claim", "alert": "r2-e1"}"#).unwrap();
//! assert_eq!(r.alert.as_deref(), Some("r2-e1"));
//! assert!(ActionRequest::parse(br#"{"action": "launch"}"#).is_err());
//! ```

use serde::Deserialize;
use swarm_operator::{AlertBoard, RequestIds};
use swarm_runtime::Scenario;
use swarm_runtime::msg::{ActionCode, AlertUpdate, OperatorAction, OperatorName, ResponseCode};
use swarm_station::alerts::WaypointRules;

/// Largest request body read (bytes); a larger one is refused unread.
pub const BODY_LIMIT: usize = 4096;

/// Why a request was refused before it reached the station.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RequestError {
    /// Unreadable or meaningless (HTTP 400).
    #[error("{0}")]
    Bad(String),
    /// No open alert of that id (HTTP 404).
    #[error("{0}")]
    NotFound(String),
}

/// What the page can ask for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionKind {
    /// Take the alert ("I have this one").
    Claim,
    /// Give the claim back.
    Release,
    /// Answer the alert.
    Respond,
    /// Every robot holds its position.
    HoldAll,
    /// The robots move on.
    ReleaseAll,
}

/// The answers the page can give.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Answer {
    /// The scenario's suggested human task.
    InterveneSuggested,
    /// A human task to the request's waypoint.
    InterveneAt,
    /// Leave the robot to its own tasks.
    Supervise,
    /// End the robot's running human task.
    Cancel,
}

impl Answer {
    fn code(self) -> ResponseCode {
        match self {
            Answer::InterveneSuggested => ResponseCode::InterveneSuggested,
            Answer::InterveneAt => ResponseCode::InterveneAt,
            Answer::Supervise => ResponseCode::Supervise,
            Answer::Cancel => ResponseCode::Cancel,
        }
    }
}

/// One request body of `POST /api/action`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActionRequest {
    /// What to do.
    pub action: ActionKind,
    /// The alert (claim, release, respond), as the page shows it (`r2-e1`).
    #[serde(default)]
    pub alert: Option<String>,
    /// The answer (respond).
    #[serde(default)]
    pub response: Option<Answer>,
    /// The waypoint of `intervene_at` (m).
    #[serde(default)]
    pub waypoint: Option<[f64; 2]>,
}

impl ActionRequest {
    /// Reads a request body.
    pub fn parse(body: &[u8]) -> Result<Self, RequestError> {
        if body.len() > BODY_LIMIT {
            return Err(RequestError::Bad(format!("request body over {BODY_LIMIT} bytes")));
        }
        serde_json::from_slice(body).map_err(|e| RequestError::Bad(format!("bad request: {e}")))
    }

    /// The action for the station, from operator `me` with the next id of
    /// `ids`, checked against the open alerts of `board` and the arena of
    /// `scenario`.
    pub fn to_action(
        &self,
        board: &AlertBoard,
        scenario: &Scenario,
        me: OperatorName,
        ids: &mut RequestIds,
    ) -> Result<OperatorAction, RequestError> {
        let mut action = OperatorAction { operator: me, ..OperatorAction::default() };
        match self.action {
            ActionKind::HoldAll | ActionKind::ReleaseAll => {
                if self.alert.is_some() || self.response.is_some() || self.waypoint.is_some() {
                    return Err(RequestError::Bad("hold_all and release_all take no alert".into()));
                }
                action.action = if self.action == ActionKind::HoldAll {
                    ActionCode::HoldAll
                } else {
                    ActionCode::ReleaseAll
                };
            }
            ActionKind::Claim | ActionKind::Release | ActionKind::Respond => {
                let alert = self.open_alert(board)?;
                action.alert = alert.id;
                action.action = match self.action {
                    ActionKind::Claim => ActionCode::Claim,
                    ActionKind::Release => ActionCode::Release,
                    _ => ActionCode::Respond,
                };
                if self.action == ActionKind::Respond {
                    let (response, waypoint) = self.answer(alert, scenario)?;
                    action.response = response;
                    action.waypoint = waypoint;
                } else if self.response.is_some() || self.waypoint.is_some() {
                    return Err(RequestError::Bad("only respond takes a response".into()));
                }
            }
        }
        action.request = ids.next_id();
        Ok(action)
    }

    /// The open alert the request names.
    fn open_alert<'b>(&self, board: &'b AlertBoard) -> Result<&'b AlertUpdate, RequestError> {
        let Some(name) = self.alert.as_deref() else {
            return Err(RequestError::Bad("this action needs an \"alert\"".into()));
        };
        board
            .iter()
            .find(|u| u.id.to_string() == name)
            .ok_or_else(|| RequestError::NotFound(format!("no open alert {name}")))
    }

    /// The answer and its waypoint (NaN unless `intervene_at`).
    fn answer(
        &self,
        alert: &AlertUpdate,
        scenario: &Scenario,
    ) -> Result<(ResponseCode, [f64; 2]), RequestError> {
        let Some(answer) = self.response else {
            return Err(RequestError::Bad("respond needs a \"response\"".into()));
        };
        let code = answer.code();
        if !alert.allows(code) {
            return Err(RequestError::Bad(format!(
                "{} does not allow {}",
                alert.id,
                swarm_operator::console::snake_case(&format!("{code:?}"))
            )));
        }
        match (answer, self.waypoint) {
            (Answer::InterveneAt, Some(w)) => match WaypointRules::new(scenario).check(w) {
                Ok(()) => Ok((code, w)),
                Err(problem) => Err(RequestError::Bad(format!("waypoint {problem}"))),
            },
            (Answer::InterveneAt, None) => {
                Err(RequestError::Bad("intervene_at needs a \"waypoint\": [x, y]".into()))
            }
            (_, Some(_)) => Err(RequestError::Bad("only intervene_at takes a waypoint".into())),
            (_, None) => Ok((code, [f64::NAN; 2])),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::msg::{AlertId, AlertStateCode, ChangeCode, Header};

    fn paper() -> Scenario {
        Scenario::parse(include_str!("../../deploy/scenarios/paper.toml"), "paper.toml".as_ref())
            .unwrap()
    }

    fn board() -> AlertBoard {
        let mut board = AlertBoard::default();
        board.apply(&AlertUpdate {
            header: Header { robot: 2, t: 6.23, ..Header::default() },
            change: ChangeCode::Raised,
            id: AlertId { deployment_start_ns: 1, robot: 2, episode: 1, revision: 0, shard: 0 },
            state: AlertStateCode::Open,
            allowed: ResponseCode::InterveneAt.bit() | ResponseCode::Supervise.bit(),
            raised_at: 6.23,
            ..AlertUpdate::default()
        });
        board
    }

    fn act(body: &str) -> Result<OperatorAction, RequestError> {
        let me = OperatorName::new("ana").unwrap();
        ActionRequest::parse(body.as_bytes())?.to_action(
            &board(),
            &paper(),
            me,
            &mut RequestIds::new(0),
        )
    }

    #[test]
    fn good_requests_become_actions() {
        let a = act(r#"{"action": "claim", "alert": "r2-e1"}"#).unwrap();
        assert_eq!((a.action, a.alert.robot, a.request), (ActionCode::Claim, 2, 1));
        let w = [16.0, 9.25];
        let body = format!(
            r#"{{"action": "respond", "alert": "r2-e1", "response": "intervene_at", "waypoint": [{}, {}]}}"#,
            w[0], w[1]
        );
        let a = act(&body).unwrap();
        assert_eq!(
            (a.action, a.response, a.waypoint),
            (ActionCode::Respond, ResponseCode::InterveneAt, w)
        );
        assert_eq!(act(r#"{"action": "hold_all"}"#).unwrap().action, ActionCode::HoldAll);
    }

    #[test]
    fn bad_requests_are_refused_with_a_reason() {
        let bad = |body: &str| match act(body) {
            Err(RequestError::Bad(why)) => why,
            other => panic!("{body}: {other:?}"),
        };
        assert!(bad("{").contains("bad request"));
        assert!(bad(r#"{"action": "claim", "alert": "r2-e1", "x": 1}"#).contains("unknown field"));
        assert!(bad(r#"{"action": "fly"}"#).contains("unknown variant"));
        assert!(bad(r#"{"action": "respond", "alert": "r2-e1"}"#).contains("needs a"));
        assert!(
            bad(r#"{"action": "respond", "alert": "r2-e1", "response": "cancel"}"#)
                .contains("does not allow cancel")
        );
        let far = r#"{"action": "respond", "alert": "r2-e1", "response": "intervene_at", "waypoint": [1e308, 0]}"#;
        assert!(bad(far).contains("outside the arena"), "{}", bad(far));
        let o = paper().obstacles[0].position;
        let near = format!(
            r#"{{"action": "respond", "alert": "r2-e1", "response": "intervene_at", "waypoint": [{}, {}]}}"#,
            o[0], o[1]
        );
        assert!(bad(&near).contains("safety distance"), "{}", bad(&near));
        assert!(bad(r#"{"action": "claim"}"#).contains("needs an"));
        assert!(
            bad(&format!(r#"{{"action": "claim", "alert": "{}"}}"#, "x".repeat(5000)))
                .contains("over 4096")
        );
        assert_eq!(
            act(r#"{"action": "claim", "alert": "r9-e1"}"#),
            Err(RequestError::NotFound("no open alert r9-e1".into()))
        );
    }
}
