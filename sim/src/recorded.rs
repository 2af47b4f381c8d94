//! A lockstep run recorded like a deployment: [`WithRecording`] passes the
//! rows and events on to another [`Recorder`] (the run folder) and writes
//! every bus message the run would have published into a recording
//! (`run.mcap`), with the sim time as log time (there is no wall clock).
//! [`run_metadata`] is what every recording of a run says about it, for
//! `swarm sim` and the `swarm record` process alike.
//!
//! What it guarantees: the recording holds the same topics and the same
//! message types as a `swarm up` recording of the same scenario (the
//! station's status heartbeat aside, which a lockstep run does not have),
//! so `swarm replay --decide` and every reader treat both alike.

use std::io;
use std::path::Path;

use swarm_recording::RecordError;
use swarm_recording::metadata::{RunMetadata, wire_versions};
use swarm_recording::session::{Recording, RecordingSummary};
use swarm_runtime::Scenario;
use swarm_runtime::envelope::Payload;
use swarm_station::TriggerKind;
use swarm_station::threshold::{ThresholdDesign, ThresholdError};

use crate::record::{EventRow, Recorder, TraceRow};

/// What a recording of `scenario` (read from `toml`) run with `seed` and
/// `trigger` says about it; `mode` is `sim`, `up` or `record`, `start_ns`
/// the run's start instant (0 in lockstep).
pub fn run_metadata(
    scenario: &Scenario,
    toml: String,
    seed: u64,
    trigger: TriggerKind,
    mode: &str,
    start_ns: u64,
) -> Result<RunMetadata, ThresholdError> {
    let h = &scenario.hddm;
    let solution = ThresholdDesign::of(h).solve()?;
    let threshold = serde_json::json!({
        "design": { "drift": h.drift, "sigma": h.sigma, "c1": h.c1, "c2": h.c2, "p0": h.p0 },
        "solution": solution,
    });
    Ok(RunMetadata {
        scenario_name: scenario.name.clone(),
        scenario_toml: toml,
        seed,
        trigger: trigger.name().to_owned(),
        mode: mode.to_owned(),
        start_ns,
        wire_versions: wire_versions(),
        threshold,
        swarm_version: env!("CARGO_PKG_VERSION").to_owned(),
    })
}

/// Another recorder plus a recording of the run's bus messages.
pub struct WithRecording<'a, R: Recorder> {
    inner: &'a mut R,
    recording: Recording,
}

impl<'a, R: Recorder> WithRecording<'a, R> {
    /// Records into `recording` beside `inner`.
    pub fn new(inner: &'a mut R, recording: Recording) -> Self {
        Self { inner, recording }
    }

    /// Finishes the recording; the summary names its files relative to
    /// `folder` (the run folder they live in, which is renamed when the run
    /// is complete).
    pub fn finish(self, folder: &Path) -> Result<RecordingSummary, RecordError> {
        let mut summary = self.recording.finish()?;
        let relative = |p: &Path| {
            p.strip_prefix(folder).map(Path::to_path_buf).unwrap_or_else(|_| p.to_path_buf())
        };
        summary.path = relative(&summary.path);
        summary.files = summary.files.iter().map(|f| relative(f)).collect();
        Ok(summary)
    }
}

impl<R: Recorder> Recorder for WithRecording<'_, R> {
    fn tick(&mut self, rows: &[TraceRow], events: &[EventRow]) -> io::Result<()> {
        self.inner.tick(rows, events)
    }

    fn message(&mut self, payload: &Payload, t: f64) -> io::Result<()> {
        // Sim time in ns as log time: sample times are k dt >= 0.
        let log_time_ns = (t * 1e9).round() as u64;
        let topic = payload.topic();
        let rec = &mut self.recording;
        let recorded = match payload {
            Payload::RobotState(m) => rec.record(topic, m, log_time_ns),
            Payload::Command(m) => rec.record(topic, m, log_time_ns),
            Payload::CommandAck(m) => rec.record(topic, m, log_time_ns),
            Payload::Request(m) => rec.record(topic, m, log_time_ns),
            Payload::Status(m) => rec.record(topic, m, log_time_ns),
            Payload::Decision(m) => rec.record(topic, m, log_time_ns),
            Payload::Alert(m) => rec.record(topic, m, log_time_ns),
            Payload::Reply(m) => rec.record(topic, m, log_time_ns),
            Payload::Process(m) => rec.record(topic, m, log_time_ns),
            // Like the `swarm record` process: the per-operator action keys
            // are not recorded, the station's replies repeat every action.
            Payload::Action(_) => return Ok(()),
        };
        recorded.map_err(io::Error::other)
    }
}
