//! Mutual TLS and access control across hosts, tried by a client no one in
//! the project wrote: the Python `eclipse-zenoh` package (pinned in
//! scripts/requirements-test.txt, in the tests' virtual environment), run
//! by deploy/multihost-demo.sh's `--outsider` in a fourth namespace that
//! runs no part of the deployment, aimed at hostC's router (its TLS
//! listener). Needs root and iproute2, like the multi-host tests.
//!
//! (a) no certificate and (b) a certificate from another CA: the router
//! refuses the TLS handshake (the client's log names the TLS alert);
//! (c) hostA's valid certificate: its command on robot 1's key is denied by
//! the router's access control and never reaches robot 1's agent;
//! (d) the station host's certificate: the same command is delivered.

use std::fs;
use std::os::unix::fs::PermissionsExt;

use serde_json::Value;
use swarm_runtime::envelope::{Wire, encode};
use swarm_runtime::msg::{CommandAction, Header, InterventionCommand};

use crate::common::{f, python, serial, summary, swarm};
use crate::multihost::demo;

/// The outsider: one case per run of itself (`case NAME CERT KEY`), each in
/// a child process whose zenoh log (TLS errors included) is captured; the
/// parent prints one JSON line per case.
const OUTSIDER: &str = r#"
import json, os, subprocess, sys, time
import zenoh

router = os.environ["SWARM_DEMO_ROUTER"]
certs = os.environ["SWARM_DEMO_CERTS"]

def config(cert, key):
    c = zenoh.Config()
    c.insert_json5("mode", '"client"')
    c.insert_json5("connect/endpoints", json.dumps([router]))
    c.insert_json5("listen/endpoints", "[]")
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/enabled", "false")
    c.insert_json5("connect/timeout_ms", "3000")
    c.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(certs + "/ca.pem"))
    c.insert_json5("transport/link/tls/verify_name_on_connect", "true")
    if cert:
        # zenoh presents a client certificate only with enable_mtls.
        c.insert_json5("transport/link/tls/enable_mtls", "true")
        c.insert_json5("transport/link/tls/connect_certificate", json.dumps(cert))
        c.insert_json5("transport/link/tls/connect_private_key", json.dumps(key))
    return c

if sys.argv[1] == "case":
    _, _, name, cert, key, payload = sys.argv
    zenoh.init_log_from_env_or("debug")
    try:
        s = zenoh.open(config(cert or None, key or None))
    except Exception as e:
        print("REFUSED " + str(e), flush=True)
        sys.exit(0)
    data = open(payload, "rb").read()
    for _ in range(5):
        s.put("swarm/paper/robot/1/command", data)
        time.sleep(0.2)
    time.sleep(0.5)
    s.close()
    print("OPENED", flush=True)
    sys.exit(0)

other, payload = sys.argv[1], sys.argv[2]
cases = [
    ("no-cert", "", "", "c.bin"),
    ("other-ca", other + "/hostC.pem", other + "/hostC.key", "c.bin"),
    ("robot-host", certs + "/hostA.pem", certs + "/hostA.key", "c.bin"),
    ("station-host", certs + "/hostC.pem", certs + "/hostC.key", "d.bin"),
]
for name, cert, key, data in cases:
    env = dict(os.environ, RUST_LOG="debug")
    p = subprocess.run([sys.executable, sys.argv[0], "case", name, cert, key, payload + "/" + data],
                       capture_output=True, text=True, timeout=20, env=env)
    out = [l for l in p.stdout.strip().splitlines() if l.startswith(("REFUSED", "OPENED"))]
    # zenoh's log (stdout or stderr): why each connection attempt failed.
    tls = [l for l in (p.stdout + p.stderr).splitlines() if "fatal alert" in l]
    print(json.dumps({"case": name, "status": p.returncode, "result": out[-1] if out else "",
                      "tls_log": tls[-5:]}), flush=True)
"#;

/// A well-formed command for robot 1 with id `id`, as the station's bridge
/// would put it on zenoh.
fn command_bytes(id: u64) -> Vec<u8> {
    let cmd = InterventionCommand {
        header: Header { robot: 1, ..Header::default() },
        command_id: id,
        action: CommandAction::Supervise,
        ..InterventionCommand::default()
    };
    let mut buf = Vec::new();
    encode("outsider", &cmd.wrap(), &mut buf);
    buf
}

