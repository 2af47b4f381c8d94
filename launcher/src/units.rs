//! systemd units for one host of a deployment: the processes `swarm up
//! --host` would start there, each a unit of its own, restarted by systemd
//! under the same policy `swarm up` applies.
//!
//! What the units guarantee:
//!
//! * **The host's share and nothing else**: the bridge always, the recorder
//!   and the station where the manifest puts the station, the scripted
//!   operator where it puts `operator = true`, `swarm-agent@.service` (one
//!   instance per robot id) where it puts robots.
//! * **The restart policy of `swarm up`**, per role (`never` is
//!   `Restart=no`): `Restart=`, a back-off from 0.5 s doubling to 8 s
//!   (`RestartSec=`, `RestartSteps=`, `RestartMaxDelaySec=`; systemd older
//!   than 254 ignores the last two with a warning and keeps 0.5 s), at most
//!   `max_restarts` restarts within the window (`StartLimitBurst=` counts
//!   starts, so it is one more). A `systemctl stop` never restarts.
//!   Unlike `swarm up`, systemd does not know the horizon: a role that ends
//!   there exits 0 and `always` would start it again, so `always` keeps
//!   `RestartPreventExitStatus=0`.
//! * **What each role resumes from** is what `swarm up` gives it: an agent
//!   `--resume` (its checkpoint), the recorder `--continue` (the next split
//!   file), the station `--resume-from` the run's recording once one exists.
//! * **One source of settings**: every unit reads `/etc/swarm-hddm/env`
//!   ([`env_file`]), so a deployment's scenario, domain and start instant
//!   are set once per host.
//!
//! ```
//! use std::time::Duration;
//!
//! use swarm_launcher::units::{UnitSettings, units_for};
//! use swarm_launcher::up::restart::RestartPolicy;
//! use swarm_runtime::deployment::{Deployment, RestartMode, RoleRestarts};
//! # let dir = tempfile::tempdir().unwrap();
//! # let path = dir.path().join("hosts.toml");
//! # std::fs::write(&path, "[[hosts]]\nname = \"a\"\naddress = \"127.0.0.1\"\nrobots = [1]\n\
//! #   station = true\noperator = true\nzenoh = { mode = \"router\", listen = [\"tcp/127.0.0.1:7447\"] }\n").unwrap();
//! let deployment = Deployment::load(&path, 1).unwrap();
//! let policy = RestartPolicy {
//!     modes: RoleRestarts::all(RestartMode::OnFailure),
//!     max_restarts: 5,
//!     window: Duration::from_secs(60),
//! };
//! let settings = UnitSettings { policy, exe: "/usr/local/bin/swarm".into() };
//! let units = units_for(&deployment, &deployment.hosts[0], &settings);
//! let agent = units.iter().find(|u| u.name == "swarm-agent@.service").unwrap();
//! assert!(agent.text.contains("\nRestart=on-failure\n"));
//! assert!(agent.text.contains("\nStartLimitBurst=6\n"));
//! ```

use std::fmt::Write as _;

use swarm_runtime::deployment::{Deployment, HostConfig, RestartMode};

use crate::up::restart::{FIRST_DELAY, MAX_DELAY, RestartPolicy};

/// Where every unit reads the deployment's settings from.
pub const ENV_PATH: &str = "/etc/swarm-hddm/env";

/// How the units restart (the policy `swarm up` applies) and which
/// binary they run.
#[derive(Debug, Clone)]
pub struct UnitSettings {
    /// Each role's mode, the limit and its window.
    pub policy: RestartPolicy,
    /// The `swarm` binary the units run.
    pub exe: String,
}

/// One file to install into `/etc/systemd/system` (or the env file).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Unit {
    /// File name, e.g. `swarm-bridge.service`.
    pub name: String,
    /// Its contents.
    pub text: String,
}

/// The options every role gets from the env file.
const COMMON: &str = "${SCENARIO} --domain ${DOMAIN} --start-at ${START_AT} --speed ${SPEED}";

