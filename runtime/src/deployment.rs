//! Deployment manifests: which host runs which robots, the station and the
//! operators, and how the hosts' bridges reach each other over zenoh.
//!
//! [`Deployment::load`] guarantees a usable manifest: host names unique and
//! valid, every robot on exactly one host, exactly one station host or the
//! station as shards (`[[shards]]`, see [`ShardConfig`]), exactly
//! one host that runs `swarm up`'s scripted operator (`operator = true`),
//! every operator name valid and acting from exactly one host (counting the
//! scripted operator's [`DEFAULT_OPERATOR`] where its host declares no
//! name), and zenoh endpoints that obey the network rule (a deployment
//! talks only over the links its manifest names): explicit
//! `tcp/<ipv4>:<port>` only, never a wildcard address, and never a default
//! listen.

use std::collections::{BTreeMap, BTreeSet};
use std::net::{Ipv4Addr, SocketAddrV4};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::msg::{OPERATOR_NAME_LEN, OperatorName};

mod scaled;
mod shards;
pub use shards::{ShardConfig, WHOLE_STATION};

/// The name `swarm up` gives its scripted operator: the operator of the
/// host with `operator = true` when that host declares no `operators`.
pub const DEFAULT_OPERATOR: &str = "operator";

/// The zenoh role of a host's bridge.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ZenohMode {
    /// Routes for the clients that connect to it (a known host).
    Router,
    /// Talks to the peers it connects to or that connect to it.
    Peer,
    /// Connects to a router only.
    Client,
}

/// One host's zenoh endpoints.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ZenohEndpoints {
    /// Router, peer or client.
    pub mode: ZenohMode,
    /// Where this host listens, e.g. `tcp/10.77.0.3:7447`.
    #[serde(default)]
    pub listen: Vec<String>,
    /// Where this host connects to.
    #[serde(default)]
    pub connect: Vec<String>,
}

/// One host of a deployment.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HostConfig {
    /// Name, e.g. `hostA` (letters, digits, `_`, `-`; at most 24).
    pub name: String,
    /// The host's IPv4 address: its certificate's subject alternative name
    /// (endpoints carry the addresses zenoh uses).
    pub address: Ipv4Addr,
    /// Robot ids (1-based) that run here.
    #[serde(default)]
    pub robots: Vec<u32>,
    /// Whether the station runs here.
    #[serde(default)]
    pub station: bool,
    /// Whether `swarm up`'s scripted operator runs here.
    #[serde(default)]
    pub operator: bool,
    /// The operator names that act from this host (each on its own action
    /// key, which only this host's bridge carries out); see
    /// [`Deployment::operators_of`] for the default.
    #[serde(default)]
    pub operators: Vec<String>,
    /// The bridge's zenoh endpoints.
    pub zenoh: ZenohEndpoints,
}

/// A validated deployment manifest.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Deployment {
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Hosts.
    pub hosts: Vec<HostConfig>,
    /// How the hosts authenticate each other (default: `none`).
    #[serde(default)]
    pub security: Security,
    /// Which roles `swarm up` restarts when they die (default: none);
    /// `swarm up --restart` overrides it.
    #[serde(default)]
    pub restart: RoleRestarts,
    /// The station as shards (default: one station, on the host with
    /// `station = true`); see [`Deployment::shards`].
    #[serde(default)]
    shards: Vec<ShardConfig>,
}

/// Marks `ids` (a host's or a shard's robots) placed in `seen`: each must
/// be one of the scenario's `1..=robots` and not placed before (`twice`
/// says what a repeat would mean).
fn place(ids: &[u32], robots: usize, seen: &mut BTreeSet<u32>, twice: &str) -> Result<(), String> {
    for &r in ids {
        if r == 0 || r as usize > robots {
            return Err(format!("robot {r} does not exist (the scenario has 1..={robots})"));
        }
        if !seen.insert(r) {
            return Err(format!("robot {r} {twice}"));
        }
    }
    Ok(())
}

/// What a host or shard name may be.
const NAME_RULE: &str = "use 1 to 24 letters, digits, `_` or `-`";

/// Whether `name` obeys [`NAME_RULE`].
fn is_valid_name(name: &str) -> bool {
    let valid = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
    !name.is_empty() && name.len() <= 24 && name.chars().all(valid)
}

