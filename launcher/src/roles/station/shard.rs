//! What one station shard supervises, and how it watches the other shards.
//!
//! A deployment's station may run as shards (`[[shards]]` of its manifest,
//! [`swarm_runtime::deployment::ShardConfig`]). [`ShardScope`] is one
//! shard's view, fixed by the manifest alone, so every shard agrees on it
//! without talking:
//!
//! - it **supervises** its own robots: it raises their alerts, commands
//!   them, publishes their decisions, judges their liveness and writes them
//!   into its run folder;
//! - it **watches** those robots and the robots of every shard it stands
//!   by for: a watched robot's samples go through the same observer from
//!   the start, so its HDDM runs warm, but until a takeover nothing of it
//!   leaves the shard. The standby's decisions after a takeover are then
//!   those the lost shard would have made (the station is a pure function
//!   of its samples), not a fresh accumulator's;
//! - it hears every other shard's status (10 Hz, its heartbeat). A shard
//!   silent for [`PEER_LOST_AFTER`] is lost: its standby takes its robots
//!   over; without a standby, the first other shard in the manifest's order
//!   raises an error-tier alert for each of them as unsupervised. Before
//!   the common start nobody is judged, and after the run's last step
//!   neither (shards end at different instants);
//! - a lost shard whose status is heard again (it was stalled, or its
//!   launcher restarted it and it resumed from the recording) is back: its
//!   standby hands its robots back at once (it stops supervising them,
//!   retracts its alerts about them that are still open and drops the
//!   commands to them it has not sent), and the shard that named them
//!   unsupervised retracts those alerts. So a robot is supervised by two
//!   shards for at most one of the standby's wake-ups (20 ms), and the
//!   manifest's routes and access rules hold throughout. The standby goes
//!   on watching the robots, so a second loss is taken over warm again.

use swarm_runtime::deployment::Deployment;
use swarm_runtime::shard::Shard;
use swarm_sim::record::EventKind;

/// How long a shard may be silent before the others report it lost: ten
/// status periods, so a loaded host's stall is not a loss, and the loss is
/// reported well within 2 s (the station checks at every wake-up, at least
/// every 20 ms).
pub const PEER_LOST_AFTER_NS: u64 = 1_000_000_000;

/// Another shard, as this one watches it.
#[derive(Debug, Clone)]
pub struct Peer {
    /// Its number (its status topic).
    pub id: Shard,
    /// Its name, for people.
    pub name: String,
    /// Its host, for people.
    pub host: String,
    /// Its robots.
    pub robots: Vec<u32>,
    /// What this shard does when it is lost.
    pub on_loss: OnLoss,
    heard_ns: u64,
    /// When it was last heard before it was reported lost: `Some` while lost.
    lost_since_ns: Option<u64>,
}

/// What became of a peer at a check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PeerChange {
    /// Silent for longer than [`PEER_LOST_AFTER_NS`]: lost.
    Lost,
    /// Heard again after it was lost, silent for `silent_ns` in all.
    Returned {
        /// From the last status before the loss to the first after it.
        silent_ns: u64,
    },
}

/// What this shard does when a peer is lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OnLoss {
    /// Take its robots over: this shard is its standby.
    TakeOver,
    /// Name its robots unsupervised: it has no standby, and this is the
    /// first other shard.
    Report,
    /// Nothing but an event: another shard takes over or reports.
    Note,
}

/// One station shard's scope (see the module docs).
#[derive(Debug, Clone)]
pub struct ShardScope {
    /// Its number (0: the unsharded station).
    pub id: Shard,
    /// Its name.
    pub name: String,
    supervised: Vec<bool>,
    watched: Vec<bool>,
    peers: Vec<Peer>,
}

impl ShardScope {
    /// The unsharded station: every robot of `n`, no peers.
    pub fn whole(n: usize) -> Self {
        Self {
            id: Shard::WHOLE,
            name: swarm_runtime::deployment::WHOLE_STATION.to_owned(),
            supervised: vec![true; n],
            watched: vec![true; n],
            peers: Vec::new(),
        }
    }

