//! A restarted station: it rebuilds what the station before it knew by
//! replaying the run's recording so far through the same code, then goes
//! live.
//!
//! What a resumed station guarantees:
//!
//! * **The same decisions and the same alerts.** The station's decisions
//!   are a pure function of its samples and its alert ids a pure function
//!   of the episodes (see `AlertId`), so replaying the recorded samples,
//!   acknowledgements and operators' actions (each reply repeats its action)
//!   in the order they were sent gives back the same episodes, the same
//!   open alerts under the same ids and the same commands: an open alert is
//!   not raised a second time, and an answered one is not answered again.
//! * **Nothing is sent twice.** What the replay decides was published by
//!   the station before; only the commands no acknowledgement settled are
//!   sent again, under the recorded station's incarnation, so a robot that
//!   applied one already recognises the re-send as a duplicate. The alert,
//!   reply and status streams go on after their last recorded sequence
//!   number.
//! * **The run folder is rewritten from the start**, row for row as the
//!   station before wrote it (its trajectory and events came from the same
//!   samples), plus a `station_resumed` event.
//! * **No sample is taken twice; the ones never seen are counted.** The
//!   station subscribes first and holds what arrives live, waits for the
//!   recorder's next flush (at most [`FLUSH_WAIT`]) so the recording reaches
//!   past the first held sample, then replays the recording and takes only
//!   the held samples after the last replayed one. What neither has (the
//!   recorder was dead too, say) is a sequence gap: counted as gaps.

use std::path::Path;
use std::time::{Duration, Instant};

use swarm_recording::writer::existing_files;
use swarm_recording::{RecordedMessage, RecordingReader};
use swarm_runtime::clock::now_ns;
use swarm_runtime::envelope::Payload;
use swarm_runtime::msg::{ActionReply, Header, OperatorAction};
use swarm_runtime::topic::Topic;
use swarm_sim::record::{EventKind, EventRow, Recorder};

use super::{Arrival, StationLoop};
use crate::roles::RoleError;

/// How long a resuming station waits for the recorder's next flush: its
/// flush period (0.5 s) plus a drain and a margin.
const FLUSH_WAIT: Duration = Duration::from_millis(1500);

/// How often the station drains its subscribers while it waits.
const HOLD_PERIOD: Duration = Duration::from_millis(5);

/// The sequence numbers the recorded station reached, to go on from.
#[derive(Debug, Default, Clone, Copy)]
struct Reached {
    updates: Option<u64>,
    replies: Option<u64>,
    status: Option<u64>,
    incarnation: Option<u64>,
}

impl Reached {
    /// The last of each stream in `messages`.
    fn of(messages: &[RecordedMessage]) -> Self {
        let mut reached = Self::default();
        for m in messages {
            match &m.payload {
                Payload::Reply(r) => reached.replies = Some(r.header.seq),
                Payload::Alert(u) => reached.updates = Some(u.header.seq),
                Payload::Status(s) => reached.status = Some(s.header.seq),
                Payload::Command(c) => reached.incarnation = Some(c.incarnation),
                _ => {}
            }
        }
        reached
    }
}

