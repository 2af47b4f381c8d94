//! The station's alert ports: what connects its [`AlertDesk`] to the bus.
//!
//! - **Operators' actions** come on one key per operator name. On a host
//!   the station listens from the start to the names it is given (those
//!   `swarm up` starts and the manifest declares); any other name may act
//!   too, so a thread of its own lists the domain's services every
//!   [`DISCOVERY_PERIOD`] and hands the station each new operator name, to
//!   which it subscribes; the service history hands it what was sent before
//!   it subscribed. Listing reads every service's static file (measured:
//!   about 3 % of a core at 4 Hz on the paper deployment, against 1 % for
//!   the whole station without it; with 64 robots one listing stalled the
//!   station long enough to lose samples when it ran in the station's loop),
//!   hence the known names, the slow period and the thread: an operator
//!   that joins is heard within the period. Across hosts the bridge creates the service of
//!   every name the manifest declares.
//! - **Alert updates and replies** are published as the desk produces them,
//!   each stamped with the station's own sequence number and send instant.
//! - **Commands** (the desk's, exactly one per accepted response) wait in an
//!   [`Outbox`] and are re-sent with the same id until the robot's ack
//!   arrives: the station is the one process that commands robots.
//!
//! From each accepted response's send stamp (the operator's) to the publish
//! of its command (the station's) is measured into
//! [`DeskPorts::action_to_command`].

use std::sync::mpsc::{self, Receiver};
use std::time::Duration;

use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, BusError, Publisher, Subscriber};
use swarm_runtime::clock::now_ns;
use swarm_runtime::latency::LatencyHistogram;
use swarm_runtime::msg::{
    ActionCode, ActionReply, AlertUpdate, ChangeCode, CommandAck, InterventionCommand,
    OperatorAction, OperatorName,
};
use swarm_runtime::outbox::Outbox;
use swarm_runtime::shard::Shard;
use swarm_runtime::topic::Topic;
use swarm_sim::desk::AlertDesk;
use swarm_sim::record::EventRow;

use super::shard::ShardScope;
use crate::roles::per_robot_where;

/// How often the station looks for operators' action services.
const DISCOVERY_PERIOD: Duration = Duration::from_secs(2);

/// Most operator names the station listens to: bounds the ports a flood
/// of made-up names can make it open (each is a subscriber and its memory).
const MAX_OPERATORS: usize = 64;

/// The station's alert ports.
pub(super) struct DeskPorts {
    /// Operator names the discovery thread found, not yet subscribed to.
    found: Receiver<OperatorName>,
    alerts: Publisher<AlertUpdate>,
    replies: Publisher<ActionReply>,
    /// Robot `j`'s command publisher at `j - 1` (`None`: a robot this
    /// shard does not watch).
    commands: Vec<Option<Publisher<InterventionCommand>>>,
    actions: Vec<(OperatorName, Subscriber<OperatorAction>)>,
    outbox: Outbox<u64, InterventionCommand>,
    /// `header.seq` of the next alert update and reply: each topic counts its own.
    update_seq: u64,
    reply_seq: u64,
    /// (command id, the answering action's send stamp) awaiting their first send.
    awaiting: Vec<(u64, u64)>,
    /// From an accepted response's send stamp to its command's publish.
    pub(super) action_to_command: LatencyHistogram,
    /// Actions drained (all operators).
    pub(super) actions_received: u64,
    /// This station's incarnation, stamped on every command: its start instant (ns).
    incarnation: u64,
    /// The shard it is: it takes the actions on its own alerts only.
    shard: Shard,
}

impl DeskPorts {
    /// Opens the ports on `bus`; commands are re-sent every `resend`.
    pub(super) fn open(
        bus: &Bus,
        scenario: &Scenario,
        resend: Duration,
        scope: &ShardScope,
    ) -> Result<Self, BusError> {
        let (n, shard) = (scenario.robot_count(), scope.id);
        Ok(Self {
            found: spawn_discovery(bus.config().clone(), scenario.name.clone()),
            alerts: bus.publisher(&Topic::Alerts(shard))?,
            replies: bus.publisher(&Topic::Reply(shard))?,
            shard,
            commands: per_robot_where(
                n,
                |id| scope.watches(id),
                |id| bus.publisher(&Topic::Command(id)),
            )?,
            actions: Vec::new(),
            outbox: Outbox::new(resend),
            update_seq: 0,
            reply_seq: 0,
            awaiting: Vec::new(),
            action_to_command: LatencyHistogram::new(),
            actions_received: 0,
            incarnation: now_ns(),
        })
    }

    /// Subscribes to the operators the discovery thread found since the
    /// last call.
    pub(super) fn discover(&mut self, bus: &Bus) -> Result<(), BusError> {
        while let Ok(name) = self.found.try_recv() {
            self.listen(bus, name)?;
        }
        Ok(())
    }

    /// Subscribes to `name`'s actions, unless it already does or listens
    /// to [`MAX_OPERATORS`] names.
    pub(super) fn listen(&mut self, bus: &Bus, name: OperatorName) -> Result<(), BusError> {
        if self.actions.iter().any(|(n, _)| *n == name) {
            return Ok(());
        }
        if self.actions.len() == MAX_OPERATORS {
            tracing::warn!(%name, "operator ignored: {MAX_OPERATORS} operators already");
            return Ok(());
        }
        self.actions.push((name, bus.subscriber(&Topic::OperatorAction(name))?));
        tracing::info!(%name, "listening to operator");
        Ok(())
    }

