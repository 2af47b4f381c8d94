//! `swarm topic list|echo|hz`: look into a running deployment, as `ros2
//! topic` does. The tools open their own iceoryx2 node in the deployment's
//! domain and only subscribe; they never publish.

use std::io::Write;
use std::time::{Duration, Instant};

use swarm_runtime::bus::{Bus, BusConfig, BusError, Message};
use swarm_runtime::msg::{
    CommandAck, InterventionCommand, InterventionRequest, RobotState, StationStatus,
};
use swarm_runtime::topic::{Topic, TopicKind};

/// Why a tool failed.
#[derive(Debug, thiserror::Error)]
pub enum ToolError {
    /// The topic path does not name a topic.
    #[error(
        "`{0}` is not a topic: use a path that `swarm topic list` prints, e.g. swarm/paper/robot/1/state"
    )]
    UnknownTopic(String),
    /// Nothing in the domain offers the topic.
    #[error(
        "no `{topic}` in domain `{domain}`: is the deployment running? `swarm topic list --domain {domain}` shows what is there"
    )]
    NotRunning {
        /// The topic path.
        topic: String,
        /// The domain.
        domain: String,
    },
    /// An event topic carries no messages to print.
    #[error("`{0}` is an event topic (wake-ups only): nothing to echo; use `swarm topic hz`")]
    EventTopic(String),
    /// The bus failed.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// Output failed.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// Encoding failed.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
}

fn config(domain: &str, swarm: &str) -> BusConfig {
    BusConfig { domain: domain.to_string(), swarm: swarm.to_string(), robots: 1 }
}

/// The topic of `path`, which must exist in `domain`: a tool never creates a
/// service (it would size it for one robot and lock the deployment out).
fn parse(domain: &str, path: &str) -> Result<(String, Topic), ToolError> {
    let swarm = path.split('/').nth(1).unwrap_or_default().to_string();
    let topic =
        Topic::parse(&swarm, path).ok_or_else(|| ToolError::UnknownTopic(path.to_string()))?;
    if !Bus::list_topics(&config(domain, &swarm))?.iter().any(|t| t == path) {
        return Err(ToolError::NotRunning { topic: path.to_string(), domain: domain.to_string() });
    }
    Ok((swarm, topic))
}

/// Prints the topics of `domain`, one per line.
pub fn topic_list(domain: &str) -> Result<(), ToolError> {
    let mut out = std::io::stdout().lock();
    for t in Bus::list_topics(&config(domain, ""))? {
        writeln!(out, "{t}")?;
    }
    Ok(())
}

/// Prints up to `count` messages of `path` as JSON lines, for at most `duration`.
pub fn topic_echo(
    domain: &str,
    path: &str,
    count: Option<u64>,
    duration: Duration,
) -> Result<(), ToolError> {
    let (swarm, topic) = parse(domain, path)?;
    let bus = Bus::open(&config(domain, &swarm), "topic-echo")?;
    match topic.kind() {
        TopicKind::RobotState => echo::<RobotState>(&bus, &topic, count, duration),
        TopicKind::Command => echo::<InterventionCommand>(&bus, &topic, count, duration),
        TopicKind::CommandAck => echo::<CommandAck>(&bus, &topic, count, duration),
        TopicKind::Request => echo::<InterventionRequest>(&bus, &topic, count, duration),
        TopicKind::Status => echo::<StationStatus>(&bus, &topic, count, duration),
        TopicKind::StationWake | TopicKind::OperatorWake => {
            Err(ToolError::EventTopic(path.to_string()))
        }
    }
}

fn echo<T: Message + serde::Serialize>(
    bus: &Bus,
    topic: &Topic,
    count: Option<u64>,
    duration: Duration,
) -> Result<(), ToolError> {
    let sub = bus.subscriber::<T>(topic)?;
    let until = Instant::now() + duration;
    let mut seen = 0u64;
    let mut out = std::io::stdout().lock();
    while Instant::now() < until && count.is_none_or(|c| seen < c) {
        if bus.wait(Duration::from_millis(5)).is_err() {
            break;
        }
        let mut failed = None;
        sub.drain(|m| {
            if count.is_some_and(|c| seen >= c) {
                return;
            }
            seen += 1;
            if let Err(e) = serde_json::to_writer(&mut out, m)
                .map_err(ToolError::from)
                .and_then(|()| writeln!(out).map_err(ToolError::from))
            {
                failed = Some(e);
            }
        })?;
        if let Some(e) = failed {
            return Err(e);
        }
        out.flush()?;
    }
    Ok(())
}

/// Prints the message rate of `path` once a second for `duration`.
pub fn topic_hz(domain: &str, path: &str, duration: Duration) -> Result<(), ToolError> {
    let (swarm, topic) = parse(domain, path)?;
    let bus = Bus::open(&config(domain, &swarm), "topic-hz")?;
    let mut count = match topic.kind() {
        TopicKind::RobotState => counter::<RobotState>(&bus, &topic)?,
        TopicKind::Command => counter::<InterventionCommand>(&bus, &topic)?,
        TopicKind::CommandAck => counter::<CommandAck>(&bus, &topic)?,
        TopicKind::Request => counter::<InterventionRequest>(&bus, &topic)?,
        TopicKind::Status => counter::<StationStatus>(&bus, &topic)?,
        TopicKind::StationWake | TopicKind::OperatorWake => {
            let l = bus.listener(&topic)?;
            Box::new(move || Ok(usize::from(l.try_wait()?)))
        }
    };
    let until = Instant::now() + duration;
    let mut window = Instant::now();
    let mut n = 0usize;
    let mut out = std::io::stdout().lock();
    while Instant::now() < until {
        if bus.wait(Duration::from_millis(2)).is_err() {
            break;
        }
        n += count()?;
        let elapsed = window.elapsed();
        if elapsed >= Duration::from_secs(1) {
            writeln!(
                out,
                "{path}: {:.1} Hz ({n} messages in {:.2} s)",
                n as f64 / elapsed.as_secs_f64(),
                elapsed.as_secs_f64()
            )?;
            out.flush()?;
            n = 0;
            window = Instant::now();
        }
    }
    Ok(())
}

type Counter<'a> = Box<dyn FnMut() -> Result<usize, BusError> + 'a>;

fn counter<'a, T: Message>(bus: &'a Bus, topic: &Topic) -> Result<Counter<'a>, ToolError> {
    let sub = bus.subscriber::<T>(topic)?;
    Ok(Box::new(move || sub.drain(|_| {})))
}