/// When a dead process (an agent, the station, the scripted operator) is started again.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RestartMode {
    /// Never: a dead process is a failure of the run.
    #[default]
    Never,
    /// When it died or exited with a failure before the horizon.
    OnFailure,
    /// Whenever it ended before the horizon, even with success.
    Always,
}

impl RestartMode {
    /// Whether a process that ended with `success` (exit 0) before its job
    /// was done is to start again.
    pub fn wants(self, success: bool) -> bool {
        match self {
            Self::Never => false,
            Self::OnFailure => !success,
            Self::Always => true,
        }
    }
}

impl std::str::FromStr for RestartMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "never" => Ok(Self::Never),
            "on-failure" => Ok(Self::OnFailure),
            "always" => Ok(Self::Always),
            _ => Err(format!("`{s}`: use never, on-failure or always")),
        }
    }
}

impl std::fmt::Display for RestartMode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Never => "never",
            Self::OnFailure => "on-failure",
            Self::Always => "always",
        })
    }
}

/// The restart mode of each role of a deployment (its `[restart]` table;
/// `swarm up --restart` overrides it for every role).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoleRestarts {
    /// Agents (each resumes from its checkpoint).
    #[serde(default)]
    pub agent: RestartMode,
    /// The station (resumes from the run's recording: needs the recorder).
    #[serde(default)]
    pub station: RestartMode,
    /// The scripted operator (rejoins under its name).
    #[serde(default)]
    pub operator: RestartMode,
    /// The recorder (goes on in the next split file).
    #[serde(default)]
    pub recorder: RestartMode,
    /// The host bridge (opens a new zenoh session; what the robots sent
    /// meanwhile is counted as the station's sequence gaps).
    #[serde(default)]
    pub bridge: RestartMode,
}

impl RoleRestarts {
    /// Every role with `mode`.
    pub fn all(mode: RestartMode) -> Self {
        Self { agent: mode, station: mode, operator: mode, recorder: mode, bridge: mode }
    }

    /// The mode of `role` (`agent`, `station`, ...); `never` for a name
    /// that is no role.
    pub fn of(&self, role: &str) -> RestartMode {
        match role {
            "agent" => self.agent,
            "station" => self.station,
            "operator" => self.operator,
            "recorder" => self.recorder,
            "bridge" => self.bridge,
            _ => RestartMode::Never,
        }
    }
}

/// How the hosts of a deployment authenticate each other.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SecurityMode {
    /// Plain TCP, no authentication: anyone who reaches an endpoint is in.
    #[default]
    None,
    /// Mutual TLS against the deployment's CA, plus zenoh access control.
    Mtls,
}

/// One host's certificate and private key (PEM files).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HostCredentials {
    /// The host's certificate, signed by the CA (`swarm certs` makes it).
    pub certificate: PathBuf,
    /// The host's private key (mode 0600).
    pub key: PathBuf,
}

/// The manifest's `[security]` section.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Security {
    /// `mtls` or `none`.
    #[serde(default)]
    pub mode: SecurityMode,
    /// The CA certificate every host's certificate is checked against.
    #[serde(default)]
    pub ca: Option<PathBuf>,
    /// Each host's certificate and key, by host name.
    #[serde(default)]
    pub hosts: BTreeMap<String, HostCredentials>,
}

/// A manifest that cannot be used, with the file and field to fix.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{}: {field}: {message}", file.display())]
pub struct DeploymentError {
    /// The manifest file.
    pub file: PathBuf,
    /// The offending field.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl Deployment {
    /// Reads and validates a manifest; `robots` is the scenario's robot count.
    pub fn load(path: &Path, robots: usize) -> Result<Self, DeploymentError> {
        let err = |field: &str, message: String| DeploymentError {
            file: path.to_path_buf(),
            field: field.to_string(),
            message,
        };
        let text = std::fs::read_to_string(path)
            .map_err(|e| err("", format!("cannot read the file: {e}")))?;
        let mut d: Deployment = crate::toml_file::from_toml(&text).map_err(|(f, m)| err(&f, m))?;
        d.validate(robots).map_err(|(f, m)| err(&f, m))?;
        d.resolve_shards(robots);
        d.resolve_paths(path.parent().unwrap_or(Path::new(".")));
        Ok(d)
    }

