//! zenoh access control generated from a deployment manifest (mode `mtls`).
//!
//! Default deny. A peer is identified by the common name of its TLS
//! certificate (one subject per manifest host, on `tls` links only), and
//! what it may *send into* a session (ingress) follows the bridges'
//! ownership rules:
//!
//! - a robot's host: its robots' state and ack keys, their liveliness
//!   tokens (`alive/robot/<id>`);
//! - the station's host: every robot's command and decision key and the
//!   station's request, status, alert and reply keys (with queryables and
//!   replies on the station's keys, for an alert snapshot); under
//!   `[[shards]]`, a shard's host: the command and decision keys of the
//!   robots it supervises or stands by for, and its own shard's station
//!   keys (`station/<k>/...`) only;
//! - an operator's host: that operator's action key;
//! - every host: its own host token (`alive/host/<name>`), and subscriber
//!   and liveliness-subscriber declarations and liveliness queries in the
//!   deployment's key space (reading is what an authenticated host may do).
//!
//! A router relays other hosts' messages, so what arrives from a router may
//! also be what any other host (but the receiving one) may send; the router
//! itself checked it on ingress from its origin. What a session sends out
//! (egress) to an authenticated host is anything in the key space: every
//! such message passed an ingress check first.
//!
//! Keys are written with `*` for the swarm name, so the list does not depend
//! on the scenario.

use serde_json::{Value, json};

use crate::deployment::{Deployment, HostConfig, ShardConfig, ZenohMode};
use crate::topic::Topic;

/// Every key of every swarm of the project.
const KEY_SPACE: &str = "swarm/**";

/// The keys `h` may put (the topics whose owner it is).
fn puts_of(d: &Deployment, h: &HostConfig) -> Vec<String> {
    let path = |t: Topic| t.path("*");
    let mut keys = Vec::new();
    for &j in &h.robots {
        keys.extend([path(Topic::RobotState(j)), path(Topic::CommandAck(j))]);
    }
    if let Some(shard) = d.shard_on(&h.name) {
        if shard.id.is_whole() {
            keys.extend([
                "swarm/*/robot/*/command".to_owned(),
                "swarm/*/robot/*/decision".to_owned(),
            ]);
        } else {
            // A shard commands its own robots, and those it stands by for.
            let robots = shard.robots.iter().chain(d.stands_by_for(shard).flat_map(|s| &s.robots));
            for &j in robots {
                keys.extend([path(Topic::Command(j)), path(Topic::Decision(j))]);
            }
        }
        let k = shard.id;
        keys.extend([
            path(Topic::Request(k)),
            path(Topic::Status(k)),
            path(Topic::Alerts(k)),
            path(Topic::Reply(k)),
        ]);
    }
    keys.extend(d.operators_of(h).into_iter().map(|n| path(Topic::OperatorAction(n))));
    keys
}

/// Every key of `shard`'s own station streams (where its queryables answer).
fn station_keys(shard: &ShardConfig) -> String {
    let status = Topic::Status(shard.id).path("*");
    let prefix = status.strip_suffix("/status").unwrap_or(&status);
    format!("{prefix}/**")
}

/// The liveliness tokens `h` may declare.
fn tokens_of(h: &HostConfig) -> Vec<String> {
    let mut keys = vec![format!("swarm/*/alive/host/{}", h.name)];
    keys.extend(h.robots.iter().map(|j| format!("swarm/*/alive/robot/{j}")));
    keys
}

/// The hosts whose messages may arrive at `me` from `from`: `from` itself,
/// and if it is another host's router every host but `me` too (it relays
/// them). A session that claims `me`'s own router name is no relay of it.
fn senders_via<'a>(
    d: &'a Deployment,
    me: &HostConfig,
    from: &'a HostConfig,
) -> Vec<&'a HostConfig> {
    if from.zenoh.mode == ZenohMode::Router && from.name != me.name {
        d.hosts.iter().filter(|h| h.name == from.name || h.name != me.name).collect()
    } else {
        vec![from]
    }
}

