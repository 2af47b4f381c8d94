//! `swarm operator`: answers the station's requests, as a scripted policy or
//! through a console for a person.
//!
//! It sleeps on the operator wake event. Every command it sends is re-sent
//! with the same id until the robot acknowledges it (early samples can be
//! lost while iceoryx2 connects; the robot applies an id once). The console
//! (`--interactive`) lists open requests and reads commands from stdin:
//! `[ROBOT] intervene X Y`, `[ROBOT] supervise`, `[ROBOT] cancel`,
//! `[ROBOT] accept` (the scenario's suggested task), `list`, `help`; without a
//! robot number a command answers the oldest open request. An unanswered
//! request is shown again every `remind` seconds.

use std::io::{BufRead, Write};
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::time::Duration;

use swarm_operator::ScriptedPolicy;
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, Publisher};
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::msg::{
    AckOutcome, CommandAck, CommandAction, Header, InterventionCommand, InterventionRequest,
    RequestAction,
};
use swarm_runtime::topic::Topic;

use super::{RoleError, bus_config};
use swarm_sim::lockstep::describe_command;

/// How to run the operator.
#[derive(Debug, Clone)]
pub struct OperatorOptions {
    /// Deployment domain.
    pub domain: String,
    /// Common start instant (ns since the epoch).
    pub start_ns: u64,
    /// Real-time speed-up.
    pub speed: f64,
    /// Read a person's answers from stdin instead of the scripted policy.
    pub interactive: bool,
    /// Re-show an unanswered request after this many wall seconds.
    pub remind: Duration,
    /// Re-send an unacknowledged command after this long.
    pub resend: Duration,
}

struct Pending {
    command: InterventionCommand,
    last_sent_ns: u64,
    sends: u32,
}

struct OpenRequest {
    request: InterventionRequest,
    shown_ns: u64,
}

/// Runs the operator until the horizon (plus a grace period) has passed.
pub fn run_operator(scenario: Arc<Scenario>, opts: &OperatorOptions) -> Result<(), RoleError> {
    let n = scenario.robot_count() as u32;
    let bus = Bus::open(&bus_config(&scenario, &opts.domain), "operator")?;
    let requests = bus.subscriber::<InterventionRequest>(&Topic::Request)?;
    let wake = bus.listener(&Topic::OperatorWake)?;
    let command_pubs: Vec<Publisher<InterventionCommand>> =
        (1..=n).map(|id| bus.publisher(&Topic::Command(id))).collect::<Result<_, _>>()?;
    let ack_subs = (1..=n)
        .map(|id| bus.subscriber::<CommandAck>(&Topic::CommandAck(id)))
        .collect::<Result<Vec<_>, _>>()?;
    let clock = SimClock::new(opts.start_ns, scenario.dt, opts.speed);
    let end_ns = clock.wall_ns(scenario.horizon) + 1_000_000_000;

    let mut policy = ScriptedPolicy::new(&scenario);
    let mut console = opts.interactive.then(Console::start);
    let mut open: Vec<OpenRequest> = Vec::new();
    let mut pending: Vec<Pending> = Vec::new();
    let mut answers: Vec<InterventionCommand> = Vec::new();
    let mut next_id = 1u64;
    let mut seq = 0u64;
    tracing::info!(interactive = opts.interactive, "operator ready");

    while now_ns() < end_ns {
        wake.wait(Duration::from_millis(10))?;
        if bus.terminated() {
            return Err(RoleError::Terminated);
        }
        let now = now_ns();
        let t = clock.sim_time(now).max(0.0);
        requests.drain(|r| {
            if console.is_none() {
                policy.on_request(r);
            }
            match r.action {
                RequestAction::Raise => {
                    open.retain(|o| o.request.header.robot != r.header.robot);
                    open.push(OpenRequest { request: *r, shown_ns: 0 });
                }
                RequestAction::Withdraw => {
                    open.retain(|o| {
                        !(o.request.header.robot == r.header.robot
                            && o.request.episode == r.episode)
                    });
                    if let Some(c) = console.as_mut() {
                        c.say(&format!(
                            "robot {} recovered by itself: request {} withdrawn",
                            r.header.robot, r.episode
                        ));
                    }
                }
            }
        })?;

        answers.clear();
        match console.as_mut() {
            None => policy.poll(t, &mut answers),
            Some(c) => {
                for o in open.iter_mut().filter(|o| {
                    o.shown_ns == 0 || now - o.shown_ns >= opts.remind.as_nanos() as u64
                }) {
                    c.show_request(&o.request, o.shown_ns != 0);
                    o.shown_ns = now;
                }
                c.read_answers(&scenario, &open, &mut answers)?;
            }
        }
        for mut cmd in answers.drain(..) {
            cmd.command_id = next_id;
            next_id += 1;
            open.retain(|o| o.request.header.robot != cmd.header.robot);
            pending.push(Pending { command: cmd, last_sent_ns: 0, sends: 0 });
        }

        for sub in &ack_subs {
            sub.drain(|a| {
                if let Some(i) = pending.iter().position(|p| p.command.command_id == a.command_id) {
                    let p = pending.swap_remove(i);
                    let msg = match a.outcome {
                        AckOutcome::Applied | AckOutcome::Duplicate => {
                            format!(
                                "robot {} applied command {} after {} send(s)",
                                a.header.robot, a.command_id, p.sends
                            )
                        }
                        AckOutcome::Rejected => {
                            format!(
                                "robot {} REJECTED command {}: {}",
                                a.header.robot,
                                a.command_id,
                                a.reason_str()
                            )
                        }
                    };
                    tracing::info!("{msg}");
                    if let Some(c) = console.as_mut() {
                        c.say(&msg);
                    }
                }
            })?;
        }

        for p in pending.iter_mut() {
            if p.sends == 0 || now - p.last_sent_ns >= opts.resend.as_nanos() as u64 {
                let robot = p.command.header.robot;
                let Some(publisher) =
                    (robot as usize).checked_sub(1).and_then(|i| command_pubs.get(i))
                else {
                    tracing::warn!(robot, "command for unknown robot dropped");
                    continue;
                };
                p.command.header.seq = seq;
                p.command.header.t = t;
                p.command.header.sent_ns = now_ns();
                seq += 1;
                publisher.publish(&p.command)?;
                if p.sends == 0 {
                    tracing::info!(t, "sent {}", describe_command(&p.command));
                } else {
                    tracing::info!(
                        t,
                        command = p.command.command_id,
                        sends = p.sends + 1,
                        "re-sent: no acknowledgement yet"
                    );
                }
                p.last_sent_ns = now;
                p.sends += 1;
            }
        }
    }
    if !pending.is_empty() {
        tracing::warn!(unacknowledged = pending.len(), "commands never acknowledged");
    }
    Ok(())
}