    /// Reads and validates a manifest for its hosts alone (no scenario at
    /// hand, e.g. `swarm certs`): the robots it places must be 1..=N.
    pub fn load_hosts(path: &Path) -> Result<Self, DeploymentError> {
        let text = std::fs::read_to_string(path).map_err(|e| DeploymentError {
            file: path.to_path_buf(),
            field: String::new(),
            message: format!("cannot read the file: {e}"),
        })?;
        // The robot count only bounds the ids; a parse error is reported by `load`.
        let robots = toml::from_str::<Deployment>(&text)
            .map(|d| d.hosts.iter().flat_map(|h| h.robots.iter().copied()).max().unwrap_or(0))
            .unwrap_or(0);
        Self::load(path, robots as usize)
    }

    /// Makes the security section's relative paths relative to `dir`.
    fn resolve_paths(&mut self, dir: &Path) {
        let resolve = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = dir.join(&*p);
            }
        };
        if let Some(ca) = &mut self.security.ca {
            resolve(ca);
        }
        for c in self.security.hosts.values_mut() {
            resolve(&mut c.certificate);
            resolve(&mut c.key);
        }
    }

    /// The TLS files of `host` under `mtls` (`None` under `none`).
    pub fn tls_files(&self, host: &str) -> Option<TlsFiles> {
        let ca = self.security.ca.clone()?;
        let own = self.security.hosts.get(host)?;
        (self.security.mode == SecurityMode::Mtls).then(|| TlsFiles {
            ca,
            certificate: own.certificate.clone(),
            key: own.key.clone(),
        })
    }

    /// The host called `name`.
    pub fn host(&self, name: &str) -> Option<&HostConfig> {
        self.hosts.iter().find(|h| h.name == name)
    }

    /// The host that runs robot `id`.
    pub fn host_of_robot(&self, id: u32) -> Option<&HostConfig> {
        self.hosts.iter().find(|h| h.robots.contains(&id))
    }

    /// A host that runs the station: the one without `[[shards]]`, the
    /// first in the manifest's host order that runs a shard with them.
    pub fn station_host(&self) -> &HostConfig {
        self.hosts.iter().find(|h| h.station).expect("validated: a station host")
    }

    /// The host of `swarm up`'s scripted operator (`operator = true`).
    pub fn operator_host(&self) -> &HostConfig {
        self.hosts.iter().find(|h| h.operator).expect("validated: one operator host")
    }

    /// The operator names that act from `host`: its declared `operators`,
    /// or [`DEFAULT_OPERATOR`] alone for the scripted operator's host when it
    /// declares none. A name that is no operator name (possible only in a
    /// manifest built by hand, never in a loaded one) is left out.
    pub fn operators_of(&self, host: &HostConfig) -> Vec<OperatorName> {
        if host.operators.is_empty() && host.operator {
            return OperatorName::new(DEFAULT_OPERATOR).into_iter().collect();
        }
        host.operators.iter().filter_map(|n| OperatorName::new(n).ok()).collect()
    }

    /// The host operator `name` acts from (see [`Deployment::operators_of`]).
    pub fn host_of_operator(&self, name: OperatorName) -> Option<&HostConfig> {
        self.hosts.iter().find(|h| self.operators_of(h).contains(&name))
    }

    fn validate(&self, robots: usize) -> Result<(), (String, String)> {
        if self.hosts.is_empty() {
            return Err(("hosts".into(), "at least one host is needed".into()));
        }
        let mut names = BTreeSet::new();
        let mut seen = BTreeSet::new();
        for (i, h) in self.hosts.iter().enumerate() {
            let f = |name: &str| format!("hosts[{i}].{name}");
            if !is_valid_name(&h.name) {
                return Err((f("name"), format!("`{}`: {NAME_RULE}", h.name)));
            }
            if !names.insert(h.name.as_str()) {
                return Err((f("name"), format!("`{}` is used twice", h.name)));
            }
            check_unicast(SocketAddrV4::new(h.address, 1))
                .map_err(|reason| (f("address"), format!("`{}`: {reason}", h.address)))?;
            place(&h.robots, robots, &mut seen, "runs on two hosts")
                .map_err(|m| (f("robots"), m))?;
            for (kind, list) in [("listen", &h.zenoh.listen), ("connect", &h.zenoh.connect)] {
                for (j, e) in list.iter().enumerate() {
                    check_endpoint(e).map_err(|m| (format!("hosts[{i}].zenoh.{kind}[{j}]"), m))?;
                }
            }
            if h.zenoh.listen.is_empty() && h.zenoh.connect.is_empty() && self.hosts.len() > 1 {
                return Err((
                    f("zenoh"),
                    "gives neither listen nor connect endpoints: this host could reach nobody"
                        .into(),
                ));
            }
            if h.zenoh.mode == ZenohMode::Client && h.zenoh.connect.is_empty() {
                return Err((f("zenoh.connect"), "a client needs a router to connect to".into()));
            }
        }
        self.validate_operators()?;
        self.validate_security()?;
        if let Some(missing) = (1..=robots as u32).find(|r| !seen.contains(r)) {
            return Err(("hosts".into(), format!("robot {missing} runs on no host")));
        }
        self.validate_shards(robots)?;
        let stations = if self.shards.is_empty() {
            self.hosts.iter().filter(|h| h.station).count()
        } else {
            1
        };
        for (role, count) in
            [("station", stations), ("operator", self.hosts.iter().filter(|h| h.operator).count())]
        {
            if count != 1 {
                return Err((
                    "hosts".into(),
                    format!("exactly one host must run the {role} ({count} do)"),
                ));
            }
        }
        Ok(())
    }

    /// The security section agrees with the endpoints and the hosts:
    /// `mtls` needs the CA, every host's credentials (and none for a host
    /// not in the manifest) and `tls/` endpoints only; `none` `tcp/` only.
    fn validate_security(&self) -> Result<(), (String, String)> {
        let sec = &self.security;
        let want = match sec.mode {
            SecurityMode::Mtls => "tls/",
            SecurityMode::None => "tcp/",
        };
        for (i, h) in self.hosts.iter().enumerate() {
            for (kind, list) in [("listen", &h.zenoh.listen), ("connect", &h.zenoh.connect)] {
                if let Some((j, e)) = list.iter().enumerate().find(|(_, e)| !e.starts_with(want)) {
                    let why = match sec.mode {
                        SecurityMode::Mtls => {
                            "security mode `mtls` needs tls/<ipv4>:<port> endpoints"
                        }
                        SecurityMode::None => {
                            "a tls/ endpoint needs security mode `mtls` (with its certificates)"
                        }
                    };
                    return Err((format!("hosts[{i}].zenoh.{kind}[{j}]"), format!("`{e}`: {why}")));
                }
            }
        }
        if sec.mode == SecurityMode::None {
            if sec.ca.is_some() || !sec.hosts.is_empty() {
                return Err((
                    "security".into(),
                    "certificates are given but mode is `none`: set mode = \"mtls\" or drop them"
                        .into(),
                ));
            }
            return Ok(());
        }
        if sec.ca.is_none() {
            return Err(("security.ca".into(), "mode `mtls` needs the CA certificate".into()));
        }
        if let Some(h) = self.hosts.iter().find(|h| !sec.hosts.contains_key(&h.name)) {
            return Err((
                "security.hosts".into(),
                format!("host `{}` has no certificate and key (mode `mtls`)", h.name),
            ));
        }
        if let Some(name) = sec.hosts.keys().find(|n| self.host(n).is_none()) {
            return Err((format!("security.hosts.{name}"), format!("`{name}` is no host")));
        }
        Ok(())
    }

    /// Every operator name valid and acting from one host only, the
    /// scripted operator's default name included (two hosts sending on one
    /// action key would break the bridges' ownership).
    fn validate_operators(&self) -> Result<(), (String, String)> {
        let mut host_of: BTreeMap<&str, &str> = BTreeMap::new();
        for (i, h) in self.hosts.iter().enumerate() {
            // The scripted operator's default name counts where it applies;
            // an error about it points at `operator`, the field that gives it.
            let default = (h.operators.is_empty() && h.operator).then_some(DEFAULT_OPERATOR);
            let declared = h.operators.iter().map(String::as_str).enumerate();
            let field = |j: Option<usize>| match j {
                Some(j) => format!("hosts[{i}].operators[{j}]"),
                None => format!("hosts[{i}].operator"),
            };
            for (j, name) in declared.map(|(j, n)| (Some(j), n)).chain(default.map(|n| (None, n))) {
                if !OperatorName::is_valid(name) {
                    return Err((
                        field(j),
                        format!(
                            "`{name}`: use 1 to {OPERATOR_NAME_LEN} letters, digits, `_` or `-`"
                        ),
                    ));
                }
                match host_of.insert(name, &h.name) {
                    Some(other) if other == h.name => {
                        return Err((field(j), format!("`{name}` is declared twice")));
                    }
                    Some(other) => {
                        return Err((
                            field(j),
                            format!("operator `{name}` acts from two hosts (`{other}` too)"),
                        ));
                    }
                    None => {}
                }
            }
        }
        Ok(())
    }
}

