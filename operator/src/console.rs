//! The operator console's language and its list of open requests, without
//! any terminal: what `swarm operator --interactive` reads and shows.
//!
//! A line is `[ROBOT] intervene X Y`, `[ROBOT] accept` (the scenario's
//! suggested task), `[ROBOT] supervise`, `[ROBOT] cancel`, `list` or `help`;
//! without a robot number a command answers the oldest open request.
//! [`parse_console_line`] checks a line against the scenario (the robot
//! exists, the waypoint is free) and numbers every command it returns with
//! the operator's [`CommandIds`]; a bad line costs no id.

use std::time::Duration;

use swarm_runtime::msg::{
    CommandAction, Header, InterventionCommand, InterventionRequest, RequestAction,
};
use swarm_runtime::scenario::Scenario;

use crate::ids::CommandIds;

/// The console's help text.
pub const HELP: &str = "commands (ROBOT optional: defaults to the oldest open request):\n  \
    [ROBOT] intervene X Y   send the robot to (X, Y) as a human task\n  \
    [ROBOT] accept          run the scenario's suggested human task\n  \
    [ROBOT] supervise       leave the robot to its own tasks\n  \
    [ROBOT] cancel          end a running human task\n  \
    list                    show open requests\n  \
    help                    this text";

/// What a console line asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum ConsoleAction {
    /// Send this command (already numbered).
    Command(InterventionCommand),
    /// Show open requests.
    List,
    /// Show help.
    Help,
    /// An empty line.
    Nothing,
}

/// One request waiting for an answer.
#[derive(Debug, Clone, Copy)]
struct OpenRequest {
    request: InterventionRequest,
    /// When it was last shown (wall ns); 0 before it was shown.
    shown_ns: u64,
}

/// The requests waiting for a person's answer, oldest first: at most one per
/// robot (a new raise replaces the robot's older one).
#[derive(Debug, Clone, Default)]
pub struct OpenRequests {
    open: Vec<OpenRequest>,
}

impl OpenRequests {
    /// Takes a request from the station: a raise opens it, a withdraw closes
    /// the robot's request of that episode.
    pub fn on_request(&mut self, r: &InterventionRequest) {
        let robot = r.header.robot;
        match r.action {
            RequestAction::Raise => {
                self.open.retain(|o| o.request.header.robot != robot);
                self.open.push(OpenRequest { request: *r, shown_ns: 0 });
            }
            RequestAction::Withdraw => self
                .open
                .retain(|o| !(o.request.header.robot == robot && o.request.episode == r.episode)),
        }
    }

    /// A command for `robot` was sent: its request is answered.
    pub fn answered(&mut self, robot: u32) {
        self.open.retain(|o| o.request.header.robot != robot);
    }

    /// The open requests, oldest first.
    pub fn iter(&self) -> impl Iterator<Item = &InterventionRequest> {
        self.open.iter().map(|o| &o.request)
    }

    /// Whether no request is open.
    pub fn is_empty(&self) -> bool {
        self.open.is_empty()
    }

    /// Hands `show` every request not shown yet (`again` false) or last shown
    /// at least `every` before wall instant `now_ns` (`again` true), and
    /// notes it shown at `now_ns`.
    pub fn remind(
        &mut self,
        now_ns: u64,
        every: Duration,
        mut show: impl FnMut(&InterventionRequest, bool),
    ) {
        let every_ns = u64::try_from(every.as_nanos()).unwrap_or(u64::MAX);
        for o in &mut self.open {
            if o.shown_ns == 0 || now_ns.saturating_sub(o.shown_ns) >= every_ns {
                show(&o.request, o.shown_ns != 0);
                o.shown_ns = now_ns;
            }
        }
    }
}

/// How the console shows a request (`again`: it was shown before).
pub fn describe_request(r: &InterventionRequest, again: bool) -> String {
    format!(
        "{}REQUEST robot {} episode {} at t = {:.2} s: decision information {:.3} m >= threshold {:.3} m, position ({:.2}, {:.2})",
        if again { "STILL OPEN: " } else { "" },
        r.header.robot,
        r.episode,
        r.header.t,
        r.decision_info,
        r.threshold,
        r.position[0],
        r.position[1]
    )
}

