//! Which topics a recording holds: the message topics of a swarm
//! ([`message_topics`]) and the `--topics` globs that pick some of them
//! ([`TopicFilter`]).
//!
//! A glob is matched against a topic's path relative to the swarm
//! (`robot/3/state`) and against its full path (`swarm/paper/robot/3/state`);
//! `*` matches any run of characters (also `/`), `?` any one character.
//! A glob that matches none of the swarm's topics is an error, so a typo
//! never records silently nothing.

use swarm_runtime::shard::Shard;
use swarm_runtime::topic::Topic;

use crate::error::RecordError;

/// Every recorded message topic of a swarm of `robots`, one per topic of
/// each of [`MESSAGE_KINDS`](crate::metadata::MESSAGE_KINDS) (so no events,
/// and no operator actions: why is said there): per robot its state,
/// decision, command and ack, then the station's requests, status, alerts
/// and replies (of each of `shards`, or of the one unsharded station when
/// it is empty), and the launcher's process events.
pub fn message_topics(robots: usize, shards: &[Shard]) -> Vec<Topic> {
    let robots = u32::try_from(robots).unwrap_or(u32::MAX);
    let mut topics = Vec::new();
    for id in 1..=robots {
        topics.extend([
            Topic::RobotState(id),
            Topic::Decision(id),
            Topic::Command(id),
            Topic::CommandAck(id),
        ]);
    }
    let whole = [Shard::WHOLE];
    for &shard in if shards.is_empty() { &whole[..] } else { shards } {
        topics.extend([
            Topic::Request(shard),
            Topic::Status(shard),
            Topic::Alerts(shard),
            Topic::Reply(shard),
        ]);
    }
    topics.push(Topic::Supervision);
    topics
}

/// The topics to record: all of them, or those matching any of some globs.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicFilter {
    globs: Vec<String>,
}

impl TopicFilter {
    /// Every topic.
    pub fn all() -> Self {
        Self::default()
    }

    /// The topics matching any of `globs` (no globs: every topic). A glob
    /// that is empty or uses `[`, `]`, `{` or `}` (not supported) is refused.
    pub fn new(globs: Vec<String>) -> Result<Self, RecordError> {
        for glob in &globs {
            if glob.is_empty() {
                return Err(RecordError::Invalid("--topics: an empty glob".into()));
            }
            if glob.contains(['[', ']', '{', '}']) {
                return Err(RecordError::Invalid(format!(
                    "--topics {glob:?}: only `*` and `?` are supported, not [..] or {{..}}"
                )));
            }
        }
        Ok(Self { globs })
    }

    /// The topics of `topics` (in `swarm`) this filter admits; an error
    /// naming a glob that matches none of them.
    pub fn select(&self, swarm: &str, topics: &[Topic]) -> Result<Vec<Topic>, RecordError> {
        if self.globs.is_empty() {
            return Ok(topics.to_vec());
        }
        let matches = |glob: &str, topic: &Topic| {
            glob_match(glob.as_bytes(), topic.to_string().as_bytes())
                || glob_match(glob.as_bytes(), topic.path(swarm).as_bytes())
        };
        if let Some(unmatched) =
            self.globs.iter().find(|glob| !topics.iter().any(|t| matches(glob, t)))
        {
            return Err(RecordError::Invalid(format!(
                "--topics {unmatched:?} matches no topic of swarm `{swarm}` (topics look like \
                 robot/1/state, robot/*/decision, station/alerts or swarm/{swarm}/robot/1/ack)"
            )));
        }
        Ok(topics.iter().filter(|t| self.globs.iter().any(|g| matches(g, t))).copied().collect())
    }
}

/// Whether `text` matches `glob` (`*` any run, `?` any one byte).
fn glob_match(glob: &[u8], text: &[u8]) -> bool {
    let (mut g, mut t) = (0, 0);
    // Where the last `*` was, and the text position it currently covers up to.
    let mut star: Option<(usize, usize)> = None;
    while t < text.len() {
        match glob.get(g) {
            Some(b'*') => {
                star = Some((g, t));
                g += 1;
            }
            Some(&c) if c == b'?' || c == text[t] => {
                g += 1;
                t += 1;
            }
            _ => match star {
                Some((star_g, star_t)) => {
                    g = star_g + 1;
                    t = star_t + 1;
                    star = Some((star_g, star_t + 1));
                }
                None => return false,
            },
        }
    }
    glob[g..].iter().all(|&c| c == b'*')
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::metadata::MESSAGE_KINDS;
    use swarm_runtime::topic::TopicKind;

    #[test]
    fn globs_match_relative_and_full_paths() {
        let topics = message_topics(3, &[]);
        // 4 per robot; request, status, alerts, reply, process events.
        assert_eq!(topics.len(), 17);
        let pick = |globs: &[&str]| {
            TopicFilter::new(globs.iter().map(|g| (*g).to_owned()).collect())
                .unwrap()
                .select("paper", &topics)
        };
        assert_eq!(pick(&[]).unwrap().len(), 17);
        assert_eq!(
            pick(&["robot/*/state"]).unwrap(),
            vec![Topic::RobotState(1), Topic::RobotState(2), Topic::RobotState(3)]
        );
        assert_eq!(
            pick(&["swarm/paper/station/*"]).unwrap(),
            vec![
                Topic::Request(Shard::WHOLE),
                Topic::Status(Shard::WHOLE),
                Topic::Alerts(Shard::WHOLE),
                Topic::Reply(Shard::WHOLE)
            ]
        );
        assert_eq!(pick(&["robot/?/ack", "station/status"]).unwrap().len(), 4);
        assert_eq!(pick(&["station/alerts", "station/reply"]).unwrap().len(), 2);
        assert_eq!(pick(&["*"]).unwrap().len(), 17);
        assert!(
            TopicFilter::new(vec!["operator/*".into()]).unwrap().select("paper", &topics).is_err()
        );
    }

    #[test]
    fn the_topics_are_those_of_the_recorded_kinds() {
        let mut kinds: Vec<TopicKind> = message_topics(2, &[]).iter().map(Topic::kind).collect();
        kinds.dedup();
        kinds.sort_by_key(|k| MESSAGE_KINDS.iter().position(|m| m == k));
        kinds.dedup();
        assert_eq!(kinds, MESSAGE_KINDS);
    }

    #[test]
    fn bad_globs_are_refused_with_the_reason() {
        let topics = message_topics(2, &[]);
        let err = TopicFilter::new(vec!["robot/9/state".into()])
            .unwrap()
            .select("paper", &topics)
            .unwrap_err();
        assert!(err.to_string().contains("matches no topic"), "{err}");
        assert!(TopicFilter::new(vec![String::new()]).is_err());
        assert!(TopicFilter::new(vec!["robot/[12]/state".into()]).is_err());
    }

    #[test]
    fn glob_matching() {
        for (glob, text, want) in [
            ("a*c", "abbbc", true),
            ("a*c", "abbb", false),
            ("*", "", true),
            ("a?c", "abc", true),
            ("a?c", "ac", false),
            ("*b*b", "abab", true),
            ("robot/1/*", "robot/12/state", false),
        ] {
            assert_eq!(glob_match(glob.as_bytes(), text.as_bytes()), want, "{glob} {text}");
        }
    }
}
