//! The operator's web front end (`swarm console`): what the page shows and
//! the page's actions, on the operator's loop.
//!
//! Beside the ports every operator has, the web front reads every robot's
//! state, the station's decision per robot and the station's status, and
//! feeds them with the alert updates, replies and acks into the
//! [`ConsoleView`] it shares with the HTTP server through a [`Hub`]. It
//! publishes a frame only when something changed and at most
//! [`FRAME_RATE`] times a second, so the page's load does not grow with
//! the number of robots or their rate. A page's action is checked against
//! the operator's alert board, numbered, and handed to the loop's outbox
//! like any console line; the page's request waits (in [`WebFront`]'s
//! table, by request id) until the station's reply answers it.

use std::collections::HashMap;
use std::sync::Arc;

use swarm_console::view::FRAME_RATE;
use swarm_console::{ConsoleView, Hub, Outcome, Pending, Requests};
use swarm_operator::{AlertBoard, RequestIds};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusError, Subscriber};
use swarm_runtime::msg::{
    ActionReply, AlertUpdate, CommandAck, DecisionState, OperatorAction, OperatorName, RobotState,
    StationStatus,
};
use swarm_runtime::shard::Shard;
use swarm_runtime::topic::Topic;

/// Wall ns between two frames.
const FRAME_GAP_NS: u64 = 1_000_000_000 / FRAME_RATE as u64;

/// The web front's ports and state.
pub struct WebFront {
    hub: Arc<Hub>,
    requests: Requests,
    scenario: Arc<Scenario>,
    name: OperatorName,
    ids: RequestIds,
    states: Vec<Subscriber<RobotState>>,
    decisions: Vec<Subscriber<DecisionState>>,
    /// Each shard's status (the one station's when unsharded). The view
    /// shows the latest status of any shard: with shards, its counts and
    /// lost robots are that shard's.
    status: Vec<Subscriber<StationStatus>>,
    /// Pages waiting for the station's reply, by request id.
    waiting: HashMap<u64, Pending>,
    /// When the last frame went out (wall ns).
    last_frame_ns: u64,
}

impl WebFront {
    /// Opens the extra ports on `bus` and a hub for the server.
    pub fn open(
        bus: &Bus,
        scenario: Arc<Scenario>,
        name: OperatorName,
        ids: RequestIds,
        shards: &[Shard],
    ) -> Result<Self, BusError> {
        let robots = 1..=scenario.robot_count() as u32;
        let states: Result<Vec<_>, _> =
            robots.clone().map(|id| bus.subscriber(&Topic::RobotState(id))).collect();
        let decisions: Result<Vec<_>, _> =
            robots.map(|id| bus.subscriber(&Topic::Decision(id))).collect();
        let (hub, requests) = Hub::new(ConsoleView::new(&scenario, name));
        Ok(Self {
            hub,
            requests,
            name,
            ids,
            states: states?,
            decisions: decisions?,
            status: shards
                .iter()
                .map(|&k| bus.subscriber(&Topic::Status(k)))
                .collect::<Result<_, _>>()?,
            waiting: HashMap::new(),
            last_frame_ns: 0,
            scenario,
        })
    }

    /// The hub the server serves.
    pub fn hub(&self) -> Arc<Hub> {
        self.hub.clone()
    }

    /// Takes an alert update the board applied (`changed`: whether it
    /// changed the board).
    pub fn on_update(&self, u: &AlertUpdate, changed: bool) {
        self.hub.view().observe_update(u, changed);
    }

    /// Takes the station's reply to one of this operator's actions and
    /// answers the page that asked, if one waits.
    pub fn on_reply(&mut self, r: &ActionReply) {
        self.hub.view().observe_reply(r);
        if let Some(page) = self.waiting.remove(&r.request) {
            page.answer(Outcome::of_reply(r));
        }
    }

    /// Takes a robot's acknowledgement (shown in the event log).
    pub fn on_ack(&self, a: &CommandAck) {
        self.hub.view().observe_ack(a);
    }

    /// Turns the pages' requests into actions in `out`; refuses at once
    /// what the board or the arena rules out.
    pub fn read_actions(&mut self, board: &AlertBoard, out: &mut Vec<OperatorAction>) {
        while let Some(page) = self.requests.try_next() {
            match page.request.to_action(board, &self.scenario, self.name, &mut self.ids) {
                Ok(action) => {
                    self.waiting.insert(action.request, page);
                    out.push(action);
                }
                Err(e) => page.answer(Outcome::Refused(e)),
            }
        }
    }

    /// Reads the robots' states, the decisions and the station's status,
    /// and publishes a frame if one is due at wall `now`.
    pub fn observe(&mut self, board: &AlertBoard, now: u64) -> Result<(), BusError> {
        let mut view = self.hub.view();
        for sub in &self.states {
            sub.drain(|s| view.observe_state(s, now))?;
        }
        for sub in &self.decisions {
            sub.drain(|d| view.observe_decision(d))?;
        }
        for status in &self.status {
            status.drain(|s| view.observe_status(s))?;
        }
        if view.changed() && now.saturating_sub(self.last_frame_ns) >= FRAME_GAP_NS {
            let frame = view.frame(board, now);
            drop(view);
            self.hub.publish(&frame);
            self.last_frame_ns = now;
        }
        Ok(())
    }

    /// Answers the pages still waiting; when `run_over`, first publishes
    /// the last frame (`ended`: the pages stop instead of reconnecting).
    pub fn finish(&mut self, board: &AlertBoard, now: u64, run_over: bool) {
        if run_over {
            let frame = {
                let mut view = self.hub.view();
                view.end();
                view.frame(board, now)
            };
            self.hub.publish(&frame);
        }
        for (_, page) in self.waiting.drain() {
            page.answer(Outcome::Conflict {
                error: "the console stopped before the station answered".into(),
                refusal: "none".into(),
                by: String::new(),
            });
        }
    }
}