/// One host's TLS files under `mtls`: the CA to check peers against, the
/// host's own certificate and key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The deployment's CA certificate.
    pub ca: PathBuf,
    /// This host's certificate.
    pub certificate: PathBuf,
    /// This host's private key.
    pub key: PathBuf,
}

/// Checks an endpoint against the network rule: `tcp/<ipv4>:<port>` or
/// `tls/<ipv4>:<port>` with the address and port of [`check_socket_addr`].
pub fn check_endpoint(e: &str) -> Result<SocketAddrV4, String> {
    let addr = e.strip_prefix("tcp/").or_else(|| e.strip_prefix("tls/")).ok_or_else(|| {
        format!("`{e}`: only tcp/<ipv4>:<port> or tls/<ipv4>:<port> endpoints are allowed")
    })?;
    let sock: SocketAddrV4 = addr
        .parse()
        .map_err(|_| format!("`{e}`: not an IPv4 address and port, e.g. tcp/127.0.0.1:7447"))?;
    check_unicast(sock).map_err(|reason| format!("`{e}`: {reason}"))?;
    Ok(sock)
}

/// Checks an `<ipv4>:<port>` address (a listener such as the live view)
/// against the network rule of [`check_unicast`].
pub fn check_socket_addr(s: &str) -> Result<SocketAddrV4, String> {
    let sock: SocketAddrV4 = s
        .parse()
        .map_err(|_| format!("`{s}`: not an IPv4 address and port, e.g. 127.0.0.1:8765"))?;
    check_unicast(sock).map_err(|reason| format!("`{s}`: {reason}"))?;
    Ok(sock)
}

