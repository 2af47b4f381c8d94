//! The operator console's language and its words, without any terminal:
//! what `swarm operator --interactive` reads and shows.
//!
//! A line is an answer (`[TARGET] accept`, `[TARGET] intervene X Y`,
//! `[TARGET] supervise`, `[TARGET] cancel`), a claim (`[TARGET] claim`,
//! `[TARGET] release`), `hold` (every robot stops and holds), `go` (release
//! the hold), `list` or `help`. TARGET is a robot number (its newest open
//! alert) or an alert id as shown (`r2-e1`); without it a line acts on the
//! oldest open alert nobody else holds. [`parse_console_line`] turns a line
//! into an action numbered by the operator's [`RequestIds`]; a bad line
//! costs no id. The station checks everything else (the waypoint's rules,
//! who holds the alert, what it allows) and its reply says why it refused.

use swarm_runtime::msg::{
    ActionCode, ActionReply, AlertId, AlertStateCode, AlertUpdate, ChangeCode, Header,
    OperatorAction, OperatorName, ResponseCode,
};

use crate::board::AlertBoard;
use crate::ids::RequestIds;

/// The console's help text.
pub const HELP: &str = "commands (TARGET optional: a robot number or an alert id like r2-e1;\n\
    without it: the oldest open alert nobody else holds):\n  \
    [TARGET] accept          answer: run the scenario's suggested human task\n  \
    [TARGET] intervene X Y   answer: send the robot to (X, Y) as a human task\n  \
    [TARGET] supervise       answer: leave the robot to its own tasks\n  \
    [TARGET] cancel          answer: end the robot's running human task\n  \
    [TARGET] claim           tell the others \"I have this one\" (renews your claim)\n  \
    [TARGET] release         give your claim back\n  \
    hold                     every robot stops and holds its position (e-stop)\n  \
    go                       release the hold: the robots move on\n  \
    list                     show the alerts not final\n  \
    help                     this text";

/// What a console line asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum ConsoleAction {
    /// Send this action (already numbered).
    Act(OperatorAction),
    /// Show the open alerts.
    List,
    /// Show help.
    Help,
    /// An empty line.
    Nothing,
}

/// Parses one console line of operator `me` against the open alerts; an
/// action it returns carries the next id of `ids`.
pub fn parse_console_line(
    line: &str,
    board: &AlertBoard,
    me: OperatorName,
    ids: &mut RequestIds,
) -> Result<ConsoleAction, String> {
    let mut words: Vec<&str> = line.split_whitespace().collect();
    let Some(first) = words.first().copied() else {
        return Ok(ConsoleAction::Nothing);
    };
    let mut action = OperatorAction { operator: me, ..OperatorAction::default() };
    match first {
        "list" => return Ok(ConsoleAction::List),
        "help" | "?" => return Ok(ConsoleAction::Help),
        "hold" | "go" if words.len() == 1 => {
            action.action =
                if first == "hold" { ActionCode::HoldAll } else { ActionCode::ReleaseAll };
            action.request = ids.next_id();
            return Ok(ConsoleAction::Act(action));
        }
        _ => {}
    }
    let target = target(first, board)?;
    if target.is_some() {
        words.remove(0);
    }
    let alert = match target {
        Some(t) => t,
        None => board
            .iter()
            .find(|u| u.state != AlertStateCode::Claimed || u.by == me)
            .map(|u| u.id)
            .ok_or("no open alert: wait for one, or `list`")?,
    };
    set_action(&mut action, &words, line)?;
    action.alert = alert;
    action.header = Header { robot: alert.robot, ..Header::default() };
    action.request = ids.next_id();
    Ok(ConsoleAction::Act(action))
}

/// The alert a first word names, if it names one (`None`: it is a verb).
fn target(word: &str, board: &AlertBoard) -> Result<Option<AlertId>, String> {
    if let Ok(robot) = word.parse::<u32>() {
        let alert = board.of_robot(robot).ok_or(format!("no open alert for robot {robot}"))?;
        return Ok(Some(alert.id));
    }
    if word.starts_with('r') && word.contains("-e") {
        return board
            .iter()
            .find(|u| u.id.to_string() == word)
            .map(|u| Some(u.id))
            .ok_or(format!("no open alert {word} (list shows them)"));
    }
    Ok(None)
}