fn case<'a>(results: &'a [Value], name: &str) -> &'a Value {
    results.iter().find(|r| r["case"] == name).unwrap_or_else(|| panic!("no case {name}"))
}

#[test]
fn only_the_station_hosts_certificate_may_command_a_robot_across_hosts() {
    let _g = serial();
    let tmp = tempfile::tempdir().unwrap();
    // Another CA's certificates for the same host names.
    let other = tmp.path().join("other-ca");
    let manifest = crate::common::repo_root().join("deploy/hosts/demo-mtls.toml");
    let made = swarm(&[
        "certs",
        "--deployment",
        manifest.to_str().unwrap(),
        "--out",
        other.to_str().unwrap(),
    ]);
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    let payload = tmp.path().join("payload");
    fs::create_dir(&payload).unwrap();
    fs::write(payload.join("c.bin"), command_bytes(9001)).unwrap();
    fs::write(payload.join("d.bin"), command_bytes(9002)).unwrap();
    let script = tmp.path().join("outsider.py");
    fs::write(&script, OUTSIDER).unwrap();
    // The namespace's processes run as root; the files stay readable to them.
    fs::set_permissions(tmp.path(), fs::Permissions::from_mode(0o755)).unwrap();
    let cmd = format!(
        "exec {} {} {} {}",
        python().display(),
        script.display(),
        other.display(),
        payload.display()
    );
    let out = tmp.path().join("run");
    demo(&out, &["--speed", "2", "--outsider", &cmd]);

    let log = fs::read_to_string(out.join("hosts/outsider.log")).unwrap();
    let results: Vec<Value> = log
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(results.len(), 4, "{log}");
    for name in ["no-cert", "other-ca"] {
        let r = case(&results, name);
        assert!(r["result"].as_str().unwrap().starts_with("REFUSED"), "{name} connected: {r}");
        let tls = r["tls_log"].to_string().to_lowercase();
        assert!(
            tls.contains("alert") || tls.contains("certificate"),
            "{name}: no TLS refusal in {r}"
        );
    }
    for name in ["robot-host", "station-host"] {
        assert_eq!(case(&results, name)["result"], "OPENED", "{log}");
    }
    let host_a = summary(&out.join("hosts/hostA"));
    let agent1 = host_a["agents"].as_array().unwrap().iter().find(|a| a["robot"] == 1).unwrap();
    // (c) never reached robot 1, (d) did: exactly one command took effect
    // (applied or rejected), re-sends of it are duplicates.
    let acted = f(&agent1["commands_applied"]) + f(&agent1["commands_rejected"]);
    assert_eq!(acted, 1.0, "robot 1's agent: {agent1}");
    let agent_log = fs::read_to_string(out.join("hosts/hostA/logs/agent-1.log")).unwrap();
    assert!(
        !agent_log.contains("9001"),
        "the robot host's command reached the agent:\n{agent_log}"
    );
    // The router's bridge counted (c)'s puts as denied and logged who sent
    // them where; the clients' bridges denied nothing of the deployment's own.
    let host_c = summary(&out);
    let router = &host_c["bridges"][0];
    // (c) puts five times; each is one denial, and nothing else is denied.
    assert_eq!(f(&router["acl_denied"]), 5.0, "hostC's bridge: {router}");
    let bridge_log = fs::read_to_string(out.join("logs/bridge.log")).unwrap();
    let denial = bridge_log.lines().find(|l| l.contains("access control denied"));
    assert!(
        denial.is_some_and(|l| l.contains("swarm/paper/robot/1/command")),
        "no denial of robot 1's command key in hostC's bridge log:\n{bridge_log}"
    );
    eprintln!(
        "hostC's bridge denied {} messages; the first: {}",
        router["acl_denied"],
        denial.unwrap()
    );
    for host in ["hostA", "hostB"] {
        let bridge = &summary(&out.join("hosts").join(host))["bridges"][0];
        assert_eq!(f(&bridge["acl_denied"]), 0.0, "{host}'s bridge: {bridge}");
    }
}
