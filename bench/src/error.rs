//! The one error type of the benchmarks, and which of its cases are the
//! user's input (exit code 2) rather than a failed run.

use swarm_runtime::bus::BusError;

/// Why a benchmark failed.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// A bad argument.
    #[error("{0}")]
    BadInput(String),
    /// The runtime bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// The raw iceoryx2 baseline failed.
    #[error("raw iceoryx2 baseline: {0}")]
    Raw(String),
    /// zenoh failed (either variant).
    #[error("zenoh: {0}")]
    Zenoh(String),
    /// A message did not arrive in time, or the peer misbehaved.
    #[error("{0}")]
    Protocol(String),
    /// The deployment run failed.
    #[error(transparent)]
    Up(#[from] swarm_launcher::up::UpError),
    /// I/O.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// JSON.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

impl BenchError {
    /// Whether the error is the user's input (exit code 2).
    pub fn is_bad_input(&self) -> bool {
        matches!(self, BenchError::BadInput(_))
    }
}

impl From<swarm_launcher::supervisor::SuperviseError> for BenchError {
    fn from(e: swarm_launcher::supervisor::SuperviseError) -> Self {
        BenchError::Protocol(e.to_string())
    }
}