/// Fills in what `action` asks from the words after the target.
fn set_action(action: &mut OperatorAction, words: &[&str], line: &str) -> Result<(), String> {
    let respond = |action: &mut OperatorAction, response| {
        action.action = ActionCode::Respond;
        action.response = response;
    };
    match words {
        ["intervene", x, y] => {
            let (Ok(x), Ok(y)) = (x.parse::<f64>(), y.parse::<f64>()) else {
                return Err("usage: [TARGET] intervene X Y (metres)".into());
            };
            if !(x.is_finite() && y.is_finite()) {
                return Err("usage: [TARGET] intervene X Y (finite metres)".into());
            }
            respond(action, ResponseCode::InterveneAt);
            action.waypoint = [x, y];
        }
        ["accept"] => respond(action, ResponseCode::InterveneSuggested),
        ["supervise"] => respond(action, ResponseCode::Supervise),
        ["cancel"] => respond(action, ResponseCode::Cancel),
        ["claim"] => action.action = ActionCode::Claim,
        ["release"] => action.action = ActionCode::Release,
        _ => return Err(format!("unknown command `{line}`: type `help`")),
    }
    Ok(())
}

fn answers(u: &AlertUpdate) -> String {
    let names: Vec<&str> = ResponseCode::ANSWERS
        .iter()
        .filter(|r| u.allows(**r))
        .map(|r| match r {
            ResponseCode::InterveneSuggested => "accept",
            ResponseCode::InterveneAt => "intervene X Y",
            ResponseCode::Supervise => "supervise",
            ResponseCode::Cancel => "cancel",
            ResponseCode::None => "",
        })
        .collect();
    names.join(", ")
}

/// How the console shows an alert update (`again`: a reminder of an alert
/// still open).
pub fn describe_update(u: &AlertUpdate, again: bool) -> String {
    let tier = snake_case(&format!("{:?}", u.tier));
    let id = u.id;
    match (u.change, again) {
        (_, true) => format!("STILL OPEN: ALERT {id} [{tier}] {}", u.title_str()),
        (ChangeCode::Raised | ChangeCode::Snapshot | ChangeCode::Escalated, false) => {
            let held = match u.state {
                AlertStateCode::Claimed => format!(" (claimed by {})", u.by),
                _ => String::new(),
            };
            let lead = if u.change == ChangeCode::Escalated { "ESCALATED " } else { "" };
            format!(
                "{lead}ALERT {id} [{tier}] {}{held}: {} answers: {}",
                u.title_str(),
                u.message_str(),
                answers(u)
            )
        }
        (ChangeCode::Claimed | ChangeCode::Renewed, false) => {
            format!("{id} claimed by {} until {:.2} s", u.by, u.until)
        }
        (ChangeCode::Released, false) => format!("{id} released by its holder: open again"),
        (ChangeCode::LeaseExpired, false) => format!("{id}: the claim lapsed: open again"),
        (ChangeCode::Responded, false) => format!(
            "{id} answered by {}: {} (command {})",
            u.by,
            snake_case(&format!("{:?}", u.response)),
            u.command_id
        ),
        (ChangeCode::Retracted, false) => {
            let why = match u.retract {
                swarm_runtime::msg::RetractCode::Recovered => {
                    format!("robot {} recovered by itself", id.robot)
                }
                swarm_runtime::msg::RetractCode::Superseded => {
                    format!("superseded by {}", u.superseded_by)
                }
                swarm_runtime::msg::RetractCode::HandedBack => {
                    format!("robot {} went back to its own shard", id.robot)
                }
                _ => "its human task ended".to_owned(),
            };
            format!("{id} retracted: {why}")
        }
        (ChangeCode::Expired, false) => format!("{id} expired unanswered"),
    }
}

/// A wire enum's variant name (its `Debug` form, `InterveneSuggested`) in
/// the words the consoles and the wire's JSON use (`intervene_suggested`).
pub fn snake_case(debug: &str) -> String {
    let mut out = String::with_capacity(debug.len() + 4);
    for (i, c) in debug.chars().enumerate() {
        if c.is_ascii_uppercase() {
            if i > 0 {
                out.push('_');
            }
            out.push(c.to_ascii_lowercase());
        } else {
            out.push(c);
        }
    }
    out
}

