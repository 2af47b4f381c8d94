//! `swarm systemd`: the units of a host, checked by systemd's own
//! `systemd-analyze verify`, their restart lines by the manifest's
//! `[restart]` table, and the station's resume switch by running its
//! command line through sh.

use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::process::Command;

use crate::common::{repo_root, swarm};

/// The demo's hosts with a `[restart]` table.
fn manifest_with_restarts(dir: &Path) -> std::path::PathBuf {
    let demo = fs::read_to_string(repo_root().join("deploy/hosts/demo.toml")).unwrap();
    let path = dir.join("hosts.toml");
    let table =
        "[restart]\nagent = \"on-failure\"\nstation = \"on-failure\"\nrecorder = \"always\"\n";
    fs::write(&path, format!("{demo}\n{table}")).unwrap();
    path
}

/// A stand-in for the `swarm` binary that prints its arguments, one a line.
fn echo_args(dir: &Path) -> std::path::PathBuf {
    let path = dir.join("swarm-args");
    fs::write(&path, "#!/bin/sh\nfor a in \"$@\"; do echo \"$a\"; done\n").unwrap();
    fs::set_permissions(&path, fs::Permissions::from_mode(0o755)).unwrap();
    path
}

fn line<'a>(unit: &'a str, key: &str) -> Option<&'a str> {
    unit.lines().find_map(|l| l.strip_prefix(key))
}

#[test]
fn units_follow_the_manifests_restart_table_and_systemd_accepts_them() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = manifest_with_restarts(tmp.path());
    let exe = echo_args(tmp.path());
    let (c, a) = (tmp.path().join("hostC"), tmp.path().join("hostA"));
    for (host, out) in [("hostC", &c), ("hostA", &a)] {
        let o = swarm(&[
            "systemd",
            "--deployment",
            manifest.to_str().unwrap(),
            "--host",
            host,
            "--out",
            out.to_str().unwrap(),
            "--exe",
            exe.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let names = |dir: &Path| {
        let mut n: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        n.sort();
        n
    };
    assert_eq!(
        names(&c),
        [
            "env",
            "swarm-bridge.service",
            "swarm-operator.service",
            "swarm-recorder.service",
            "swarm-station.service"
        ]
    );
    assert_eq!(names(&a), ["env", "swarm-agent@.service", "swarm-bridge.service"]);
    let read = |dir: &Path, name: &str| fs::read_to_string(dir.join(name)).unwrap();
    let restart = |dir: &Path, name: &str| line(&read(dir, name), "Restart=").map(str::to_owned);
    assert_eq!(restart(&a, "swarm-agent@.service").as_deref(), Some("on-failure"));
    assert_eq!(restart(&c, "swarm-station.service").as_deref(), Some("on-failure"));
    assert_eq!(restart(&c, "swarm-recorder.service").as_deref(), Some("always"));
    assert_eq!(restart(&c, "swarm-operator.service").as_deref(), Some("no"));
    assert_eq!(restart(&c, "swarm-bridge.service").as_deref(), Some("no"));
    assert_eq!(line(&read(&a, "swarm-agent@.service"), "StartLimitBurst="), Some("6"));
    assert!(read(&a, "env").contains("HOST=hostA\n"));

    // systemd's reader: every unit parses and its command exists. Keys of
    // systemd 254+ are reported as unknown by older ones, and nothing else.
    let mut units: Vec<String> =
        ["swarm-bridge", "swarm-operator", "swarm-recorder", "swarm-station"]
            .iter()
            .map(|u| c.join(format!("{u}.service")).display().to_string())
            .collect();
    // A template is verified through an instance of it.
    let agent = a.join("swarm-agent@2.service");
    fs::copy(a.join("swarm-agent@.service"), &agent).unwrap();
    units.push(agent.display().to_string());
    let v = Command::new("systemd-analyze")
        .args(["verify", "--man=no"])
        .args(&units)
        .output()
        .expect("systemd-analyze (apt-get install -y systemd) runs");
    let said = String::from_utf8_lossy(&v.stderr);
    assert!(v.status.success(), "systemd-analyze verify: {said}");
    let unexpected: Vec<&str> = said
        .lines()
        .filter(|l| {
            !l.contains("Unknown key 'RestartSteps'")
                && !l.contains("Unknown key 'RestartMaxDelaySec'")
        })
        .filter(|l| !l.trim().is_empty())
        .collect();
    assert!(unexpected.is_empty(), "systemd-analyze verify: {unexpected:?}");
}

#[test]
fn the_station_unit_resumes_only_once_the_run_has_a_recording() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = manifest_with_restarts(tmp.path());
    let exe = echo_args(tmp.path());
    let out = tmp.path().join("units");
    let args = ["systemd", "--deployment", manifest.to_str().unwrap(), "--host", "hostC"];
    let o = swarm(
        &[&args[..], &["--out", out.to_str().unwrap(), "--exe", exe.to_str().unwrap()]].concat(),
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let unit = fs::read_to_string(out.join("swarm-station.service")).unwrap();
    let exec = line(&unit, "ExecStart=").unwrap();
    // What systemd hands sh: `$$` is a literal `$`.
    let command = exec.strip_prefix("/bin/sh -c '").and_then(|c| c.strip_suffix('\'')).unwrap();
    let command = command.replace("$$", "$");
    let run_dir = tmp.path().join("run dir");
    let run = || {
        let o = Command::new("sh")
            .args(["-c", &command])
            .env("RUN_DIR", &run_dir)
            .env("SCENARIO", "/etc/swarm-hddm/scenario.toml")
            .env("DOMAIN", "demo")
            .env("START_AT", "123")
            .env("SPEED", "1")
            .env("SEED", "7")
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap()
    };
    let first = run();
    let args: Vec<&str> = first.lines().collect();
    assert_eq!(args[..2], ["station", "/etc/swarm-hddm/scenario.toml"], "{args:?}");
    assert!(first.contains("--start-at\n123\n") && first.contains("--seed\n7\n"), "{first}");
    assert!(!first.contains("--resume-from"), "a first start resumes nothing: {first}");
    let partial = tmp.path().join("run dir.partial");
    fs::create_dir_all(&partial).unwrap();
    fs::write(partial.join("run.mcap"), b"").unwrap();
    let again = run();
    let want = format!("--resume-from\n{}\n", partial.join("run.mcap").display());
    assert!(again.contains(&want), "a restart resumes from the recording: {again}");
}

#[test]
fn an_unknown_host_or_a_relative_binary_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let manifest = manifest_with_restarts(tmp.path());
    let out = tmp.path().join("units");
    let base =
        ["systemd", "--deployment", manifest.to_str().unwrap(), "--out", out.to_str().unwrap()];
    let o = swarm(&[&base[..], &["--host", "hostZ"]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("hostA, hostB, hostC"));
    let o = swarm(&[&base[..], &["--host", "hostA", "--exe", "swarm"]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("absolute path"));
    assert!(!out.exists(), "nothing written");
}
