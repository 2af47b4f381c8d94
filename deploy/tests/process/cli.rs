//! The `swarm` command line: `--help`, `swarm threshold` and its exit codes.

use std::process::Output;

use crate::common::swarm;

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
