//! `swarm operator`: answers the station's requests, as a scripted policy or
//! through a console for a person.
//!
//! It sleeps on the operator wake event. Each wake-up runs the same steps in
//! the same order: take the station's requests, collect the answers (from
//! the scripted policy, or from the console's lines), settle the robots'
//! acknowledgements, and send what is due. Every command waits in an
//! [`Outbox`] and is re-sent with the same id until the robot acknowledges
//! it (early samples can be lost while iceoryx2 connects; the robot applies
//! an id once). The console (`--interactive`, language in
//! [`swarm_operator::console`]) lists open requests and reads commands from
//! stdin; an unanswered request is shown again every `remind` seconds.

use std::io::{BufRead, Write};
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::time::Duration;

use swarm_operator::console::{self, ConsoleAction, OpenRequests, parse_console_line};
use swarm_operator::{CommandIds, ScriptedPolicy};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, Listener, Publisher, Subscriber};
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::msg::{
    AckOutcome, CommandAck, InterventionCommand, InterventionRequest, RequestAction,
};
use swarm_runtime::outbox::Outbox;
use swarm_runtime::topic::Topic;

use super::{RoleError, RunContext, per_robot};

/// How long the operator sleeps on its wake event at most.
const WAKE_TIMEOUT: Duration = Duration::from_millis(10);
/// How long past the horizon the operator keeps answering (wall ns).
const GRACE_NS: u64 = 1_000_000_000;

/// How to run the operator.
#[derive(Debug, Clone)]
pub struct OperatorOptions {
    /// Bus domain and common clock.
    pub run: RunContext,
    /// Read a person's answers from stdin instead of the scripted policy.
    pub interactive: bool,
    /// Re-show an unanswered request after this many wall seconds.
    pub remind: Duration,
    /// Re-send an unacknowledged command after this long.
    pub resend: Duration,
}

/// Runs the operator until the horizon (plus a grace period) has passed.
pub fn run_operator(scenario: Arc<Scenario>, opts: &OperatorOptions) -> Result<(), RoleError> {
    let mut operator = OperatorLoop::open(scenario, opts)?;
    while now_ns() < operator.end_ns {
        operator.tick()?;
    }
    if !operator.outbox.is_empty() {
        tracing::warn!(unacknowledged = operator.outbox.len(), "commands never acknowledged");
    }
    Ok(())
}

/// The operator's bus ports.
struct Ports {
    bus: Bus,
    requests: Subscriber<InterventionRequest>,
    wake: Listener,
    /// Robot `j`'s command publisher at `j - 1`.
    commands: Vec<Publisher<InterventionCommand>>,
    acks: Vec<Subscriber<CommandAck>>,
}

impl Ports {
    fn open(scenario: &Scenario, domain: &str) -> Result<Self, RoleError> {
        let n = scenario.robot_count();
        let bus = Bus::open(&BusConfig::for_scenario(scenario, domain), "operator")?;
        Ok(Self {
            requests: bus.subscriber(&Topic::Request)?,
            wake: bus.listener(&Topic::OperatorWake)?,
            commands: per_robot(n, |id| bus.publisher(&Topic::Command(id)))?,
            acks: per_robot(n, |id| bus.subscriber(&Topic::CommandAck(id)))?,
            bus,
        })
    }
}

/// Where the answers come from.
enum Answerer {
    /// The scenario's scripted person.
    Scripted(ScriptedPolicy),
    /// A person at the console.
    Person(Console),
}

/// The operator between wake-ups.
struct OperatorLoop<'a> {
    scenario: Arc<Scenario>,
    opts: &'a OperatorOptions,
    ports: Ports,
    clock: SimClock,
    /// Wall instant after which the operator stops.
    end_ns: u64,
    answerer: Answerer,
    open: OpenRequests,
    outbox: Outbox<u64, InterventionCommand>,
    /// This wake-up's answers; reused.
    answers: Vec<InterventionCommand>,
    /// Sequence number of the next command sent (re-sends included).
    seq: u64,
}

impl<'a> OperatorLoop<'a> {
    fn open(scenario: Arc<Scenario>, opts: &'a OperatorOptions) -> Result<Self, RoleError> {
        let ports = Ports::open(&scenario, &opts.run.domain)?;
        let clock = opts.run.clock(scenario.dt, 0);
        let answerer = if opts.interactive {
            Answerer::Person(Console::start())
        } else {
            Answerer::Scripted(ScriptedPolicy::new(&scenario))
        };
        tracing::info!(interactive = opts.interactive, "operator ready");
        Ok(Self {
            end_ns: clock.wall_ns(scenario.horizon) + GRACE_NS,
            answerer,
            open: OpenRequests::default(),
            outbox: Outbox::new(opts.resend),
            answers: Vec::new(),
            seq: 0,
            scenario,
            opts,
            ports,
            clock,
        })
    }

    /// Sleeps until woken, then runs one wake-up's steps in order.
    fn tick(&mut self) -> Result<(), RoleError> {
        self.ports.wake.wait(WAKE_TIMEOUT)?;
        if self.ports.bus.terminated() {
            return Err(RoleError::Terminated);
        }
        let now = now_ns();
        let t = self.clock.sim_time(now).max(0.0);
        self.take_requests()?;
        self.collect_answers(now, t);
        self.settle_acks()?;
        self.send_due(now, t)
    }

