//! What the station side of a run records from the robots' state samples:
//! the trace rows, the episode events, and per-robot statistics (closest
//! approaches, goal time). One [`RunObserver`] serves the lockstep simulator
//! and the `swarm station` process, so both write the same outputs from the
//! same samples.

use nalgebra::Vector2;
use swarm_runtime::msg::{
    DecisionState, Header, HumanTaskStatus, InterventionRequest, RequestAction, RobotState,
};
use swarm_runtime::scenario::{Scenario, distance};
use swarm_station::episode::EpisodeEvent;
use swarm_station::{Dropped, Station};

use crate::nearest::NearestRobot;
use crate::record::{
    ClosestApproaches, CommandCounts, EventKind, EventRow, RobotResult, RunOutcome, TraceRow,
    TriggerTimes,
};

#[derive(Debug, Clone, Copy)]
struct RobotTrack {
    closest: ClosestApproaches,
    goal_reached_at: Option<f64>,
    /// Largest |sideways offset| outside human tasks (m); NaN before one.
    widest_offset: f64,
}

/// The station plus the bookkeeping of a run's outputs.
#[derive(Debug)]
pub struct RunObserver {
    station: Station,
    obstacles: Vec<[f64; 2]>,
    robots: Vec<RobotTrack>,
    /// Every robot's latest position, for the closest approach between
    /// robots at a cost per sample that does not grow with the swarm.
    nearest: NearestRobot,
}

impl RunObserver {
    /// Observes `scenario` through `station`.
    pub fn new(scenario: &Scenario, station: Station) -> Self {
        Self {
            station,
            obstacles: scenario.obstacles.iter().map(|o| o.position).collect(),
            nearest: NearestRobot::new(&scenario.arena, scenario.robot_count()),
            robots: vec![
                RobotTrack {
                    closest: ClosestApproaches::NONE,
                    goal_reached_at: None,
                    widest_offset: f64::NAN,
                };
                scenario.robot_count()
            ],
        }
    }

    /// The station.
    pub fn station(&self) -> &Station {
        &self.station
    }

    /// Drops samples dated after sim time `t` from now on (see
    /// [`Station::admit_until`]).
    pub fn admit_until(&mut self, t: f64) {
        self.station.admit_until(t);
    }

    /// Counts `samples` refused on robot `topic`'s topic before they were a
    /// state (see [`Station::count_invalid`]).
    pub fn count_invalid(&mut self, topic: u32, samples: u64) {
        self.station.count_invalid(topic, samples);
    }

    /// Refuses a sample on robot `topic`'s topic from a writer outside the
    /// deployment (see [`Station::refuse_foreign`]).
    pub fn refuse_foreign(&mut self, topic: u32, state: &RobotState) -> Dropped {
        self.station.refuse_foreign(topic, state)
    }

    /// Feeds one state sample that arrived on robot `topic`'s topic (see
    /// [`Station::ingest_from`]): appends its trace row and events, and the
    /// requests to forward to the operator, and returns the station's
    /// decision state after it (its header's `seq` and `sent_ns` are left 0
    /// for the publisher to stamp). A dropped sample changes nothing but the
    /// station's counters.
    pub fn observe(
        &mut self,
        topic: u32,
        state: &RobotState,
        rows: &mut Vec<TraceRow>,
        events: &mut Vec<EventRow>,
        requests: &mut Vec<InterventionRequest>,
    ) -> Result<DecisionState, Dropped> {
        let threshold = self.station.threshold().threshold;
        let ingested = self.station.ingest_from(topic, state)?;
        let (id, t) = (state.header.robot, state.header.t);
        let decision = DecisionState {
            header: Header { robot: id, seq: 0, t, sent_ns: 0 },
            sample_seq: state.header.seq,
            decision_info: ingested.decision_info,
            threshold,
            hddm_firing: ingested.hddm_firing,
            baseline_firing: ingested.baseline_firing,
            episode: ingested.episode.0,
            episode_open: ingested.episode.1,
            forecast_t: ingested.forecast.at,
            p_within_5s: ingested.forecast.p_within[0],
            p_within_10s: ingested.forecast.p_within[1],
            eta_p10_s: ingested.forecast.eta[0],
            eta_p50_s: ingested.forecast.eta[1],
            eta_p90_s: ingested.forecast.eta[2],
            sideways_offset: ingested.sideways_offset,
        };
        let i = id as usize - 1;
        let human = state.human == HumanTaskStatus::Running;
        rows.push(TraceRow {
            t,
            robot: id,
            x: state.position[0],
            y: state.position[1],
            vx: state.velocity[0],
            vy: state.velocity[1],
            decision_info: ingested.decision_info,
            threshold,
            human,
        });
        for ev in ingested.events {
            events.push(episode_event(id, t, ev));
        }
        for req in ingested.requests {
            requests.push(*req);
            if req.action == RequestAction::Withdraw {
                events.push(EventRow {
                    t,
                    robot: id,
                    kind: EventKind::RequestWithdrawn,
                    detail: format!("episode {}", req.episode),
                });
            }
        }

        let d_obstacle = self
            .obstacles
            .iter()
            .map(|o| distance(state.position, *o))
            .fold(f64::INFINITY, f64::min);
        let d_robot = self.nearest.place(i, Vector2::from(state.position));
        let track = &mut self.robots[i];
        track.closest.update(d_obstacle, d_robot, !human);
        if !human {
            track.widest_offset = track.widest_offset.max(ingested.sideways_offset.abs());
        }
        if state.goal_reached && track.goal_reached_at.is_none() {
            track.goal_reached_at = Some(t);
            events.push(EventRow {
                t,
                robot: id,
                kind: EventKind::GoalReached,
                detail: String::new(),
            });
        }
        Ok(decision)
    }

    /// The run's results so far; `sent` states were published by robots.
    pub fn outcome(&self, sent: u64, commands: CommandCounts) -> RunOutcome {
        let robots = self
            .station
            .monitors()
            .iter()
            .zip(&self.robots)
            .map(|(m, r)| RobotResult {
                id: m.id(),
                episodes: m.episodes().episodes().to_vec(),
                goal_reached_at: r.goal_reached_at,
                closest: r.closest,
                max_decision_info: m.max_decision_info(),
                max_sideways_offset: r.widest_offset,
                received: m.received_and_gaps().0,
                gaps: m.received_and_gaps().1,
                trigger_times: TriggerTimes {
                    hddm: m.hddm_firings().to_vec(),
                    baseline: m.baseline_firings().to_vec(),
                },
            })
            .collect();
        RunOutcome {
            threshold: *self.station.threshold(),
            robots,
            sent,
            received: self.station.counts(),
            commands,
            alerts: Vec::new(),
        }
    }
}

fn episode_event(robot: u32, t: f64, ev: &EpisodeEvent) -> EventRow {
    let (kind, detail) = match ev {
        EpisodeEvent::Opened(e) => (
            EventKind::Request,
            format!("episode {}: decision information {:.4} m", e.number, e.decision_info),
        ),
        EpisodeEvent::Applied(e) => (
            EventKind::HumanTaskStarted,
            format!("episode {} command {}", e.number, e.command_id.unwrap_or(0)),
        ),
        EpisodeEvent::Closed(e) => (
            EventKind::EpisodeClosed,
            format!("episode {}: {:?}", e.number, e.outcome).to_lowercase(),
        ),
    };
    EventRow { t, robot, kind, detail }
}