    /// The shard of `deployment` that runs on `host`, for a swarm of `n`
    /// robots; an error naming the host if it runs none.
    pub fn of_host(deployment: &Deployment, host: &str, n: usize) -> Result<Self, String> {
        let me = deployment
            .shard_on(host)
            .ok_or_else(|| format!("host `{host}` runs no station shard in the manifest"))?;
        let mut supervised = vec![false; n];
        let mut watched = vec![false; n];
        for &r in &me.robots {
            supervised[r as usize - 1] = true;
            watched[r as usize - 1] = true;
        }
        for lost in deployment.stands_by_for(me) {
            for &r in &lost.robots {
                watched[r as usize - 1] = true;
            }
        }
        let first_other = |of: Shard| deployment.shards().iter().find(|s| s.id != of).map(|s| s.id);
        let peers = deployment
            .shards()
            .iter()
            .filter(|s| s.id != me.id)
            .map(|s| {
                let on_loss = match deployment.standby_of(s) {
                    Some(standby) if standby.id == me.id => OnLoss::TakeOver,
                    None if first_other(s.id) == Some(me.id) => OnLoss::Report,
                    _ => OnLoss::Note,
                };
                Peer {
                    id: s.id,
                    name: s.name.clone(),
                    host: s.host.clone(),
                    robots: s.robots.clone(),
                    on_loss,
                    heard_ns: 0,
                    lost_since_ns: None,
                }
            })
            .collect();
        Ok(Self { id: me.id, name: me.name.clone(), supervised, watched, peers })
    }

    /// Whether this shard supervises `robot` now.
    pub fn supervises(&self, robot: u32) -> bool {
        flag(&self.supervised, robot)
    }

    /// Whether this shard ingests `robot`'s samples.
    pub fn watches(&self, robot: u32) -> bool {
        flag(&self.watched, robot)
    }

    /// The other shards, in the manifest's order.
    pub fn peers(&self) -> &[Peer] {
        &self.peers
    }

    /// Peer `i`'s status arrived at wall `now_ns`.
    pub fn heard(&mut self, i: usize, now_ns: u64) {
        if let Some(p) = self.peers.get_mut(i) {
            p.heard_ns = now_ns;
        }
    }

    /// The peers newly lost or back at wall `now_ns` (by index), judged
    /// only between the common start `start_ns` and the run's last step
    /// `last_ns`: the robots of a peer this shard stands by for are
    /// supervised here from its loss to its return.
    pub fn check(&mut self, now_ns: u64, start_ns: u64, last_ns: u64) -> Vec<(usize, PeerChange)> {
        if now_ns <= start_ns || now_ns >= last_ns {
            return Vec::new();
        }
        let mut changes = Vec::new();
        for (i, p) in self.peers.iter_mut().enumerate() {
            let last_heard = p.heard_ns.max(start_ns);
            match p.lost_since_ns {
                None if now_ns.saturating_sub(last_heard) > PEER_LOST_AFTER_NS => {
                    p.lost_since_ns = Some(last_heard);
                    changes.push((i, PeerChange::Lost));
                }
                Some(since) if last_heard > since => {
                    p.lost_since_ns = None;
                    changes.push((i, PeerChange::Returned { silent_ns: last_heard - since }));
                }
                _ => {}
            }
        }
        for &(i, change) in &changes {
            if self.peers[i].on_loss == OnLoss::TakeOver {
                for k in 0..self.peers[i].robots.len() {
                    let r = self.peers[i].robots[k] as usize;
                    self.supervised[r - 1] = change == PeerChange::Lost;
                }
            }
        }
        changes
    }
}

/// The event shard `me` writes for each robot of `peer` at `change`: its
/// kind and its detail (which shard, how long silent, what `me` does).
pub fn change_event(me: &str, peer: &Peer, change: PeerChange) -> (EventKind, String) {
    let (kind, when, what) = match (change, peer.on_loss) {
        (PeerChange::Lost, on_loss) => {
            let when = format!("silent for over {:.1} s", PEER_LOST_AFTER_NS as f64 * 1e-9);
            let what = match on_loss {
                OnLoss::TakeOver => format!("taken over by {me}"),
                OnLoss::Report => "unsupervised (no standby)".to_owned(),
                OnLoss::Note => "left to its standby or the first other shard".to_owned(),
            };
            (EventKind::ShardLost, when, what)
        }
        (PeerChange::Returned { silent_ns }, on_loss) => {
            let when = format!("heard again after {:.2} s", silent_ns as f64 * 1e-9);
            let what = match on_loss {
                OnLoss::TakeOver => format!("handed back by {me}"),
                OnLoss::Report | OnLoss::Note => "supervised by it again".to_owned(),
            };
            (EventKind::ShardReturned, when, what)
        }
    };
    (kind, format!("shard {} ({}, on {}) {when}: {what}", peer.name, peer.id, peer.host))
}

