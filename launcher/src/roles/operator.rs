//! `swarm operator --name NAME`: answers the station's alerts, as a
//! scripted policy, through a terminal console for a person, or through a
//! web console (`swarm console`: the page, see [`web`]). Several run side
//! by side on one deployment, each under its own name.
//!
//! It never commands a robot: it sends actions (claim, release, respond,
//! hold-all, release-all) on its own key, `operator/<NAME>/action`, and the
//! station arbitrates and commands. On start it asks the station for a
//! snapshot of every alert not final yet, so a console that joins late sees
//! them. It sleeps on the operator wake event (the station notifies after
//! each alert update or reply). Each wake-up runs the same steps in the
//! same order: apply the station's alert updates to its [`AlertBoard`],
//! read the replies to its own actions, collect new actions (from the
//! scripted policy, or from the console's lines), note the robots'
//! acknowledgements (shown at the console), and send what is due. Every
//! action waits in an [`Outbox`] and is re-sent with the same request id
//! until the station's reply arrives (the station answers a repeat with its
//! first answer).

use std::io::{BufRead, Write};
use std::net::SocketAddrV4;
use std::sync::Arc;
use std::sync::mpsc::{self, Receiver, TryRecvError};
use std::time::Duration;

use swarm_operator::console::{self, ConsoleAction, parse_console_line};
use swarm_operator::{AlertBoard, RequestIds, ScriptedPolicy};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, Listener, Notifier, Publisher, Subscriber};
use swarm_runtime::clock::{SimClock, now_ns};
use swarm_runtime::msg::{
    AckOutcome, ActionCode, ActionReply, AlertUpdate, CommandAck, Header, OperatorAction,
    OperatorName,
};
use swarm_runtime::outbox::Outbox;
use swarm_runtime::shard::Shard;
use swarm_runtime::topic::Topic;

use super::{RoleError, RunContext, per_robot};
use swarm_console::ConsoleServer;
use web::WebFront;

pub mod web;

/// How long the operator sleeps on its wake event at most.
const WAKE_TIMEOUT: Duration = Duration::from_millis(10);
/// How long past the horizon the operator keeps answering (wall ns).
const GRACE_NS: u64 = 1_000_000_000;

/// How to run the operator.
#[derive(Debug, Clone)]
pub struct OperatorOptions {
    /// Bus domain and common clock.
    pub run: RunContext,
    /// The operator's name (its action key; claims belong to it).
    pub name: OperatorName,
    /// Who answers.
    pub front: Front,
    /// Re-show an unanswered alert after this many wall seconds.
    pub remind: Duration,
    /// Re-send an unanswered action after this long.
    pub resend: Duration,
    /// The station shards whose alerts and replies it reads: every shard of
    /// the deployment ([`Shard::WHOLE`] alone for an unsharded station), so
    /// one operator sees the alerts of every shard as one list (alert ids
    /// carry their shard, and an action goes to the shard that owns its
    /// alert: each shard hears every operator and takes its own).
    pub shards: Vec<Shard>,
}

/// Who answers the alerts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Front {
    /// The scenario's scripted policy.
    Scripted,
    /// A person at this terminal (stdin and stdout).
    Terminal,
    /// People at the web console served on `listen`.
    Web {
        /// The address served (explicit unicast IPv4).
        listen: SocketAddrV4,
        /// The token every request must carry (required off loopback).
        token: Option<String>,
    },
}

/// Runs the operator until the horizon (plus a grace period) has passed
/// or it is told to stop.
///
/// An operator that joined a deployment can outlive it (it ends on its own
/// clock, at the same instant as the deployment's processes), after
/// `swarm up` cleaned the domain; so on the way out it removes what its
/// own node left, and the domain's files if no process of the domain is
/// alive any more (never disturbing a live one).
pub fn run_operator(scenario: Arc<Scenario>, opts: &OperatorOptions) -> Result<(), RoleError> {
    let result = OperatorLoop::open(scenario, opts).and_then(|mut operator| {
        let ticks = (|| -> Result<(), RoleError> {
            while now_ns() < operator.end_ns {
                operator.tick()?;
            }
            Ok(())
        })();
        operator.finish();
        ticks?;
        if !operator.outbox.is_empty() {
            tracing::warn!(
                unanswered = operator.outbox.len(),
                "actions the station never answered"
            );
        }
        Ok(())
    });
    if let Err(e) = Bus::clean(&opts.run.domain) {
        tracing::debug!("cleaning the domain on exit: {e}");
    }
    result
}

/// The operator's bus ports.
struct Ports {
    bus: Bus,
    /// One per shard, in [`OperatorOptions::shards`]' order.
    alerts: Vec<Subscriber<AlertUpdate>>,
    replies: Vec<Subscriber<ActionReply>>,
    wake: Listener,
    actions: Publisher<OperatorAction>,
    wake_station: Notifier,
    acks: Vec<Subscriber<CommandAck>>,
}