/// The `access_control` section of `me`'s zenoh session.
pub fn access_control(d: &Deployment, me: &HostConfig) -> Value {
    let mut rules = vec![
        json!({
            "id": "read", "permission": "allow", "flows": ["ingress"],
            "messages": ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"],
            "key_exprs": [KEY_SPACE],
        }),
        json!({
            "id": "send", "permission": "allow", "flows": ["egress"],
            "messages": [
                "put", "declare_subscriber", "query", "reply", "declare_queryable",
                "liveliness_token", "liveliness_query", "declare_liveliness_subscriber",
            ],
            "key_exprs": [KEY_SPACE],
        }),
    ];
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    for from in &d.hosts {
        let senders = senders_via(d, me, from);
        let mut puts: Vec<String> = senders.iter().flat_map(|h| puts_of(d, h)).collect();
        let mut tokens: Vec<String> = senders.iter().flat_map(|h| tokens_of(h)).collect();
        puts.sort();
        puts.dedup();
        tokens.sort();
        let name = &from.name;
        let mut own = vec!["read".to_owned(), "send".to_owned(), format!("tokens-{name}")];
        rules.push(json!({
            "id": format!("tokens-{name}"), "permission": "allow", "flows": ["ingress"],
            "messages": ["liveliness_token"], "key_exprs": tokens,
        }));
        if !puts.is_empty() {
            rules.push(json!({
                "id": format!("puts-{name}"), "permission": "allow", "flows": ["ingress"],
                "messages": ["put"], "key_exprs": puts,
            }));
            own.push(format!("puts-{name}"));
        }
        let mut answers: Vec<String> =
            senders.iter().filter_map(|h| d.shard_on(&h.name)).map(station_keys).collect();
        if !answers.is_empty() {
            answers.sort();
            rules.push(json!({
                "id": format!("answers-{name}"), "permission": "allow", "flows": ["ingress"],
                "messages": ["declare_queryable", "reply"], "key_exprs": answers,
            }));
            own.push(format!("answers-{name}"));
        }
        subjects.push(json!({
            "id": format!("host-{name}"), "cert_common_names": [name], "link_protocols": ["tls"],
        }));
        policies.push(json!({ "rules": own, "subjects": [format!("host-{name}")] }));
    }
    json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo() -> Deployment {
        let p =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/hosts/demo-mtls.toml");
        Deployment::load(&p, 3).unwrap()
    }

    /// The keys rule `id` allows, and its messages.
    fn rule<'a>(acl: &'a Value, id: &str) -> &'a Value {
        acl["rules"].as_array().unwrap().iter().find(|r| r["id"] == id).unwrap()
    }

    fn keys(acl: &Value, id: &str) -> Vec<String> {
        serde_json::from_value(rule(acl, id)["key_exprs"].clone()).unwrap()
    }

    #[test]
    fn only_the_station_host_may_put_commands_and_robots_their_own_state() {
        let d = demo();
        let router = d.host("hostC").unwrap();
        let acl = access_control(&d, router);
        assert_eq!(acl["default_permission"], "deny");
        let a = keys(&acl, "puts-hostA");
        assert!(a.contains(&"swarm/*/robot/1/state".to_owned()), "{a:?}");
        assert!(a.contains(&"swarm/*/robot/2/ack".to_owned()), "{a:?}");
        assert!(!a.iter().any(|k| k.contains("command") || k.contains("robot/3")), "{a:?}");
        assert!(!acl["rules"].as_array().unwrap().iter().any(|r| r["id"] == "answers-hostA"));
        let c = keys(&acl, "puts-hostC");
        assert!(c.contains(&"swarm/*/robot/*/command".to_owned()), "{c:?}");
        assert!(c.contains(&"swarm/*/operator/operator/action".to_owned()), "{c:?}");
        assert!(!c.iter().any(|k| k.ends_with("/state")), "{c:?}");
        assert_eq!(
            keys(&acl, "tokens-hostB"),
            ["swarm/*/alive/host/hostB", "swarm/*/alive/robot/3"]
        );
        // Subjects by certificate common name, on TLS links only.
        let subjects = acl["subjects"].as_array().unwrap();
        assert!(subjects.iter().all(|s| s["link_protocols"] == json!(["tls"])));
        assert!(subjects.iter().any(|s| s["cert_common_names"] == json!(["hostA"])));
    }

    #[test]
    fn what_comes_through_the_router_may_be_any_other_hosts() {
        let d = demo();
        let acl = access_control(&d, d.host("hostA").unwrap());
        // From the router: the station's keys and hostB's, never hostA's own.
        let via = keys(&acl, "puts-hostC");
        assert!(via.contains(&"swarm/*/robot/3/state".to_owned()), "{via:?}");
        assert!(via.contains(&"swarm/*/robot/*/command".to_owned()), "{via:?}");
        assert!(!via.contains(&"swarm/*/robot/1/state".to_owned()), "{via:?}");
    }
}