fn flag(flags: &[bool], robot: u32) -> bool {
    (robot as usize).checked_sub(1).and_then(|i| flags.get(i)).copied().unwrap_or(false)
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: u64 = 1_000_000_000;

    fn demo(standby: bool) -> Deployment {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("hosts.toml");
        let text = format!(
            r#"
[[hosts]]
name = "hostA"
address = "10.77.0.1"
robots = [1, 2]
zenoh = {{ mode = "client", connect = ["tcp/10.77.0.3:7447"] }}
[[hosts]]
name = "hostB"
address = "10.77.0.2"
robots = [3]
zenoh = {{ mode = "client", connect = ["tcp/10.77.0.3:7447"] }}
[[hosts]]
name = "hostC"
address = "10.77.0.3"
operator = true
zenoh = {{ mode = "router", listen = ["tcp/10.77.0.3:7447"] }}
[[shards]]
name = "west"
host = "hostA"
robots = [1, 2]
{}
[[shards]]
name = "east"
host = "hostC"
robots = [3]
"#,
            if standby { "standby = \"east\"" } else { "" }
        );
        std::fs::write(&p, text).unwrap();
        Deployment::load(&p, 3).unwrap()
    }

    #[test]
    fn a_standby_watches_what_it_may_take_over_and_supervises_it_once_the_shard_is_lost() {
        let d = demo(true);
        let mut east = ShardScope::of_host(&d, "hostC", 3).unwrap();
        assert_eq!(east.id, Shard::new(2).unwrap());
        assert!(east.supervises(3) && !east.supervises(1));
        assert!(east.watches(1) && east.watches(2) && east.watches(3));
        assert_eq!(east.peers()[0].on_loss, OnLoss::TakeOver);
        let (start, last) = (10 * S, 40 * S);
        assert!(east.check(5 * S, start, last).is_empty(), "nobody is judged before the start");
        east.heard(0, 11 * S);
        assert!(east.check(12 * S, start, last).is_empty(), "silent 1 s: not yet");
        assert_eq!(east.check(12 * S + 1, start, last), [(0, PeerChange::Lost)]);
        assert!(east.supervises(1) && east.supervises(2));
        assert!(east.check(20 * S, start, last).is_empty(), "a loss is reported once");
        // Back: handed back, still watched; lost again: taken over again.
        east.heard(0, 21 * S);
        let back = PeerChange::Returned { silent_ns: 10 * S };
        assert_eq!(east.check(21 * S, start, last), [(0, back)]);
        assert!(
            !east.supervises(1) && !east.supervises(2) && east.watches(1) && east.supervises(3)
        );
        assert!(east.check(22 * S, start, last).is_empty(), "a return is reported once");
        assert_eq!(east.check(22 * S + 1, start, last), [(0, PeerChange::Lost)]);
        assert!(east.supervises(2));
        // The lost shard's own view: it does not stand by for anyone.
        let west = ShardScope::of_host(&d, "hostA", 3).unwrap();
        assert!(!west.watches(3) && west.supervises(2));
        assert_eq!(west.peers()[0].on_loss, OnLoss::Report, "east has no standby; west is first");
        assert!(ShardScope::of_host(&d, "hostB", 3).unwrap_err().contains("hostB"));
        let peer = &east.peers()[0];
        let (kind, lost) = change_event("east", peer, PeerChange::Lost);
        assert_eq!(kind, EventKind::ShardLost);
        assert_eq!(lost, "shard west (s1, on hostA) silent for over 1.0 s: taken over by east");
        let (kind, back) = change_event("east", peer, back);
        assert_eq!(kind, EventKind::ShardReturned);
        assert_eq!(
            back,
            "shard west (s1, on hostA) heard again after 10.00 s: handed back by east"
        );
    }

    #[test]
    fn without_a_standby_the_first_other_shard_reports_and_nothing_is_taken_over() {
        let d = demo(false);
        let mut east = ShardScope::of_host(&d, "hostC", 3).unwrap();
        assert!(!east.watches(1));
        assert_eq!(east.peers()[0].on_loss, OnLoss::Report);
        assert_eq!(east.check(15 * S, 10 * S, 40 * S), [(0, PeerChange::Lost)]);
        assert!(!east.supervises(1), "reported, not taken over");
        east.heard(0, 16 * S);
        let back = PeerChange::Returned { silent_ns: 6 * S };
        assert_eq!(east.check(16 * S, 10 * S, 40 * S), [(0, back)]);
        assert!(!east.supervises(1), "reported back, never taken over");
        let mut late = ShardScope::of_host(&d, "hostC", 3).unwrap();
        assert!(late.check(40 * S, 10 * S, 40 * S).is_empty(), "not judged after the last step");
        let whole = ShardScope::whole(3);
        assert!(whole.supervises(3) && whole.peers().is_empty() && whole.id.is_whole());
    }
}
