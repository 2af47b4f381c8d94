//! Bad scenarios and arguments: exit code 2, one line naming the file and the
//! field, no panic, and no run folder (neither DIR nor DIR.partial).

use std::fs;
use std::path::Path;

use crate::common::{scenario, swarm_on};

/// Applies `edit` to the paper scenario, runs `swarm sim` on it, and checks
/// the failure names `field`.
fn rejects(name: &str, edit: impl Fn(String) -> String, field: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let text = fs::read_to_string(scenario("paper")).unwrap();
    let edited = edit(text.clone());
    assert_ne!(edited, text, "{name}: the edit changed nothing");
    let path = tmp.path().join(format!("{name}.toml"));
    fs::write(&path, edited).unwrap();
    let out = tmp.path().join("run");
    let o = swarm_on("sim", &path, &out, &[]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{name}: exit {:?}, stderr: {stderr}", o.status);
    assert!(!stderr.contains("panicked"), "{name}: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{name}: one line expected, got {lines:?}");
    assert!(lines[0].contains(&format!("{name}.toml")), "{name}: file not named: {}", lines[0]);
    assert!(lines[0].contains(field), "{name}: field `{field}` not named: {}", lines[0]);
    assert!(
        !out.exists() && !tmp.path().join("run.partial").exists(),
        "{name}: a run folder was left"
    );
}

#[test]
fn unknown_field() {
    rejects("unknown", |t| t.replace("kappa = 2.0", "kappa = 2.0\nkapa = 1.0"), "kapa");
}

#[test]
fn missing_field() {
    rejects(
        "missing",
        |t| t.replace("v_max = 1.0             # m/s, move-to-target saturation\n", ""),
        "v_max",
    );
}

#[test]
fn negative_distance() {
    rejects(
        "negdist",
        |t| t.replace("safety_distance = 1.5", "safety_distance = -1.5"),
        "control.safety_distance",
    );
}

#[test]
fn negative_gain() {
    rejects(
        "neggain",
        |t| t.replace("lambda_avoid = 2.0", "lambda_avoid = -2.0"),
        "control.lambda_avoid",
    );
}

#[test]
fn nan_coordinate() {
    rejects(
        "nan",
        |t| t.replace("start = [8.78, 10.24]", "start = [nan, 10.24]"),
        "robots[1].start",
    );
}

#[test]
fn infinite_coordinate() {
    rejects(
        "inf",
        |t| t.replace("position = [13.0, 8.0]", "position = [13.0, inf]"),
        "obstacles[1].position",
    );
}

#[test]
fn robot_starting_inside_an_obstacle() {
    rejects(
        "inside",
        |t| t.replace("start = [8.78, 4.0]", "start = [19.1, 3.2]"),
        "robots[2].start",
    );
}

#[test]
fn human_task_for_a_robot_that_does_not_exist() {
    rejects(
        "norobot",
        |t| t.replace("robot = 2\nwaypoint", "robot = 9\nwaypoint"),
        "operator.tasks[0].robot",
    );
}

#[test]
fn wrong_type() {
    rejects("wrongtype", |t| t.replace("dt = 0.01", "dt = \"fast\""), "dt");
}

#[test]
fn not_toml_at_all() {
    rejects("garbage", |t| format!("{t}\n[[[ not toml"), "line");
}

#[test]
fn missing_scenario_file_and_bad_arguments() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    let o = swarm_on("sim", Path::new("/nonexistent/paper.toml"), &out, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("/nonexistent/paper.toml"));
    let paper = scenario("paper");
    let o = swarm_on("sim", &paper, &out, &["--trigger", "rule"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("hddm, baseline or none"));
    assert!(!out.exists());
}

#[test]
fn existing_output_is_kept_unless_forced() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("run");
    fs::create_dir(&out).unwrap();
    fs::write(out.join("keep.txt"), "earlier result").unwrap();
    let paper = scenario("paper");
    let o = swarm_on("sim", &paper, &out, &["--no-plots"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--force"));
    assert_eq!(fs::read_to_string(out.join("keep.txt")).unwrap(), "earlier result");
    let o = swarm_on("sim", &paper, &out, &["--no-plots", "--force"]);
    assert!(o.status.success());
    assert!(out.join("summary.json").exists() && !out.join("keep.txt").exists());
}