    /// Hands the station's new requests to the policy or the console.
    fn take_requests(&mut self) -> Result<(), RoleError> {
        let (answerer, open) = (&mut self.answerer, &mut self.open);
        self.ports.requests.drain(|r| {
            open.on_request(r);
            match answerer {
                Answerer::Scripted(policy) => policy.on_request(r),
                Answerer::Person(c) if r.action == RequestAction::Withdraw => c.say(&format!(
                    "robot {} recovered by itself: request {} withdrawn",
                    r.header.robot, r.episode
                )),
                Answerer::Person(_) => {}
            }
        })?;
        Ok(())
    }

    /// Puts the answers due at wall `now` (sim time `t`) into the outbox.
    fn collect_answers(&mut self, now: u64, t: f64) {
        self.answers.clear();
        match &mut self.answerer {
            Answerer::Scripted(policy) => policy.poll(t, &mut self.answers),
            Answerer::Person(c) => {
                self.open.remind(now, self.opts.remind, |r, again| {
                    c.say(&console::describe_request(r, again));
                });
                c.read_answers(&self.scenario, &self.open, &mut self.answers);
            }
        }
        for cmd in self.answers.drain(..) {
            self.open.answered(cmd.header.robot);
            self.outbox.push(cmd.command_id, cmd);
        }
    }

    /// Takes the acknowledged commands out of the outbox.
    fn settle_acks(&mut self) -> Result<(), RoleError> {
        let (outbox, answerer) = (&mut self.outbox, &self.answerer);
        for sub in &self.ports.acks {
            sub.drain(|a| {
                let Some(delivered) = outbox.acknowledge(&a.command_id) else {
                    return;
                };
                let msg = match a.outcome {
                    AckOutcome::Applied | AckOutcome::Duplicate => format!(
                        "robot {} applied command {} after {} send(s)",
                        a.header.robot, a.command_id, delivered.sends
                    ),
                    AckOutcome::Rejected => format!(
                        "robot {} REJECTED command {}: {}",
                        a.header.robot,
                        a.command_id,
                        a.reason_str()
                    ),
                };
                tracing::info!("{msg}");
                if let Answerer::Person(c) = answerer {
                    c.say(&msg);
                }
            })?;
        }
        Ok(())
    }

    /// Sends every command that was never sent or is due again at wall
    /// `now`, stamped with sim time `t`.
    fn send_due(&mut self, now: u64, t: f64) -> Result<(), RoleError> {
        let (commands, seq) = (&self.ports.commands, &mut self.seq);
        self.outbox.send_due(now, |cmd, send| {
            let robot = cmd.header.robot;
            let Some(publisher) = (robot as usize).checked_sub(1).and_then(|i| commands.get(i))
            else {
                tracing::warn!(robot, "command for unknown robot dropped");
                return Ok(false);
            };
            cmd.header.seq = *seq;
            cmd.header.t = t;
            cmd.header.sent_ns = now_ns();
            *seq += 1;
            publisher.publish(cmd)?;
            if send == 1 {
                tracing::info!(t, "sent {cmd}");
            } else {
                tracing::info!(
                    t,
                    command = cmd.command_id,
                    sends = send,
                    "re-sent: no acknowledgement yet"
                );
            }
            Ok::<_, RoleError>(true)
        })
    }
}

/// The terminal console: lines from stdin on a reader thread, so the
/// operator loop never blocks on a person.
struct Console {
    lines: Receiver<String>,
    closed: bool,
    ids: CommandIds,
}

impl Console {
    fn start() -> Self {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::stdin().lock().lines() {
                let Ok(l) = line else { break };
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        let c = Self { lines: rx, closed: false, ids: CommandIds::default() };
        c.say("operator console: type `help` for commands");
        c
    }

    fn say(&self, text: &str) {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{text}");
        let _ = out.flush();
    }

    /// Answers the lines typed since the last call; commands go to `out`.
    fn read_answers(
        &mut self,
        scenario: &Scenario,
        open: &OpenRequests,
        out: &mut Vec<InterventionCommand>,
    ) {
        loop {
            let line = match self.lines.try_recv() {
                Ok(l) => l,
                Err(TryRecvError::Empty) => return,
                Err(TryRecvError::Disconnected) => {
                    if !self.closed {
                        self.closed = true;
                        tracing::info!("console input closed");
                    }
                    return;
                }
            };
            match parse_console_line(&line, scenario, open, &mut self.ids) {
                Ok(ConsoleAction::Command(cmd)) => out.push(cmd),
                Ok(ConsoleAction::List) => {
                    if open.is_empty() {
                        self.say("no open requests");
                    }
                    for r in open.iter() {
                        self.say(&console::describe_request(r, true));
                    }
                }
                Ok(ConsoleAction::Help) => self.say(console::HELP),
                Ok(ConsoleAction::Nothing) => {}
                Err(e) => self.say(&format!("? {e}")),
            }
        }
    }
}