/// Parses one console line against the open requests; a command it returns
/// carries the next id of `ids`.
pub fn parse_console_line(
    line: &str,
    scenario: &Scenario,
    open: &OpenRequests,
    ids: &mut CommandIds,
) -> Result<ConsoleAction, String> {
    let mut words: Vec<&str> = line.split_whitespace().collect();
    let Some(first) = words.first() else {
        return Ok(ConsoleAction::Nothing);
    };
    match *first {
        "list" => return Ok(ConsoleAction::List),
        "help" | "?" => return Ok(ConsoleAction::Help),
        _ => {}
    }
    let robot: Option<u32> = first.parse().ok();
    if robot.is_some() {
        words.remove(0);
    }
    let request = match robot {
        Some(id) => open.iter().find(|r| r.header.robot == id),
        None => open.iter().next(),
    };
    let robot = match (robot, request) {
        (Some(id), _) => id,
        (None, Some(r)) => r.header.robot,
        (None, None) => return Err("no open request: name the robot, e.g. `2 cancel`".into()),
    };
    if scenario.robot(robot).is_none() {
        return Err(format!("robot {robot} does not exist (1..={})", scenario.robot_count()));
    }
    let mut cmd = InterventionCommand {
        header: Header { robot, ..Header::default() },
        episode: request.map_or(0, |r| r.episode),
        gain: scenario.control.lambda_human,
        eps: scenario.human_task(robot).map_or(0.075, |t| t.eps),
        timeout: scenario.human_task(robot).and_then(|t| t.timeout).unwrap_or(0.0),
        ..InterventionCommand::default()
    };
    set_action(&mut cmd, &words, line, scenario)?;
    ids.assign(&mut cmd);
    Ok(ConsoleAction::Command(cmd))
}