    /// Hands every operator's new actions to `desk` at time `t`.
    pub(super) fn drain_actions(
        &mut self,
        desk: &mut AlertDesk,
        t: f64,
        events: &mut Vec<EventRow>,
    ) -> Result<(), BusError> {
        let shard = self.shard.number();
        for (name, sub) in &self.actions {
            // Every shard hears every operator; an action on another
            // shard's alert is that shard's to take (and to answer).
            let n = sub.drain(|a| {
                if !a.action.names_alert() || a.alert.shard == shard {
                    desk.action(t, a, *name, events);
                }
            })?;
            self.actions_received += n as u64;
        }
        Ok(())
    }

    /// A robot's ack: its command is delivered.
    pub(super) fn acknowledge(&mut self, ack: &CommandAck) {
        self.outbox.acknowledge(&ack.command_id);
    }

    /// Commands never acknowledged yet.
    pub(super) fn unacknowledged(&self) -> usize {
        self.outbox.len()
    }

    /// Publishes the desk's updates and replies and queues its commands;
    /// empties the desk's lists. Returns how many updates and replies it
    /// published (the operators are to be woken for them).
    /// Commands go only to the robots `supervises` says yes to (a shard's
    /// hold-all holds its own robots; the other shards hold theirs).
    pub(super) fn publish(
        &mut self,
        desk: &mut AlertDesk,
        supervises: impl Fn(u32) -> bool,
    ) -> Result<usize, BusError> {
        let published = desk.updates.len() + desk.replies.len();
        for u in &desk.updates {
            let mut u = *u;
            (u.header.seq, u.header.sent_ns) = (self.update_seq, now_ns());
            self.update_seq += 1;
            self.alerts.publish(&u)?;
            if u.change == ChangeCode::Responded && u.command_id != 0 {
                let answer = desk
                    .replies
                    .iter()
                    .find(|r| r.accepted && r.action == ActionCode::Respond && r.alert == u.id);
                if let Some(r) = answer.filter(|r| r.action_sent_ns > 0) {
                    self.awaiting.push((u.command_id, r.action_sent_ns));
                }
            }
        }
        for r in &desk.replies {
            let mut r = *r;
            (r.header.seq, r.header.sent_ns) = (self.reply_seq, now_ns());
            self.reply_seq += 1;
            self.replies.publish(&r)?;
        }
        for cmd in desk.commands.iter().filter(|c| supervises(c.header.robot)) {
            let cmd = InterventionCommand { incarnation: self.incarnation, ..*cmd };
            self.outbox.push(cmd.command_id, cmd);
        }
        desk.clear();
        Ok(published)
    }

    /// Takes the desk's outputs of a replayed stretch (a resumed station):
    /// the station before published them already, so the updates and
    /// replies are dropped and the commands queued as sent at `sent_ns`
    /// (sent again only if no acknowledgement settles them in time).
    pub(super) fn replayed(&mut self, desk: &mut AlertDesk, sent_ns: u64) {
        for cmd in &desk.commands {
            let cmd = InterventionCommand { incarnation: self.incarnation, ..*cmd };
            self.outbox.push_sent(cmd.command_id, cmd, sent_ns);
        }
        desk.clear();
    }

    /// Goes on from a recorded station: after its last alert update's and
    /// reply's sequence numbers, and under its incarnation, so a command
    /// it sent and this one sends again is the same command to the robot.
    /// Called before the replay.
    pub(super) fn go_on_from(
        &mut self,
        updates: Option<u64>,
        replies: Option<u64>,
        incarnation: Option<u64>,
    ) {
        self.update_seq = updates.map_or(self.update_seq, |s| s + 1);
        self.reply_seq = replies.map_or(self.reply_seq, |s| s + 1);
        self.incarnation = incarnation.unwrap_or(self.incarnation);
    }

    /// Sends every command never sent or due again at wall `now`.
    pub(super) fn send_due(&mut self, now: u64) -> Result<(), BusError> {
        let (commands, awaiting, latency) =
            (&self.commands, &mut self.awaiting, &mut self.action_to_command);
        self.outbox.send_due(now, |cmd, send| {
            let Some(publisher) =
                (cmd.header.robot as usize).checked_sub(1).and_then(|i| commands.get(i)?.as_ref())
            else {
                tracing::warn!(
                    robot = cmd.header.robot,
                    "command dropped: the robot is unknown or not watched by this shard"
                );
                return Ok(false);
            };
            cmd.header.sent_ns = now_ns();
            publisher.publish(cmd)?;
            if send == 1 {
                if let Some(i) = awaiting.iter().position(|(id, _)| *id == cmd.command_id) {
                    let (_, action_sent_ns) = awaiting.swap_remove(i);
                    latency.record_stamps(action_sent_ns, cmd.header.sent_ns);
                }
                tracing::info!(t = cmd.header.t, "sent {cmd}");
            } else {
                tracing::info!(
                    command = cmd.command_id,
                    sends = send,
                    "re-sent: no acknowledgement yet"
                );
            }
            Ok::<_, BusError>(true)
        })
    }
}

/// Starts the thread that lists the domain's services every
/// [`DISCOVERY_PERIOD`] and sends each operator name it has not sent
/// before; it ends when the receiver is gone (or with the process).
fn spawn_discovery(config: BusConfig, swarm: String) -> Receiver<OperatorName> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut sent: Vec<OperatorName> = Vec::new();
        loop {
            match Bus::list_topics(&config) {
                Ok(paths) => {
                    for path in paths {
                        let Some(Topic::OperatorAction(name)) = Topic::parse(&swarm, &path) else {
                            continue;
                        };
                        if sent.contains(&name) {
                            continue;
                        }
                        if tx.send(name).is_err() {
                            return;
                        }
                        sent.push(name);
                    }
                }
                Err(e) => tracing::debug!("listing services for operators: {e}"),
            }
            std::thread::sleep(DISCOVERY_PERIOD);
        }
    });
    rx
}
