//! What a bus is opened with: the domain, the swarm and its size
//! ([`BusConfig`]), the iceoryx2 service types, and the settings and limits
//! of every topic's service ([`ServiceSettings`]), which are the same in
//! every process.

use iceoryx2::prelude::*;

use crate::Scenario;
use crate::topic::{BenchTopic, Topic};

/// The iceoryx2 service type of [`Bus`](super::Bus): single-threaded ports.
pub type Ipc = ipc::Service;
/// The iceoryx2 service type of [`ThreadSafeBus`](super::ThreadSafeBus): ports behind a mutex, `Send`
/// and `Sync`. Both kinds meet on the same services and shared memory.
pub type IpcThreadSafe = ipc_threadsafe::Service;

/// Where a bus lives and how large the swarm is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BusConfig {
    /// Deployment isolation: 1-32 characters from `A-Z a-z 0-9 _ -`.
    /// Processes see each other only within one domain.
    pub domain: String,
    /// Topic namespace, the scenario name (see [`Topic::path`]).
    pub swarm: String,
    /// Robots in the swarm; sizes every service. Give every process of a
    /// deployment the same value.
    pub robots: usize,
    /// Whether every robot reads every other robot's state (the scenario's
    /// inter-robot avoidance): only then does a robot's state service admit
    /// a subscriber per robot. Give every process of a deployment the same
    /// value.
    pub robots_read_peers: bool,
}

impl BusConfig {
    /// A config from its parts, for a swarm whose robots do not read each
    /// other: what a tool (`swarm topic echo`, `swarm status`) that opens
    /// a deployment's existing services asks for.
    pub fn new(domain: impl Into<String>, swarm: impl Into<String>, robots: usize) -> Self {
        Self { domain: domain.into(), swarm: swarm.into(), robots, robots_read_peers: false }
    }

    /// The bus of `scenario`'s deployment in `domain`: its topics live under
    /// the scenario's name and its services are sized for its robots and
    /// whether they avoid each other, so every process of the deployment,
    /// reading the same scenario, opens them with the same settings.
    pub fn for_scenario(scenario: &Scenario, domain: &str) -> Self {
        Self {
            robots_read_peers: scenario.inter_robot.is_some(),
            ..Self::new(domain, scenario.name.clone(), scenario.robot_count())
        }
    }
}

/// The iceoryx2 settings of one topic's service (see the module docs for
/// why they are the same in every process).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceSettings {
    /// Publishers (pub-sub) or notifiers (event) the service admits.
    pub max_senders: usize,
    /// Subscribers (pub-sub) or listeners (event) the service admits.
    pub max_receivers: usize,
    /// Processes (nodes) that may open the service at once.
    pub max_nodes: usize,
    /// Subscriber queue length (pub-sub only).
    pub buffer: usize,
    /// Samples a late subscriber receives on connecting (pub-sub only).
    pub history: usize,
    /// The largest event id a notifier may send (event only; 0 for
    /// pub-sub): the station's wake-up carries the robot that published,
    /// so it drains that robot's subscribers, not all of them.
    pub max_event_id: usize,
}

/// Subscribers of any one topic on a host that are not robots: the
/// station, the recorder, the host bridge, operators and consoles, `swarm
/// topic echo`/`hz` and `swarm status`, and a restarted process whose
/// predecessor's port is not cleaned up yet. No robot reads a station,
/// alert or command topic (its own commands aside), so these need no more
/// as the swarm grows: sized by the robot count, as before, a robot's
/// every service held `robots + 8` subscriber queues in shared memory, and
/// the swarm's memory grew with the square of the robots (iceoryx2 sizes a
/// publisher's memory for every subscriber the service admits).
pub const OBSERVERS: usize = 16;

/// Node slots a service keeps beyond its senders and receivers: processes
/// that died and whose nodes are not cleaned up yet (a restarted agent
/// opens its services beside its predecessor's remains); without them a
/// restart fails with "process limit reached".
const DEAD_NODE_SLACK: usize = 8;

impl ServiceSettings {
    /// The settings of `topic` on the bus `bus`.
    ///
    /// * receivers [`OBSERVERS`] (16), plus, on a robot's state when the
    ///   robots read each other (`bus.robots_read_peers`), every other
    ///   robot, plus, on a robot's commands, the robot;
    /// * nodes: every sender and receiver a process of its own, plus 8
    ///   for dead ones (see `DEAD_NODE_SLACK`);
    /// * buffer 16: rides out the 40-90 ms stalls of a loaded VM at 100 Hz
    ///   (a peer reading states wants only the latest, but iceoryx2 sizes
    ///   every subscriber's queue alike, so the station's need sets it);
    /// * history 1 for state, decision and status (a late joiner wants the latest
    ///   value only), 8 for commands, acks and requests (nothing sent while
    ///   a peer is still connecting is lost);
    /// * senders: state and decision 2 (the robot or the station, or the
    ///   host bridge for a remote one), commands 2 (see below), everything
    ///   else 3 (operator and a re-sending console or launcher, plus the
    ///   host bridge); event notifiers `robots + 8`
    ///   (every robot may wake the station), listeners 8.
    pub fn for_topic(topic: &Topic, bus: &BusConfig) -> Self {
        let peers = if bus.robots_read_peers { bus.robots.saturating_sub(1) } else { 0 };
        let settings = |max_senders, max_receivers, buffer, history| Self {
            max_senders,
            max_receivers,
            max_nodes: max_senders + max_receivers + DEAD_NODE_SLACK,
            buffer,
            history,
            max_event_id: 0,
        };
        match topic {
            Topic::RobotState(_) => settings(2, OBSERVERS + peers, 16, 1),
            Topic::Decision(_) => settings(2, OBSERVERS, 16, 1),
            Topic::Status(_) => settings(3, OBSERVERS, 16, 1),
            // Two writers of a robot's commands on a host at most: the
            // station (or the shard that supervises it), and the host
            // bridge where another host's station (a standby shard) may
            // command it too. Robots take commands only from those two
            // writers' processes, whoever else opens a publisher.
            Topic::Command(_) => settings(2, OBSERVERS + 1, 16, 8),
            Topic::CommandAck(_) | Topic::Request(_) => settings(3, OBSERVERS, 16, 8),
            // Alerts and replies: a burst (a hold-all answers and changes
            // many at once; a snapshot sends every open alert) must fit the
            // queue of a console that is slow to drain; a late console asks
            // for a snapshot rather than relying on history.
            Topic::Alerts(_) | Topic::Reply(_) => settings(3, OBSERVERS, 256, 16),
            // An operator's actions: its own process (several consoles may
            // share a name, e.g. a restart overlapping its predecessor),
            // the host bridge; history so an action sent while the station
            // connects is not lost.
            Topic::OperatorAction(_) => settings(4, 8, 64, 8),
            // The launcher's process events: its own publisher and the
            // host bridge's; history so a station that restarts hears what
            // was published while it was down.
            Topic::Supervision => settings(2, OBSERVERS, 64, 16),
            Topic::StationWake | Topic::OperatorWake => {
                Self { max_event_id: bus.robots, ..settings(bus.robots + 8, 8, 0, 0) }
            }
        }
    }
}

