//! The station as shards: `[[shards]]` of a manifest.
//!
//! A manifest without `[[shards]]` has one station, on the host with
//! `station = true`, supervising every robot: [`Deployment::load`] gives it
//! as the one shard [`Shard::WHOLE`], named `station`, so code that asks
//! "which shard supervises robot j" has one answer for both forms. A
//! manifest with `[[shards]]` gives each shard a name, a host and robots:
//!
//! ```toml
//! [[shards]]
//! name = "west"
//! host = "hostA"
//! robots = [1, 2]
//! standby = "east"   # takes robots 1 and 2 over if `west` is lost
//!
//! [[shards]]
//! name = "east"
//! host = "hostC"
//! robots = [3]
//! ```
//!
//! What a loaded manifest guarantees: every robot supervised by exactly one
//! shard; shard names unique and valid; each shard on a host of the
//! manifest, at most one shard per host (a shard writes its host's run
//! folder); a standby, if given, is another shard; a shard without robots
//! of its own stands by for one that has them; no host also says `station
//! = true` (with shards, a host's station is its shard, and that flag is
//! set on each shard's host after validation). The shards are numbered in
//! the manifest's order from 1 ([`Shard::new`]), the number every alert id
//! and station topic of the shard carries. Routes and access rules follow
//! from this alone, so a standby that takes robots over needs no route or
//! rule that was not there from the start.

use std::collections::BTreeSet;

use serde::{Deserialize, Serialize};

use super::{Deployment, HostConfig};
use crate::shard::Shard;

/// The name of the one shard of a manifest without `[[shards]]`.
pub const WHOLE_STATION: &str = "station";

/// One station shard of a deployment.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShardConfig {
    /// Name, e.g. `west` (letters, digits, `_`, `-`; at most 24).
    pub name: String,
    /// The host it runs on.
    pub host: String,
    /// The robots it supervises (1-based ids).
    #[serde(default)]
    pub robots: Vec<u32>,
    /// The shard that takes these robots over if this one is lost; without
    /// one, a lost shard's robots are named unsupervised in an error-tier
    /// alert.
    #[serde(default)]
    pub standby: Option<String>,
    /// Its number (set by [`Deployment::load`]: 1, 2, ... in the
    /// manifest's order, [`Shard::WHOLE`] for a manifest without shards).
    #[serde(skip)]
    pub id: Shard,
}

impl Deployment {
    /// The station's shards: the manifest's `[[shards]]` in its order, or
    /// the one whole station.
    pub fn shards(&self) -> &[ShardConfig] {
        &self.shards
    }

    /// Whether the manifest gives the station as shards.
    pub fn is_sharded(&self) -> bool {
        self.shards.iter().any(|s| !s.id.is_whole())
    }

    /// The shard numbered `id`.
    pub fn shard(&self, id: Shard) -> Option<&ShardConfig> {
        self.shards.iter().find(|s| s.id == id)
    }

    /// The shard that runs on `host`, if any.
    pub fn shard_on(&self, host: &str) -> Option<&ShardConfig> {
        self.shards.iter().find(|s| s.host == host)
    }

    /// The shard that supervises robot `id`.
    pub fn shard_of_robot(&self, id: u32) -> Option<&ShardConfig> {
        self.shards.iter().find(|s| s.robots.contains(&id))
    }

    /// The shard that stands by for `shard`, if the manifest names one.
    pub fn standby_of(&self, shard: &ShardConfig) -> Option<&ShardConfig> {
        let name = shard.standby.as_deref()?;
        self.shards.iter().find(|s| s.name == name)
    }

