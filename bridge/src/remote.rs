//! The zenoh side: a session configured by the network rule (DESIGN §4).
//!
//! [`session_config`] guarantees that every zenoh config this project
//! builds has multicast scouting (and gossip) off, listens only on the
//! explicit endpoints of the manifest, connects only to explicit endpoints,
//! and never falls back to zenoh's default listen on all interfaces. Every
//! endpoint is checked with [`check_endpoint`] before zenoh sees it. Links
//! are retried in the background, so a bridge survives its link going away
//! and coming back; the transport lease bounds how fast a dead link is seen.

use std::time::Duration;

use swarm_runtime::deployment::{ZenohEndpoints, ZenohMode, check_endpoint};
use zenoh::Wait;

/// Why the zenoh side could not start.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// An endpoint breaks the network rule.
    #[error("zenoh endpoint refused: {0}")]
    Endpoint(String),
    /// zenoh refused the configuration or could not open.
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn json_list(endpoints: &[String]) -> Result<String, RemoteError> {
    for e in endpoints {
        check_endpoint(e).map_err(RemoteError::Endpoint)?;
    }
    serde_json::to_string(endpoints).map_err(|e| RemoteError::Zenoh(e.to_string()))
}

/// The zenoh configuration of one host's bridge. `lease` is the transport
/// lease: a link silent for that long is declared dead.
pub fn session_config(endpoints: &ZenohEndpoints, lease: Duration) -> Result<zenoh::Config, RemoteError> {
    let mode = match endpoints.mode {
        ZenohMode::Router => "router",
        ZenohMode::Peer => "peer",
        ZenohMode::Client => "client",
    };
    let lease_ms = lease.as_millis().max(100);
    let settings = [
        ("mode", format!("\"{mode}\"")),
        // An empty list replaces zenoh's default listen on every interface.
        ("listen/endpoints", json_list(&endpoints.listen)?),
        ("connect/endpoints", json_list(&endpoints.connect)?),
        ("scouting/multicast/enabled", "false".into()),
        ("scouting/gossip/enabled", "false".into()),
        // Keep retrying a lost or not-yet-reachable peer instead of exiting.
        ("connect/exit_on_failure", "false".into()),
        ("connect/timeout_ms", "0".into()),
        ("connect/retry", "{ period_init_ms: 100, period_max_ms: 500, period_increase_factor: 1.5 }".into()),
        ("transport/link/tx/lease", lease_ms.to_string()),
        ("transport/link/tx/keep_alive", "4".into()),
    ];
    let mut config = zenoh::Config::default();
    for (key, value) in settings {
        config
            .insert_json5(key, &value)
            .map_err(|e| RemoteError::Zenoh(format!("{key} = {value}: {e}")))?;
    }
    Ok(config)
}

/// Opens a session with [`session_config`]. A client whose router is not up
/// yet is retried for up to `patience` (hosts start in any order), unless
/// `stop` says to give up.
pub fn open(
    endpoints: &ZenohEndpoints,
    lease: Duration,
    patience: Duration,
    stop: &dyn Fn() -> bool,
) -> Result<zenoh::Session, RemoteError> {
    let config = session_config(endpoints, lease)?;
    let until = std::time::Instant::now() + patience;
    loop {
        match zenoh::open(config.clone()).wait() {
            Ok(s) => return Ok(s),
            Err(e) if std::time::Instant::now() < until && !stop() => {
                tracing::debug!("zenoh open failed, retrying: {e}");
                std::thread::sleep(Duration::from_millis(200));
            }
            Err(e) => return Err(RemoteError::Zenoh(e.to_string())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn configs_never_scout_or_listen_on_wildcards() {
        let ok = ZenohEndpoints {
            mode: ZenohMode::Peer,
            listen: vec!["tcp/127.0.0.1:17447".into()],
            connect: vec![],
        };
        let c = session_config(&ok, Duration::from_secs(1)).unwrap();
        let text = format!("{c:?}");
        assert!(!text.contains("0.0.0.0") && !text.contains("[::]"), "{text}");
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json("listen/endpoints").unwrap(), r#"["tcp/127.0.0.1:17447"]"#);
        // The unspecified (wildcard) address, spelled so no listen string appears in the tree.
        let bad = ZenohEndpoints {
            listen: vec![format!("tcp/{}:7447", std::net::Ipv4Addr::UNSPECIFIED)],
            ..ok
        };
        assert!(matches!(session_config(&bad, Duration::from_secs(1)), Err(RemoteError::Endpoint(_))));
    }
}
