//! `swarm topic list|echo|hz`: look into a running deployment, as `ros2
//! topic` does. The tools open their own iceoryx2 node in the deployment's
//! domain and only subscribe; they never publish, and never create a topic.
//! Every message topic echoes as its wire type's JSON: the robots' (state,
//! command, ack, decision), the station's (request, status, alerts, reply)
//! and each operator's actions (`operator/<name>/action`).

use std::io::Write;
use std::time::{Duration, Instant};

use clap::Subcommand;
use swarm_runtime::bus::{Bus, BusConfig, BusError, Message};
use swarm_runtime::by_message_type;
use swarm_runtime::topic::Topic;

use crate::cli::args::positive_seconds;
use crate::failure::Failure;

/// The `swarm topic` subcommands.
#[derive(Subcommand)]
pub enum TopicCommand {
    /// List the topics of a running deployment.
    List {
        /// Deployment domain.
        #[arg(long, default_value = "default")]
        domain: String,
    },
    /// Print every message of a topic as JSON, one per line.
    #[command(long_about = "Print every message of TOPIC as one JSON line, e.g.\n  \
        swarm topic echo swarm/paper/robot/2/state --domain default --count 10\n  \
        swarm topic echo swarm/paper/station/alerts   (every change of every alert)\n  \
        swarm topic echo swarm/paper/station/reply    (the station's answer to each action)\n  \
        swarm topic echo swarm/paper/operator/ana/action   (operator ana's actions)")]
    Echo {
        /// Topic path, as `swarm topic list` prints it.
        topic: String,
        /// Deployment domain.
        #[arg(long, default_value = "default")]
        domain: String,
        /// Stop after this many messages.
        #[arg(long)]
        count: Option<u64>,
        /// Stop after this many seconds.
        #[arg(long, default_value_t = 3600.0)]
        duration: f64,
    },
    /// Print the message rate of a topic every second.
    Hz {
        /// Topic path, as `swarm topic list` prints it.
        topic: String,
        /// Deployment domain.
        #[arg(long, default_value = "default")]
        domain: String,
        /// Stop after this many seconds.
        #[arg(long, default_value_t = 3600.0)]
        duration: f64,
    },
}

/// Runs one topic tool.
pub fn run(cmd: TopicCommand) -> Result<(), Failure> {
    match cmd {
        TopicCommand::List { domain } => list(&domain),
        TopicCommand::Echo { topic, domain, count, duration } => {
            echo(&domain, &topic, count, positive_seconds("--duration", duration)?)
        }
        TopicCommand::Hz { topic, domain, duration } => {
            hz(&domain, &topic, positive_seconds("--duration", duration)?)
        }
    }
}

/// The bus of `swarm` in `domain`, sized for one robot: the tools only open
/// services that exist, which keep the size their deployment gave them.
fn config(domain: &str, swarm: &str) -> BusConfig {
    BusConfig::new(domain, swarm, 1)
}

/// The swarm and topic of `path` (`swarm/<swarm>/...`).
fn parse_path(path: &str) -> Result<(String, Topic), Failure> {
    let swarm = path.split('/').nth(1).unwrap_or_default().to_string();
    let topic = Topic::parse(&swarm, path).ok_or_else(|| {
        Failure::usage(format_args!(
            "`{path}` is not a topic: use a path that `swarm topic list` prints, e.g. \
             swarm/paper/robot/1/state, swarm/paper/station/alerts or \
             swarm/paper/operator/NAME/action"
        ))
    })?;
    Ok((swarm, topic))
}

/// The topic of `path`, which must exist in `domain`: a tool never creates a
/// service (it would size it for one robot and lock the deployment out).
fn existing(domain: &str, path: &str) -> Result<(String, Topic), Failure> {
    let (swarm, topic) = parse_path(path)?;
    if !Bus::list_topics(&config(domain, &swarm))?.iter().any(|t| t == path) {
        return Err(Failure::usage(format_args!(
            "no `{path}` in domain `{domain}`: is the deployment running? `swarm topic list --domain {domain}` shows what is there"
        )));
    }
    Ok((swarm, topic))
}

/// Prints the topics of `domain`, one per line; `(stale)` after each when
/// no process of the domain is alive (a crashed deployment left them).
fn list(domain: &str) -> Result<(), Failure> {
    let topics = Bus::list_topics(&config(domain, ""))?;
    let stale = !topics.is_empty() && Bus::alive_nodes(domain)? == 0;
    let mut out = std::io::stdout().lock();
    for t in &topics {
        writeln!(out, "{t}{}", if stale { " (stale)" } else { "" })?;
    }
    if stale {
        eprintln!(
            "no process of domain `{domain}` is alive: these topics were left by a crashed \
             deployment; `swarm clean --domain {domain}` removes them"
        );
    }
    Ok(())
}

/// Prints up to `count` messages of `path` as JSON lines, for at most `duration`.
fn echo(domain: &str, path: &str, count: Option<u64>, duration: Duration) -> Result<(), Failure> {
    let (swarm, topic) = existing(domain, path)?;
    let bus = Bus::open(&config(domain, &swarm), "topic-echo")?;
    by_message_type!(
        topic.kind(),
        T => echo_as::<T>(&bus, &topic, count, duration),
        events => Err(Failure::usage(format_args!(
            "`{path}` is an event topic (wake-ups only): nothing to echo; use `swarm topic hz`"
        ))),
    )
}

fn echo_as<T: Message + serde::Serialize>(
    bus: &Bus,
    topic: &Topic,
    count: Option<u64>,
    duration: Duration,
) -> Result<(), Failure> {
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
                .map_err(Failure::from)
                .and_then(|()| writeln!(out).map_err(Failure::from))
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
fn hz(domain: &str, path: &str, duration: Duration) -> Result<(), Failure> {
    let (swarm, topic) = existing(domain, path)?;
    let bus = Bus::open(&config(domain, &swarm), "topic-hz")?;
    let mut count: Counter<'_> = by_message_type!(
        topic.kind(),
        T => counter::<T>(&bus, &topic)?,
        events => {
            let l = bus.listener(&topic)?;
            Box::new(move || Ok(usize::from(l.try_wait()?)))
        },
    );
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

fn counter<'a, T: Message>(bus: &'a Bus, topic: &Topic) -> Result<Counter<'a>, Failure> {
    let sub = bus.subscriber::<T>(topic)?;
    Ok(Box::new(move || sub.drain(|_| {})))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The message type `swarm topic echo` reads `path` as; None for an event.
    fn echoed_as(path: &str) -> Option<&'static str> {
        fn kind<T: Message>() -> &'static str {
            T::KIND
        }
        let (_, topic) = parse_path(path).ok()?;
        by_message_type!(topic.kind(), T => Some(kind::<T>()), events => None)
    }

    #[test]
    fn every_message_topic_echoes_as_its_type() {
        for (path, kind) in [
            ("swarm/paper/robot/2/state", "RobotState"),
            ("swarm/paper/station/status", "StationStatus"),
            ("swarm/paper/station/alerts", "AlertUpdate"),
            ("swarm/paper/station/reply", "ActionReply"),
            ("swarm/paper/operator/ana/action", "OperatorAction"),
        ] {
            assert_eq!(echoed_as(path), Some(kind), "{path}");
        }
        assert_eq!(echoed_as("swarm/paper/operator/wake"), None);
        assert!(parse_path("swarm/paper/operator/a.b/action").is_err());
        assert!(parse_path("swarm/paper/station/alert").is_err());
    }
}