/// How the console shows the station's reply to one of its actions.
pub fn describe_reply(r: &ActionReply) -> String {
    let what = match r.action {
        ActionCode::Respond => format!("{} {}", snake_case(&format!("{:?}", r.response)), r.alert),
        ActionCode::HoldAll => "hold".into(),
        ActionCode::ReleaseAll => "go".into(),
        ActionCode::Snapshot => "snapshot".into(),
        other => format!("{} {}", snake_case(&format!("{other:?}")), r.alert),
    };
    if r.accepted {
        format!("ok: {what} (request {})", r.request)
    } else {
        format!("refused: {what}: {}", r.text_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn me() -> OperatorName {
        OperatorName::new("ana").unwrap()
    }

    fn alert(robot: u32, holder: Option<&str>) -> AlertUpdate {
        let mut u = AlertUpdate {
            header: Header { robot, t: 6.0, ..Header::default() },
            id: AlertId { deployment_start_ns: 1, robot, episode: 1, revision: 0, shard: 0 },
            raised_at: f64::from(robot),
            allowed: ResponseCode::InterveneSuggested.bit() | ResponseCode::Supervise.bit(),
            ..AlertUpdate::default()
        };
        if let Some(h) = holder {
            (u.state, u.by) = (AlertStateCode::Claimed, OperatorName::new(h).unwrap());
        }
        u.set_text("Robot needs a decision", "Decision information 3.1 m reached 3.002 m.");
        u
    }

    fn board(alerts: &[AlertUpdate]) -> AlertBoard {
        let mut b = AlertBoard::default();
        for a in alerts {
            b.apply(a);
        }
        b
    }

    fn act(line: &str, b: &AlertBoard) -> Result<OperatorAction, String> {
        match parse_console_line(line, b, me(), &mut RequestIds::new(0))? {
            ConsoleAction::Act(a) => Ok(a),
            other => Err(format!("{other:?}")),
        }
    }

    #[test]
    fn lines_become_actions_on_the_named_or_oldest_free_alert() {
        let b = board(&[alert(2, Some("bo")), alert(3, None)]);
        let a = act("accept", &b).unwrap();
        assert_eq!(
            (a.alert.robot, a.action, a.response),
            (3, ActionCode::Respond, ResponseCode::InterveneSuggested)
        );
        let a = act("2 intervene 14 9.5", &b).unwrap();
        assert_eq!(
            (a.alert.robot, a.response, a.waypoint),
            (2, ResponseCode::InterveneAt, [14.0, 9.5])
        );
        let a = act("r3-e1 claim", &b).unwrap();
        assert_eq!((a.alert.robot, a.action), (3, ActionCode::Claim));
        assert_eq!(act("hold", &b).unwrap().action, ActionCode::HoldAll);
        assert_eq!(act("go", &b).unwrap().action, ActionCode::ReleaseAll);
        assert_eq!(act("release", &b).unwrap().operator, me());
    }

    #[test]
    fn bad_lines_are_explained_and_cost_no_id() {
        let b = board(&[alert(2, None)]);
        assert!(act("9 supervise", &b).unwrap_err().contains("no open alert for robot 9"));
        assert!(act("r7-e1 accept", &b).unwrap_err().contains("no open alert r7-e1"));
        assert!(act("2 intervene nan 8", &b).unwrap_err().contains("usage"));
        assert!(act("2 intervene 14 x", &b).unwrap_err().contains("usage"));
        assert!(act("fly away", &b).unwrap_err().contains("help"));
        assert!(act("accept", &AlertBoard::default()).unwrap_err().contains("no open alert"));
        let mut ids = RequestIds::new(0);
        for line in ["list", "fly away", "9 cancel", "", "help"] {
            let _ = parse_console_line(line, &b, me(), &mut ids);
        }
        assert_eq!(ids.next_id(), 1);
    }

    #[test]
    fn updates_and_replies_read_as_one_line_each() {
        let u = alert(2, None);
        let shown = describe_update(&u, false);
        assert!(
            shown.starts_with("ALERT r2-e1 [info] Robot needs a decision: Decision"),
            "{shown}"
        );
        assert!(shown.ends_with("answers: accept, supervise"), "{shown}");
        assert!(describe_update(&u, true).starts_with("STILL OPEN: ALERT r2-e1"));
        let mut r = ActionReply {
            accepted: false,
            action: ActionCode::Claim,
            alert: u.id,
            ..Default::default()
        };
        r.set_text("alert r2-e1 is claimed by bo until 36.00 s");
        assert_eq!(
            describe_reply(&r),
            "refused: claim r2-e1: alert r2-e1 is claimed by bo until 36.00 s"
        );
    }
}
