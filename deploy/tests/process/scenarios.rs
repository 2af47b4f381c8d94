//! The shipped scenarios end to end through `swarm sim`: the paper's
//! timeline (three robots, four obstacles, robot 2 stuck in a local minimum
//! until a person sends it a waypoint), the counterfactual without
//! intervention, the baseline beside the HDDM, the UAV experiment, the
//! run-folder contract, and determinism.

use std::fs;
use std::path::Path;

use crate::common::{episodes, f, robot, scenario, sim};
use serde_json::Value;

/// The window the intervention must start in (s); its upper end is not 2 pi.
#[allow(clippy::approx_constant)]
const ON_WINDOW: std::ops::RangeInclusive<f64> = 6.18..=6.28;

#[test]
fn paper_scenario_reproduces_the_papers_timeline() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("paper");
    let s = sim(&scenario("paper"), &out, &[]);

    assert_eq!(s["schema_version"], 1);
    assert_eq!(s["scenario"], "paper");
    assert_eq!(s["mode"], "sim");
    assert_eq!(s["trigger"], "hddm");
    assert_eq!(f(&s["dt"]), 0.01);

    let r2 = robot(&s, 2);
    assert!((f(&r2["threshold"]) - 3.0023).abs() < 1e-3, "threshold {}", r2["threshold"]);
    let eps = episodes(r2);
    assert_eq!(eps.len(), 1, "robot 2 episodes: {eps:?}");
    let (on, applied, off) = (f(&eps[0]["on"]), f(&eps[0]["applied_at"]), f(&eps[0]["off"]));
    assert!(ON_WINDOW.contains(&on), "on at {on}");
    assert!((9.3..=9.5).contains(&off), "off at {off}");
    assert!(applied >= on && applied <= on + 0.011, "applied_at {applied}");
    let goal = f(&r2["goal_reached_at"]);
    assert!(goal > off, "robot 2 reaches its goal after the intervention ({goal})");
    assert!((27.5..=29.5).contains(&goal), "goal at {goal} (reference 28.6 s)");
    // Fig. 9: the human task passes inside D of the new obstacle.
    let dmin = f(&r2["min_obstacle_distance"]);
    assert!((1.05..1.2).contains(&dmin), "robot 2 closest approach {dmin} (reference 1.13 m)");

    for id in [1, 3] {
        let r = robot(&s, id);
        assert!(episodes(r).is_empty(), "robot {id} must not trigger");
        assert!(f(&r["max_decision_info"]) < 1.0, "robot {id} max Z {}", r["max_decision_info"]);
        let d = f(&r["min_obstacle_distance"]);
        assert!((1.45..1.5).contains(&d), "robot {id} closest approach {d}");
        assert!(!r["goal_reached_at"].is_null());
    }

    let m = &s["messages"];
    assert_eq!(m["sent"], 9000);
    assert_eq!(m["received"], 9000);
    assert_eq!(m["gaps"], 0);

    // The folder contract: renamed from DIR.partial, CSVs and plots present.
    assert!(!tmp.path().join("paper.partial").exists());
    let traj = fs::read_to_string(out.join("trajectory.csv")).unwrap();
    let mut lines = traj.lines();
    assert!(lines.next().unwrap().starts_with("t,robot,x,y,vx,vy,decision_info,threshold,human"));
    assert_eq!(lines.clone().count(), 9000, "one row per robot per step");
    let robots_seen: std::collections::BTreeSet<&str> =
        lines.map(|l| l.split(',').nth(1).unwrap()).collect();
    assert_eq!(robots_seen.into_iter().collect::<Vec<_>>(), ["1", "2", "3"], "1-based ids");
    let events = fs::read_to_string(out.join("events.csv")).unwrap();
    assert!(events.starts_with("t,robot,kind,detail\n"));
    assert!(events.contains(",2,request,"));
    for png in ["trajectories", "obstacle_distances", "decision_info", "intervention"] {
        let bytes = fs::read(out.join(format!("{png}.png"))).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{png}.png is a PNG");
        assert!(bytes.len() > 10_000, "{png}.png looks empty ({} bytes)", bytes.len());
    }
}