impl Ports {
    fn open(scenario: &Scenario, domain: &str, opts: &OperatorOptions) -> Result<Self, RoleError> {
        let (n, name) = (scenario.robot_count(), opts.name);
        let bus =
            Bus::open(&BusConfig::for_scenario(scenario, domain), &format!("operator-{name}"))?;
        let per_shard = |topic: fn(Shard) -> Topic| opts.shards.iter().map(move |&s| topic(s));
        Ok(Self {
            alerts: per_shard(Topic::Alerts)
                .map(|t| bus.subscriber(&t))
                .collect::<Result<_, _>>()?,
            replies: per_shard(Topic::Reply)
                .map(|t| bus.subscriber(&t))
                .collect::<Result<_, _>>()?,
            wake: bus.listener(&Topic::OperatorWake)?,
            actions: bus.publisher(&Topic::OperatorAction(name))?,
            wake_station: bus.notifier(&Topic::StationWake)?,
            acks: per_robot(n, |id| bus.subscriber(&Topic::CommandAck(id)))?,
            bus,
        })
    }
}

/// Where the actions come from.
enum Answerer {
    /// The scenario's scripted person.
    Scripted(ScriptedPolicy),
    /// A person at the console.
    Person(Console),
    /// People at the web console (boxed: the front holds a port per robot).
    Web(Box<WebFront>, ConsoleServer),
}

/// The operator between wake-ups.
struct OperatorLoop<'a> {
    opts: &'a OperatorOptions,
    ports: Ports,
    clock: SimClock,
    /// Wall instant after which the operator stops.
    end_ns: u64,
    answerer: Answerer,
    board: AlertBoard,
    outbox: Outbox<u64, OperatorAction>,
    /// This wake-up's new actions; reused.
    actions: Vec<OperatorAction>,
    /// Sequence number of the next action sent (re-sends included).
    seq: u64,
}