    /// The shards `shard` stands by for.
    pub fn stands_by_for<'a>(
        &'a self,
        shard: &'a ShardConfig,
    ) -> impl Iterator<Item = &'a ShardConfig> + 'a {
        self.shards.iter().filter(move |s| s.standby.as_deref() == Some(shard.name.as_str()))
    }

    /// The hosts whose station may supervise robot `id`: its shard's, and
    /// its standby's.
    pub fn supervisors_of_robot(&self, id: u32) -> Vec<&HostConfig> {
        let Some(shard) = self.shard_of_robot(id) else { return Vec::new() };
        let standby = self.standby_of(shard);
        [Some(shard), standby].into_iter().flatten().filter_map(|s| self.host(&s.host)).collect()
    }

    /// Checks `[[shards]]` (see the module docs); the field and the reason
    /// on failure.
    pub(super) fn validate_shards(&self, robots: usize) -> Result<(), (String, String)> {
        if self.shards.is_empty() {
            return Ok(());
        }
        if usize::from(Shard::MAX) < self.shards.len() {
            return Err((
                "shards".into(),
                format!("{} shards: at most {} are supported", self.shards.len(), Shard::MAX),
            ));
        }
        if let Some(i) = self.hosts.iter().position(|h| h.station) {
            return Err((
                format!("hosts[{i}].station"),
                "the manifest gives [[shards]]: each shard names its host, so no host says \
                 `station = true`"
                    .into(),
            ));
        }
        let (mut names, mut hosts, mut seen) = (BTreeSet::new(), BTreeSet::new(), BTreeSet::new());
        for (i, s) in self.shards.iter().enumerate() {
            let f = |name: &str| format!("shards[{i}].{name}");
            if !super::is_valid_name(&s.name) {
                return Err((f("name"), format!("`{}`: {}", s.name, super::NAME_RULE)));
            }
            if !names.insert(s.name.as_str()) {
                return Err((f("name"), format!("`{}` is used twice", s.name)));
            }
            if self.host(&s.host).is_none() {
                return Err((f("host"), format!("`{}` is no host of the manifest", s.host)));
            }
            if !hosts.insert(s.host.as_str()) {
                return Err((
                    f("host"),
                    format!("`{}` runs two shards (at most one per host)", s.host),
                ));
            }
            super::place(&s.robots, robots, &mut seen, "is in two shards")
                .map_err(|m| (f("robots"), m))?;
        }
        for (i, s) in self.shards.iter().enumerate() {
            if let Some(standby) = &s.standby {
                if standby == &s.name {
                    return Err((
                        format!("shards[{i}].standby"),
                        "a shard cannot stand by for itself".into(),
                    ));
                }
                if !names.contains(standby.as_str()) {
                    return Err((
                        format!("shards[{i}].standby"),
                        format!("`{standby}` is no shard"),
                    ));
                }
            }
            if s.robots.is_empty() && self.stands_by_for(s).all(|p| p.robots.is_empty()) {
                return Err((
                    format!("shards[{i}].robots"),
                    format!("`{}` supervises no robot and stands by for none", s.name),
                ));
            }
        }
        if let Some(missing) = (1..=robots as u32).find(|r| !seen.contains(r)) {
            return Err(("shards".into(), format!("robot {missing} is in no shard")));
        }
        Ok(())
    }

    /// Numbers the validated shards and marks their hosts as station hosts,
    /// or gives the one whole station as the one shard.
    pub(super) fn resolve_shards(&mut self, robots: usize) {
        if self.shards.is_empty() {
            let host = self.hosts.iter().find(|h| h.station).map(|h| h.name.clone());
            self.shards.push(ShardConfig {
                name: WHOLE_STATION.to_owned(),
                host: host.unwrap_or_default(),
                robots: (1..=robots as u32).collect(),
                standby: None,
                id: Shard::WHOLE,
            });
            return;
        }
        for (k, s) in self.shards.iter_mut().enumerate() {
            // Validated: at most `Shard::MAX` shards.
            s.id = u16::try_from(k + 1).ok().and_then(Shard::new).unwrap_or_default();
        }
        let on_shard: BTreeSet<String> = self.shards.iter().map(|s| s.host.clone()).collect();
        for h in &mut self.hosts {
            h.station = on_shard.contains(&h.name);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::deployment::tests::{GOOD, write};

    /// Three hosts, shard `west` (robots 1-2, standby `east`) on hostA and
    /// `east` (robot 3) on hostC.
    pub(crate) const SHARDED: &str = r#"
[[hosts]]
name = "hostA"
address = "10.77.0.1"
robots = [1, 2]
zenoh = { mode = "client", connect = ["tcp/10.77.0.3:7447"] }
[[hosts]]
name = "hostB"
address = "10.77.0.2"
robots = [3]
zenoh = { mode = "client", connect = ["tcp/10.77.0.3:7447"] }
[[hosts]]
name = "hostC"
address = "10.77.0.3"
operator = true
zenoh = { mode = "router", listen = ["tcp/10.77.0.3:7447"] }
[[shards]]
name = "west"
host = "hostA"
robots = [1, 2]
standby = "east"
[[shards]]
name = "east"
host = "hostC"
robots = [3]
"#;

    #[test]
    fn a_manifest_without_shards_has_the_whole_station_as_its_one_shard() {
        let (_d, p) = write(GOOD);
        let d = Deployment::load(&p, 3).unwrap();
        assert!(!d.is_sharded());
        let [whole] = d.shards() else { panic!("one shard") };
        assert_eq!(
            (whole.id, whole.name.as_str(), whole.host.as_str()),
            (Shard::WHOLE, "station", "hostC")
        );
        assert_eq!(whole.robots, [1, 2, 3]);
        assert_eq!(d.shard_of_robot(2).map(|s| s.id), Some(Shard::WHOLE));
        let supervisors: Vec<&str> =
            d.supervisors_of_robot(1).iter().map(|h| h.name.as_str()).collect();
        assert_eq!(supervisors, ["hostC"]);
    }

    #[test]
    fn shards_are_numbered_in_order_and_their_hosts_run_the_station() {
        let (_d, p) = write(SHARDED);
        let d = Deployment::load(&p, 3).unwrap();
        assert!(d.is_sharded());
        let ids: Vec<u16> = d.shards().iter().map(|s| s.id.number()).collect();
        assert_eq!(ids, [1, 2]);
        let stations: Vec<&str> =
            d.hosts.iter().filter(|h| h.station).map(|h| h.name.as_str()).collect();
        assert_eq!(stations, ["hostA", "hostC"]);
        let west = d.shard_on("hostA").unwrap();
        assert_eq!(d.standby_of(west).map(|s| s.name.as_str()), Some("east"));
        let east = d.shard(Shard::new(2).unwrap()).unwrap();
        assert_eq!(d.stands_by_for(east).map(|s| s.name.as_str()).collect::<Vec<_>>(), ["west"]);
        assert_eq!(d.shard_of_robot(3).unwrap().name, "east");
        let supervisors: Vec<&str> =
            d.supervisors_of_robot(2).iter().map(|h| h.name.as_str()).collect();
        assert_eq!(supervisors, ["hostA", "hostC"]);
        assert!(d.shard_on("hostB").is_none());
    }

    #[test]
    fn bad_shards_are_refused_naming_the_field() {
        let cases = [
            ("robots = [3]\n", "robots = [2, 3]\n", "shards[1].robots", "robot 2 is in two shards"),
            ("robots = [3]\n", "robots = []\n", "shards", "robot 3 is in no shard"),
            ("robots = [3]\n", "robots = [4]\n", "shards[1].robots", "robot 4 does not exist"),
            (
                "standby = \"east\"",
                "standby = \"north\"",
                "shards[0].standby",
                "`north` is no shard",
            ),
            ("standby = \"east\"", "standby = \"west\"", "shards[0].standby", "itself"),
            ("host = \"hostC\"", "host = \"hostA\"", "shards[1].host", "runs two shards"),
            ("host = \"hostC\"", "host = \"hostQ\"", "shards[1].host", "no host"),
            ("name = \"east\"\n", "name = \"e st\"\n", "shards[1].name", "`e st`"),
            (
                "operator = true\n",
                "operator = true\nstation = true\n",
                "hosts[2].station",
                "[[shards]]",
            ),
        ];
        // Each change is made in the `[[shards]]` part (the last `from` there).
        let shards_from = SHARDED.find("[[shards]]").unwrap();
        let change = |text: &str, from: &str, to: &str| {
            let at = text.rfind(from).filter(|&at| at > shards_from).expect(from);
            format!("{}{to}{}", &text[..at], &text[at + from.len()..])
        };
        for (from, to, field, why) in cases {
            let text = if from.starts_with("operator") {
                SHARDED.replacen(from, to, 1)
            } else {
                change(SHARDED, from, to)
            };
            assert_ne!(text, SHARDED, "{from}");
            let (_d, p) = write(&text);
            let e = Deployment::load(&p, 3).unwrap_err();
            assert_eq!(e.field, field, "{to}: {e}");
            assert!(e.message.contains(why), "{to}: {e}");
        }
        // A shard with no robots of its own is a standby, or refused.
        let spare = change(
            &change(SHARDED, "robots = [3]\n", "robots = []\n"),
            "robots = [1, 2]\n",
            "robots = [1, 2, 3]\n",
        );
        let (_d, p) = write(&spare);
        assert!(Deployment::load(&p, 3).is_ok());
        let idle = change(&spare, "standby = \"east\"", "");
        let (_d, p) = write(&idle);
        let e = Deployment::load(&p, 3).unwrap_err();
        assert_eq!(e.field, "shards[1].robots", "{e}");
    }
}