#[test]
fn without_intervention_robot_2_stays_stuck() {
    let tmp = tempfile::tempdir().unwrap();
    let s = sim(&scenario("paper"), &tmp.path().join("none"), &["--trigger", "none", "--no-plots"]);
    assert_eq!(s["trigger"], "none");
    let r2 = robot(&s, 2);
    assert!(r2["goal_reached_at"].is_null(), "robot 2 reached its goal without help");
    assert!(episodes(r2).is_empty());
    // The HDDM still watched: it would have fired at the same instant.
    let hddm = r2["trigger_times"]["hddm"].as_array().unwrap();
    assert!(ON_WINDOW.contains(&f(&hddm[0])));
    for id in [1, 3] {
        assert!(!robot(&s, id)["goal_reached_at"].is_null());
    }
}

#[test]
fn baseline_timing_is_reported_beside_the_hddm() {
    let tmp = tempfile::tempdir().unwrap();
    let hddm = sim(&scenario("paper"), &tmp.path().join("hddm"), &["--no-plots"]);
    let base =
        sim(&scenario("paper"), &tmp.path().join("base"), &["--trigger", "baseline", "--no-plots"]);
    assert_eq!(base["trigger"], "baseline");
    let first_on = |s: &Value| f(&episodes(robot(s, 2))[0]["on"]);
    let (t_hddm, t_base) = (first_on(&hddm), first_on(&base));
    // The rule fires once the robot has been slow for the dwell time: a
    // different instant from the HDDM's, and reported by both runs.
    assert!((t_hddm - t_base).abs() > 0.02, "hddm {t_hddm} vs baseline {t_base}");
    let shadow = f(&robot(&hddm, 2)["trigger_times"]["baseline"][0]);
    assert_eq!(shadow, t_base, "the HDDM run reports when the baseline would have fired");
    for id in [1, 3] {
        assert!(episodes(robot(&base, id)).is_empty());
    }
}

#[test]
fn set_based_activation_reaches_the_goal_sooner() {
    let tmp = tempfile::tempdir().unwrap();
    let text = fs::read_to_string(scenario("paper"))
        .unwrap()
        .replace("activation = \"stacked\"", "activation = \"set-based\"");
    let path = tmp.path().join("set-based.toml");
    fs::write(&path, text).unwrap();
    let s = sim(&path, &tmp.path().join("run"), &["--no-plots"]);
    let r2 = robot(&s, 2);
    assert_eq!(episodes(r2).len(), 1);
    let goal = f(&r2["goal_reached_at"]);
    assert!((20.5..=22.5).contains(&goal), "goal at {goal} (reference 21.6 s)");
    let zmax = f(&r2["max_decision_info"]);
    assert!((4.0..=5.0).contains(&zmax), "max Z {zmax} (reference 4.4 m)");
}

/// Robot 2's largest speed from `after` s on, in the run folder `dir`.
fn robot_2_top_speed(dir: &Path, after: f64) -> (f64, f64) {
    let text = fs::read_to_string(dir.join("trajectory.csv")).unwrap();
    let mut top = (0.0, 0.0);
    for line in text.lines().skip(1) {
        let c: Vec<f64> = line.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect();
        let speed = c[4].hypot(c[5]);
        if c[1] == 2.0 && c[0] >= after && speed > top.1 {
            top = (c[0], speed);
        }
    }
    top
}

