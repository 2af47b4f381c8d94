//! `swarm record`: the recorder as its own process, writing every message
//! topic of a deployment on this host into an MCAP file
//! ([`swarm_recording::Recording`]): per robot its state, decision, command
//! and ack, and the station's requests, status, alerts and replies (those of
//! [`MESSAGE_KINDS`](swarm_recording::metadata::MESSAGE_KINDS); the
//! operators' actions are not recorded, their replies repeat them).
//!
//! It subscribes to the topics it records ([`BusTap`], one subscriber per
//! topic of [`Recording::topics`]) and drains them on
//! its own timer, every [`DRAIN_PERIOD`] (divided by the run's speed-up),
//! never on the station's wake
//! event, so recording changes nothing for the other processes; each
//! message's log time is the instant the drain took it from its queue. It
//! flushes the file every [`FLUSH_PERIOD`] even when nothing arrives, so a
//! SIGKILL loses at most that much. It stops, finishing the file, on
//! SIGINT/SIGTERM, after `duration`, or, given the run's clock, by itself
//! after the run like the station: once every robot's last sample has
//! arrived plus [`TAIL`] for the station's last outputs, or at the horizon
//! plus [`GRACE_NS`].

use std::path::PathBuf;
use std::time::Duration;

use serde::Serialize;
use swarm_recording::bus::BusTap;
use swarm_recording::{RecordError, Recording, RecordingOptions, RecordingSummary, RunMetadata};
use swarm_runtime::Scenario;
use swarm_runtime::bus::{Bus, BusConfig, BusError};
use swarm_runtime::clock::now_ns;
use swarm_runtime::records::DeploymentWriters;
use swarm_runtime::topic::Topic;
use swarm_runtime::usage::cpu_seconds;

use super::{RoleError, RunContext};

/// How often the recorder drains its subscribers at real-time speed (2
/// samples of a 100 Hz robot; a subscriber queues 16); at `--speed X` it
/// drains X times as often ([`drain_period`]).
pub const DRAIN_PERIOD: Duration = Duration::from_millis(20);
/// The shortest drain period, whatever the speed.
const MIN_DRAIN_PERIOD: Duration = Duration::from_millis(1);
/// How often it flushes the file when messages stop (wall).
pub const FLUSH_PERIOD: Duration = Duration::from_millis(500);
/// How long it goes on after every robot's last sample (the station's last
/// decisions and status).
pub const TAIL: Duration = Duration::from_millis(300);
/// How long past the horizon it waits for late samples (wall ns), as the station.
pub const GRACE_NS: u64 = 2_000_000_000;

/// How to record.
#[derive(Debug, Clone)]
pub struct RecorderOptions {
    /// Bus domain.
    pub domain: String,
    /// The (first) MCAP file.
    pub out: PathBuf,
    /// What the recording says about the run.
    pub metadata: RunMetadata,
    /// Split size, live view, topics.
    pub recording: RecordingOptions,
    /// The run's clock: with it the recorder ends by itself after the run;
    /// without, it records until a signal (or `duration`).
    pub run: Option<RunContext>,
    /// Stop after this long (wall).
    pub duration: Option<Duration>,
    /// The deployment's speed-up over real time (sets the drain period).
    pub speed: f64,
}

/// The drain period at `speed` times real time: [`DRAIN_PERIOD`] / `speed`,
/// at least 1 ms.
pub fn drain_period(speed: f64) -> Duration {
    if speed.is_finite() && speed > 1.0 {
        DRAIN_PERIOD.div_f64(speed).max(MIN_DRAIN_PERIOD)
    } else {
        DRAIN_PERIOD
    }
}

/// What `--stats` holds: the recording's summary and the recorder's CPU time.
#[derive(Debug, Clone, Serialize)]
pub struct RecorderReport {
    /// The recording.
    #[serde(flatten)]
    pub summary: RecordingSummary,
    /// CPU time the recorder process used (s).
    pub cpu_seconds: f64,
    /// Robots' states and commands not recorded because their writer is
    /// not the deployment's own (under a launcher only).
    pub foreign_writer: u64,
}

