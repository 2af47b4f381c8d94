//! Intervention episodes of one robot: when a request was raised, when the
//! robot started the human task, when and how it ended.
//!
//! [`EpisodeTracker`] guarantees one episode per stuck event: an episode opens
//! at the first sample whose trigger fires while armed, and the tracker
//! re-arms only after the trigger has stopped firing outside a human task
//! (the decision information stays above the threshold long after a
//! successful intervention, so re-arming on it alone would open a second
//! episode for the same stuck event). An aborted human task closes its episode as failed and
//! raises a new request at once if the trigger still fires. An unanswered
//! request whose trigger stops firing is withdrawn.

use serde::Serialize;
use swarm_runtime::msg::{HumanTaskStatus, RobotState};

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeOutcome {
    /// Still open at the end of the run.
    Open,
    /// The human task reached its waypoint.
    Completed,
    /// The human task ran out of time.
    Failed,
    /// The operator cancelled the human task.
    Cancelled,
    /// The robot recovered before a human task started.
    Withdrawn,
}

/// One intervention episode, times in sim seconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct InterventionEpisode {
    /// 1-based episode number of this robot.
    pub number: u32,
    /// When the request was raised (the crossing sample's time).
    pub on: f64,
    /// Decision information at the crossing (m).
    pub decision_info: f64,
    /// When the robot started the human task.
    pub applied_at: Option<f64>,
    /// When the episode closed.
    pub off: Option<f64>,
    /// How it ended.
    pub outcome: EpisodeOutcome,
    /// The human command that ran, once applied.
    pub command_id: Option<u64>,
}

/// What a sample changed about the episodes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum EpisodeEvent {
    /// A new episode opened: raise a request.
    Opened(InterventionEpisode),
    /// The robot started the human task of the open episode.
    Applied(InterventionEpisode),
    /// The open episode closed.
    Closed(InterventionEpisode),
}

/// Episode state machine of one robot.
#[derive(Debug, Clone, Default)]
pub struct EpisodeTracker {
    episodes: Vec<InterventionEpisode>,
    open: bool,
    disarmed: bool,
}

impl EpisodeTracker {
    /// All episodes so far, oldest first.
    pub fn episodes(&self) -> &[InterventionEpisode] {
        &self.episodes
    }

    /// The open episode, if any.
    pub fn open_episode(&self) -> Option<&InterventionEpisode> {
        self.episodes.last().filter(|_| self.open)
    }