/// The units of `host` of `deployment`, in start order (bridge first).
pub fn units_for(deployment: &Deployment, host: &HostConfig, settings: &UnitSettings) -> Vec<Unit> {
    let exe = &settings.exe;
    let mut units = vec![unit(
        settings,
        "bridge",
        "swarm-bridge.service",
        &format!("swarm-hddm host bridge ({})", host.name),
        &format!("{exe} bridge {COMMON} --deployment ${{DEPLOYMENT}} --host ${{HOST}}"),
        "",
    )];
    // Under `[[shards]]`: the station runs this host's shard, and the
    // recorder and the operator read every shard's topics.
    let (shard, shards) = if deployment.is_sharded() {
        (
            // Inside the station's `sh -c` (`$$`: a literal `$` to systemd).
            " --deployment \"$${DEPLOYMENT}\" --host \"$${HOST}\"".to_owned(),
            format!(" --shards {}", deployment.shards().len()),
        )
    } else {
        (String::new(), String::new())
    };
    if host.station {
        units.push(unit(
            settings,
            "recorder",
            "swarm-recorder.service",
            "swarm-hddm recorder (the run's run.mcap)",
            // --continue: a restart goes on in the next split file; the
            // first start finds none and writes run.mcap.
            &format!(
                "{exe} record {COMMON}{shards} --seed ${{SEED}} --mode up --out \
                 ${{RUN_DIR}}.partial/run.mcap --stats ${{RUN_DIR}}.partial/logs/recorder.json \
                 --continue"
            ),
            "ExecStartPre=/bin/mkdir -p ${RUN_DIR}.partial/logs\n",
        ));
        let operators: String = deployment
            .hosts
            .iter()
            .flat_map(|h| deployment.operators_of(h))
            .map(|n| format!(" --operator {n}"))
            .collect();
        // A restart resumes from the recording so far: the same alerts under
        // the same ids, no command twice. sh picks the option ($$ is a
        // literal $ to systemd).
        let station = format!(
            "/bin/sh -c 'r=\"$${{RUN_DIR}}.partial/run.mcap\"; set --; [ -e \"$$r\" ] && set -- \
             --resume-from \"$$r\"; exec {exe} station \"$${{SCENARIO}}\" --domain \"$${{DOMAIN}}\" \
             --start-at \"$${{START_AT}}\" --speed \"$${{SPEED}}\" --seed \"$${{SEED}}\" --partial \
             \"$${{RUN_DIR}}.partial\"{operators}{shard} \"$$@\"'"
        );
        units.push(unit(
            settings,
            "station",
            "swarm-station.service",
            "swarm-hddm station (writes the run into RUN_DIR.partial)",
            &station,
            "ExecStartPre=/bin/mkdir -p ${RUN_DIR}.partial/logs\n",
        ));
    }
    if host.operator {
        units.push(unit(
            settings,
            "operator",
            "swarm-operator.service",
            "swarm-hddm scripted operator",
            &format!("{exe} operator {COMMON}{shards} --name operator"),
            "",
        ));
    }
    if !host.robots.is_empty() {
        units.push(unit(
            settings,
            "agent",
            "swarm-agent@.service",
            "swarm-hddm agent (robot %i)",
            &format!(
                "{exe} agent {COMMON} --robot %i --seed ${{SEED}} --stats \
                 /var/lib/swarm-hddm/agent-%i.json --resume"
            ),
            "StateDirectory=swarm-hddm\n",
        ));
    }
    units
}

/// One role's unit.
fn unit(
    settings: &UnitSettings,
    role: &str,
    name: &str,
    description: &str,
    exec: &str,
    extra: &str,
) -> Unit {
    let mut text = String::new();
    let after = if role == "bridge" { "network-online.target" } else { "swarm-bridge.service" };
    let _ = write!(
        text,
        "# Generated by `swarm systemd`; the deployment's settings are in {ENV_PATH}.\n\
         [Unit]\nDescription={description}\nAfter={after}\nWants={after}\n"
    );
    let policy = &settings.policy;
    let mode = policy.modes.of(role);
    if mode != RestartMode::Never {
        let _ = write!(
            text,
            "StartLimitIntervalSec={}\nStartLimitBurst={}\n",
            policy.window.as_secs(),
            policy.max_restarts + 1
        );
    }
    let _ = write!(
        text,
        "\n[Service]\nEnvironmentFile={ENV_PATH}\n{extra}ExecStart={exec}\n\
         # Every role takes SIGINT as a stop request and ends cleanly.\n\
         KillSignal=SIGINT\nTimeoutStopSec=10\nLimitNOFILE=65536\n"
    );
    text.push_str(&restart_lines(mode));
    text.push_str("\n[Install]\nWantedBy=multi-user.target\n");
    Unit { name: name.to_owned(), text }
}

/// `Restart=` and the back-off for `mode`.
fn restart_lines(mode: RestartMode) -> String {
    let restart = match mode {
        RestartMode::Never => return "Restart=no\n".into(),
        RestartMode::OnFailure => "on-failure",
        RestartMode::Always => "always\nRestartPreventExitStatus=0",
    };
    // The doublings from the first back-off to the cap.
    let steps = (MAX_DELAY.as_secs_f64() / FIRST_DELAY.as_secs_f64()).log2().round();
    format!(
        "Restart={restart}\n# swarm up's back-off: doubling from RestartSec to RestartMaxDelaySec.\n\
         RestartSec={}ms\nRestartSteps={steps}\nRestartMaxDelaySec={}s\n",
        FIRST_DELAY.as_millis(),
        MAX_DELAY.as_secs()
    )
}