#[test]
fn avoidance_hysteresis_removes_the_spike_at_the_trap_and_nothing_else() {
    let tmp = tempfile::tempdir().unwrap();
    let paper = scenario("paper");
    let text = fs::read_to_string(&paper).unwrap();
    assert!(text.contains("\nsensor_range = "), "paper.toml sets the sensor range");
    let path = tmp.path().join("hysteresis.toml");
    fs::write(
        &path,
        text.replace("\nsensor_range = ", "\navoidance_hysteresis = 0.1\nsensor_range = "),
    )
    .unwrap();
    let (plain, latched) = (tmp.path().join("plain"), tmp.path().join("latched"));
    let a = sim(&paper, &plain, &["--no-plots", "--trigger", "none"]);
    let b = sim(&path, &latched, &["--no-plots", "--trigger", "none"]);
    // Stuck at the trap, robot 2 loses an obstacle row for a step without
    // hysteresis: a jump of about 0.9 m/s at 17.6 s. With it, it stays still.
    let (t, spike) = robot_2_top_speed(&plain, 8.0);
    assert!(spike > 0.5 && (17.0..18.5).contains(&t), "the twitch: {spike} m/s at {t} s");
    let (t, still) = robot_2_top_speed(&latched, 8.0);
    assert!(still < 0.05, "with hysteresis robot 2 moves at {still} m/s at {t} s");
    // The robots passing by reach their goals as before.
    for id in [1, 3] {
        let (ga, gb) = (f(&robot(&a, id)["goal_reached_at"]), f(&robot(&b, id)["goal_reached_at"]));
        assert!((ga - gb).abs() <= 0.05, "robot {id}: goal {ga} s, with hysteresis {gb} s");
    }
}

#[test]
fn with_the_preset_retimed_both_traps_raise_an_episode_and_without_only_the_first() {
    let tmp = tempfile::tempdir().unwrap();
    let retimed = scenario("two-traps");
    let text = fs::read_to_string(&retimed).unwrap();
    let fixed = tmp.path().join("fixed.toml");
    let line = "\nretime_after_intervention = true\n";
    assert!(text.contains(line), "two-traps.toml re-times its preset");
    fs::write(&fixed, text.replace(line, "\n")).unwrap();
    let a = sim(&retimed, &tmp.path().join("retimed"), &["--no-plots"]);
    let b = sim(&fixed, &tmp.path().join("fixed"), &["--no-plots"]);
    let (with, without) = (episodes(robot(&a, 1)), episodes(robot(&b, 1)));
    assert_eq!(with.len(), 2, "re-timed: {with:?}");
    for e in with {
        assert_eq!(e["outcome"], "completed", "re-timed: {with:?}");
    }
    // The second trap lies past x = 22 m: at least 8 m of travel after the first task.
    assert!(f(&with[1]["on"]) > f(&with[0]["off"]) + 8.0, "re-timed: {with:?}");
    assert!(!robot(&a, 1)["goal_reached_at"].is_null(), "re-timed: the goal is never reached");
    assert_eq!(without.len(), 1, "fixed schedule: {without:?}");
    // The first episode is the paper's either way.
    for eps in [with, without] {
        assert!(ON_WINDOW.contains(&f(&eps[0]["on"])), "{eps:?}");
    }
    assert!(robot(&b, 1)["goal_reached_at"].is_null(), "fixed schedule: stuck at the second");
}

/// The scenario `name` with `[hddm] pre_alert = level`, written into `dir`.
fn with_pre_alert(name: &str, level: &str, dir: &Path) -> std::path::PathBuf {
    let text = fs::read_to_string(scenario(name)).unwrap();
    let line = "\n[hddm]\n";
    assert!(text.contains(line), "{name}.toml has an [hddm] table");
    let path = dir.join(format!("{name}-pre-{level}.toml"));
    fs::write(&path, text.replace(line, &format!("{line}pre_alert = {level}\n"))).unwrap();
    path
}

/// `(robot, episode, revision, tier, cause, raised_at, outcome)` of every alert.
fn alert_rows(s: &Value) -> Vec<(u64, u64, u64, String, String, f64, String)> {
    let text = |v: &Value| v.as_str().unwrap().to_string();
    s["alerts"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let id = &a["id"];
            let n = |k: &str| id[k].as_u64().unwrap();
            let (tier, cause, outcome) = (text(&a["tier"]), text(&a["cause"]), text(&a["outcome"]));
            (n("robot"), n("episode"), n("revision"), tier, cause, f(&a["raised_at"]), outcome)
        })
        .collect()
}