/// Fills in the action part of `cmd` (for `cmd.header.robot`) from the words
/// after the robot number.
fn set_action(
    cmd: &mut InterventionCommand,
    words: &[&str],
    line: &str,
    scenario: &Scenario,
) -> Result<(), String> {
    let robot = cmd.header.robot;
    match words {
        ["intervene", x, y] => {
            let (x, y) = (x.parse::<f64>(), y.parse::<f64>());
            let (Ok(x), Ok(y)) = (x, y) else {
                return Err("usage: [ROBOT] intervene X Y (metres)".into());
            };
            if let Some(problem) = scenario.waypoint_problem([x, y]) {
                return Err(format!("not a waypoint: {problem}"));
            }
            cmd.action = CommandAction::Intervene;
            cmd.waypoint = [x, y];
        }
        ["accept"] => {
            let Some(task) = scenario.human_task(robot) else {
                return Err(format!(
                    "the scenario suggests no task for robot {robot}: use intervene X Y"
                ));
            };
            cmd.action = CommandAction::Intervene;
            cmd.waypoint = task.waypoint;
            cmd.gain = task.gain.unwrap_or(scenario.control.lambda_human);
        }
        ["supervise"] => cmd.action = CommandAction::Supervise,
        ["cancel"] => cmd.action = CommandAction::Cancel,
        _ => return Err(format!("unknown command `{line}`: type `help`")),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn paper() -> Scenario {
        Scenario::load(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/scenarios/paper.toml"),
        )
        .unwrap()
    }

    fn request(robot: u32) -> InterventionRequest {
        InterventionRequest {
            header: Header { robot, ..Header::default() },
            episode: 1,
            ..InterventionRequest::default()
        }
    }

    fn open(requests: &[InterventionRequest]) -> OpenRequests {
        let mut open = OpenRequests::default();
        for r in requests {
            open.on_request(r);
        }
        open
    }

    fn parse(line: &str, requests: &[InterventionRequest]) -> Result<ConsoleAction, String> {
        parse_console_line(line, &paper(), &open(requests), &mut CommandIds::default())
    }

    fn command(
        line: &str,
        requests: &[InterventionRequest],
    ) -> Result<InterventionCommand, String> {
        match parse(line, requests)? {
            ConsoleAction::Command(c) => Ok(c),
            other => Err(format!("{other:?}")),
        }
    }

    #[test]
    fn console_commands_answer_the_oldest_request_or_the_named_robot() {
        let open = [request(2), request(3)];
        let c = command("intervene 14 9", &open).unwrap();
        assert_eq!(
            (c.header.robot, c.action, c.waypoint),
            (2, CommandAction::Intervene, [14.0, 9.0])
        );
        let c = command("3 supervise", &open).unwrap();
        assert_eq!((c.header.robot, c.action), (3, CommandAction::Supervise));
        let c = command("accept", &open).unwrap();
        assert_eq!((c.waypoint, c.eps), ([14.0, 9.0], 0.075));
        assert_eq!(command("1 cancel", &[]).unwrap().action, CommandAction::Cancel);
    }

    #[test]
    fn console_rejects_bad_lines() {
        let open = [request(2)];
        assert!(command("intervene 13 8", &open).unwrap_err().contains("inside obstacles"));
        assert!(command("intervene nan 8", &open).is_err());
        assert!(command("intervene 100 8", &open).unwrap_err().contains("outside the arena"));
        assert!(command("9 supervise", &open).unwrap_err().contains("does not exist"));
        assert!(command("cancel", &[]).unwrap_err().contains("no open request"));
        assert!(command("1 accept", &open).unwrap_err().contains("suggests no task"));
        assert!(command("fly away", &open).unwrap_err().contains("help"));
        assert!(command("2 intervene 14 x", &open).unwrap_err().contains("usage"));
        assert_eq!(parse("  ", &open).unwrap(), ConsoleAction::Nothing);
        assert_eq!(parse("list", &open).unwrap(), ConsoleAction::List);
        assert_eq!(parse("help", &open).unwrap(), ConsoleAction::Help);
        assert_eq!(parse("?", &open).unwrap(), ConsoleAction::Help);
    }

    #[test]
    fn only_commands_take_an_id() {
        let (scenario, open) = (paper(), open(&[request(2)]));
        let mut ids = CommandIds::default();
        for line in ["list", "fly away", "9 cancel", ""] {
            let _ = parse_console_line(line, &scenario, &open, &mut ids);
        }
        let ids: Vec<u64> = ["supervise", "2 cancel"]
            .iter()
            .map(|line| match parse_console_line(line, &scenario, &open, &mut ids) {
                Ok(ConsoleAction::Command(c)) => c.command_id,
                other => panic!("{other:?}"),
            })
            .collect();
        assert_eq!(ids, [1, 2]);
    }

    #[test]
    fn open_requests_follow_raises_withdraws_and_answers() {
        let mut open = open(&[request(2), request(3)]);
        let mut again = request(2);
        again.episode = 2;
        open.on_request(&again);
        assert_eq!(
            open.iter().map(|r| (r.header.robot, r.episode)).collect::<Vec<_>>(),
            [(3, 1), (2, 2)]
        );
        let mut withdraw = request(2);
        withdraw.action = RequestAction::Withdraw;
        open.on_request(&withdraw);
        assert_eq!(open.iter().count(), 2, "an older episode's withdraw closes nothing");
        withdraw.episode = 2;
        open.on_request(&withdraw);
        open.answered(3);
        assert!(open.is_empty());
    }

    #[test]
    fn unanswered_requests_are_shown_again_after_the_reminder_interval() {
        let mut open = open(&[request(2)]);
        let mut shown = Vec::new();
        let every = Duration::from_secs(5);
        for now in [100, 101, 100 + 5_000_000_000, 100 + 6_000_000_000] {
            open.remind(now, every, |r, again| shown.push((now, r.header.robot, again)));
        }
        assert_eq!(shown, [(100, 2, false), (5_000_000_100, 2, true)]);
        assert!(describe_request(&request(2), true).starts_with("STILL OPEN: REQUEST robot 2"));
    }
}
