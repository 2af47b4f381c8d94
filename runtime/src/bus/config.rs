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
}

impl BusConfig {
    /// A config from its three parts.
    pub fn new(domain: impl Into<String>, swarm: impl Into<String>, robots: usize) -> Self {
        Self { domain: domain.into(), swarm: swarm.into(), robots }
    }

    /// The bus of `scenario`'s deployment in `domain`: its topics live under
    /// the scenario's name and its services are sized for its robots, so
    /// every process of the deployment opens them with the same settings.
    pub fn for_scenario(scenario: &Scenario, domain: &str) -> Self {
        Self::new(domain, scenario.name.clone(), scenario.robot_count())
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

impl ServiceSettings {
    /// The settings of `topic` for a swarm of `robots`.
    ///
    /// * receivers `robots + 8`: every robot reads every other robot's
    ///   state, plus the station, the host bridge and tools like
    ///   `swarm topic echo` (iceoryx2's default of 8 breaks at 8 robots);
    /// * nodes `robots + 16`: iceoryx2's default of 20 fails from ~20 robots;
    /// * buffer 16: rides out the 40-90 ms stalls of a loaded VM at 100 Hz;
    /// * history 1 for state, decision and status (a late joiner wants the latest
    ///   value only), 8 for commands, acks and requests (nothing sent while
    ///   a peer is still connecting is lost);
    /// * senders: state and decision 2 (the robot or the station, or the
    ///   host bridge for a remote one), commands 1 (see below), everything
    ///   else 3 (operator and a re-sending console or launcher, plus the
    ///   host bridge); event notifiers `robots + 8`
    ///   (every robot may wake the station), listeners 8.
    pub fn for_topic(topic: &Topic, robots: usize) -> Self {
        let max_receivers = robots + 8;
        let max_nodes = robots + 16;
        match topic {
            Topic::RobotState(_) | Topic::Decision(_) => Self {
                max_senders: 2,
                max_receivers,
                max_nodes,
                buffer: 16,
                history: 1,
                max_event_id: 0,
            },
            Topic::Status => Self {
                max_senders: 3,
                max_receivers,
                max_nodes,
                buffer: 16,
                history: 1,
                max_event_id: 0,
            },
            // One writer of a robot's commands on each host: the station
            // on its own, the host bridge on a robot's; nobody else can
            // open a command publisher while it lives.
            Topic::Command(_) => Self {
                max_senders: 1,
                max_receivers,
                max_nodes,
                buffer: 16,
                history: 8,
                max_event_id: 0,
            },
            Topic::CommandAck(_) | Topic::Request => Self {
                max_senders: 3,
                max_receivers,
                max_nodes,
                buffer: 16,
                history: 8,
                max_event_id: 0,
            },
            // Alerts and replies: a burst (a hold-all answers and changes
            // many at once; a snapshot sends every open alert) must fit the
            // queue of a console that is slow to drain; a late console asks
            // for a snapshot rather than relying on history.
            Topic::Alerts | Topic::Reply => Self {
                max_senders: 3,
                max_receivers,
                max_nodes,
                buffer: 256,
                history: 16,
                max_event_id: 0,
            },
            // An operator's actions: its own process (several consoles may
            // share a name, e.g. a restart overlapping its predecessor),
            // the host bridge; history so an action sent while the station
            // connects is not lost.
            Topic::OperatorAction(_) => Self {
                max_senders: 4,
                max_receivers: 8,
                max_nodes: 16,
                buffer: 64,
                history: 8,
                max_event_id: 0,
            },
            // The launcher's process events: its own publisher and the
            // host bridge's; history so a station that restarts hears what
            // was published while it was down.
            Topic::Supervision => Self {
                max_senders: 2,
                max_receivers,
                max_nodes,
                buffer: 64,
                history: 16,
                max_event_id: 0,
            },
            Topic::StationWake | Topic::OperatorWake => Self {
                max_senders: robots + 8,
                max_receivers: 8,
                max_nodes,
                buffer: 0,
                history: 0,
                max_event_id: robots,
            },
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
    /// Its service in the namespace of `swarm`, for a swarm of `robots`.
    fn service(&self, swarm: &str, robots: usize) -> TopicService;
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
    fn service(&self, swarm: &str, robots: usize) -> TopicService {
        let settings = ServiceSettings::for_topic(self, robots);
        TopicService { path: self.path(swarm), is_event: self.is_event(), settings }
    }
}

impl BusTopic for BenchTopic {
    fn service(&self, swarm: &str, _robots: usize) -> TopicService {
        let settings = ServiceSettings::for_bench(self);
        TopicService { path: self.path(swarm), is_event: self.is_event(), settings }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_scale_with_the_swarm() {
        let s = ServiceSettings::for_topic(&Topic::RobotState(1), 64);
        assert_eq!((s.max_receivers, s.max_nodes, s.history), (72, 80, 1));
        assert!(s.buffer >= 8);
        let c = ServiceSettings::for_topic(&Topic::Command(1), 64);
        assert!(c.history >= 8 && c.max_senders == 1);
        let e = ServiceSettings::for_topic(&Topic::StationWake, 64);
        assert!(e.max_senders >= 72);
    }
}