#[test]
fn the_pre_alert_foretells_each_trap_and_the_crossing_supersedes_it() {
    let tmp = tempfile::tempdir().unwrap();
    let paper = sim(&with_pre_alert("paper", "0.8", tmp.path()), &tmp.path().join("p"), &[]);
    let rows = alert_rows(&paper);
    assert_eq!(rows.len(), 2, "{rows:?}");
    let (info, warning) = (&rows[0], &rows[1]);
    assert_eq!((info.0, info.1, info.2), (2, 1, 0), "{rows:?}");
    assert_eq!(
        (info.3.as_str(), info.4.as_str(), info.6.as_str()),
        ("info", "forecast", "superseded")
    );
    assert_eq!((warning.0, warning.1, warning.2), (2, 1, 1), "{rows:?}");
    assert_eq!((warning.3.as_str(), warning.4.as_str()), ("warning", "crossing"));
    assert!(ON_WINDOW.contains(&warning.5), "{rows:?}");
    assert!(info.5 <= warning.5 - 2.0, "foretold less than 2 s ahead: {rows:?}");
    // The paper's timeline is untouched: the same episode, the same rescue.
    let e = episodes(robot(&paper, 2));
    assert!(e.len() == 1 && ON_WINDOW.contains(&f(&e[0]["on"])), "{e:?}");

    // A low level also foretells robot 3, which never crosses: cleared.
    let low = sim(&with_pre_alert("paper", "0.5", tmp.path()), &tmp.path().join("low"), &[]);
    let of_3: Vec<_> = alert_rows(&low).into_iter().filter(|r| r.0 == 3).collect();
    assert!(!of_3.is_empty(), "level 0.5: robot 3 is foretold in the paper run");
    for r in of_3 {
        assert_eq!((r.3.as_str(), r.6.as_str()), ("info", "recovered"), "{r:?}");
    }

    // Both traps of a re-timed mission are foretold, each by its own episode.
    let two = sim(&with_pre_alert("two-traps", "0.8", tmp.path()), &tmp.path().join("two"), &[]);
    let foretold: Vec<_> =
        alert_rows(&two).into_iter().filter(|r| r.4 == "forecast").map(|r| (r.1, r.6)).collect();
    assert_eq!(foretold, [(1, "superseded".into()), (2, "superseded".into())]);
}

#[test]
fn with_the_signed_lag_robot_2_is_still_helped_and_the_free_robots_gather_less_evidence() {
    let tmp = tempfile::tempdir().unwrap();
    let paper = scenario("paper");
    let text = fs::read_to_string(&paper).unwrap();
    let line = "\nsigma_noise = 0.0";
    assert!(text.contains(line), "paper.toml sets sigma_noise");
    let path = tmp.path().join("lag.toml");
    fs::write(&path, text.replace(line, &format!("{line}\nevidence = \"lag\""))).unwrap();
    let norm = sim(&paper, &tmp.path().join("norm"), &["--no-plots"]);
    let lag = sim(&path, &tmp.path().join("lag"), &["--no-plots"]);
    // Stuck in the trap, robot 2 lags along its path but is also pushed
    // aside, which the lag leaves out: the same episode, a little later
    // (6.40 s against 6.23 s).
    let (a, b) = (episodes(robot(&norm, 2)), episodes(robot(&lag, 2)));
    assert_eq!(b.len(), 1, "lag: {b:?}");
    let later = f(&b[0]["on"]) - f(&a[0]["on"]);
    assert!((0.0..=0.3).contains(&later), "norm {a:?}, lag {b:?}");
    assert_eq!(b[0]["outcome"], "completed");
    // Robots 1 and 3 pass the obstacles: pushed aside (and ahead), which the lag ignores.
    for id in [1, 3] {
        let (zn, zl) =
            (f(&robot(&norm, id)["max_decision_info"]), f(&robot(&lag, id)["max_decision_info"]));
        assert!(zl < zn, "robot {id}: max Z {zn} m with the norm, {zl} m with the lag");
        assert!(eps_of(&lag, id).is_empty(), "robot {id} triggered on its lag");
        // What the lag leaves out is published on its own: pushed 0.70 m
        // aside, whatever the evidence.
        let (on, ol) = (
            f(&robot(&norm, id)["max_sideways_offset"]),
            f(&robot(&lag, id)["max_sideways_offset"]),
        );
        assert!((0.5..1.0).contains(&on), "robot {id}: {on} m beside its path");
        assert_eq!(on, ol, "robot {id}: the offset does not depend on the evidence");
    }
}