impl<'a> OperatorLoop<'a> {
    fn open(scenario: Arc<Scenario>, opts: &'a OperatorOptions) -> Result<Self, RoleError> {
        let ports = Ports::open(&scenario, &opts.run.domain, opts)?;
        let clock = opts.run.clock(scenario.dt, 0);
        // Above every id an earlier process of this name used (see RequestIds).
        let mut ids = RequestIds::new(now_ns());
        let snapshot = OperatorAction {
            operator: opts.name,
            request: ids.next_id(),
            action: ActionCode::Snapshot,
            ..OperatorAction::default()
        };
        let answerer = match &opts.front {
            Front::Terminal => Answerer::Person(Console::start(opts.name, ids)),
            Front::Scripted => Answerer::Scripted(ScriptedPolicy::new(&scenario, opts.name, ids)),
            Front::Web { listen, token } => {
                let front =
                    WebFront::open(&ports.bus, scenario.clone(), opts.name, ids, &opts.shards)?;
                let server = ConsoleServer::start(front.hub(), *listen, token.clone())
                    .map_err(|e| RoleError::BadInput(e.to_string()))?;
                tracing::info!(url = %server.url(), "web console ready");
                Answerer::Web(Box::new(front), server)
            }
        };
        let mut outbox = Outbox::new(opts.resend);
        outbox.push(snapshot.request, snapshot);
        tracing::info!(name = %opts.name, front = ?opts.front, "operator ready");
        Ok(Self {
            end_ns: clock.wall_ns(scenario.horizon) + GRACE_NS,
            answerer,
            board: AlertBoard::default(),
            outbox,
            actions: Vec::new(),
            seq: 0,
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
        self.take_updates()?;
        self.take_replies()?;
        self.collect_actions(now, t);
        self.show_acks()?;
        if let Answerer::Web(front, _) = &mut self.answerer {
            front.observe(&self.board, now)?;
        }
        self.send_due(now, t)
    }

    /// Ends what the front end started: at the end of the run the web
    /// console's last frame says the run is over (its pages stop); a console
    /// stopped before that (a signal, a restart) only closes its streams, so
    /// its pages reconnect to the console that takes its place.
    fn finish(&mut self) {
        if let Answerer::Web(front, server) = &mut self.answerer {
            let now = now_ns();
            let run_over = now >= self.end_ns;
            front.finish(&self.board, now, run_over);
            if run_over {
                // Time for the pages to receive the last frame.
                std::thread::sleep(Duration::from_millis(300));
            }
            server.stop();
        }
    }

    /// Applies the station's alert updates to the board and hands them to
    /// the policy or the console.
    fn take_updates(&mut self) -> Result<(), RoleError> {
        let (answerer, board) = (&mut self.answerer, &mut self.board);
        for alerts in &self.ports.alerts {
            Self::take_shard_updates(alerts, answerer, board)?;
        }
        Ok(())
    }

    /// [`OperatorLoop::take_updates`] of one shard's topic.
    fn take_shard_updates(
        alerts: &Subscriber<AlertUpdate>,
        answerer: &mut Answerer,
        board: &mut AlertBoard,
    ) -> Result<(), RoleError> {
        alerts.drain(|u| {
            let changed = board.apply(u);
            match answerer {
                Answerer::Scripted(policy) => policy.on_update(u),
                Answerer::Person(c) if changed => c.say(&console::describe_update(u, false)),
                Answerer::Person(_) => {}
                Answerer::Web(front, _) => front.on_update(u, changed),
            }
            if changed {
                tracing::info!(alert = %u.id, change = ?u.change, by = %u.by, "alert update");
            }
        })?;
        Ok(())
    }

    /// Takes the replies to this operator's actions out of the outbox.
    fn take_replies(&mut self) -> Result<(), RoleError> {
        let (outbox, answerer, me) = (&mut self.outbox, &mut self.answerer, self.opts.name);
        for replies in &self.ports.replies {
            replies.drain(|r| {
                // A hold-all or snapshot is answered by every shard: the
                // first answer settles it.
                if r.operator != me || outbox.acknowledge(&r.request).is_none() {
                    return;
                }
                let line = console::describe_reply(r);
                if r.accepted {
                    tracing::info!(request = r.request, "{line}");
                } else {
                    tracing::warn!(request = r.request, "{line}");
                }
                match answerer {
                    Answerer::Person(c) => c.say(&line),
                    Answerer::Web(front, _) => front.on_reply(r),
                    Answerer::Scripted(_) => {}
                }
            })?;
        }
        Ok(())
    }

    /// Puts the actions due at wall `now` (sim time `t`) into the outbox.
    fn collect_actions(&mut self, now: u64, t: f64) {
        self.actions.clear();
        match &mut self.answerer {
            Answerer::Scripted(policy) => policy.poll(t, &mut self.actions),
            Answerer::Person(c) => {
                self.board.remind(now, self.opts.remind, |u, again| {
                    if again {
                        c.say(&console::describe_update(u, true));
                    }
                });
                c.read_actions(&self.board, &mut self.actions);
            }
            Answerer::Web(front, _) => front.read_actions(&self.board, &mut self.actions),
        }
        for action in self.actions.drain(..) {
            self.outbox.push(action.request, action);
        }
    }

    /// Shows what the robots did with the station's commands (the console
    /// follows its answers to the robot).
    fn show_acks(&mut self) -> Result<(), RoleError> {
        let answerer = &self.answerer;
        for sub in &self.ports.acks {
            sub.drain(|a| {
                let c = match answerer {
                    Answerer::Person(c) => c,
                    Answerer::Web(front, _) => return front.on_ack(a),
                    Answerer::Scripted(_) => return,
                };
                match a.outcome {
                    AckOutcome::Applied => {
                        c.say(&format!("robot {} applied command {}", a.header.robot, a.command_id))
                    }
                    AckOutcome::Rejected => c.say(&format!(
                        "robot {} REJECTED command {}: {}",
                        a.header.robot,
                        a.command_id,
                        a.reason_str()
                    )),
                    AckOutcome::Duplicate => {}
                }
            })?;
        }
        Ok(())
    }

    /// Sends every action never sent or due again at wall `now`, stamped
    /// with sim time `t`, and wakes the station if anything went out.
    fn send_due(&mut self, now: u64, t: f64) -> Result<(), RoleError> {
        let (publisher, seq) = (&self.ports.actions, &mut self.seq);
        let mut sent = 0;
        self.outbox.send_due(now, |action, send| {
            action.header = Header { seq: *seq, t, sent_ns: now_ns(), ..action.header };
            *seq += 1;
            publisher.publish(action)?;
            sent += 1;
            if send == 1 {
                tracing::info!(t, request = action.request, action = ?action.action, alert = %action.alert, "sent");
            } else {
                tracing::info!(request = action.request, sends = send, "re-sent: no reply yet");
            }
            Ok::<_, RoleError>(true)
        })?;
        if sent > 0 {
            self.ports.wake_station.notify()?;
        }
        Ok(())
    }
}

/// The terminal console: lines from stdin on a reader thread, so the
/// operator loop never blocks on a person.
struct Console {
    name: OperatorName,
    lines: Receiver<String>,
    closed: bool,
    ids: RequestIds,
}

impl Console {
    fn start(name: OperatorName, ids: RequestIds) -> Self {
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::stdin().lock().lines() {
                let Ok(l) = line else { break };
                if tx.send(l).is_err() {
                    break;
                }
            }
        });
        let c = Self { name, lines: rx, closed: false, ids };
        c.say(&format!("operator console of {name}: type `help` for commands"));
        c
    }

    fn say(&self, text: &str) {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "{text}");
        let _ = out.flush();
    }

    /// Turns the lines typed since the last call into actions in `out`.
    fn read_actions(&mut self, board: &AlertBoard, out: &mut Vec<OperatorAction>) {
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
            match parse_console_line(&line, board, self.name, &mut self.ids) {
                Ok(ConsoleAction::Act(action)) => out.push(action),
                Ok(ConsoleAction::List) => {
                    if board.is_empty() {
                        self.say("no open alerts");
                    }
                    for u in board.iter() {
                        self.say(&console::describe_update(u, false));
                    }
                }
                Ok(ConsoleAction::Help) => self.say(console::HELP),
                Ok(ConsoleAction::Nothing) => {}
                Err(e) => self.say(&format!("? {e}")),
            }
        }
    }
}