    /// Feeds one sample: `firing` is the trigger's verdict at `state`.
    /// Appends at most two events (a close and a re-open) to `events`.
    pub fn update(
        &mut self,
        state: &RobotState,
        firing: bool,
        z: f64,
        events: &mut Vec<EpisodeEvent>,
    ) {
        let t = state.header.t;
        if self.open {
            let ep = self.episodes.last_mut().expect("an open episode exists");
            match ep.applied_at {
                None if state.human == HumanTaskStatus::Running && state.human_since >= ep.on => {
                    ep.applied_at = Some(state.human_since);
                    ep.command_id = Some(state.command_id);
                    events.push(EpisodeEvent::Applied(*ep));
                }
                None if !firing => {
                    ep.off = Some(t);
                    ep.outcome = EpisodeOutcome::Withdrawn;
                    self.open = false;
                    self.disarmed = false;
                    events.push(EpisodeEvent::Closed(*ep));
                }
                Some(_) if ep.command_id == Some(state.command_id) => {
                    let outcome = match state.human {
                        HumanTaskStatus::Done => Some(EpisodeOutcome::Completed),
                        HumanTaskStatus::Aborted => Some(EpisodeOutcome::Failed),
                        HumanTaskStatus::Cancelled => Some(EpisodeOutcome::Cancelled),
                        HumanTaskStatus::Idle | HumanTaskStatus::Running => None,
                    };
                    if let Some(outcome) = outcome {
                        ep.off = Some(t);
                        ep.outcome = outcome;
                        self.open = false;
                        // A failed task is raised again at once; any other end waits for re-arm.
                        self.disarmed = outcome != EpisodeOutcome::Failed;
                        events.push(EpisodeEvent::Closed(*ep));
                    }
                }
                _ => {}
            }
        }
        if self.open {
            return;
        }
        let human_running = state.human == HumanTaskStatus::Running;
        if self.disarmed && !firing && !human_running {
            self.disarmed = false;
        }
        if !self.disarmed && firing && !human_running {
            let ep = InterventionEpisode {
                number: self.episodes.len() as u32 + 1,
                on: t,
                decision_info: z,
                applied_at: None,
                off: None,
                outcome: EpisodeOutcome::Open,
                command_id: None,
            };
            self.episodes.push(ep);
            self.open = true;
            self.disarmed = true;
            events.push(EpisodeEvent::Opened(ep));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_runtime::msg::Header;

    fn state(t: f64, human: HumanTaskStatus, cmd: u64, since: f64) -> RobotState {
        RobotState {
            header: Header { robot: 2, seq: 0, t, sent_ns: 0 },
            position: [0.0, 0.0],
            velocity: [0.0, 0.0],
            human,
            goal_reached: false,
            holding: false,
            command_id: cmd,
            human_since: since,
        }
    }

    use HumanTaskStatus::*;

    #[test]
    fn one_stuck_event_gives_one_episode() {
        let mut tr = EpisodeTracker::default();
        let mut ev = Vec::new();
        tr.update(&state(1.0, Idle, 0, f64::NAN), false, 1.0, &mut ev);
        tr.update(&state(2.0, Idle, 0, f64::NAN), true, 3.1, &mut ev);
        assert!(matches!(ev[..], [EpisodeEvent::Opened(e)] if e.on == 2.0));
        tr.update(&state(2.01, Running, 5, 2.01), true, 3.1, &mut ev);
        assert!(matches!(ev[1], EpisodeEvent::Applied(e) if e.applied_at == Some(2.01)));
        tr.update(&state(5.0, Done, 5, 2.01), true, 4.0, &mut ev);
        assert!(
            matches!(ev[2], EpisodeEvent::Closed(e) if e.off == Some(5.0) && e.outcome == EpisodeOutcome::Completed)
        );
        // Still above the threshold after the task: no second episode.
        for k in 0..100 {
            tr.update(&state(5.0 + k as f64, Done, 5, 2.01), true, 5.0, &mut ev);
        }
        assert_eq!(tr.episodes().len(), 1);
        // Falls below, then crosses again: a second episode.
        tr.update(&state(200.0, Done, 5, 2.01), false, 1.0, &mut ev);
        tr.update(&state(201.0, Done, 5, 2.01), true, 3.5, &mut ev);
        assert_eq!(tr.episodes().len(), 2);
        assert_eq!(tr.episodes()[1].number, 2);
    }

    /// A tracker fed `samples`: (t, task status, command id, human since,
    /// trigger fires, decision information).
    fn tracked(
        samples: &[(f64, HumanTaskStatus, u64, f64, bool, f64)],
    ) -> (EpisodeTracker, Vec<EpisodeEvent>) {
        let mut tr = EpisodeTracker::default();
        let mut ev = Vec::new();
        for &(t, human, cmd, since, fires, z) in samples {
            tr.update(&state(t, human, cmd, since), fires, z, &mut ev);
        }
        (tr, ev)
    }

    #[test]
    fn unanswered_request_is_withdrawn_when_the_robot_recovers() {
        let (tr, ev) =
            tracked(&[(1.0, Idle, 0, f64::NAN, true, 3.1), (1.5, Idle, 0, f64::NAN, false, 2.0)]);
        assert!(matches!(ev[1], EpisodeEvent::Closed(e) if e.outcome == EpisodeOutcome::Withdrawn));
        assert!(tr.open_episode().is_none());
    }

    #[test]
    fn failed_task_is_raised_again_at_once() {
        let (tr, _) = tracked(&[
            (1.0, Idle, 0, f64::NAN, true, 3.1),
            (1.01, Running, 9, 1.01, true, 3.1),
            (4.0, Aborted, 9, 1.01, true, 3.3),
        ]);
        assert_eq!(tr.episodes().len(), 2);
        assert_eq!(tr.episodes()[0].outcome, EpisodeOutcome::Failed);
        assert_eq!(tr.episodes()[1].on, 4.0);
    }

    #[test]
    fn an_older_command_does_not_apply_a_new_episode() {
        // A task that started before the request does not answer it.
        let (tr, _) =
            tracked(&[(3.0, Idle, 0, f64::NAN, true, 3.1), (3.01, Running, 4, 1.0, true, 3.1)]);
        assert_eq!(tr.open_episode().unwrap().applied_at, None);
    }
}