#[test]
fn uav_2_is_helped_out_and_uavs_keep_their_distance() {
    let tmp = tempfile::tempdir().unwrap();
    for seed in ["0", "1", "2"] {
        let s = sim(
            &scenario("uav"),
            &tmp.path().join(format!("uav{seed}")),
            &["--seed", seed, "--no-plots"],
        );
        let r2 = robot(&s, 2);
        let eps = episodes(r2);
        assert_eq!(eps.len(), 1, "seed {seed}: {eps:?}");
        assert_eq!(eps[0]["outcome"], "completed");
        assert!(f(&r2["threshold"]) > 2.95 && f(&r2["threshold"]) < 3.05);
        for id in 1..=3 {
            let r = robot(&s, id);
            assert!(
                !r["goal_reached_at"].is_null(),
                "seed {seed}: UAV {id} never reached its goal"
            );
            let d = f(&r["min_robot_distance_autonomous"]);
            assert!(d >= 0.95 * 3.0, "seed {seed}: UAV {id} came within {d} m of another");
            if id != 2 {
                assert!(eps_of(&s, id).is_empty(), "seed {seed}: UAV {id} triggered");
            }
        }
    }
}

fn eps_of(s: &Value, id: u64) -> Vec<Value> {
    episodes(robot(s, id)).clone()
}

#[test]
fn same_seed_same_run_other_seed_other_wind() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, seed: &str| {
        let out = tmp.path().join(name);
        sim(&scenario("uav"), &out, &["--seed", seed, "--no-plots"]);
        fs::read(Path::new(&out).join("trajectory.csv")).unwrap()
    };
    let a = run("a", "5");
    assert_eq!(a, run("b", "5"), "same seed must give the same trajectory");
    assert_ne!(a, run("c", "6"), "another seed must change the wind");
}

#[test]
fn inter_robot_avoidance_keeps_the_safe_distance_head_on() {
    // Two robots swap places on nearly the same line with a 3 m safe distance.
    let tmp = tempfile::tempdir().unwrap();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/process/headon.toml");
    let s = sim(&path, &tmp.path().join("run"), &["--trigger", "none", "--no-plots"]);
    for id in [1, 2] {
        let r = robot(&s, id);
        let d = f(&r["min_robot_distance_autonomous"]);
        assert!(d >= 0.95 * 3.0, "robot {id} came within {d} m");
        assert!(!r["goal_reached_at"].is_null(), "robot {id} never got past the other");
        assert!(r["min_obstacle_distance"].is_null(), "no obstacles: null, not a number");
    }
    // Without the task they would pass 0.5 m apart.
    let text = fs::read_to_string(&path)
        .unwrap()
        .replace("[inter_robot]\nsafety_distance = 3.0\ngain = 2.0\n", "");
    let free = tmp.path().join("free.toml");
    fs::write(&free, text).unwrap();
    let s = sim(&free, &tmp.path().join("free"), &["--trigger", "none", "--no-plots"]);
    assert!(f(&robot(&s, 1)["min_robot_distance_autonomous"]) < 1.0);
}