impl ServiceSettings {
    /// The settings of a benchmark stream (`swarm bench latency` only):
    /// one sender, one receiver, at most one sample in flight (buffer 2);
    /// 4 nodes (each process has one); no history, the benchmark says hello
    /// until answered.
    pub fn for_bench(topic: &BenchTopic) -> Self {
        Self {
            max_senders: 1,
            max_receivers: 1,
            max_nodes: 4,
            buffer: if topic.is_event() { 0 } else { 2 },
            history: 0,
            max_event_id: 0,
        }
    }
}

/// What the bus can open: a deployment [`Topic`] or a [`BenchTopic`];
/// sealed.
pub trait BusTopic: sealed::Sealed {
    /// Its service on the bus `bus`.
    fn service(&self, bus: &BusConfig) -> TopicService;
}

/// What the bus needs to know to open a topic's service.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicService {
    /// The service name.
    pub path: String,
    /// Whether it is an event (notifier/listener) rather than messages.
    pub is_event: bool,
    /// Its settings.
    pub settings: ServiceSettings,
}

mod sealed {
    pub trait Sealed {}
    impl Sealed for crate::topic::Topic {}
    impl Sealed for crate::topic::BenchTopic {}
}

impl BusTopic for Topic {
    fn service(&self, bus: &BusConfig) -> TopicService {
        let settings = ServiceSettings::for_topic(self, bus);
        TopicService { path: self.path(&bus.swarm), is_event: self.is_event(), settings }
    }
}

impl BusTopic for BenchTopic {
    fn service(&self, bus: &BusConfig) -> TopicService {
        let settings = ServiceSettings::for_bench(self);
        TopicService { path: self.path(&bus.swarm), is_event: self.is_event(), settings }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shard::Shard;

    fn receivers(topic: Topic, robots: usize, robots_read_peers: bool) -> usize {
        let bus = BusConfig { robots_read_peers, ..BusConfig::new("d", "s", robots) };
        ServiceSettings::for_topic(&topic, &bus).max_receivers
    }

    #[test]
    fn only_a_robots_state_read_by_its_peers_grows_with_the_swarm() {
        for robots in [1, 8, 64, 1024] {
            assert_eq!(receivers(Topic::RobotState(1), robots, false), OBSERVERS, "{robots}");
            assert_eq!(receivers(Topic::RobotState(1), robots, true), OBSERVERS + robots - 1);
            for read_peers in [false, true] {
                for topic in [Topic::Decision(1), Topic::CommandAck(1), Topic::Status(Shard::WHOLE)]
                {
                    assert_eq!(receivers(topic, robots, read_peers), OBSERVERS, "{topic:?}");
                }
                assert_eq!(receivers(Topic::Command(1), robots, read_peers), OBSERVERS + 1);
                assert_eq!(receivers(Topic::Alerts(Shard::WHOLE), robots, read_peers), OBSERVERS);
            }
        }
    }

    #[test]
    fn settings_follow_the_scenario_every_process_reads() {
        let paper = include_str!("../../../deploy/scenarios/paper.toml");
        let mut scenario = Scenario::parse(paper, std::path::Path::new("paper.toml")).unwrap();
        let bus = BusConfig::for_scenario(&scenario, "d");
        assert_eq!((bus.robots, bus.robots_read_peers), (3, false));
        let s = ServiceSettings::for_topic(&Topic::RobotState(1), &bus);
        assert_eq!((s.max_senders, s.max_receivers, s.max_nodes), (2, 16, 26));
        assert_eq!((s.buffer, s.history), (16, 1));
        scenario.inter_robot =
            Some(crate::scenario::InterRobotConfig { safety_distance: 0.5, gain: 1.0 });
        let bus = BusConfig::for_scenario(&scenario, "d");
        let s = ServiceSettings::for_topic(&Topic::RobotState(1), &bus);
        assert_eq!((s.max_receivers, s.max_nodes), (18, 28));
        let c = ServiceSettings::for_topic(&Topic::Command(1), &bus);
        assert!(c.history >= 8 && c.max_senders == 2);
        let e = ServiceSettings::for_topic(&Topic::StationWake, &bus);
        assert!(e.max_senders >= 3 + 8 && e.max_event_id == 3);
    }
}