/// The env file every unit reads, for `host` with the manifest at
/// `deployment_path`.
pub fn env_file(host: &HostConfig, deployment_path: &str) -> Unit {
    let robots: Vec<String> = host.robots.iter().map(|r| format!("swarm-agent@{r}")).collect();
    let text = format!(
        "# {ENV_PATH}: shared by the swarm-hddm units of host {host}.\n\
         # Start: systemctl start swarm-bridge{station}{operator}{agents}\n\
         SCENARIO=/etc/swarm-hddm/scenario.toml\n\
         DEPLOYMENT={deployment_path}\n\
         HOST={host}\n\
         DOMAIN=default\n\
         # The common start instant, ns since the epoch, the same on every host\n\
         # (hosts under NTP/PTP), e.g. date -d '+30 sec' +%s%N\n\
         START_AT=0\n\
         SPEED=1\n\
         SEED=0\n\
         RUN_DIR=/var/lib/swarm-hddm/run\n",
        host = host.name,
        station = if host.station { " swarm-recorder swarm-station" } else { "" },
        operator = if host.operator { " swarm-operator" } else { "" },
        agents = robots.iter().map(|r| format!(" {r}")).collect::<String>(),
    );
    Unit { name: "env".into(), text }
}

#[cfg(test)]
mod tests {
    use swarm_runtime::deployment::RoleRestarts;

    use super::*;

    fn line_of<'a>(unit: &'a Unit, key: &str) -> Option<&'a str> {
        unit.text.lines().find_map(|l| l.strip_prefix(key))
    }

    #[test]
    fn each_mode_gives_its_restart_line() {
        assert_eq!(restart_lines(RestartMode::Never), "Restart=no\n");
        assert!(restart_lines(RestartMode::OnFailure).starts_with("Restart=on-failure\n"));
        let always = restart_lines(RestartMode::Always);
        assert!(always.starts_with("Restart=always\nRestartPreventExitStatus=0\n"), "{always}");
        assert!(
            always.contains("RestartSec=500ms\n") && always.contains("RestartMaxDelaySec=8s\n")
        );
    }

    #[test]
    fn a_role_that_never_restarts_has_no_start_limit() {
        let policy = RestartPolicy {
            modes: RoleRestarts { agent: RestartMode::Always, ..RoleRestarts::default() },
            max_restarts: 3,
            window: std::time::Duration::from_secs(30),
        };
        let settings = UnitSettings { policy, exe: "/x/swarm".into() };
        let agent = unit(&settings, "agent", "a", "d", "/x/swarm agent", "");
        assert_eq!(line_of(&agent, "StartLimitBurst="), Some("4"));
        assert_eq!(line_of(&agent, "StartLimitIntervalSec="), Some("30"));
        let bridge = unit(&settings, "bridge", "b", "d", "/x/swarm bridge", "");
        assert_eq!(line_of(&bridge, "Restart="), Some("no"));
        assert_eq!(line_of(&bridge, "StartLimitBurst="), None);
        assert_eq!(line_of(&bridge, "After="), Some("network-online.target"));
    }

    #[test]
    fn under_shards_each_shard_host_runs_its_shard_and_the_operator_reads_every_shard() {
        let manifest = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../deploy/hosts/demo-shards.toml");
        let d = Deployment::load(&manifest, 3).unwrap();
        let policy = RestartPolicy {
            modes: RoleRestarts::default(),
            max_restarts: 3,
            window: std::time::Duration::from_secs(30),
        };
        let settings = UnitSettings { policy, exe: "/x/swarm".into() };
        let named = |host: &str, name: &str| {
            let units = units_for(&d, d.host(host).unwrap(), &settings);
            units.into_iter().find(|u| u.name == name).map(|u| u.text)
        };
        let station = named("hostA", "swarm-station.service").expect("hostA runs shard west");
        assert!(
            station.contains("--deployment \"$${DEPLOYMENT}\" --host \"$${HOST}\""),
            "{station}"
        );
        assert!(named("hostA", "swarm-recorder.service").unwrap().contains(" --shards 2 "));
        assert!(named("hostC", "swarm-operator.service").unwrap().contains(" --shards 2 "));
        assert!(named("hostB", "swarm-station.service").is_none());
    }
}