/// The network rule for one socket address: an explicit unicast IPv4
/// address (never a wildcard, broadcast or multicast address) and an
/// explicit port (not 0: a listener must be findable). The error says
/// which part breaks the rule.
pub fn check_unicast(sock: SocketAddrV4) -> Result<(), &'static str> {
    if sock.ip().is_unspecified() || *sock.ip() == Ipv4Addr::BROADCAST || sock.ip().is_multicast() {
        return Err(
            "wildcard, broadcast and multicast addresses are not allowed: name the interface's address",
        );
    }
    if sock.port() == 0 {
        return Err("give an explicit port");
    }
    Ok(())
}

/// The environment variable zenoh reads, once per process, for the thread
/// counts of its runtimes (it has no session config key for them).
pub const ZENOH_RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// The zenoh runtimes of a bridge process: one receive worker instead of
/// zenoh's two. With two, a worker woken by the socket may hand the
/// receive task to the other (another wake-up, often on the other core)
/// before the bridge's callback runs; one worker reads, decodes and
/// publishes into iceoryx2 on the thread the socket woke. Measured with
/// `swarm bench latency --paths bridged` (README, Performance).
pub const BRIDGE_ZENOH_RUNTIME: &str = "(rx: (worker_threads: 1))";

/// The environment a bridge process is started with for its zenoh
/// runtimes ([`BRIDGE_ZENOH_RUNTIME`]); empty when the caller's own
/// environment already chooses them, which then passes on unchanged.
pub fn bridge_runtime_env() -> Vec<(&'static str, &'static str)> {
    if std::env::var_os(ZENOH_RUNTIME_ENV).is_some() {
        Vec::new()
    } else {
        vec![(ZENOH_RUNTIME_ENV, BRIDGE_ZENOH_RUNTIME)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn write(text: &str) -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("hosts.toml");
        std::fs::write(&p, text).unwrap();
        (dir, p)
    }

    pub(super) const GOOD: &str = r#"
[[hosts]]
name = "hostA"
address = "10.77.0.1"
robots = [1, 2]
zenoh = { mode = "client", connect = ["tcp/10.77.0.3:7447"] }
[[hosts]]
name = "hostC"
address = "10.77.0.3"
robots = [3]
station = true
operator = true
zenoh = { mode = "router", listen = ["tcp/10.77.0.3:7447"] }
"#;

    #[test]
    fn a_good_manifest_loads() {
        let (_d, p) = write(GOOD);
        let d = Deployment::load(&p, 3).unwrap();
        assert_eq!(d.host_of_robot(2).unwrap().name, "hostA");
        assert_eq!(d.station_host().name, "hostC");
    }

    #[test]
    fn the_restart_table_sets_each_role_and_refuses_unknown_ones() {
        let (_d, p) = write(GOOD);
        assert_eq!(Deployment::load(&p, 3).unwrap().restart, RoleRestarts::default());
        let text = format!("[restart]\nagent = \"on-failure\"\nstation = \"always\"\n{GOOD}");
        let (_d, p) = write(&text);
        let r = Deployment::load(&p, 3).unwrap().restart;
        assert_eq!((r.of("agent"), r.of("station")), (RestartMode::OnFailure, RestartMode::Always));
        assert_eq!((r.of("operator"), r.of("bridge")), (RestartMode::Never, RestartMode::Never));
        let text = format!("[restart]\nbridge = \"always\"\n{GOOD}");
        let (_d, p) = write(&text);
        assert_eq!(Deployment::load(&p, 3).unwrap().restart.of("bridge"), RestartMode::Always);
        for bad in ["console = \"always\"", "agent = \"sometimes\""] {
            let (_d, p) = write(&format!("[restart]\n{bad}\n{GOOD}"));
            let e = Deployment::load(&p, 3).unwrap_err().to_string();
            assert!(e.contains("restart"), "{bad}: {e}");
        }
    }

    #[test]
    fn the_network_rule_is_enforced() {
        // Wildcards spelled from constants, so no wildcard endpoint string stands in the tree.
        let any4 = format!("tcp/{}:7447", Ipv4Addr::UNSPECIFIED);
        let any6 = format!("tcp/[{}]:7447", std::net::Ipv6Addr::UNSPECIFIED);
        for bad in [
            any4.as_str(),
            any6.as_str(),
            "udp/10.0.0.1:7447",
            "tcp/10.0.0.1:0",
            "tcp/224.0.0.1:7447",
        ] {
            assert!(check_endpoint(bad).is_err(), "{bad} accepted");
        }
        for bad in [
            format!("{}:8765", Ipv4Addr::UNSPECIFIED),
            format!("{}:8765", Ipv4Addr::BROADCAST),
            "239.1.2.3:8765".to_owned(),
            "127.0.0.1:0".to_owned(),
            "tcp/127.0.0.1:8765".to_owned(),
            "tls/127.0.0.1:8765".to_owned(),
            "localhost:8765".to_owned(),
            "[::1]:8765".to_owned(),
        ] {
            assert!(check_socket_addr(&bad).is_err(), "{bad} accepted");
        }
        assert_eq!(
            check_socket_addr("127.0.0.1:8765"),
            Ok(SocketAddrV4::new([127, 0, 0, 1].into(), 8765))
        );
        assert_eq!(
            check_endpoint("tcp/10.0.0.1:0").unwrap_err(),
            "`tcp/10.0.0.1:0`: give an explicit port"
        );
        let (_d, p) = write(
            &GOOD
                .replace("tcp/10.77.0.3:7447\"] }\n[[hosts]]", &format!("{any4}\"] }}\n[[hosts]]")),
        );
        let e = Deployment::load(&p, 3).unwrap_err();
        assert_eq!(e.field, "hosts[0].zenoh.connect[0]");
    }

    #[test]
    fn shipped_manifests_only_name_loopback_or_the_demo_namespaces() {
        // The network rule: traffic only to 127.0.0.0/8 or to the namespaces
        // deploy/multihost-demo.sh creates (10.213.77.0/24).
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../deploy/hosts");
        let mut checked = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            let d = Deployment::load(&path, 3).unwrap_or_else(|e| panic!("{e}"));
            for h in &d.hosts {
                for e in h.zenoh.listen.iter().chain(&h.zenoh.connect) {
                    let ip = *check_endpoint(e).unwrap().ip();
                    let demo = ip.octets()[..3] == [10, 213, 77];
                    assert!(ip.is_loopback() || demo, "{}: {e}", path.display());
                }
            }
            checked += 1;
        }
        assert!(checked >= 2, "no manifests found in {}", dir.display());
    }

    #[test]
    fn robots_must_be_placed_exactly_once() {
        let (_d, p) = write(&GOOD.replace("robots = [3]", "robots = [2]"));
        assert!(Deployment::load(&p, 3).unwrap_err().message.contains("two hosts"));
        let (_d, p) = write(&GOOD.replace("robots = [3]", "robots = []"));
        assert!(Deployment::load(&p, 3).unwrap_err().message.contains("robot 3 runs on no host"));
        let (_d, p) = write(GOOD);
        assert!(Deployment::load(&p, 2).unwrap_err().message.contains("does not exist"));
    }

    /// GOOD with `operators` lines on hostA and hostC (`None`: no line).
    fn with_operators(a: Option<&str>, c: Option<&str>) -> String {
        let line =
            |names: Option<&str>| names.map_or(String::new(), |n| format!("\noperators = {n}"));
        GOOD.replace("robots = [1, 2]", &format!("robots = [1, 2]{}", line(a)))
            .replace("operator = true", &format!("operator = true{}", line(c)))
    }

    fn names(list: &[&str]) -> Vec<OperatorName> {
        list.iter().map(|n| OperatorName::new(n).unwrap()).collect()
    }

    #[test]
    fn the_scripted_operators_host_has_the_default_name() {
        let (_d, p) = write(GOOD);
        let d = Deployment::load(&p, 3).unwrap();
        assert_eq!(d.operators_of(d.host("hostC").unwrap()), names(&[DEFAULT_OPERATOR]));
        assert_eq!(d.operators_of(d.host("hostA").unwrap()), names(&[]));
        let default = OperatorName::new(DEFAULT_OPERATOR).unwrap();
        assert_eq!(d.host_of_operator(default).unwrap().name, "hostC");
        assert!(d.host_of_operator(OperatorName::new("ana").unwrap()).is_none());
    }

    #[test]
    fn declared_operators_are_found_on_their_hosts() {
        let (_d, p) = write(&with_operators(Some(r#"["ana", "bo"]"#), Some(r#"["cy"]"#)));
        let d = Deployment::load(&p, 3).unwrap();
        assert_eq!(d.operators_of(d.host("hostA").unwrap()), names(&["ana", "bo"]));
        // Declared names replace the default on the scripted operator's host.
        assert_eq!(d.operators_of(d.host("hostC").unwrap()), names(&["cy"]));
        for (name, host) in [("ana", "hostA"), ("bo", "hostA"), ("cy", "hostC")] {
            let found = d.host_of_operator(OperatorName::new(name).unwrap());
            assert_eq!(found.map(|h| h.name.as_str()), Some(host), "{name}");
        }
        assert!(d.host_of_operator(OperatorName::new(DEFAULT_OPERATOR).unwrap()).is_none());
        // The default name may be declared elsewhere once the scripted
        // operator's host names its own.
        let (_d, p) = write(&with_operators(Some(r#"["operator"]"#), Some(r#"["cy"]"#)));
        let d = Deployment::load(&p, 3).unwrap();
        let default = OperatorName::new(DEFAULT_OPERATOR).unwrap();
        assert_eq!(d.host_of_operator(default).unwrap().name, "hostA");
    }

    #[test]
    fn operator_names_are_valid_and_act_from_one_host() {
        let long = format!(r#"["{}"]"#, "a".repeat(OPERATOR_NAME_LEN + 1));
        for (a, c, field, says) in [
            (Some(r#"["a.b"]"#), None, "hosts[0].operators[0]", "`a.b`: use 1 to 32"),
            (Some(r#"["ana", ""]"#), None, "hosts[0].operators[1]", "``: use 1 to 32"),
            (Some(long.as_str()), None, "hosts[0].operators[0]", "use 1 to 32"),
            (Some(r#"["ana", "bo", "ana"]"#), None, "hosts[0].operators[2]", "declared twice"),
            (Some(r#"["ana"]"#), Some(r#"["ana"]"#), "hosts[1].operators[0]", "two hosts"),
            // The scripted operator's default name clashes with a declared one.
            (Some(r#"["operator"]"#), None, "hosts[1].operator", "`operator` acts from two"),
        ] {
            let (_d, p) = write(&with_operators(a, c));
            let e = Deployment::load(&p, 3).unwrap_err();
            assert_eq!(e.field, field, "{a:?} {c:?}: {e}");
            assert!(e.message.contains(says), "{a:?} {c:?}: {e}");
        }
        let (_d, p) = write(&with_operators(Some("[1]"), None));
        // A type error names its field and line too.
        assert_eq!(Deployment::load(&p, 3).unwrap_err().field, "hosts[0].operators[0] (line 6)");
    }

    /// GOOD under mTLS: tls/ endpoints, the CA and both hosts' files.
    fn mtls() -> String {
        let security = "[security]\nmode = \"mtls\"\nca = \"certs/ca.pem\"\n\
            hosts.hostA = { certificate = \"certs/hostA.pem\", key = \"certs/hostA.key\" }\n\
            hosts.hostC = { certificate = \"/etc/c.pem\", key = \"/etc/c.key\" }\n";
        format!("{security}{}", GOOD.replace("tcp/", "tls/"))
    }

    #[test]
    fn an_mtls_manifest_loads_with_paths_beside_it() {
        let (dir, p) = write(&mtls());
        let d = Deployment::load(&p, 3).unwrap();
        assert_eq!(d.security.mode, SecurityMode::Mtls);
        let a = d.tls_files("hostA").unwrap();
        assert_eq!(a.ca, dir.path().join("certs/ca.pem"));
        assert_eq!(a.key, dir.path().join("certs/hostA.key"));
        assert_eq!(d.tls_files("hostC").unwrap().certificate, Path::new("/etc/c.pem"));
        let (_d, p) = write(GOOD);
        let plain = Deployment::load(&p, 3).unwrap();
        assert_eq!(plain.security.mode, SecurityMode::None, "the default");
        assert!(plain.tls_files("hostA").is_none());
    }

    #[test]
    fn the_security_section_must_match_the_endpoints_and_hosts() {
        let one_tcp = mtls().replacen(
            "tls/10.77.0.3:7447\"] }\n[[hosts]]",
            "tcp/10.77.0.3:7447\"] }\n[[hosts]]",
            1,
        );
        for (text, field, says) in [
            (
                one_tcp,
                "hosts[0].zenoh.connect[0]",
                "`tcp/10.77.0.3:7447`: security mode `mtls` needs tls/",
            ),
            (
                GOOD.replacen("tcp/", "tls/", 1),
                "hosts[0].zenoh.connect[0]",
                "needs security mode `mtls`",
            ),
            (mtls().replace("ca = \"certs/ca.pem\"\n", ""), "security.ca", "needs the CA"),
            (
                mtls().replace("hosts.hostA", "hosts.hostX"),
                "security.hosts",
                "host `hostA` has no certificate",
            ),
            (
                mtls().replace("mode = \"mtls\"", "mode = \"none\"").replace("tls/", "tcp/"),
                "security",
                "mode is `none`",
            ),
        ] {
            let (_d, p) = write(&text);
            let e = Deployment::load(&p, 3).unwrap_err();
            assert_eq!(e.field, field, "{e}");
            assert!(e.message.contains(says), "{e}");
        }
        // An entry for a host the manifest does not have.
        let extra = "hosts.hostQ = { certificate = \"q.pem\", key = \"q.key\" }\n[[hosts]]";
        let (_d, p) = write(&mtls().replacen("[[hosts]]", extra, 1));
        assert_eq!(Deployment::load(&p, 3).unwrap_err().field, "security.hosts.hostQ");
        let (_d, p) = write(&mtls().replace("mode = \"mtls\"", "mode = \"tls\""));
        assert!(Deployment::load(&p, 3).unwrap_err().message.contains("unknown variant"));
    }
}
