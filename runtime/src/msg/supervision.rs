//! Wire type of supervision: what the launcher says about its processes.
//!
//! `swarm up` publishes one [`ProcessEvent`] on `Topic::Supervision` each
//! time one of its processes dies and is started again, or dies beyond
//! its restart policy. The station writes each into `events.csv`, the
//! recorder into the recording, so a run's restarts are on its record
//! beside what they caused (a robot lost, then back); the station raises
//! an error-tier alert for a robot whose agent is given up.
//!
//! The topic keeps a history, so a station that is itself restarting hears
//! what was published while it was down (it tells repeats by `seq`).

use iceoryx2::prelude::ZeroCopySend;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::Header;

wire_enum! {
    /// Which role a process plays.
    RoleCode => "swarm.Role.v1" as "snake_case" {
        /// A robot's agent (`header.robot` is its robot).
        #[default]
        Agent = 0,
        /// The station.
        Station = 1,
        /// The operator.
        Operator = 2,
        /// The recorder.
        Recorder = 3,
        /// The host's bridge.
        Bridge = 4,
    }
}

wire_enum! {
    /// What happened to the process.
    ProcessChange => "swarm.ProcessChange.v1" as "snake_case" {
        /// It died and is being started again (after `backoff_ms`).
        #[default]
        Restarting = 0,
        /// It died and its restart policy gives it up: no more restarts.
        GivenUp = 1,
    }
}

/// One process of a deployment died: restarted, or given up.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema, ZeroCopySend)]
#[type_name("swarm.ProcessEvent.v2")]
pub struct ProcessEvent {
    /// Header; `robot` the agent's robot (0 for the other roles), `seq` the
    /// launcher's count of events, `t` the sim time it saw the death (s).
    pub header: Header,
    /// The role of the process.
    pub role: RoleCode,
    /// What happens now.
    pub change: ProcessChange,
    /// The pid that died.
    pub pid: u32,
    /// How it ended: its exit code, or minus the signal that killed it.
    pub exit: i32,
    /// Its restarts so far, this one included (for `Restarting`).
    pub restarts: u32,
    /// The back-off before the new process (ms; 0 when given up).
    pub backoff_ms: u32,
}

impl Default for ProcessEvent {
    fn default() -> Self {
        Self {
            header: Header::default(),
            role: RoleCode::Agent,
            change: ProcessChange::Restarting,
            pid: 0,
            exit: 0,
            restarts: 0,
            backoff_ms: 0,
        }
    }
}

impl RoleCode {
    /// The role's name as the launcher's process list writes it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Agent => "agent",
            Self::Station => "station",
            Self::Operator => "operator",
            Self::Recorder => "recorder",
            Self::Bridge => "bridge",
        }
    }

    /// The role named `name` (as [`RoleCode::name`] writes it).
    pub fn of_name(name: &str) -> Option<Self> {
        [Self::Agent, Self::Station, Self::Operator, Self::Recorder, Self::Bridge]
            .into_iter()
            .find(|r| r.name() == name)
    }
}

impl std::fmt::Display for ProcessEvent {
    /// E.g. `agent (robot 2, pid 41): signal 9; restart 1 in 0.5 s`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let who = match self.header.robot {
            0 => format!("{} (pid {})", self.role.name(), self.pid),
            r => format!("{} (robot {r}, pid {})", self.role.name(), self.pid),
        };
        let how = match self.exit {
            e if e < 0 => format!("signal {}", -e),
            e => format!("exit {e}"),
        };
        match self.change {
            ProcessChange::Restarting => write!(
                f,
                "{who}: {how}; restart {} in {:.1} s",
                self.restarts,
                f64::from(self.backoff_ms) / 1e3
            ),
            ProcessChange::GivenUp => write!(f, "{who}: {how}; restart limit reached, given up"),
        }
    }
}