/// The terminal console: lines from stdin on a reader thread, so the
/// operator loop never blocks on a person.
struct Console {
    lines: Receiver<String>,
    closed: bool,
}

impl Console {
    fn start() -> Self {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::stdin().lock().lines() {
                match line {
                    Ok(l) => {
                        if tx.send(l).is_err() {
                            break;
                        }
                    }
                    Err(_) => break,
                }
            }
        });
        let c = Self { lines: rx, closed: false };
        c.say("operator console: type `help` for commands");
        c
    }

    fn say(&self, text: &str) {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{text}");
        let _ = out.flush();
    }

    fn show_request(&self, r: &InterventionRequest, again: bool) {
        self.say(&format!(
            "{}REQUEST robot {} episode {} at t = {:.2} s: decision information {:.3} m >= threshold {:.3} m, position ({:.2}, {:.2})",
            if again { "STILL OPEN: " } else { "" },
            r.header.robot,
            r.episode,
            r.header.t,
            r.decision_info,
            r.threshold,
            r.position[0],
            r.position[1]
        ));
    }

    fn read_answers(
        &mut self,
        scenario: &Scenario,
        open: &[OpenRequest],
        out: &mut Vec<InterventionCommand>,
    ) -> Result<(), RoleError> {
        loop {
            let line = match self.lines.try_recv() {
                Ok(l) => l,
                Err(TryRecvError::Empty) => return Ok(()),
                Err(TryRecvError::Disconnected) => {
                    if !self.closed {
                        self.closed = true;
                        tracing::info!("console input closed");
                    }
                    return Ok(());
                }
            };
            match parse_console_line(&line, scenario, open) {
                Ok(ConsoleAction::Command(cmd)) => out.push(cmd),
                Ok(ConsoleAction::List) => {
                    if open.is_empty() {
                        self.say("no open requests");
                    }
                    for o in open {
                        self.show_request(&o.request, true);
                    }
                }
                Ok(ConsoleAction::Help) => self.say(CONSOLE_HELP),
                Ok(ConsoleAction::Nothing) => {}
                Err(e) => self.say(&format!("? {e}")),
            }
        }
    }
}

const CONSOLE_HELP: &str = "commands (ROBOT optional: defaults to the oldest open request):\n  \
    [ROBOT] intervene X Y   send the robot to (X, Y) as a human task\n  \
    [ROBOT] accept          run the scenario's suggested human task\n  \
    [ROBOT] supervise       leave the robot to its own tasks\n  \
    [ROBOT] cancel          end a running human task\n  \
    list                    show open requests\n  \
    help                    this text";

/// What a console line asks for.
#[derive(Debug, Clone, PartialEq)]
pub enum ConsoleAction {
    /// Send this command (its id is assigned by the caller).
    Command(InterventionCommand),
    /// Show open requests.
    List,
    /// Show help.
    Help,
    /// An empty line.
    Nothing,
}

/// Parses one console line against the open requests.
pub fn parse_console_line(
    line: &str,
    scenario: &Scenario,
    open: &[impl AsRequest],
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
        Some(id) => open.iter().map(AsRequest::request).find(|r| r.header.robot == id),
        None => open.iter().map(AsRequest::request).next(),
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
    match words.as_slice() {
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
    Ok(ConsoleAction::Command(cmd))
}

/// Anything that holds an intervention request.
pub trait AsRequest {
    /// The request.
    fn request(&self) -> &InterventionRequest;
}

impl AsRequest for OpenRequest {
    fn request(&self) -> &InterventionRequest {
        &self.request
    }
}

impl AsRequest for InterventionRequest {
    fn request(&self) -> &InterventionRequest {
        self
    }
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

    fn command(line: &str, open: &[InterventionRequest]) -> Result<InterventionCommand, String> {
        match parse_console_line(line, &paper(), open)? {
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
        assert_eq!(parse_console_line("  ", &paper(), &open).unwrap(), ConsoleAction::Nothing);
    }
}