/// Records until the run ends, a signal arrives or `duration` passes, and
/// finishes the file.
pub fn run_recorder(
    scenario: &Scenario,
    opts: &RecorderOptions,
) -> Result<RecorderReport, RoleError> {
    // The recording first: a bad --topics glob or --live address fails before the bus opens.
    let mut recording =
        Recording::create(&opts.out, scenario, opts.metadata.clone(), opts.recording.clone())
            .map_err(role_error)?;
    let bus = Bus::open(&BusConfig::for_scenario(scenario, &opts.domain), "recorder")?;
    let mut tap = BusTap::open(&bus, &recording, DeploymentWriters::new(&opts.domain))?;
    let mut end = RunEnd::new(scenario, opts);
    tracing::info!(topics = recording.topics().len(), out = %opts.out.display(), "recording");
    let period = drain_period(opts.speed);
    let mut last_flush = now_ns();
    loop {
        let now = now_ns();
        match tap.drain_into(&mut recording) {
            Err(RecordError::Bus(BusError::Terminated)) => break,
            other => other.map_err(role_error)?,
        };
        if now.saturating_sub(last_flush) >= FLUSH_PERIOD.as_nanos() as u64 {
            recording.flush().map_err(role_error)?;
            last_flush = now;
        }
        if end.reached(&recording, now) || bus.wait(period).is_err() {
            break;
        }
    }
    let summary = recording.finish().map_err(role_error)?;
    tracing::info!(messages = summary.messages, gaps = summary.gaps, "recording finished");
    let foreign_writer = tap.foreign_writer();
    if foreign_writer > 0 {
        tracing::warn!(
            foreign_writer,
            "not recorded: messages from writers outside the deployment"
        );
    }
    Ok(RecorderReport { summary, cpu_seconds: cpu_seconds(), foreign_writer })
}

/// When the recorder stops by itself.
struct RunEnd {
    /// Wall instant to stop at whatever arrived.
    deadline_ns: Option<u64>,
    /// Robots whose last sample ends the run (none without the run's clock).
    robots: u32,
    /// Sim time of a robot's last sample.
    last_t: f64,
    /// When every robot's last sample was first seen.
    all_done_ns: Option<u64>,
}

impl RunEnd {
    fn new(scenario: &Scenario, opts: &RecorderOptions) -> Self {
        let started = now_ns();
        let by_duration = opts.duration.map(|d| started + d.as_nanos() as u64);
        let by_horizon = opts
            .run
            .as_ref()
            .map(|run| run.clock(scenario.dt, 0).wall_ns(scenario.horizon) + GRACE_NS);
        let deadline_ns = [by_duration, by_horizon].into_iter().flatten().min();
        let robots = if opts.run.is_some() { scenario.robot_count() as u32 } else { 0 };
        let last_t = scenario.steps().saturating_sub(1) as f64 * scenario.dt;
        Self { deadline_ns, robots, last_t, all_done_ns: None }
    }

    /// Whether the recorder should stop at `now`.
    fn reached(&mut self, recording: &Recording, now: u64) -> bool {
        if self.deadline_ns.is_some_and(|deadline| now >= deadline) {
            return true;
        }
        if self.robots == 0 {
            return false;
        }
        if self.all_done_ns.is_none() {
            let done = (1..=self.robots).all(|id| {
                recording.last_t(Topic::RobotState(id)).is_some_and(|t| t >= self.last_t - 1e-9)
            });
            self.all_done_ns = done.then_some(now);
        }
        self.all_done_ns.is_some_and(|done| now >= done + TAIL.as_nanos() as u64)
    }
}

/// The role error of a recording error.
fn role_error(e: RecordError) -> RoleError {
    match e {
        RecordError::Invalid(reason) => RoleError::BadInput(reason),
        RecordError::Bus(e) => RoleError::from(e),
        e => RoleError::Io(std::io::Error::other(e.to_string())),
    }
}
