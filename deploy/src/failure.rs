//! The binary's one error type and the one place that decides what a library
//! error means for the person at the terminal: their input was bad (exit 2),
//! the command ran and failed (exit 1), or a signal stopped it (exit 130).
//!
//! Every library error the CLI can meet implements [`Classify`] here, so `?`
//! in any subcommand turns it into a [`Failure`] with the right exit code and
//! no command maps errors by hand. Where the same error type means bad input
//! only because of what the command was doing (e.g. claiming the `--out`
//! folder the user named), the command says so with [`Failure::bad_input`].

use swarm_bench::error::BenchError;
use swarm_bridge::BridgeError;
use swarm_eval::EvalError;
use swarm_launcher::merge::MergeError;
use swarm_launcher::roles::RoleError;
use swarm_launcher::up::UpError;
use swarm_recording::{ReadError, RecordError};
use swarm_runtime::bus::BusError;
use swarm_runtime::deployment::DeploymentError;
use swarm_runtime::scenario::ScenarioError;
use swarm_sim::decide::DecideError;
use swarm_sim::run_folder::RunFolderError;
use swarm_station::threshold::ThresholdError;

/// What went wrong, as far as the exit code is concerned.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// The user's input (arguments, scenario, manifest, output folder): exit 2.
    BadInput,
    /// The command ran and failed: exit 1.
    Failed,
    /// SIGINT or SIGTERM stopped it: exit 130.
    Interrupted,
}

/// An error type that knows which [`Verdict`] it deserves.
pub trait Classify {
    /// The verdict of this error.
    fn verdict(&self) -> Verdict;
}

/// A subcommand's failure: the error to print and its verdict.
#[derive(Debug)]
pub struct Failure {
    verdict: Verdict,
    error: anyhow::Error,
}

impl Failure {
    /// The user's input is at fault, whatever the error's type says.
    pub fn bad_input(error: impl Into<anyhow::Error>) -> Self {
        Self { verdict: Verdict::BadInput, error: error.into() }
    }

    /// A bad-input failure with this message.
    pub fn usage(message: impl std::fmt::Display) -> Self {
        Self::bad_input(anyhow::anyhow!("{message}"))
    }

    /// The process exit code: 2 bad input, 1 failed, 130 interrupted.
    pub fn exit_code(&self) -> u8 {
        match self.verdict {
            Verdict::BadInput => 2,
            Verdict::Failed => 1,
            Verdict::Interrupted => 130,
        }
    }

    /// The error and its causes in one line, each said once: many error
    /// types already show their source in their own message, and `{:#}`
    /// would print it a second time ("No such file (os error 2): No such
    /// file (os error 2)").
    pub fn message(&self) -> String {
        let mut line = String::new();
        for cause in self.error.chain() {
            let text = cause.to_string();
            if line.contains(&text) {
                continue;
            }
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
        line
    }
}

impl<E: Classify + Into<anyhow::Error>> From<E> for Failure {
    fn from(e: E) -> Self {
        Self { verdict: e.verdict(), error: e.into() }
    }
}

/// `impl Classify` for each listed type: the listed patterns give their
/// verdict, every other case of the type is [`Verdict::Failed`].
macro_rules! classify {
    ($($t:ty { $($case:pat $(if $guard:expr)? => $verdict:expr),* $(,)? })*) => {
        $(impl Classify for $t {
            #[allow(unreachable_patterns, reason = "some types list every case")]
            fn verdict(&self) -> Verdict {
                match self {
                    $($case $(if $guard)? => $verdict,)*
                    _ => Verdict::Failed,
                }
            }
        })*
    };
}

classify! {
    anyhow::Error {}
    std::io::Error {}
    serde_json::Error {}
    BusError {}
    ScenarioError { _ => Verdict::BadInput }
    DeploymentError { _ => Verdict::BadInput }
    ThresholdError { ThresholdError::InvalidParameter { .. } => Verdict::BadInput }
    RunFolderError {
        RunFolderError::Exists(_)
        | RunFolderError::PartialExists(_)
        | RunFolderError::InUse { .. }
        | RunFolderError::NoFolderName(_) => Verdict::BadInput,
    }
    RoleError {
        RoleError::Terminated => Verdict::Interrupted,
        RoleError::BadInput(_) => Verdict::BadInput,
    }
    UpError {
        UpError::DomainInUse { .. } | UpError::DomainHeld { .. } => Verdict::BadInput,
        UpError::HostLimit(_) => Verdict::BadInput,
        UpError::Options(_) => Verdict::BadInput,
        UpError::Output(e) => e.verdict(),
        UpError::Interrupted(_) => Verdict::Interrupted,
    }
    // The shards' folders and the --out folder are the user's input.
    MergeError {
        MergeError::BadInput { .. } | MergeError::Shards(_) => Verdict::BadInput,
        MergeError::Folder(e) => e.verdict(),
    }
    // The manifest names the host and the zenoh endpoints.
    BridgeError { BridgeError::Remote(_) | BridgeError::UnknownHost(_) => Verdict::BadInput }
    EvalError { EvalError::BadInput(_) => Verdict::BadInput }
    BenchError { e if e.is_bad_input() => Verdict::BadInput }
    // The recording is the user's input (a file they named).
    ReadError { _ => Verdict::BadInput }
    RecordError { RecordError::Invalid(_) => Verdict::BadInput }
    // Every other case is about the recording file or the flags.
    DecideError { DecideError::Threshold(e) => e.verdict(), _ => Verdict::BadInput }
}
