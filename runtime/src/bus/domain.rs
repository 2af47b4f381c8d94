//! The domain: the iceoryx2 configuration and file prefix that keep one
//! deployment's nodes, services and files apart from every other's, and the
//! list of services that live in it.

use std::sync::Once;

use iceoryx2::config::Config;
use iceoryx2::prelude::*;

use super::config::BusConfig;
use super::error::BusError;

/// The file prefix iceoryx2 uses for every file of `domain`
/// (`iox2.swarm.<domain>.`, in `/dev/shm` and under `/tmp/iceoryx2`).
pub fn file_prefix(domain: &str) -> Result<String, BusError> {
    let valid = (1..=32).contains(&domain.len())
        && domain.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    if !valid {
        return Err(BusError::InvalidDomain { domain: domain.to_owned() });
    }
    Ok(format!("iox2.swarm.{domain}."))
}

/// The iceoryx2 config of a domain, built in code: no config file is
/// looked up, so iceoryx2 does not warn that none was loaded.
pub(super) fn domain_config(domain: &str) -> Result<Config, BusError> {
    let prefix = file_prefix(domain)?;
    let mut config = Config::default();
    config.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|_| BusError::InvalidDomain { domain: domain.to_owned() })?;
    // Default 128 costs ~470 KB of heap per subscriber (2 GB at 64 robots);
    // it only needs to hold samples of publishers that just left. Must be
    // >= subscriber_max_borrowed_samples (2) or iceoryx2 warns.
    config.defaults.publish_subscribe.subscriber_expired_connection_buffer = 4;
    Ok(config)
}

/// iceoryx2 logs to stderr; keep it to warnings and errors unless the user
/// asks for more with `IOX2_LOG_LEVEL`.
pub(super) fn quiet_iceoryx2_logs() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| set_log_level_from_env_or(LogLevel::Warn));
}

/// Names of all services of `config.domain`, sorted (for
/// `swarm topic list`). Needs no bus of its own.
pub(super) fn list_topics(config: &BusConfig) -> Result<Vec<String>, BusError> {
    quiet_iceoryx2_logs();
    let iox_config = domain_config(&config.domain)?;
    let mut names = Vec::new();
    ipc::Service::list(&iox_config, |service| {
        names.push(service.static_details.name().to_string());
        CallbackProgression::Continue
    })
    .map_err(|e| BusError::Transport {
        op: "list services",
        topic: "*".to_owned(),
        domain: config.domain.clone(),
        detail: format!("{e:?}"),
    })?;
    names.sort();
    names.dedup();
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn domain_validation() {
        assert_eq!(file_prefix("t1_a-B").unwrap(), "iox2.swarm.t1_a-B.");
        for bad in ["", "a.b", "a/b", "a b", &"x".repeat(33), "ü"] {
            let err = file_prefix(bad).unwrap_err();
            assert!(err.to_string().contains("A-Z a-z 0-9 _ -"), "{err}");
        }
        assert!(file_prefix(&"x".repeat(32)).is_ok());
    }

    #[test]
    fn prefixes_are_prefix_free() {
        let a = file_prefix("a").unwrap();
        let ab = file_prefix("a_b").unwrap();
        assert!(!ab.starts_with(&a) && !a.starts_with(&ab));
        assert!(!a.starts_with("iox2_"));
    }
}
