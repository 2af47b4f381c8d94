//! The `swarm` command line: `--help`, `swarm threshold` and its exit codes,
//! and the robots an agent process is given.

use std::process::Output;

use crate::common::{assert_clean, domain, scenario, swarm};

/// `swarm threshold --drift D --sigma S --c1 C1 --c2 C2 --p0 P0 --json`.
fn threshold_json([drift, sigma, c1, c2, p0]: [&str; 5]) -> Output {
    swarm(&[
        "threshold",
        "--drift",
        drift,
        "--sigma",
        sigma,
        "--c1",
        c1,
        "--c2",
        c2,
        "--p0",
        p0,
        "--json",
    ])
}

#[test]
fn help_names_every_command_and_an_example() {
    let o = swarm(&["--help"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    for word in ["sim", "threshold", "deploy/scenarios/paper.toml"] {
        assert!(text.contains(word), "--help lacks {word}: {text}");
    }
    let o = swarm(&["sim", "--help"]);
    let text = String::from_utf8_lossy(&o.stdout);
    for word in ["--out", "--seed", "--trigger", "summary.json", "DIR.partial"] {
        assert!(text.contains(word), "sim --help lacks {word}");
    }
}

#[test]
fn threshold_json_gives_the_papers_design() {
    let o = threshold_json(["1", "1.2", "1", "60", "0.1"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON on stdout");
    let keys: Vec<&String> = v.as_object().unwrap().keys().collect();
    assert_eq!(keys.len(), 4, "{keys:?}");
    assert!((v["threshold"].as_f64().unwrap() - 3.002).abs() < 5e-4);
    let er = v["error_rate"].as_f64().unwrap();
    let dt = v["decision_time"].as_f64().unwrap();
    let b = v["bayes_risk"].as_f64().unwrap();
    assert!(er > 0.0 && er < 0.5 && dt > 0.0);
    assert!((b - (dt + 60.0 * er)).abs() < 1e-9, "B = c1 DT + c2 ER");
}

#[test]
fn threshold_known_value_for_zero_start() {
    let o = threshold_json(["1", "1", "1", "10", "0"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!((v["threshold"].as_f64().unwrap() - 1.3437).abs() < 5e-5);
}

#[test]
fn no_interior_optimum_exits_1_with_a_clear_message() {
    let o = threshold_json(["1", "1", "1", "0.5", "1"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(o.stdout.is_empty(), "nothing on stdout when there is no optimum");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("no interior local minimum"), "{err}");
}

#[test]
fn invalid_parameters_exit_2_naming_them() {
    for (name, args) in [
        ("sigma", ["--drift", "1", "--sigma", "NaN", "--c1", "1", "--c2", "1"]),
        ("drift", ["--drift", "-1", "--sigma", "1", "--c1", "1", "--c2", "1"]),
        ("c2", ["--drift", "1", "--sigma", "1", "--c1", "1", "--c2", "0"]),
    ] {
        let mut all = vec!["threshold"];
        all.extend_from_slice(&args);
        let o = swarm(&all);
        assert_eq!(o.status.code(), Some(2), "{name}");
        assert!(String::from_utf8_lossy(&o.stderr).contains(name), "{name} not named");
    }
    let o = swarm(&["threshold", "--drift", "one", "--sigma", "1", "--c1", "1", "--c2", "1"]);
    assert_eq!(o.status.code(), Some(2));
}

#[test]
fn bad_robot_ranges_exit_2_naming_the_range_before_anything_opens() {
    let test_domain = domain("badrange");
    let d: &str = &test_domain;
    let paper = scenario("paper");
    let paper = paper.to_str().unwrap();
    let cases: [(&[&str], &str); 8] = [
        (&["--robots", "3-1"], "the first robot comes after the last"),
        (&["--robots", "0-2"], "robot ids start at 1"),
        (&["--robots", "1-x"], "`x` is not a robot id"),
        (&["--robot", "0"], "'0' for '--robot"),
        (&["--robot", "1", "--robots", "1-2"], "cannot be used with"),
        (&[], "--robots <A-B>"),
        (&["--robots", "2-5"], "--robots 2-5: "),
        (&["--robots", "1-3", "--stats", "agents.json"], "put {robot} in the path"),
    ];
    for (robots, says) in cases {
        let args = [&["agent", paper, "--domain", d][..], robots].concat();
        let o = swarm(&args);
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{robots:?}: {stderr}");
        assert!(stderr.contains(says), "{robots:?} should say `{says}`: {stderr}");
        assert!(!stderr.contains("panicked"), "{robots:?}: {stderr}");
    }
    // Beyond the scenario's robots, the count is named.
    let o = swarm(&["agent", paper, "--domain", d, "--robots", "2-5"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("has robots 1..=3"));
    // The launcher's and the benchmark's fleet size.
    for command in [&["up", paper, "--out", "/nonexistent/run"][..], &["bench", "scale"]] {
        let o = swarm(&[command, &["--robots-per-process", "0"]].concat());
        assert_eq!(o.status.code(), Some(2), "{command:?}");
        assert!(String::from_utf8_lossy(&o.stderr).contains("'0' for '--robots-per-process"));
    }
    let o = swarm(&["bench", "scale", "--rate", "1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--rate 1: give a rate from 2 to 1000 Hz"));
    assert_clean(d);
}