impl StationLoop<'_> {
    /// Rebuilds the station's state from the recording whose first file
    /// is `first`, then takes the samples that arrived meanwhile.
    pub(super) fn resume(&mut self, first: &Path) -> Result<(), RoleError> {
        let started = Instant::now();
        let held = self.hold_until_flushed(first)?;
        let messages = read_recording(first)?;
        let reached = Reached::of(&messages);
        self.desk_ports.go_on_from(reached.updates, reached.replies, reached.incarnation);
        self.status_seq = reached.status.map_or(0, |s| s + 1);
        let mut replayed_states = 0u64;
        for m in &messages {
            replayed_states += u64::from(matches!(m.payload, Payload::RobotState(_)));
            self.replay(m)?;
        }
        let last_seqs = last_state_seqs(&messages, self.scenario.robot_count());
        self.replayed_seq = last_seqs;
        self.tick.clear();
        let now = now_ns();
        self.observer.admit_until(self.clock.sim_time(now + super::FUTURE_SLACK.as_nanos() as u64));
        let t_desk = self.clock.sim_time(now);
        for (robot, arrival) in &held {
            self.live_sample(*robot, arrival, t_desk)?;
        }
        let detail = format!(
            "replayed {} messages ({replayed_states} states) of {} in {:.0} ms",
            messages.len(),
            first.display(),
            started.elapsed().as_secs_f64() * 1e3
        );
        tracing::warn!(%detail, "station resumed");
        self.tick.events.push(EventRow {
            t: t_desk,
            robot: 0,
            kind: EventKind::StationResumed,
            detail,
        });
        self.folder.tick(&self.tick.rows, &self.tick.events)?;
        Ok(())
    }

    /// Drains the state subscribers into a list until the recording at
    /// `first` has grown once (the recorder flushed) or [`FLUSH_WAIT`]
    /// passed: `(robot, arrival)` in arrival order.
    fn hold_until_flushed(&mut self, first: &Path) -> Result<Vec<(u32, Arrival)>, RoleError> {
        let size = || {
            existing_files(first).iter().map(|f| f.metadata().map_or(0, |m| m.len())).sum::<u64>()
        };
        let before = size();
        let deadline = Instant::now() + FLUSH_WAIT;
        let mut held = Vec::new();
        loop {
            for (i, sub) in self.ports.states.iter().enumerate() {
                let Some(sub) = sub else { continue };
                let robot = i as u32 + 1;
                sub.drain_with_writer(|writer, s| held.push((robot, Arrival::now(writer, *s))))?;
            }
            if size() != before {
                return Ok(held);
            }
            if Instant::now() >= deadline {
                tracing::warn!(
                    "the recording did not grow in {FLUSH_WAIT:?}: is the recorder alive? \
                     the samples it lacks are counted as gaps"
                );
                return Ok(held);
            }
            std::thread::sleep(HOLD_PERIOD);
        }
    }

    /// Feeds one recorded message through the station at its send instant.
    fn replay(&mut self, m: &RecordedMessage) -> Result<(), RoleError> {
        let now = m.publish_time_ns;
        let t_desk = self.clock.sim_time(now);
        self.tick.clear();
        match (&m.topic, &m.payload) {
            (Topic::RobotState(robot), Payload::RobotState(s)) => {
                self.observer.admit_until(f64::INFINITY);
                let _ = self.take_sample(*robot, now, s, t_desk);
            }
            (_, Payload::CommandAck(a)) => self.take_ack(a, t_desk),
            (_, Payload::Process(e)) => self.take_process(e),
            (_, Payload::Reply(r)) => {
                let action = action_of_reply(r);
                self.desk.action(t_desk, &action, r.operator, &mut self.tick.events);
            }
            _ => return Ok(()),
        }
        self.check_liveness(now);
        self.desk.tick(t_desk, &mut self.tick.events);
        self.desk_ports.replayed(&mut self.desk, now);
        self.folder.tick(&self.tick.rows, &self.tick.events)?;
        Ok(())
    }
}

/// The action a reply answered, as its operator sent it.
fn action_of_reply(r: &ActionReply) -> OperatorAction {
    OperatorAction {
        header: Header { robot: r.header.robot, seq: 0, t: r.header.t, sent_ns: r.action_sent_ns },
        operator: r.operator,
        request: r.request,
        action: r.action,
        alert: r.alert,
        response: r.response,
        waypoint: r.waypoint,
    }
}

/// Every message of the recording a station takes or goes on from, in the
/// order they were sent (each sender's send instant, one host's clock).
fn read_recording(first: &Path) -> Result<Vec<RecordedMessage>, RoleError> {
    let bad = |e: swarm_recording::ReadError| {
        RoleError::BadInput(format!("cannot resume from the recording: {e}"))
    };
    let mut messages = Vec::new();
    for file in existing_files(first) {
        let reader = RecordingReader::open(&file).map_err(bad)?;
        for m in reader.messages() {
            match m {
                Ok(m) => messages.push(m),
                Err(e) => tracing::warn!("{}: {e}", file.display()),
            }
        }
    }
    messages.sort_by_key(|m| m.publish_time_ns);
    Ok(messages)
}

/// Per robot, robot 1 first: the last sequence number of its recorded states.
fn last_state_seqs(messages: &[RecordedMessage], robots: usize) -> Vec<Option<u64>> {
    let mut last = vec![None; robots];
    for m in messages {
        if let Payload::RobotState(s) = &m.payload {
            let i = (s.header.robot as usize).wrapping_sub(1);
            if let Some(slot) = last.get_mut(i) {
                *slot = Some(slot.map_or(s.header.seq, |l: u64| l.max(s.header.seq)));
            }
        }
    }
    last
}
