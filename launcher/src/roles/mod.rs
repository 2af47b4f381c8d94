//! The process roles of a deployment: `swarm agent`, `swarm station`,
//! `swarm operator`. Each role is a loop over the iceoryx2 bus around the
//! same library pieces the lockstep simulator uses (robot, station, policy),
//! so a multi-process run can be checked against `swarm sim`.
//!
//! Each loop is a small state machine: a wake-up (or a tick) runs named steps
//! in a fixed order, each a method of the role's loop struct. What can be
//! decided without a bus lives in the logic crates and is unit-tested there:
//! liveness in `swarm_station::liveness`, the console language and command
//! ids in `swarm_operator`, re-sending until acknowledged in
//! `swarm_runtime::outbox`. The loops live here rather than in their crates
//! because the station role writes the run folder with the simulator's
//! writer and plots.

pub mod agent;
pub mod checkpoint;
pub mod operator;
pub mod recorder;
pub mod replay;
pub mod station;

use swarm_runtime::bus::BusError;
use swarm_runtime::clock::SimClock;

use swarm_sim::run_folder::RunFolderError;

/// What every process of a run shares: the bus domain and the common clock
/// (start instant and real-time speed-up).
#[derive(Debug, Clone)]
pub struct RunContext {
    /// Deployment domain.
    pub domain: String,
    /// Common start instant (ns since the epoch).
    pub start_ns: u64,
    /// Real-time speed-up.
    pub speed: f64,
}

impl RunContext {
    /// The run's clock for control period `dt`, started `offset_ns` after the
    /// common start.
    pub fn clock(&self, dt: f64, offset_ns: u64) -> SimClock {
        SimClock::new(self.start_ns + offset_ns, dt, self.speed)
    }
}

/// How often an unacknowledged message (a station's command, an
/// operator's action) is sent again: several times within a robot's
/// 100 ms lost-sample budget would flood; once per 100 ms recovers a lost
/// sample well within a person's reaction time.
pub const RESEND: std::time::Duration = std::time::Duration::from_millis(100);

/// One port per robot of a swarm of `robots`, robot 1 first.
fn per_robot<T>(
    robots: usize,
    port: impl Fn(u32) -> Result<T, BusError>,
) -> Result<Vec<T>, BusError> {
    (1..=robots as u32).map(port).collect()
}

/// One port per robot of `robots` that `opens` picks, robot 1 first, and
/// `None` for the others. A station shard opens only the robots it watches:
/// each robot's ports cost the process about 30 file descriptors, so a
/// shard that opened the whole swarm would meet the per-process limit
/// as soon as the whole station would (`up::limits`).
fn per_robot_where<T>(
    robots: usize,
    opens: impl Fn(u32) -> bool,
    port: impl Fn(u32) -> Result<T, BusError>,
) -> Result<Vec<Option<T>>, BusError> {
    (1..=robots as u32).map(|id| if opens(id) { port(id).map(Some) } else { Ok(None) }).collect()
}

/// Why a role stopped.
#[derive(Debug, thiserror::Error)]
pub enum RoleError {
    /// The request to terminate (SIGINT/SIGTERM) arrived.
    #[error("terminated by signal")]
    Terminated,
    /// Bad arguments or scenario.
    #[error("{0}")]
    BadInput(String),
    /// The bus failed.
    #[error(transparent)]
    Bus(BusError),
    /// Writing outputs failed.
    #[error(transparent)]
    Output(#[from] RunFolderError),
    /// Other I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

impl From<BusError> for RoleError {
    fn from(e: BusError) -> Self {
        // A signal seen inside a bus call is the same request to stop.
        match e {
            BusError::Terminated => Self::Terminated,
            e => Self::Bus(e),
        }
    }
}
